"""The re-planner as the environments' expert: one :class:`~slung.closedloop.replanning.Replanner` per copy.

With ``expert="replan"`` an environment's ``expert_action()`` flies the thrusts of a
receding-horizon re-planner (:mod:`slung.closedloop.replanning`) for each copy's sensed (noisy) state at
that copy's own time, in place of the plan flown by the cascade PID. Each copy's re-planner
starts again from the first plan at that copy's reset; with moving obstacles it is given the
obstacles where they are at the copy's time.
"""

from __future__ import annotations

import numpy as np

from slung.closedloop.replan_options import ReplanOptions
from slung.closedloop.replanning import Replanner


class ReplanExpert:
    """Thrusts (B, n, 3) N of B re-planners, one per copy of a batched environment.

    Args:
        scenario: the task (obstacles at t = 0).
        plan: the first plan of every copy (a successful :class:`~slung.Plan`).
        num: B.
        dt: control period (s).
        hold: how long the goal is held after a plan's t_N (s).
        options: :class:`~slung.ReplanOptions`.
    """

    def __init__(self, scenario, plan, num: int, dt: float, hold: float, options: ReplanOptions) -> None:
        self.scenario, self.dt = scenario, float(dt)
        first = Replanner(scenario, plan, dt, options, hold=hold)  # may remake the plan with its margins, once
        self.replanners = [first] + [Replanner(scenario, first.plan, dt, options, hold=hold) for _ in range(num - 1)]

    def reset(self, index: np.ndarray) -> None:
        """Start copies ``index`` again from the first plan, clock 0, empty logs."""
        for b in np.asarray(index, dtype=int):
            self.replanners[b].reset()

    def thrust(self, observed, step_index: np.ndarray, fallback: np.ndarray,
               integral: np.ndarray | None = None) -> np.ndarray:
        """Thrusts (B, n, 3) N for the sensed snapshot ``observed`` at steps ``step_index`` (B,);
        a copy whose sensed state is not finite (it diverged) gets ``fallback`` (n, 3) N.
        ``integral`` (B, 3) N: each re-planner's integral term replaced by this one (the
        re-planner's own state, its integral included, is left as it is)."""
        out = np.empty((len(self.replanners), *fallback.shape))
        for b, replanner in enumerate(self.replanners):
            pieces = (observed.payload[b], observed.payload_vel[b], observed.uav[b], observed.uav_vel[b])
            if not all(np.isfinite(p).all() for p in pieces):
                out[b] = fallback
                continue
            t = float(step_index[b]) * self.dt
            obstacles = self.scenario.obstacles_at(t) if self.scenario.moving else None
            out[b] = replanner.thrust(t, *pieces, obstacles)
            if integral is not None:
                out[b] += integral[b] - replanner.integral
        return out
