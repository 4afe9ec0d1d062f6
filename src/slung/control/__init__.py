"""Tracking controllers: the cascade PID that flies planned UAV setpoints, the expert (a plan
flown by that PID with a swing damper), a plan tracker with thrust feed-forward and PDs on the
payload and the cables, the integral term on the payload error that the re-planner adds to it,
and the attitude/thrust layer of the MuJoCo quadrotors."""

from slung.control.attitude import AttitudeController, AttitudeGains, frame_inertia
from slung.control.expert import ExpertController, SwingGains, make_pid, start_hover_force
from slung.control.integral import INTEGRAL_GAIN, INTEGRAL_LIMIT, PayloadIntegral
from slung.control.pid import CascadePID, PIDGains
from slung.control.reference import Reference
from slung.control.tracker import PlanTracker, TrackerGains

__all__ = ["INTEGRAL_GAIN", "INTEGRAL_LIMIT", "AttitudeController", "AttitudeGains", "CascadePID", "ExpertController",
           "PIDGains", "PayloadIntegral", "PlanTracker", "Reference", "SwingGains", "TrackerGains", "frame_inertia", "make_pid", "start_hover_force"]
