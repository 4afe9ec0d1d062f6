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

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from slung.errors import ValidationError
from slung.infra.untrusted import check_number, real_array, short_repr
from slung.model.dynamics import Model
from slung.model.geometry import reference_point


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
            check_number(f"noise.{name}", getattr(self, name), low=0.0, low_open=True)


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
        self._predict_only = False

    def reset(self) -> None:
        """Forget the estimate (the next measurement is taken as it is)."""
        self.estimate = None
        self._predict_only = False

    def predict_next(self) -> None:
        """Let the next :meth:`update` predict only, ignoring its measurement (one missing, or
        refused by :class:`MeasurementGuard`'s gate)."""
        self._predict_only = True

    def update(self, measured: np.ndarray, thrust: np.ndarray | None) -> np.ndarray:
        """The estimate (nx,) after the measurement ``measured`` (nx,) of this step, predicted
        from the last estimate under ``thrust`` (nu,) N, the thrusts commanded since (None:
        the first measurement, taken as it is)."""
        measured = np.asarray(measured, float)
        predict_only, self._predict_only = self._predict_only or not np.all(np.isfinite(measured)), False
        if self.estimate is None or thrust is None:
            self.estimate = measured.copy()
            return self.estimate.copy()
        nq = self.model.system.nq
        with np.errstate(all="ignore"):  # a diverged prediction is replaced below
            prior = self.model.rk4_step(self.estimate, np.asarray(thrust, float).reshape(-1), self.dt)
        if not np.all(np.isfinite(prior)):
            self.estimate = measured.copy()
            return self.estimate.copy()
        if predict_only:  # no usable measurement this step: the model's prediction alone
            self.estimate = prior
            return self.estimate.copy()
        innovation = (measured - prior).reshape(2, nq)  # rows: positions, velocities
        azimuths = innovation[0, 3::2]  # a_i: the same direction 2 pi apart
        innovation[0, 3::2] = np.remainder(azimuths + np.pi, 2 * np.pi) - np.pi
        correction = np.einsum("kij,jk->ik", self.gains, innovation)
        self.estimate = prior + correction.reshape(-1)
        return self.estimate.copy()


# ---- the measurements a controller is given -------------------------------------------------
#: m: a measured position (payload or UAV) this far from where the last accepted measurement,
#: moved on at its velocity, puts it is refused as a sensor fault (motion capture's noise is
#: ~1 cm, a team at 2 m/s moves 4 cm in a 20 ms step)
GATE_M = 0.5
#: s: a gap without accepted measurements this long makes the prediction too stale to gate by
GATE_STALE_S = 0.5
#: consecutive refused measurements after which the next one is taken as it is: a team that
#: really was pushed that far is followed after a few steps, not flown blind
GATE_STEPS = 10


class MeasurementGuard:
    """The measurements handed to a controller (:meth:`slung.Replanner.thrust`), checked at its
    entry and stood in for where a sensor fails.

    A measurement of the wrong shape or type (a (2,) payload, complex numbers, a string) or a
    time that is not finite, negative or earlier than the last one is a caller's error: a
    :class:`ValidationError` naming ``t``, ``payload``, ``payload_vel``, ``uav`` or ``uav_vel``.
    A measurement holding NaN (a dropped sample) or one whose positions lie more than ``gate``
    m from where the last accepted one, moved on at its velocity, puts them (a glitch) is a
    sensor fault: it is replaced by that prediction and :attr:`fresh` is False (the observer
    then predicts, :meth:`StateObserver.predict_next`). After ``steps`` refused measurements in
    a row, or ``stale`` s without an accepted one, the next finite measurement is taken as it is.

    Obstacles measured for a re-plan (``obstacles="constant-velocity"``) are checked the same
    way: the same number and kinds as the scenario's, finite, and an obstacle whose centre
    jumps more than ``gate`` m from its prediction keeps its prediction (:meth:`obstacles`).

    Args:
        n: UAVs.
        start: the measurement (payload, payload velocity, UAVs, UAV velocities) assumed
            before the first one (the plan's start): what a missing first sample is replaced by.
    """

    def __init__(self, n: int, start: tuple[np.ndarray, ...], gate: float = GATE_M, stale: float = GATE_STALE_S,
                 steps: int = GATE_STEPS) -> None:
        self.n, self.start = int(n), tuple(np.array(a, float) for a in start)
        self.gate, self.stale, self.steps = float(gate), float(stale), int(steps)
        self.reset()

    def reset(self) -> None:
        """Forget every measurement (a new episode)."""
        self.last_t: float | None = None  # of the last call
        self._accepted: tuple[float, tuple[np.ndarray, ...]] | None = None
        self._refused = 0
        self.fresh = True
        self.missing = self.gated = 0  # counts over the episode
        self._obstacles: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, centres, velocities)
        self.obstacles_gated = 0

    def __call__(self, t: Any, payload: Any, payload_vel: Any, uav: Any, uav_vel: Any) -> tuple[Any, ...]:
        """``(t, payload, payload_vel, uav, uav_vel)`` to control with: checked, and the
        prediction where this measurement is missing or refused (:attr:`fresh` says which)."""
        t = check_number("t", t, low=0.0, what="a finite time in s >= 0")
        if self.last_t is not None and t < self.last_t - 1e-9:
            raise ValidationError("t", f"runs backwards: {t!r} s after {self.last_t!r} s (an episode's clock only "
                                  "moves on; reset() starts a new one)")
        n = self.n
        measured = tuple(real_array(name, value, shape, finite=False)
                         for name, value, shape in (("payload", payload, (3,)), ("payload_vel", payload_vel, (3,)),
                                                    ("uav", uav, (n, 3)), ("uav_vel", uav_vel, (n, 3))))
        self.last_t = t
        predicted = self._predicted(t)
        if not all(np.all(np.isfinite(a)) for a in measured):
            self.missing += 1
            return self._stand_in(t, predicted)
        if self._accepted is not None and self._refused < self.steps and t - self._accepted[0] <= self.stale:
            off = max(float(np.linalg.norm(measured[0] - predicted[0])),
                      float(np.max(np.linalg.norm(measured[2] - predicted[2], axis=-1))))
            if off > self.gate:
                self.gated += 1
                return self._stand_in(t, predicted)
        self._accepted, self._refused, self.fresh = (t, measured), 0, True
        return (t, *measured)

    def _predicted(self, t: float) -> tuple[np.ndarray, ...]:
        if self._accepted is None:
            return self.start
        t0, (p, v, u, uv) = self._accepted
        gap = t - t0
        return p + v * gap, v, u + uv * gap, uv

    def _stand_in(self, t: float, predicted: tuple[np.ndarray, ...]) -> tuple[Any, ...]:
        self._refused += 1
        self.fresh = False
        return (t, *(a.copy() for a in predicted))

    def obstacles(self, t: float, obstacles: Any, expected: tuple) -> tuple | None:
        """``obstacles`` (as measured at ``t``) checked against the scenario's ``expected``
        ones (count and kind), each finite; one whose centre jumps more than ``gate`` m from
        where its last accepted measurement and velocity put it is replaced by that prediction.
        None stays None (the obstacles' known motion is used)."""
        if obstacles is None:
            return None
        if not isinstance(obstacles, (tuple, list)) or len(obstacles) != len(expected):
            raise ValidationError("obstacles", f"must be the scenario's {len(expected)} obstacles as measured now, "
                                  f"got {short_repr(obstacles)}")
        for k, (seen, known) in enumerate(zip(obstacles, expected, strict=True)):
            if type(seen) is not type(known):
                raise ValidationError(f"obstacles[{k}]", f"must be a {type(known).__name__} as in the scenario, "
                                      f"got {type(seen).__name__}")
        centres_a = np.array([reference_point(seen) for seen in obstacles], dtype=float).reshape(len(obstacles), 3)
        if self._obstacles is None:
            velocities = np.array([np.asarray(o.velocity, float) for o in expected])
            prediction = np.array([reference_point(o) for o in expected], float) + velocities * t
        else:
            t0, last, velocities = self._obstacles
            prediction = last + velocities * (t - t0)
        jumped = ~np.all(np.isfinite(centres_a), axis=1) | (np.linalg.norm(centres_a - prediction, axis=1) > self.gate)
        if self._obstacles is None:  # the first measurement: only a missing one is replaced
            jumped = ~np.all(np.isfinite(centres_a), axis=1)
        accepted = np.where(jumped[:, None], prediction, centres_a)
        if self._obstacles is not None and t > self._obstacles[0]:
            t0, last, old = self._obstacles
            velocities = np.where(jumped[:, None], old, (accepted - last) / (t - t0))
        self._obstacles = (t, accepted, velocities)
        self.obstacles_gated += int(jumped.sum())
        return tuple(_moved_to(o, c) if j else o for o, c, j in zip(obstacles, accepted, jumped, strict=True))


def _moved_to(obstacle, centre: np.ndarray):
    """``obstacle`` with its reference point at ``centre`` (3,)."""
    if hasattr(obstacle, "half_size"):
        return dataclasses.replace(obstacle, center=tuple(float(c) for c in centre))
    return dataclasses.replace(obstacle, center=(float(centre[0]), float(centre[1])), base=float(centre[2]))
