"""Attitude and thrust layer of a quadrotor (geometric SO(3) control, Lee et al. 2010).

A desired thrust force vector (world frame) fixes the body z axis; a yaw setpoint fixes the rest
of the attitude. The controller returns the collective thrust (N, along the body z axis) and
the body torques (N m) that a mixer would hand to the four rotors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slung.infra._reduce import clip


def frame_inertia(mass: float, arm: float = 0.165, rotor_mass: float = 0.07,
                  body_size: tuple[float, float, float] = (0.10, 0.10, 0.06)) -> np.ndarray:
    """Principal inertia (3,) in kg m^2 of an X quadrotor: four rotor units (motor + propeller,
    ``rotor_mass`` kg each) at ``arm`` m from the centre (330 mm motor-to-motor -> 0.165 m) and
    the rest of ``mass`` as a solid box of ``body_size`` (m)."""
    body = mass - 4 * rotor_mass
    a, b, c = body_size
    r2 = (arm / np.sqrt(2.0)) ** 2  # each rotor's offset along x and along y
    ixx = body * (b * b + c * c) / 12 + 4 * rotor_mass * r2
    iyy = body * (a * a + c * c) / 12 + 4 * rotor_mass * r2
    izz = body * (a * a + b * b) / 12 + 4 * rotor_mass * arm * arm
    return np.array([ixx, iyy, izz])


@dataclass(frozen=True)
class AttitudeGains:
    """Natural frequency (rad/s) and damping ratio of the attitude loop, per body axis."""

    omega: tuple[float, float, float] = (25.0, 25.0, 8.0)
    zeta: tuple[float, float, float] = (0.8, 0.8, 0.9)


class AttitudeController:
    """Batched geometric attitude controller for ``n`` quadrotors.

    Args:
        inertia: principal inertias (n, 3) or (3,) in kg m^2.
        gains: :class:`AttitudeGains`.
        torque_max: torque bound (3,) in N m.
    """

    def __init__(self, inertia: np.ndarray, gains: AttitudeGains | None = None,
                 torque_max=(1.0, 1.0, 0.3)) -> None:
        gains = gains or AttitudeGains()
        self.J = np.atleast_2d(np.asarray(inertia, dtype=float))
        w, z = np.asarray(gains.omega), np.asarray(gains.zeta)
        self.kR = self.J * w * w
        self.kw = self.J * 2.0 * z * w
        self.torque_max = np.asarray(torque_max, dtype=float)

    def __call__(self, R: np.ndarray, omega: np.ndarray, force: np.ndarray,
                 yaw: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Collective thrust (n,) N and body torques (n, 3) N m.

        Args:
            R: body-to-world rotations (n, 3, 3).
            omega: body angular velocities (n, 3) rad/s (body frame, as a gyro reads it).
            force: desired thrust vectors (n, 3) N, world frame.
            yaw: yaw setpoints (n,) or scalar, rad.
        """
        norm = np.linalg.norm(force, axis=-1, keepdims=True)
        b3 = np.where(norm > 1e-6, force / np.maximum(norm, 1e-12), np.array([0.0, 0.0, 1.0]))
        yaw = np.broadcast_to(np.asarray(yaw, dtype=float), b3.shape[:-1])
        b1c = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2, axis=-1, keepdims=True)
        b1 = np.cross(b2, b3)
        Rd = np.stack([b1, b2, b3], axis=-1)
        # e_R = 1/2 vee(Rd^T R - R^T Rd)
        E = np.einsum("nji,njk->nik", Rd, R)
        E = E - np.swapaxes(E, -1, -2)
        e_R = 0.5 * np.stack([E[:, 2, 1], E[:, 0, 2], E[:, 1, 0]], axis=-1)
        Jw = self.J * omega
        torque = -self.kR * e_R - self.kw * omega + np.cross(omega, Jw)
        torque = clip(torque, -self.torque_max, self.torque_max)
        thrust = np.einsum("ni,ni->n", force, R[:, :, 2])
        return np.maximum(thrust, 0.0), torque
