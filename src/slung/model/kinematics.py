"""Kinematics of the team, written once: the cable unit vector (numpy for any batch shape
``...``, or CasADi for the symbolic model and the planner), the UAV positions and velocities it
gives, and the inverse map from measured positions to the model state (the observer, the MuJoCo
backend and the renderer all read states through :func:`state_from_positions`).

Per cable i, the azimuth ``a_i`` and elevation ``b_i`` (rad) give the unit vector from the
payload to UAV i, ``eta_i = [cos a cos b, sin a cos b, sin b]``, and UAV i sits at
``xi_i = p + l_i eta_i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def cable_directions(alpha: Any, beta: Any) -> Any:
    """Unit vectors from the payload to each UAV: numpy angles (..., n) in rad -> (..., n, 3);
    CasADi scalars (one cable's angles, SX/MX) -> the column (3,) the symbolic model uses."""
    if type(alpha).__module__.startswith("casadi") or type(beta).__module__.startswith("casadi"):
        import casadi as cs

        return cs.vertcat(cs.cos(alpha) * cs.cos(beta), cs.sin(alpha) * cs.cos(beta), cs.sin(beta))
    return np.stack(cable_components((np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta))), axis=-1)


def cable_components(trig: Sequence[Any]) -> tuple[Any, Any, Any]:
    """The cable unit vector's components ``(x, y, z)`` from ``(cos a, sin a, cos b, sin b)``
    (arrays of any one shape): what :func:`cable_directions` stacks, for the code that keeps
    the angles' cosines and sines between steps (:class:`slung.model.fast_model.FastModel`)."""
    ca, sa, cb, sb = trig
    return ca * cb, sa * cb, sb


def cable_direction_rates(alpha: np.ndarray, beta: np.ndarray, alpha_rate: np.ndarray,
                          beta_rate: np.ndarray) -> np.ndarray:
    """Time derivatives (..., n, 3) in 1/s of the cable unit vectors, from the angles (..., n)
    rad and their rates (..., n) rad/s."""
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    ald, bed = alpha_rate, beta_rate
    return np.stack([-sa * cb * ald - ca * sb * bed, ca * cb * ald - sa * sb * bed, cb * bed], axis=-1)


def uav_positions(payload: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
                  lengths: np.ndarray) -> np.ndarray:
    """UAV positions (..., n, 3) in m: payload positions (..., 3) m, cable angles (..., n) rad,
    cable lengths (n,) or (..., n) m."""
    return payload[..., None, :] + np.asarray(lengths)[..., None] * cable_directions(alpha, beta)


def uav_velocities(payload_velocity: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
                   alpha_rate: np.ndarray, beta_rate: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """UAV velocities (..., n, 3) in m/s: payload velocities (..., 3) m/s, cable angles (..., n)
    rad and their rates (..., n) rad/s, cable lengths (n,) or (..., n) m."""
    rates = cable_direction_rates(alpha, beta, alpha_rate, beta_rate)
    return payload_velocity[..., None, :] + np.asarray(lengths)[..., None] * rates


def state_from_positions(payload: np.ndarray, payload_velocity: np.ndarray, uav: np.ndarray,
                         uav_velocity: np.ndarray, near_alpha: np.ndarray | None = None) -> np.ndarray:
    """The model state (..., 3 + 2n + 3 + 2n) = ``[p, a_1, b_1, .., pdot, adot_1, bdot_1, ..]``
    of measured positions and velocities: payload (..., 3) m and m/s, UAVs (..., n, 3) m and
    m/s. The angles are those of each payload-to-UAV vector (whatever its length: a measured
    cable may be stretched by noise), their rates the rates of that vector's direction; the
    azimuths within pi of ``near_alpha`` (..., n) rad when given (else in (-pi, pi])."""
    r = np.asarray(uav, float) - np.asarray(payload, float)[..., None, :]
    rd = np.asarray(uav_velocity, float) - np.asarray(payload_velocity, float)[..., None, :]
    rho2 = np.maximum(r[..., 0] ** 2 + r[..., 1] ** 2, 1e-12)
    rho = np.sqrt(rho2)
    alpha = np.arctan2(r[..., 1], r[..., 0])
    if near_alpha is not None:
        alpha = near_alpha + np.remainder(alpha - near_alpha + np.pi, 2 * np.pi) - np.pi
    beta = np.arctan2(r[..., 2], rho)
    alpha_rate = (r[..., 0] * rd[..., 1] - r[..., 1] * rd[..., 0]) / rho2
    rho_rate = (r[..., 0] * rd[..., 0] + r[..., 1] * rd[..., 1]) / rho
    beta_rate = (rho * rd[..., 2] - r[..., 2] * rho_rate) / (rho2 + r[..., 2] ** 2)
    angles = np.stack([alpha, beta], axis=-1).reshape(*alpha.shape[:-1], -1)
    rates = np.stack([alpha_rate, beta_rate], axis=-1).reshape(*alpha.shape[:-1], -1)
    return np.concatenate([payload, angles, payload_velocity, rates], axis=-1)
