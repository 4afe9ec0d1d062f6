"""Tracking controllers: the cascade PID that flies planned UAV setpoints (the expert) and the
attitude/thrust layer of the MuJoCo quadrotors."""

from slung.control.attitude import AttitudeController, AttitudeGains, frame_inertia
from slung.control.pid import CascadePID, PIDGains

__all__ = ["AttitudeController", "AttitudeGains", "CascadePID", "PIDGains", "frame_inertia"]
