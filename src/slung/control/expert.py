"""The expert: a plan flown by the cascade PID (paper Section 4.2) with a payload swing damper.

Each UAV tracks its planned position and velocity (the setpoints the paper streamed to the
Pixhawks) one control step ahead. A team of two UAVs leaves the payload free to swing about
the line through the UAVs: an undamped 1.4 m pendulum (period ~2.4 s) that plain tracking
excites and never removes (measured: +-0.2 m in MuJoCo after 5 s of hover on paper-sim1). The
swing damper adds to every UAV's velocity setpoint

    kc * d + kd * d',    d = (p - mean_i xi_i) - (p_ref - mean_i xi_ref_i)   (horizontal),

i.e. the team moves towards where the payload hangs away from its planned place (the classic
"move under the load" rule); with kc = 2 /s, kd = -0.3 the paper-sim1 swing falls below 2 cm
within 5 s (``tests/test_control_expert.py``). With three or more UAVs the payload is held by
the geometry and the term is small.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slung.control.pid import CascadePID, PIDGains
from slung.control.reference import Reference


@dataclass(frozen=True)
class SwingGains:
    """Gains of the swing damper: ``kc`` (1/s) on the payload offset, ``kd`` (-) on its rate."""

    kc: float = 2.0
    kd: float = -0.3


def thrust_limits(scenario) -> tuple[float, np.ndarray]:
    """The scenario's tilt bound (rad) and per-UAV thrust magnitude bound (n,) in N."""
    _, hi = scenario.thrust_bounds()
    return float(scenario.limits.tilt_max), np.linalg.norm(hi.reshape(-1, 3), axis=1)


def make_pid(scenario, dt: float, gains: PIDGains | None = None) -> CascadePID:
    """A :class:`CascadePID` with the scenario's masses, gravity, tilt and thrust limits."""
    tilt, thrust_max = thrust_limits(scenario)
    sys = scenario.system
    return CascadePID(sys.uav_mass, sys.g, dt, gains, tilt_max=tilt, thrust_max=thrust_max)


def start_hover_force(scenario) -> np.ndarray:
    """Thrusts (n, 3) N that hold the start configuration at rest."""
    sys = scenario.system
    alpha, beta = np.asarray(scenario.start.alpha), np.asarray(scenario.start.beta)
    return sys.hover_control(alpha, beta).reshape(sys.n, 3)


class ExpertController:
    """Batched expert for B copies flying one :class:`Reference` (arrays (B, n, 3)).

    Args:
        reference: the tabulated plan; its ``dt`` is the controller period.
        scenario: the task (masses and limits).
        gains: PID gains.
        swing: swing-damper gains (``SwingGains(0, 0)`` gives the plain cascade PID).
    """

    def __init__(self, reference: Reference, scenario, gains: PIDGains | None = None,
                 swing: SwingGains | None = None) -> None:
        self.reference, self.scenario = reference, scenario
        self.swing = SwingGains() if swing is None else swing
        self.pid = make_pid(scenario, reference.dt, gains)
        self.hover = start_hover_force(scenario)
        self.reset(1)

    def reset(self, num: int = 1, index=None) -> None:
        """Zero the controller state of all ``num`` copies (or rows ``index``), the integrator
        preloaded with the start hover thrusts."""
        count = num if index is None else self.pid.integral.shape[0]
        bias = np.broadcast_to(self.hover, (count, *self.hover.shape))
        self.pid.reset(num, force_bias=bias if index is None else bias[index], index=index)

    def setpoints(self, k: np.ndarray, uav_pos: np.ndarray, uav_vel: np.ndarray,
                  payload_pos: np.ndarray, payload_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity setpoints (B, n, 3) at control steps k (B,), given the UAV
        positions/velocities (B, n, 3) and payload position/velocity (B, 3) now."""
        ref = self.reference
        k = np.asarray(k, dtype=int)
        pos_sp, vel_sp = ref.uav(k + 1)
        now_pos, now_vel = ref.uav(k)
        d = (payload_pos - uav_pos.mean(axis=1)) - (ref.payload_pos(k) - now_pos.mean(axis=1))
        dd = (payload_vel - uav_vel.mean(axis=1)) - (ref.payload_vel(k) - now_vel.mean(axis=1))
        damp = self.swing.kc * d + self.swing.kd * dd
        damp[..., 2] = 0.0  # the swing is horizontal; vertical tracking stays the PID's
        return pos_sp, vel_sp + damp[:, None, :]

    def __call__(self, k: np.ndarray, uav_pos: np.ndarray, uav_vel: np.ndarray,
                 payload_pos: np.ndarray, payload_vel: np.ndarray) -> np.ndarray:
        """Thrust force vectors (B, n, 3) N, world frame; advances the PID by one period."""
        pos_sp, vel_sp = self.setpoints(k, uav_pos, uav_vel, payload_pos, payload_vel)
        return self.pid(uav_pos, uav_vel, pos_sp, vel_sp)
