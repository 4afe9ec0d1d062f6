"""A state observer for a team in flight: the model's prediction corrected by noisy measurements.

Positions and velocities measured by motion capture carry noise (the environments' default:
1 cm and 5 cm/s), and a cable's angle rates, the rates of the payload-to-UAV direction, carry
that velocity noise divided by the cable length. A plan made from one such sample brakes for a
swing that is not there. :class:`StateObserver` keeps an estimate of the full model state
``x = [q, qdot]`` (nx,): every control step it predicts with one RK4 step of the nominal model
under the thrusts that were commanded, then corrects each coordinate and its rate towards the
measurement with the steady-state Kalman gain of a constant-velocity model (per coordinate:
the position and the velocity both measured, the model's error an unknown acceleration). The
gains are computed here by iterating the 2x2 Riccati recursion (written by hand: no SciPy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slung.dynamics import Model
from slung.errors import ValidationError


@dataclass(frozen=True)
class ObserverNoise:
    """Standard deviations the observer assumes: measured positions (m) and velocities (m/s),
    and the model's acceleration error (m/s^2 on the payload, rad/s^2 on the angles). The
    defaults: the environments' sensor noise, and the model errors that gave the smallest
    estimation errors in closed loop under their default disturbances
    (``benchmarks/observer_errors.py``, docs/design-notes/replanning-warm-start.md)."""

    position: float = 0.01
    velocity: float = 0.05
    payload_acceleration: float = 1.0
    angle_acceleration: float = 1.0

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "payload_acceleration", "angle_acceleration"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise ValidationError(f"noise.{name}", f"must be a finite number > 0, got {value!r}")


def steady_state_gain(dt: float, position_sigma: float, velocity_sigma: float, acceleration_sigma: float,
                      iterations: int = 500) -> np.ndarray:
    """The steady-state Kalman gain (2, 2) of ``[position, velocity]`` with both measured
    (standard deviations ``position_sigma``, ``velocity_sigma``) and a white acceleration of
    ``acceleration_sigma`` driving it over steps of ``dt`` (s)."""
    F = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([[0.5 * dt**2], [dt]])
    Q = acceleration_sigma**2 * (G @ G.T)
    R = np.diag([position_sigma**2, velocity_sigma**2])
    P = R.copy()
    for _ in range(iterations):
        prior = F @ P @ F.T + Q
        gain = prior @ np.linalg.inv(prior + R)
        P = (np.eye(2) - gain) @ prior
    return gain


class StateObserver:
    """The estimate of one team's state, updated once per control step (every ``dt``).

    Args:
        system: the nominal :class:`slung.System` (the model the planner uses).
        dt: control period (s).
        noise: :class:`ObserverNoise`.
    """

    def __init__(self, system, dt: float, noise: ObserverNoise | None = None) -> None:
        self.model, self.dt = Model(system), float(dt)
        noise = noise or ObserverNoise()
        nq = system.nq
        lengths = np.repeat(np.asarray(system.cable_length, float), 2)  # a_i, b_i
        # an angle is the direction of the difference of two measured points
        pos_sigma = np.concatenate([np.full(3, noise.position), np.sqrt(2) * noise.position / lengths])
        vel_sigma = np.concatenate([np.full(3, noise.velocity), np.sqrt(2) * noise.velocity / lengths])
        acc_sigma = np.concatenate([np.full(3, noise.payload_acceleration), np.full(nq - 3, noise.angle_acceleration)])
        gains = np.stack([steady_state_gain(self.dt, p, v, a) for p, v, a in zip(pos_sigma, vel_sigma, acc_sigma,
                                                                                 strict=True)])
        self.gains = gains  # (nq, 2, 2): per coordinate, [[from position, from velocity] of position; of velocity]
        self.estimate: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the estimate (the next measurement is taken as it is)."""
        self.estimate = None

    def update(self, measured: np.ndarray, thrust: np.ndarray | None) -> np.ndarray:
        """The estimate (nx,) after the measurement ``measured`` (nx,) of this step, predicted
        from the last estimate under ``thrust`` (nu,) N, the thrusts commanded since (None:
        the first measurement, taken as it is)."""
        measured = np.asarray(measured, float)
        if self.estimate is None or thrust is None:
            self.estimate = measured.copy()
            return self.estimate.copy()
        nq = self.model.system.nq
        with np.errstate(all="ignore"):  # a diverged prediction is replaced below
            prior = self.model.rk4_step(self.estimate, np.asarray(thrust, float).reshape(-1), self.dt)
        if not np.all(np.isfinite(prior)):
            self.estimate = measured.copy()
            return self.estimate.copy()
        innovation = (measured - prior).reshape(2, nq)  # rows: positions, velocities
        azimuths = innovation[0, 3::2]  # a_i: the same direction 2 pi apart
        innovation[0, 3::2] = np.remainder(azimuths + np.pi, 2 * np.pi) - np.pi
        correction = np.einsum("kij,jk->ik", self.gains, innovation)
        self.estimate = prior + correction.reshape(-1)
        return self.estimate.copy()
