"""A plan tabulated at the control rate: what a tracking controller or a track task looks up.

:meth:`slung.Plan.sample` re-integrates the plan between its nodes; doing that at every control
step of every environment would cost more than the simulation, so :class:`Reference` samples it
once at ``t_k = k dt`` for ``k = 0..K`` and holds the final state for ``hold`` seconds after t_N
(the settle phase in which the team hovers over the goal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from slung.errors import ValidationError
from slung.infra._reduce import clip
from slung.model.fast_model import FastModel


class Targets(NamedTuple):
    """What a tracker aims at over control steps k (B,): the plan at the end of the step (k + 1)
    and its thrust over the step (k)."""

    uav_pos: np.ndarray  #: (B, n, 3) m, planned UAV positions at k + 1
    uav_vel: np.ndarray  #: (B, n, 3) m/s, at k + 1
    payload: np.ndarray  #: (B, 3) m, planned payload position at k + 1
    payload_vel: np.ndarray  #: (B, 3) m/s, at k + 1
    thrust: np.ndarray | None  #: (B, n, 3) N, the plan's thrusts at k (None: a plan without controls)


#: the longest table a reference makes (10^6 steps: ~28 h at 100 Hz, a few hundred MB of states)
MAX_STEPS = 1_000_000


@dataclass(frozen=True)
class Reference:
    """Plan states and UAV setpoints at the control steps ``t_k = k dt``, k = 0..K.

    Attributes:
        dt: control period (s).
        t_final: the plan's t_N (s); after it the final state is held.
        states: (K+1, nx) model states.
        uav_pos, uav_vel: (K+1, n, 3) UAV positions (m) and velocities (m/s).
        thrust: (K+1, n, 3) the plan's thrust vectors (N), held over each interval; after t_N
            the thrusts that hold the final configuration at rest.
    """

    dt: float
    t_final: float
    states: np.ndarray
    uav_pos: np.ndarray
    uav_vel: np.ndarray
    thrust: np.ndarray | None = None

    @classmethod
    def from_plan(cls, plan, dt: float, hold: float = 5.0) -> Reference:
        """Tabulate ``plan`` (a :class:`slung.Plan`) every ``dt`` s until ``t_N + hold``."""
        if not dt > 0:
            raise ValidationError("dt", f"must be > 0, got {dt!r}")
        if not 0 <= hold < math.inf:
            raise ValidationError("hold", f"must be finite and >= 0, got {hold!r}")
        steps = (plan.t_final + hold) / dt
        if not steps <= MAX_STEPS:
            raise ValidationError("dt", f"{dt!r} s tabulates t_N + hold = {plan.t_final + hold:g} s in "
                                  f"{steps:g} steps, more than {MAX_STEPS}")
        steps = int(math.ceil(steps - 1e-9))
        times = np.minimum(np.arange(steps + 1) * dt, plan.t_final)
        states = np.asarray(plan.sample(times), dtype=float)
        model = FastModel(plan.scenario.system)
        return cls(float(dt), float(plan.t_final), states, model.uav_positions(states),
                   model.uav_velocities(states), _thrusts(plan, np.arange(steps + 1) * dt))

    @property
    def steps(self) -> int:
        """K: index of the last tabulated step."""
        return len(self.states) - 1

    @property
    def nq(self) -> int:
        return self.states.shape[1] // 2

    def index(self, k: np.ndarray | int) -> np.ndarray:
        """Step indices clipped to [0, K] (the final state is held beyond the table)."""
        steps = np.asarray(k)
        if steps.dtype.kind != "i":  # unsigned, float or beyond int64 (a time far past the table): clipped first
            steps = np.asarray(clip(steps.astype(float), 0, self.steps))
        return clip(steps.astype(np.int64, copy=False), 0, self.steps)

    def payload_pos(self, k: np.ndarray | int) -> np.ndarray:
        """Planned payload positions (..., 3) m at steps k (...)."""
        return self.states[self.index(k), :3]

    def payload_next(self, k: np.ndarray | int) -> np.ndarray:
        """Planned payload positions (..., 3) m at the end of steps k >= 0 (...), i.e.
        ``payload_pos(k + 1)``, in one lookup (the integral term's every step): the targets'
        payload column of :meth:`targets`' table."""
        m = 6 * self.uav_pos.shape[1]
        return self._target_table[self.index(k), m:m + 3]

    def payload_vel(self, k: np.ndarray | int) -> np.ndarray:
        """Planned payload velocities (..., 3) m/s at steps k (...)."""
        nq = self.nq
        return self.states[self.index(k), nq:nq + 3]

    def uav_thrust(self, k: np.ndarray | int) -> np.ndarray:
        """The plan's thrust vectors (..., n, 3) N at steps k (...)."""
        if self.thrust is None:
            raise ValidationError("plan", "has no controls to tabulate thrusts from")
        return self.thrust[self.index(k)]

    def uav(self, k: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """Planned UAV positions and velocities, each (..., n, 3), at steps k (...)."""
        i = self.index(k)
        return self.uav_pos[i], self.uav_vel[i]

    def targets(self, k: np.ndarray) -> Targets:
        """:class:`Targets` of steps k (B,): one table lookup (a tracker's every step)."""
        rows = self._target_table[self.index(k)]  # (B, width)
        B, n = len(rows), self.uav_pos.shape[1]
        m = 3 * n
        return Targets(rows[:, :m].reshape(B, n, 3), rows[:, m:2 * m].reshape(B, n, 3), rows[:, 2 * m:2 * m + 3],
                       rows[:, 2 * m + 3:2 * m + 6],
                       None if self.thrust is None else rows[:, 2 * m + 6:].reshape(B, n, 3))

    @cached_property
    def _target_table(self) -> np.ndarray:
        """(K+1, 6n + 6 [+ 3n]) rows of :meth:`targets`: the plan at k + 1 (held at K) and the thrust at k."""
        nxt = self.index(np.arange(self.steps + 1) + 1)
        nq, K1 = self.nq, self.steps + 1
        parts = [self.uav_pos[nxt].reshape(K1, -1), self.uav_vel[nxt].reshape(K1, -1),
                 self.states[nxt, :3], self.states[nxt, nq:nq + 3]]
        if self.thrust is not None:
            parts.append(self.thrust.reshape(K1, -1))
        return np.concatenate(parts, axis=-1)


def _thrusts(plan, times: np.ndarray) -> np.ndarray | None:
    """The plan's thrusts (len(times), n, 3) N at ``times``: the control of the interval each
    time falls in, and the final configuration's hover thrusts after t_N (None for a
    plan-like object without controls)."""
    if getattr(plan, "controls", None) is None or getattr(plan, "times", None) is None:
        return None
    sys = plan.scenario.system
    controls = np.asarray(plan.controls, dtype=float)
    interval = np.clip(np.searchsorted(plan.times, times, side="right") - 1, 0, len(controls) - 1)
    out = controls[interval].reshape(len(times), sys.n, 3)
    _, alpha, beta = sys.unpack_q(np.asarray(plan.states[-1, : sys.nq]))
    out[times >= plan.t_final] = np.asarray(sys.hover_control(alpha, beta)).reshape(sys.n, 3)
    return out
