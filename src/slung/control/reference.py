"""A plan tabulated at the control rate: what a tracking controller or a track task looks up.

:meth:`slung.Plan.sample` re-integrates the plan between its nodes; doing that at every control
step of every environment would cost more than the simulation, so :class:`Reference` samples it
once at ``t_k = k dt`` for ``k = 0..K`` and holds the final state for ``hold`` seconds after t_N
(the settle phase in which the team hovers over the goal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slung.errors import ValidationError
from slung.sim.analytic import FastModel


@dataclass(frozen=True)
class Reference:
    """Plan states and UAV setpoints at the control steps ``t_k = k dt``, k = 0..K.

    Attributes:
        dt: control period (s).
        t_final: the plan's t_N (s); after it the final state is held.
        states: (K+1, nx) model states.
        uav_pos, uav_vel: (K+1, n, 3) UAV positions (m) and velocities (m/s).
    """

    dt: float
    t_final: float
    states: np.ndarray
    uav_pos: np.ndarray
    uav_vel: np.ndarray

    @classmethod
    def from_plan(cls, plan, dt: float, hold: float = 5.0) -> Reference:
        """Tabulate ``plan`` (a :class:`slung.Plan`) every ``dt`` s until ``t_N + hold``."""
        if not dt > 0:
            raise ValidationError("dt", f"must be > 0, got {dt!r}")
        if not hold >= 0:
            raise ValidationError("hold", f"must be >= 0, got {hold!r}")
        steps = int(math.ceil((plan.t_final + hold) / dt - 1e-9))
        times = np.minimum(np.arange(steps + 1) * dt, plan.t_final)
        states = np.asarray(plan.sample(times), dtype=float)
        model = FastModel(plan.scenario.system)
        return cls(float(dt), float(plan.t_final), states, model.uav_positions(states),
                   model.uav_velocities(states))

    @property
    def steps(self) -> int:
        """K: index of the last tabulated step."""
        return len(self.states) - 1

    @property
    def nq(self) -> int:
        return self.states.shape[1] // 2

    def index(self, k: np.ndarray | int) -> np.ndarray:
        """Step indices clipped to [0, K] (the final state is held beyond the table)."""
        return _clip(np.asarray(k, dtype=int), 0, self.steps)

    def payload_pos(self, k: np.ndarray | int) -> np.ndarray:
        """Planned payload positions (..., 3) m at steps k (...)."""
        return self.states[self.index(k), :3]

    def payload_vel(self, k: np.ndarray | int) -> np.ndarray:
        """Planned payload velocities (..., 3) m/s at steps k (...)."""
        nq = self.nq
        return self.states[self.index(k), nq:nq + 3]

    def uav(self, k: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
        """Planned UAV positions and velocities, each (..., n, 3), at steps k (...)."""
        i = self.index(k)
        return self.uav_pos[i], self.uav_vel[i]


def _clip(x, lo, hi):
    # np.clip on small arrays costs ~10 us of dtype checks; two ufuncs cost ~1 us
    return np.minimum(np.maximum(x, lo), hi)
