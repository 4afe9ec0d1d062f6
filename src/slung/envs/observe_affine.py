"""The observations of a few copies as the affine maps they are: one matrix product each.

Apart from its obstacle slots, every entry of an observation (:mod:`slung.envs.observe`) is a
state or plan value or the difference of two, so the observation is an affine function of one
input row per copy: the sensed state, the elapsed fraction and the plan's row of the step. For
the one copy of a single env, numpy's per-call cost is most of the layout's assembly (some
thirty operations on arrays of three to sixty entries); one product ``z @ A + c`` gives the same
values for a fraction of it.

:class:`AffineObservation` reads ``A`` and ``c`` from the layout's own assembly
(:func:`~slung.envs.observe.centralised`, :func:`~slung.envs.observe.per_agent`) once, at zero
and at each unit input, so the layout is written once. Every coefficient is 0 or +-1 and each
entry sums at most two inputs (a difference), so the product in float64 is the assembly's own
arithmetic and the observation equals it to the bit (``tests/test_observe_affine.py``). A
non-finite input would spread through the product's zero coefficients, so such a state is
left to the assembly, which bounds it entry by entry.

The plan tracker's thrusts are an affine map of the same input rows too
(:mod:`slung.envs.tracker_affine`).
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

import numpy as np

from slung.envs.observe import (
    agent_slots_at,
    bounded,
    centralised,
    centralised_slots_at,
    per_agent,
    track_pieces,
    track_row_size,
)

#: up to this many copies an observation is one product (more: the assembly's slices are cheaper)
FEW_COPIES = 8
#: input entries below this magnitude: no product or sum of them overflows float64 (no NaN can arise)
MODERATE = 1e150


def moderate(z: np.ndarray) -> bool:
    """Whether every entry of the input rows z is finite and below :data:`MODERATE` in magnitude,
    so that the maps' products are finite (an observation's float32 cast may still reach inf,
    which its bound clips)."""
    return bool(np.abs(z).max() < MODERATE)  # NaN compares False


class AffineObservation:
    """One observation layout (centralised or per agent) of a team as ``z @ A + c``.

    The input row z of a copy (float64): payload (3) m, payload velocity (3) m/s, UAVs (3n) m,
    UAV velocities (3n) m/s, tensions / (m_p g) (n), elapsed fraction (1), and in the track task
    the plan's row of the step (:func:`~slung.envs.observe.track_pieces`' layout) and, if
    observed, the integral term / (m_p g) (3).

    Args:
        agents: per-agent observations (:func:`~slung.envs.observe.per_agent`), else centralised.
        n: UAVs.
        goal: (3,) m, the payload's goal.
        count: obstacle slots per point (K).
        lookahead: look-ahead steps of the plan (L; track task).
        track, thrust, integral: the layout's optional parts (track task, the plan's thrusts,
            the integral term), as :func:`~slung.envs.observe.centralised_size` takes them.
    """

    def __init__(self, agents: bool, n: int, goal: np.ndarray, count: int, lookahead: int, track: bool,
                 thrust: bool = False, integral: bool = False) -> None:
        self.agents, self.n, self.count = agents, n, count
        self.lookahead, self.thrust = lookahead, thrust
        self.track, self.integral = track, track and integral
        self._assemble: Callable = per_agent if agents else centralised
        self._slots_at = agent_slots_at(n) if agents else centralised_slots_at(n)
        size = self.input_size
        self.c = self._probe(np.zeros((1, size)), goal)[0]  # (dim or n dim,): the constant
        zero_and_units = self._probe(np.vstack([np.zeros(size), np.eye(size)]), np.zeros(3))  # one batched assembly
        self.A = zero_and_units[1:] - zero_and_units[0]  # (size, dim or n dim)

    @property
    def input_size(self) -> int:
        """The length of a copy's input row z."""
        return sum(self.widths())

    def widths(self) -> list[int]:
        """The lengths of the input row's parts, in order (see the class docstring)."""
        n = self.n
        widths = [3, 3, 3 * n, 3 * n, n, 1]
        if self.track:
            widths.append(track_row_size(n, self.lookahead, self.thrust))
        if self.integral:
            widths.append(3)
        return widths

    def inputs(self, snap, weight: float, step_rows: np.ndarray, integral: np.ndarray | None = None) -> np.ndarray:
        """The input rows z (B, input_size) of the copies of ``snap`` (:class:`~slung.envs.core.Snapshot`):
        ``weight`` m_p g (N), ``step_rows`` (B, 1 [+ W]) each copy's elapsed fraction and, in the
        track task, the plan's row of its step, and the integral term / (m_p g) (B, 3) where the
        layout has it."""
        B = len(snap.payload)
        parts = [snap.payload, snap.payload_vel, snap.uav.reshape(B, -1), snap.uav_vel.reshape(B, -1),
                 snap.tension / weight, step_rows]
        if self.integral:
            parts.append(integral)
        return np.concatenate(parts, axis=1)

    def __call__(self, z: np.ndarray, slot_values: np.ndarray) -> np.ndarray:
        """Observations (B, dim) (per agent (B, n, dim)) float32 of :func:`moderate` input rows z
        (B, input_size) and the obstacle slots' values (B, 4K) (per agent (B, n, 4K)), bounded as
        the assembly bounds them (other rows are the assembly's to bound, entry by entry)."""
        out = (z @ self.A + self.c).astype(np.float32)
        if self.agents:
            out = out.reshape(len(z), self.n, -1)
        out[..., self._slots_at:self._slots_at + 4 * self.count] = slot_values
        return bounded(out, nan_free=True)  # moderate rows (see `moderate`) make no NaN

    def _probe(self, z: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The assembly's observations (R, dim or n dim) of input rows z (R, input_size) in
        float64, with ``goal`` and empty slots."""
        n, R = self.n, len(z)
        parts = np.split(z, np.cumsum(self.widths())[:-1], axis=1)
        snap = SimpleNamespace(payload=parts[0], payload_vel=parts[1], uav=parts[2].reshape(R, n, 3),
                               uav_vel=parts[3].reshape(R, n, 3), tension=parts[4])
        track = None
        if self.track:
            track = track_pieces(parts[6], n, self.lookahead, self.thrust)
            if self.integral:
                track["payload_integral"] = parts[7]
        return self._assemble(snap, goal, 1.0, (), self.count, parts[5][:, 0], track, None, None,
                              np.float64).reshape(R, -1)

