"""The simulation side of the transport environments: B copies of one scenario in one backend.

:class:`TransportCore` owns the simulator(s), turns normalised actions into thrusts (directly,
or through the built-in cascade PID for setpoint actions), and after each step measures what
the task needs (:class:`Snapshot`). Gymnasium, vector and PettingZoo environments all sit on it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from slung.control import make_pid, start_hover_force
from slung.envs.config import EnvConfig
from slung.envs.disturbances import Disturbances
from slung.errors import ValidationError
from slung.infra._reduce import clip, min_last
from slung.sim.flight import ANALYTIC_STEP, min_separation, slack_cables
from slung.sim.geometry_checks import cable_obstacle_clearance, point_obstacle_distance


def as_real_array(value, shape: tuple[int, ...], where: str, what: str = "") -> np.ndarray:
    """``value`` as a float64 array of exactly ``shape``; a :class:`ValidationError` naming
    ``where`` for another shape or for values that are not real numbers (strings, complex,
    objects), which numpy would otherwise convert or reshape silently."""
    if value is None:
        raise ValidationError(where, f"needs an array of shape {tuple(shape)}, got None")
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nested lists, objects numpy cannot hold
        raise ValidationError(where, f"needs an array of shape {tuple(shape)} of real numbers ({exc})") from exc
    if a.dtype.kind not in "biuf":
        raise ValidationError(where, f"must hold real numbers, got dtype {a.dtype}")
    if a.shape != tuple(shape):
        raise ValidationError(where, f"needs shape {tuple(shape)}{' (' + what + ')' if what else ''}, got shape {a.shape}")
    return a.astype(float, copy=False)  # no copy of an array that is float64 already (as before)


@dataclass
class Snapshot:
    """What the task sees after a step, batched (B, ...), SI units, angles in rad."""

    payload: np.ndarray  # (B, 3)
    payload_vel: np.ndarray  # (B, 3)
    uav: np.ndarray  # (B, n, 3)
    uav_vel: np.ndarray  # (B, n, 3)
    tension: np.ndarray  # (B, n)
    slack: np.ndarray  # (B, n) bool
    alpha: np.ndarray  # (B, n)
    beta: np.ndarray  # (B, n)
    clearance: np.ndarray  # (B,) min cable-obstacle distance (inf without obstacles)
    separation: np.ndarray  # (B,) min UAV distance
    collided: np.ndarray  # (B,) bool
    reason: list  # (B,) what collided first ("" if nothing)


class TransportCore:
    """B copies of one scenario in one backend.

    Args:
        scenario: the task.
        backend: "analytic" (one batched RK4 simulator) or "mujoco" (B MuJoCo models).
        action: "force" (3 per UAV: thrust vector scaled to the scenario's thrust bounds) or
            "setpoint" (6 per UAV: position offset and velocity for the built-in PID).
        num: B.
        config: :class:`EnvConfig`.
        hover_zero: force actions: map 0 to the start's hover thrust, -1 and 1 to the bounds
            (piecewise linear per axis); else (the residual modes' thrust space) the bounds'
            midpoint is 0 (one linear map).
    """

    # one AnalyticSim stepping the batch, or one MujocoSim per copy
    sims: list[Any]

    def __init__(self, scenario, backend: str, action: str, num: int, config: EnvConfig,
                 hover_zero: bool = False) -> None:
        self.scenario, self.backend, self.action, self.num, self.config = scenario, backend, action, num, config
        sys = scenario.system
        self.n = sys.n
        dt = config.control_dt
        self.sims: list[Any]  # one AnalyticSim (the batch) or B MujocoSims
        if backend == "analytic":
            from slung.sim.analytic import AnalyticSim

            substeps = max(1, math.ceil(dt / ANALYTIC_STEP - 1e-9))
            self.sims = [AnalyticSim(sys, num, dt=dt / substeps, substeps=substeps)]
        else:
            from slung.sim.mujoco_backend import MujocoSim

            self.sims = [MujocoSim(scenario, control_dt=dt) for _ in range(num)]
        lo, hi = scenario.thrust_bounds()
        self.u_lo, self.u_hi = lo.reshape(self.n, 3), hi.reshape(self.n, 3)
        self.per_uav = 3 if action == "force" else 6
        self.pid = make_pid(scenario, dt)
        self.hover = start_hover_force(scenario)
        # force action 0: the hover thrust (hover_zero) or the bounds' midpoint
        self.u_zero = np.clip(self.hover, self.u_lo, self.u_hi) if hover_zero else 0.5 * (self.u_lo + self.u_hi)
        self.u_up = np.maximum(self.u_hi - self.u_zero, 1e-9)  # N per unit of positive action
        self.u_down = np.maximum(self.u_zero - self.u_lo, 1e-9)  # N per unit of negative action
        self._one_scale = bool(np.array_equal(self.u_up, self.u_down))
        self.pid.reset(num, force_bias=np.broadcast_to(self.hover, (num, self.n, 3)))
        self.step_index = np.zeros(num, dtype=int)
        self.slack_time = np.zeros((num, self.n))
        self._warned_clip = False
        self.disturbances = Disturbances(scenario, config, num)
        self._moving = scenario.moving
        from slung.sim.mujoco_backend import CABLE_RADIUS, PAYLOAD_RADIUS, UAV_RADIUS

        # clearances beyond every threshold the task compares them with need not be exact
        self._far = 0.1 + max(CABLE_RADIUS, UAV_RADIUS, PAYLOAD_RADIUS,
                              scenario.body.half_width + scenario.limits.obstacle_clearance_min)
        # None until reset() sets them (typed as set: every use comes after the reset)
        self.snapshot: Snapshot = None  # type: ignore[assignment]  # the true state after the last step
        self.observed: Snapshot = None  # type: ignore[assignment]  # the same as the sensors report it (noise)

    # ---- state --------------------------------------------------------------------------------
    def times(self) -> np.ndarray:
        """Each copy's time since its reset (B,) in s: where the moving obstacles are for it."""
        return self.step_index * self.config.control_dt

    def obstacle_times(self) -> np.ndarray | None:
        """:meth:`times` for a scenario with moving obstacles, else None (every obstacle stands)."""
        return self.times() if self._moving else None

    def reset(self, x: np.ndarray, index: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Place copies ``index`` (k,) at model states x (k, nx), at rest in rotation, clocks 0;
        with disturbances on, draw their flown parameters from ``rng`` first."""
        index = np.asarray(index, dtype=int)
        dist = self.disturbances
        if self.config.disturbed:
            dist.reset(np.random.default_rng() if rng is None else rng, index)
        if self.backend == "analytic":
            if dist.mismatch:
                self.sims[0].set_parameters(dist.payload_mass, dist.cable_length)
            self.sims[0].set_state(x, index)
        else:
            for row, i in enumerate(index):
                if dist.mismatch:
                    self.sims[i].set_parameters(dist.payload_mass[i], dist.cable_length[i])
                self.sims[i].set_state(x[row][None])
        self.pid.reset(self.num, force_bias=np.broadcast_to(self.hover, (len(index), self.n, 3)), index=index)
        self.step_index[index] = 0
        self.slack_time[index] = 0.0
        self._measure()

    # ---- actions ------------------------------------------------------------------------------
    def check_action(self, action: np.ndarray, where: str = "action") -> np.ndarray:
        """The action (B, n * per_uav) or (B, n, per_uav) of real numbers as float64 (B, n, per_uav):
        raises on another shape or type and on NaN/inf, clips to [-1, 1] (said once)."""
        per_uav = (self.num, self.n, self.per_uav)  # accepted as well as the flat rows
        expected = per_uav if np.shape(action) == per_uav else (self.num, self.n * self.per_uav)
        a = as_real_array(action, expected, where,
                          f"{self.n * self.per_uav} values per environment ({self.n} UAVs x {self.per_uav})")
        a = a.reshape(per_uav)
        if not np.all(np.isfinite(a)):
            raise ValidationError(where, "contains NaN or infinite values; the environment was not stepped")
        if np.any(np.abs(a) > 1.0):
            if not self._warned_clip:
                warnings.warn(f"{where}: values outside [-1, 1] are clipped (said once per environment)",
                              stacklevel=3)
                self._warned_clip = True
            a = clip(a, -1.0, 1.0)
        return a

    def forces(self, a: np.ndarray) -> np.ndarray:
        """Thrust vectors (B, n, 3) N from checked actions (B, n, per_uav); advances the PID."""
        if self.action == "force":
            return self.u_zero + a * self._scale(a)
        s = self.observed  # the PID acts on what the sensors report
        assert s is not None, "measured at reset"
        pos_sp = s.uav + self.config.setpoint_pos_range * a[..., :3]
        vel_sp = self.config.setpoint_vel_range * a[..., 3:]
        return self.pid(s.uav, s.uav_vel, pos_sp, vel_sp)

    def force_to_action(self, force: np.ndarray) -> np.ndarray:
        """Inverse of the force-action map, clipped to [-1, 1]: (B, n, 3) N -> (B, n, 3)."""
        d = force - self.u_zero
        return clip(d / self._scale(d), -1.0, 1.0)

    def _scale(self, x: np.ndarray) -> np.ndarray:
        """N per unit of action on the side of 0 each entry of ``x`` (B, n, 3) is on (one scale
        either side when 0 is the bounds' midpoint: no choice to make)."""
        return self.u_up if self._one_scale else np.where(x >= 0.0, self.u_up, self.u_down)

    def setpoint_to_action(self, pos_sp: np.ndarray, vel_sp: np.ndarray) -> np.ndarray:
        """Setpoints (B, n, 3) -> setpoint actions (B, n, 6), clipped to [-1, 1]."""
        s, c = self.observed, self.config
        assert s is not None, "measured at reset"
        a = np.concatenate([(pos_sp - s.uav) / c.setpoint_pos_range, vel_sp / c.setpoint_vel_range], axis=-1)
        return clip(a, -1.0, 1.0)

    def step(self, a: np.ndarray, active: np.ndarray | None = None) -> Snapshot:
        """Advance every copy one control period with checked actions a (B, n, per_uav).
        ``active`` (B,) bool limits the MuJoCo copies stepped (the analytic batch steps all)."""
        force = self.forces(a)
        dist = self.disturbances
        dist.advance_wind(self.config.control_dt)
        if self.backend == "analytic":
            if dist.forced:  # a force on a UAV adds to its thrust
                self.sims[0].step((force + dist.uav_force).reshape(self.num, -1), payload_force=dist.payload_force)
            else:
                self.sims[0].step(force.reshape(self.num, -1))
        else:
            forces = (dist.uav_force, dist.payload_force) if dist.forced else None
            for i, sim in enumerate(self.sims):
                if active is None or active[i]:
                    if forces is not None:
                        sim.set_wind(forces[0][i], forces[1][i])
                    sim.step(force[i])
        self.step_index += 1
        self._measure()
        snapshot = self.snapshot
        assert snapshot is not None
        self.slack_time = np.where(snapshot.slack, self.slack_time + self.config.control_dt, 0.0)
        return snapshot

    # ---- measurements -------------------------------------------------------------------------
    def _measure(self) -> None:
        self.snapshot = self.measure()
        self.observed = self.disturbances.observe(self.snapshot)

    def measure(self) -> Snapshot:
        """The :class:`Snapshot` of the current states."""
        if self.backend == "analytic":
            sim = self.sims[0]
            p, pv = sim.payload_position(), sim.payload_velocity()
            u, uv = sim.uav_kinematics()
            tension, slack = sim.tension.copy(), slack_cables(sim)
        else:
            def gather(get):  # one copy (the common case) needs no concatenation
                return get(self.sims[0]) if self.num == 1 else np.concatenate([get(s) for s in self.sims])

            p, pv = gather(lambda s: s.payload_position()), gather(lambda s: s.payload_velocity())
            u, uv = gather(lambda s: s.uav_positions()), gather(lambda s: s.uav_velocities())
            tension, slack = gather(lambda s: s.tension), gather(slack_cables)
            clearance = gather(lambda s: s.clearance)
        if self.backend == "analytic":  # the angles are state variables; wrap the azimuths
            x = self.sims[0].x
            alpha = np.remainder(x[:, 3:self.scenario.system.nq:2] + np.pi, 2 * np.pi) - np.pi
            beta = x[:, 4:self.scenario.system.nq:2]
            # float32 geometry: ~1e-7 m of rounding against mm-scale contact thresholds, half the cost
            p32, u32 = p.astype(np.float32), u.astype(np.float32)
            clearance = cable_obstacle_clearance(p32, u32, self.scenario.obstacles, far=self._far,
                                                 times=self.obstacle_times())
        else:
            p32, u32 = p, u
            rel = u - p[:, None, :]
            r = np.linalg.norm(rel, axis=-1)
            alpha = np.arctan2(rel[..., 1], rel[..., 0])
            beta = np.arcsin(clip(rel[..., 2] / np.maximum(r, 1e-12), -1.0, 1.0))
        # one reduction over a flat row: a two-axis min costs several times more
        clearance = (min_last(clearance.reshape(self.num, -1)).astype(float) if clearance.size
                     else np.full(self.num, np.inf))
        separation = min_separation(u)
        collided, reason = self._collisions(p32, u32, clearance, separation)
        return Snapshot(p, pv, u, uv, tension, slack, alpha, beta, clearance, separation, collided, reason)

    def _collisions(self, p: np.ndarray, u: np.ndarray, clearance: np.ndarray,
                    separation: np.ndarray) -> tuple[np.ndarray, list]:
        """Collision flags (B,) and reasons: MuJoCo's contacts, or for the analytic backend the
        bodies' sizes of the MuJoCo model against the obstacles, each other and the floor."""
        if self.backend == "mujoco":
            return (np.array([bool(s.collided[0]) for s in self.sims]),
                    [s.collision_reason for s in self.sims])
        from slung.sim.mujoco_backend import CABLE_RADIUS, PAYLOAD_RADIUS, UAV_RADIUS

        obstacles = self.scenario.obstacles
        kinds = []  # (name, (B,) hit) in the order a reason is reported
        if obstacles:
            # a cable's clearance bounds its end points' distances from below: only copies with a
            # cable closer than a UAV radius can have a UAV or payload contact
            near = np.flatnonzero(clearance < max(UAV_RADIUS, PAYLOAD_RADIUS))
            uav_hit = np.zeros(self.num, dtype=bool)
            payload_hit = np.zeros(self.num, dtype=bool)
            if near.size:
                times = self.obstacle_times()
                t_near = None if times is None else times[near]
                uav_hit[near] = point_obstacle_distance(
                    u[near], obstacles, None if t_near is None else t_near[:, None]).min(axis=(1, 2)) < UAV_RADIUS
                payload_hit[near] = point_obstacle_distance(p[near], obstacles, t_near).min(axis=1) < PAYLOAD_RADIUS
            kinds += [("cable-obstacle", clearance < CABLE_RADIUS), ("uav-obstacle", uav_hit),
                      ("payload-obstacle", payload_hit)]
        kinds += [("uav-uav", separation < 2 * UAV_RADIUS),
                  ("floor", (p[:, 2] < self.scenario.floor) | np.any(u[..., 2] < self.scenario.floor, axis=-1))]
        hit = np.zeros(self.num, dtype=bool)
        reason = [""] * self.num
        for name, flags in kinds:
            for b in np.flatnonzero(flags & ~hit):
                reason[b] = name
            hit |= flags
        return hit, reason

    def states(self) -> np.ndarray:
        """Model states (B, nx) (for MuJoCo the closest analytic state)."""
        if self.backend == "analytic":
            return self.sims[0].x.copy()
        return np.concatenate([s.x for s in self.sims])
