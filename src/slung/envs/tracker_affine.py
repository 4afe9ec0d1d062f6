"""The plan tracker's thrusts of a few copies as the affine map they are, on the observation's
input rows.

The residual modes on the plan tracker add its thrusts to the policy's correction. With the
tracker's base gains alone (:attr:`~slung.control.tracker.PlanTracker.plain`) those thrusts are
the plan's terms of the step, from a table, plus a linear function of the sensed state, and the
sensed state (and the integral term) is part of the input row z of an
:class:`~slung.envs.observe_affine.AffineObservation`: one product on the row the observation
already made, instead of the tracker's dozen array operations.
"""

from __future__ import annotations

import numpy as np

from slung.control.tracker import PlanTracker
from slung.envs.observe_affine import AffineObservation


class AffineTrackerBase:
    """The plan tracker's thrusts (B, n, 3) N of a few copies, plus the integral term where the
    input row has it, as ``T[k] + z @ G`` on the input rows z of an
    :class:`~slung.envs.observe_affine.AffineObservation`.

    T is the tracker's :attr:`~slung.control.tracker.PlanTracker.plan_terms` (the plan's part
    at each step); G (input_size, 3n) is read from its
    :meth:`~slung.control.tracker.PlanTracker.state_terms` at each unit input, and the integral's
    inputs (the term / (m_p g)) carry ``weight`` on every UAV. The values equal the tracker's
    (plus the term) to rounding (~1e-15 N). Made for a tracker of the plain gains only
    (:attr:`~slung.control.tracker.PlanTracker.plain`).

    Args:
        tracker: a plain :class:`~slung.control.tracker.PlanTracker`.
        layout: the observation layout whose input rows z this reads.
        weight: m_p g (N), the integral inputs' scale.
        integral: add the integral term (the layout must observe it).
    """

    def __init__(self, tracker: PlanTracker, layout: AffineObservation, weight: float, integral: bool) -> None:
        if not tracker.plain:
            raise ValueError("the tracker's radial or across gains are not affine in the state")
        if integral and not layout.integral:
            raise ValueError("the layout's input rows do not hold the integral term")
        n, widths = layout.n, layout.widths()
        self.n, self.tracker, self.reference = n, tracker, tracker.reference
        self.table = tracker.plan_terms.reshape(len(tracker.plan_terms), 3 * n)  # (K+1, 3n)
        units = np.eye(layout.input_size)  # every unit input at once (the terms are batched)
        payload, payload_vel, uav, uav_vel = np.split(units, np.cumsum(widths)[:4], axis=1)[:4]
        R = len(units)
        self.G = tracker.state_terms(uav.reshape(R, n, 3), uav_vel.reshape(R, n, 3), payload,
                                     payload_vel).reshape(R, 3 * n)  # (input_size, 3n)
        if integral:  # the last three inputs: the term / (m_p g), on every UAV alike
            self.G[-3:] = np.tile(weight * np.eye(3), n)

    def __call__(self, k: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Thrusts (B, n, 3) N at control steps k (B,) of the copies' finite input rows z (B, input_size)."""
        force = z @ self.G
        force += self.table[self.reference.index(k)]
        return force.reshape(len(z), self.n, 3)
