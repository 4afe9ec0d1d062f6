"""Disturbances of the transport environments: wind gusts, model mismatch, sensor noise.

What the simulator flies differs from what the plan, the expert and the built-in PID assume
(the fields of :class:`~slung.envs.config.EnvConfig` named in :data:`~slung.envs.config.DISTURBANCES`):

* **wind gusts**: a horizontal force on every UAV and on the payload, each axis an
  Ornstein-Uhlenbeck process with standard deviation ``wind_gust`` (N) and correlation time
  ``wind_tau`` (s), held over a control period;
* **payload mass and cable length mismatch**: at every reset the flown payload mass and cable
  lengths are the scenario's times factors drawn uniformly from ``[1 - e, 1 + e]``;
* **sensor noise**: white Gaussian noise on every position and velocity that the policy
  observes and the controllers use (``sensor_noise_pos`` m, ``sensor_noise_vel`` m/s);
* **a push**: an impulse of ``push_impulse`` N s on the payload or on one UAV drawn at random
  (``push_body``), as a force held over one control period, horizontal in a direction drawn
  at random, at a time drawn uniformly from [``push_time_min``, ``push_time_max``] s (drawn at
  reset after everything else, and only when a push is on, so that the other disturbances of
  a seed are the same with and without it).

Everything is drawn from the environment's seeded RNG at reset (the parameters) and from a
generator seeded from it (the gusts and the noise), so a seed replays the same disturbances
whatever the policy does.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from slung.envs.config import EnvConfig


class Disturbances:
    """Disturbance state of B copies of one scenario.

    Args:
        scenario: the nominal task (what the plan and the controllers assume).
        config: the environment options; zero disturbance fields switch each part off.
        num: B.
    """

    def __init__(self, scenario, config: EnvConfig, num: int) -> None:
        self.config, self.num = config, num
        sys = scenario.system
        self.n = sys.n
        self.payload_mass = np.full(num, float(sys.payload_mass))  # (B,) kg flown
        self.cable_length = np.tile(np.asarray(sys.cable_length, dtype=float), (num, 1))  # (B, n) m flown
        self._nominal = (float(sys.payload_mass), np.asarray(sys.cable_length, dtype=float))
        self.uav_wind = np.zeros((num, self.n, 3))  # N
        self.payload_wind = np.zeros((num, 3))  # N
        self._noise = np.random.default_rng(0)
        self.t = np.zeros(num)  # s since each copy's reset
        self.push_at = np.full(num, np.inf)  # s
        self.push_force = np.zeros((num, 3))  # N while the push lasts
        self.push_uav = np.full(num, -1)  # the UAV pushed (-1: the payload)

    @property
    def mismatch(self) -> bool:
        """Whether the flown mass or cable lengths differ from the scenario's."""
        return self.config.payload_mass_error > 0 or self.config.cable_length_error > 0

    @property
    def windy(self) -> bool:
        return self.config.wind_gust > 0

    @property
    def pushing(self) -> bool:
        return self.config.push_impulse > 0

    @property
    def forced(self) -> bool:
        """Whether any external force acts (wind or a push)."""
        return self.windy or self.pushing

    @property
    def uav_force(self) -> np.ndarray:
        """External force (B, n, 3) N on each UAV this control period: wind and push."""
        if not self.pushing:
            return self.uav_wind
        out = self.uav_wind.copy()
        on = self._push_on() & (self.push_uav >= 0)
        out[np.flatnonzero(on), self.push_uav[on]] += self.push_force[on]
        return out

    @property
    def payload_force(self) -> np.ndarray:
        """External force (B, 3) N on the payload this control period: wind and push."""
        if not self.pushing:
            return self.payload_wind
        on = self._push_on() & (self.push_uav < 0)
        return self.payload_wind + np.where(on[:, None], self.push_force, 0.0)

    def _push_on(self) -> np.ndarray:
        # the period [t, t + dt) that holds the push time (t: the time before this period's step)
        dt = self.config.control_dt
        start = self.t - dt
        return (self.push_at >= start - 1e-9) & (self.push_at < self.t - 1e-9)

    @property
    def noisy(self) -> bool:
        return self.config.sensor_noise_pos > 0 or self.config.sensor_noise_vel > 0

    def reset(self, rng: np.random.Generator, index: np.ndarray) -> None:
        """New flown parameters and calm air for copies ``index`` (k,), drawn from ``rng``; a
        reset of every copy also reseeds the gust and noise generator from ``rng``."""
        c = self.config
        k = len(index)
        m0, l0 = self._nominal
        if self.mismatch:
            self.payload_mass[index] = m0 * (1.0 + rng.uniform(-1, 1, k) * c.payload_mass_error)
            self.cable_length[index] = l0 * (1.0 + rng.uniform(-1, 1, (k, self.n)) * c.cable_length_error)
        if k == self.num:
            self._noise = np.random.default_rng(int(rng.integers(2**63)))
        self.uav_wind[index] = 0.0
        self.payload_wind[index] = 0.0
        self.t[index] = 0.0
        if self.pushing:
            self.push_at[index] = rng.uniform(c.push_time_min, c.push_time_max, k)
            heading = rng.uniform(0.0, 2.0 * math.pi, k)
            self.push_uav[index] = rng.integers(0, self.n, k) if c.push_body == "uav" else -1
            force = c.push_impulse / c.control_dt
            self.push_force[index] = force * np.stack([np.cos(heading), np.sin(heading), np.zeros(k)], axis=1)

    def advance_wind(self, dt: float) -> None:
        """One control period of the gust processes (exact OU discretisation) and of the
        clock the push is timed on."""
        self.t += dt
        if not self.windy:
            return
        a = math.exp(-dt / self.config.wind_tau)
        kick = self.config.wind_gust * math.sqrt(1.0 - a * a)
        self.uav_wind[..., :2] = a * self.uav_wind[..., :2] + kick * self._noise.standard_normal((self.num, self.n, 2))
        self.payload_wind[:, :2] = a * self.payload_wind[:, :2] + kick * self._noise.standard_normal((self.num, 2))

    def observe(self, snap):
        """The snapshot as the sensors report it: positions and velocities with noise (a new
        snapshot; ``snap`` itself is left true). Without sensor noise, ``snap``."""
        if not self.noisy:
            return snap
        c, g = self.config, self._noise
        return dataclasses.replace(
            snap,
            payload=snap.payload + c.sensor_noise_pos * g.standard_normal(snap.payload.shape),
            payload_vel=snap.payload_vel + c.sensor_noise_vel * g.standard_normal(snap.payload_vel.shape),
            uav=snap.uav + c.sensor_noise_pos * g.standard_normal(snap.uav.shape),
            uav_vel=snap.uav_vel + c.sensor_noise_vel * g.standard_normal(snap.uav_vel.shape))
