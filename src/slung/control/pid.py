"""Cascade position/velocity PID with velocity feed-forward (the paper's Pixhawk, Section 4.2).

Every UAV tracks a position setpoint and a velocity setpoint. The outer loop turns the position
error into a velocity command around the feed-forward velocity; the inner loop turns the
velocity error into an acceleration (P + I + D), and the output is the thrust force vector that
produces it, ``F = m (a + g e3)``, tilt- and magnitude-limited like PX4's multicopter position
controller. The integrator carries the steady cable load (the controller knows nothing about
the payload), so it starts preloaded with the hover load when one is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slung.errors import ValidationError
from slung.infra._reduce import clip


@dataclass(frozen=True)
class PIDGains:
    """Gains and limits of the cascade (SI units).

    Attributes:
        kp_pos: position gain (1/s): velocity command per metre of error.
        kp_vel: velocity P gain (1/s): acceleration per m/s of error.
        ki_vel: velocity I gain (1/s^2).
        kd_vel: velocity D gain (dimensionless), on the measured velocity (no setpoint kick).
        vel_max: bound on the correction the position loop adds to the feed-forward (m/s).
        acc_max: bound on the commanded acceleration, per axis (m/s^2).
        integral_max: bound on the integrator, per axis (m/s^2 equivalent).
    """

    kp_pos: float = 2.5
    kp_vel: float = 5.0
    ki_vel: float = 2.0
    kd_vel: float = 0.0
    vel_max: float = 2.0
    acc_max: float = 9.81
    integral_max: float = 6.0


class CascadePID:
    """Batched cascade PID for ``n`` UAVs (arrays ``(B, n, 3)``).

    Args:
        masses: UAV masses (n,) in kg.
        g: gravity (m/s^2).
        dt: controller period (s).
        gains: :class:`PIDGains`.
        tilt_max: largest thrust angle from vertical (rad).
        thrust_max: largest thrust magnitude per UAV (n,) in N.
    """

    def __init__(self, masses, g: float, dt: float, gains: PIDGains | None = None,
                 tilt_max: float = math.radians(45.0), thrust_max=None) -> None:
        self.m = np.asarray(masses, dtype=float)
        if self.m.ndim != 1 or np.any(self.m <= 0):
            raise ValidationError("masses", "must be a list of positive masses")
        if not dt > 0:
            raise ValidationError("dt", f"must be > 0, got {dt}")
        self.g, self.dt = float(g), float(dt)
        self.gains = gains or PIDGains()
        self.tan_tilt = math.tan(tilt_max)
        self.thrust_max = (np.full(len(self.m), np.inf) if thrust_max is None
                           else np.broadcast_to(np.asarray(thrust_max, float), self.m.shape).copy())
        self.integral = np.zeros((1, len(self.m), 3))
        self._prev_vel: np.ndarray | None = None

    def reset(self, num: int = 1, force_bias: np.ndarray | None = None, index=None) -> None:
        """Zero the state of ``num`` copies (or of rows ``index``); preload the integrator so
        that zero error gives ``force_bias`` (B, n, 3) N, e.g. the hover thrusts."""
        if index is None:
            self.integral = np.zeros((num, len(self.m), 3))
            self._prev_vel = None
            index = slice(None)
        else:
            self.integral[index] = 0.0
        if force_bias is not None:
            bias = np.asarray(force_bias, float) / self.m[:, None]
            bias[..., 2] -= self.g
            self.integral[index] = np.clip(bias, -self.gains.integral_max, self.gains.integral_max)
        if self._prev_vel is not None:
            self._prev_vel[index] = np.nan

    def __call__(self, pos: np.ndarray, vel: np.ndarray, pos_sp: np.ndarray, vel_sp: np.ndarray) -> np.ndarray:
        """Thrust force vectors (B, n, 3) in N (world frame) from UAV positions/velocities and
        their setpoints, all (B, n, 3) in m and m/s. Advances the integrator by ``dt``."""
        k = self.gains
        v_cmd = vel_sp + clip(k.kp_pos * (pos_sp - pos), -k.vel_max, k.vel_max)
        err = v_cmd - vel
        acc = k.kp_vel * err + self.integral
        if k.kd_vel:
            if self._prev_vel is not None:
                dv = (vel - self._prev_vel) / self.dt
                acc -= k.kd_vel * np.nan_to_num(dv)
            self._prev_vel = vel.copy()
        acc = clip(acc, -k.acc_max, k.acc_max)
        force = self.m[:, None] * acc
        force[..., 2] += self.m * self.g
        force, saturated = self.limit(force)
        # conditional integration (anti-windup): hold the integrator while the output saturates
        self.integral = np.where(saturated[..., None], self.integral,
                                 clip(self.integral + k.ki_vel * self.dt * err, -k.integral_max, k.integral_max))
        return force

    def limit(self, force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tilt- and magnitude-limit thrust vectors (..., n, 3); returns them and a saturation
        flag (..., n). Vertical thrust is kept, the horizontal part shrinks (PX4's priority)."""
        force = np.array(force, dtype=float)
        fz = np.maximum(force[..., 2], 0.0)
        force[..., 2] = fz
        horiz = np.hypot(force[..., 0], force[..., 1])
        h_max = fz * self.tan_tilt
        scale = np.where(horiz > h_max, h_max / np.maximum(horiz, 1e-12), 1.0)
        force[..., :2] *= scale[..., None]
        norm = np.linalg.norm(force, axis=-1)
        over = norm > self.thrust_max
        force *= np.where(over, self.thrust_max / np.maximum(norm, 1e-12), 1.0)[..., None]
        return force, over | (scale < 1.0)
