"""Tracking controllers: the cascade PID that flies planned UAV setpoints, the expert (a plan
flown by that PID with a swing damper) and the attitude/thrust layer of the MuJoCo quadrotors."""

from slung.control.attitude import AttitudeController, AttitudeGains, frame_inertia
from slung.control.expert import ExpertController, SwingGains, make_pid, start_hover_force
from slung.control.pid import CascadePID, PIDGains
from slung.control.reference import Reference

__all__ = ["AttitudeController", "AttitudeGains", "CascadePID", "ExpertController", "PIDGains",
           "Reference", "SwingGains", "frame_inertia", "make_pid", "start_hover_force"]
