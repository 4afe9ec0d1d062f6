"""A plan tracker in the task's own coordinates: the plan's thrusts fed forward, one PD on the
payload and one on each cable.

The expert (:class:`~slung.control.ExpertController`, the paper's cascade PID on UAV setpoints)
has no thrust feed-forward, and the time-optimal plan rides its thrust and tilt bounds, so the
PID lags it. Feeding the plan's thrusts forward removes that lag, but a PD on the UAV positions
alone leaves the payload free to swing under a gust: the UAVs hold their planned places while
the payload is pushed aside, which turns every cable. This tracker splits the correction:

* the payload's error (``p_ref - p``, ``v_ref - v``) is corrected by the whole team together
  (the same force on every UAV), which carries the payload back;
* each cable's error, the planned vector from the payload to its UAV minus the flown one (and
  its rate), is corrected by its own UAV, which keeps the cable at its planned direction.

With equal gains the two add up to a PD on the UAV positions; a stiffer cable PD holds the
cables to the plan (low swing) at little cost in payload tracking. The default gains were
chosen on 6 val scenarios of forest-3uav in MuJoCo with the disturbance preset (UAVs of about
1 kg); a sweep is in ``benchmarks/tracking_feedforward.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slung.control.reference import Reference
from slung.errors import ValidationError


@dataclass(frozen=True)
class TrackerGains:
    """PD gains of :class:`PlanTracker`: payload (common to the team) and cable (per UAV)."""

    kp_payload: float = 15.0  # N/m
    kd_payload: float = 8.0  # N s/m
    kp_cable: float = 25.0  # N/m
    kd_cable: float = 9.0  # N s/m

    def __post_init__(self) -> None:
        for name in ("kp_payload", "kd_payload", "kp_cable", "kd_cable"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValidationError(name, f"must be a finite gain >= 0, got {value!r}")


class PlanTracker:
    """Batched thrusts (B, n, 3) N that track a :class:`Reference` (stateless: no integrators).

    Args:
        reference: the plan tabulated at the control rate.
        gains: :class:`TrackerGains`.
    """

    def __init__(self, reference: Reference, gains: TrackerGains | None = None) -> None:
        self.reference = reference
        self.gains = gains or TrackerGains()

    def __call__(self, k: np.ndarray, uav_pos: np.ndarray, uav_vel: np.ndarray, payload: np.ndarray,
                 payload_vel: np.ndarray) -> np.ndarray:
        """Thrusts (B, n, 3) N at control steps k (B,) for the sensed UAV positions and
        velocities (B, n, 3) and payload position and velocity (B, 3); the targets are the
        plan's at the end of the step (k + 1), the feed-forward its thrust over the step (k)."""
        ref, g = self.reference, self.gains
        pos_ref, vel_ref = ref.uav(k + 1)
        p_ref, v_ref = ref.payload_pos(k + 1), ref.payload_vel(k + 1)
        payload_push = g.kp_payload * (p_ref - payload) + g.kd_payload * (v_ref - payload_vel)  # (B, 3)
        cable_err = (pos_ref - p_ref[:, None]) - (uav_pos - payload[:, None])  # (B, n, 3)
        cable_rate_err = (vel_ref - v_ref[:, None]) - (uav_vel - payload_vel[:, None])
        return (ref.uav_thrust(k) + payload_push[:, None] + g.kp_cable * cable_err
                + g.kd_cable * cable_rate_err)
