"""Transport tasks: a system, start and goal configurations, obstacles and limits.

A :class:`Scenario` is loaded from / saved to TOML (``Scenario.load("paper-sim2")`` or a path).
Angles are radians inside the code; a file may give any angle key in degrees by the ``_deg``
suffix (``alpha_deg``), else radians. Validation is strict and every error names its field.

File layout (all keys listed; unknown keys are errors)::

    name = "paper-sim2"
    source = "free text: where the numbers come from"
    floor = 0.0   height of the ground plane (m, default 0); every cable body stays above it
    [system]      uav_mass = [..] (kg), payload_mass (kg), cable_length = [..] (m), g (m/s^2)
    [start]       payload = [x, y, z] (m), alpha[_deg] = [..], beta[_deg] = [..]
    [goal]        same keys as [start]
    [ranges]      alpha[_deg], beta[_deg]: half-widths around the start angles (scalar or list)
    [limits]      thrust_xy_max_weight, thrust_z_min_weight, thrust_z_max_weight (multiples of
                  each UAV's weight m_i g), tilt_max[_deg], payload_velocity_max = [vx, vy, vz]
                  (m/s), uav_separation_min (d_u, m), obstacle_clearance_min (d_s, m),
                  tension_min (N), floor_clearance_min (m, default 0: how far the lowest
                  point of every cable body stays above ``floor``)
    [body]        half_width (m), end_margin (m): the cuboid around each cable
    [[obstacles]] type = "cylinder": center = [x, y], radius, height, base
                  type = "box": center = [x, y, z], half_size = [hx, hy, hz]
                  either may add velocity = [vx, vy, vz] (m/s, default 0): the obstacle is
                  where the file puts it at t = 0 (the start) and moves at constant velocity

Plausible ranges (:data:`PLAUSIBLE`, inclusive; a value outside is a unit slip or a typo, and
near the float limits masses and distances overflow without a sign)::

    system.uav_mass            0.01 .. 1000 kg     system.payload_mass     0.001 .. 1000 kg
    system.cable_length        0.05 .. 100 m       system.g                0.1 .. 100 m/s^2
    coordinates (payload, obstacle centres, bases)                       -10^4 .. 10^4 m
    obstacle radius, height, half_size             0.001 .. 10^4 m
    obstacle speed |velocity|                      0 .. 10 m/s
    body.half_width            0.001 .. 10 m       body.end_margin         0 .. 10 m
    ranges.alpha, ranges.beta  0 .. 180 deg        limits.tilt_max         (0, 90) deg
    limits.thrust_*_weight     0 .. 100 (x weight; xy and z max > 0, z min < z max)
    limits.payload_velocity_max  (0, 1000] m/s     limits.uav_separation_min  (0, 1000] m
    limits.obstacle_clearance_min  0 .. 100 m
    limits.tension_min         >= 0 N and below what a UAV's greatest thrust can hold at rest,
                               min_i m_i g (1 + sqrt(2 xy_max^2 + z_max^2))
    at most 32 UAVs and 1000 obstacles; a file of at most 16 MiB nested at most 32 deep
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Set
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from slung.errors import SlungError, ValidationError
from slung.infra.atomic import atomic_write_text
from slung.infra.resources import shipped_dirs
from slung.infra.untrusted import check_path, parse_toml, read_text, save_error, short_repr
from slung.model.geometry import (
    Box,
    Cylinder,
    DistanceEngine,
    Obstacle,
    cable_body_bottom,
    obstacles_at,
)
from slung.model.system import System, cable_directions


@dataclass(frozen=True)
class Configuration:
    """Payload position (3,) in m and cable angles alpha, beta (n,) in rad."""

    payload: tuple[float, float, float]
    alpha: tuple[float, ...]
    beta: tuple[float, ...]

    def q(self) -> np.ndarray:
        """Generalised coordinates (3 + 2n,)."""
        angles = np.stack([self.alpha, self.beta], axis=-1).reshape(-1)
        return np.concatenate([self.payload, angles])

    def uav_positions(self, system: System) -> np.ndarray:
        """UAV positions (n, 3) in m."""
        eta = cable_directions(np.asarray(self.alpha), np.asarray(self.beta))
        return np.asarray(self.payload) + np.asarray(system.cable_length)[:, None] * eta


@dataclass(frozen=True)
class Limits:
    """Actuation, state and safety limits (paper constraints (14)-(16), (24)-(25)).

    Thrust bounds are multiples of each UAV's weight ``m_i g``; ``tilt_max`` (rad) bounds the
    thrust vector's angle from vertical (the paper's attitude bound: a quadrotor's tilt equals
    its thrust direction's); ``payload_velocity_max`` (m/s) is per axis; ``tension_min`` (N) keeps
    every cable taut with margin (the paper leaves T >= 0 implicit).
    """

    thrust_xy_max_weight: float = 1.0
    thrust_z_min_weight: float = 0.0
    thrust_z_max_weight: float = 2.5
    tilt_max: float = math.radians(45.0)
    payload_velocity_max: tuple[float, float, float] = (0.8, 0.8, 0.8)
    uav_separation_min: float = 1.1
    obstacle_clearance_min: float = 0.05
    tension_min: float = 0.2
    floor_clearance_min: float = 0.0


@dataclass(frozen=True)
class CableBody:
    """Size of the cuboid wrapped around each cable (paper Fig. 2): half width and end margin (m)."""

    half_width: float = 0.2
    end_margin: float = 0.1


@dataclass(frozen=True)
class Scenario:
    """One transport task. Angles in rad, lengths in m, masses in kg."""

    name: str
    system: System
    start: Configuration
    goal: Configuration
    alpha_range: tuple[float, ...]
    beta_range: tuple[float, ...]
    obstacles: tuple[Obstacle, ...] = ()
    limits: Limits = field(default_factory=Limits)
    body: CableBody = field(default_factory=CableBody)
    source: str = ""
    floor: float = 0.0  # m: height of the ground plane

    # ---- loading and saving -------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | os.PathLike, *, validate: bool = True) -> Scenario:
        """Load by shipped name (``"paper-sim2"``) or by path to a TOML file."""
        path = _resolve(name_or_path)
        text = read_text(path, "scenario")
        return cls.from_toml(text, validate=validate, origin=str(path))

    @classmethod
    def from_toml(cls, text: str, *, validate: bool = True, origin: str = "<string>") -> Scenario:
        return cls.from_dict(parse_toml(text, "toml", origin), validate=validate)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, validate: bool = True) -> Scenario:
        scenario = _parse(data)
        if validate:
            scenario.validate()
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form that :meth:`from_dict` reads back exactly."""
        lim = self.limits
        return {
            "name": self.name,
            "source": self.source,
            "system": self.system.to_dict(),
            "start": _configuration_dict(self.start),
            "goal": _configuration_dict(self.goal),
            "ranges": {**_angle_entry("alpha", self.alpha_range), **_angle_entry("beta", self.beta_range)},
            "limits": {
                "thrust_xy_max_weight": lim.thrust_xy_max_weight,
                "thrust_z_min_weight": lim.thrust_z_min_weight,
                "thrust_z_max_weight": lim.thrust_z_max_weight,
                **_angle_entry("tilt_max", lim.tilt_max),
                "payload_velocity_max": list(lim.payload_velocity_max),
                "uav_separation_min": lim.uav_separation_min,
                "obstacle_clearance_min": lim.obstacle_clearance_min,
                "tension_min": lim.tension_min,
                # written only when set, so that files and cache keys of floorless tasks stay as they were
                **({"floor_clearance_min": lim.floor_clearance_min} if lim.floor_clearance_min else {}),
            },
            "body": {"half_width": self.body.half_width, "end_margin": self.body.end_margin},
            "obstacles": [o.to_dict() for o in self.obstacles],
            **({"floor": self.floor} if self.floor else {}),
        }

    def to_toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(self.to_dict(), multiline_strings=True)

    def save(self, path: str | os.PathLike) -> Path:
        """Write TOML atomically (temporary file, then rename)."""
        path = check_path(path)
        try:
            atomic_write_text(path, self.to_toml())
        except OSError as exc:
            raise save_error(path, "scenario", exc) from exc
        return path

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (not validated: call :meth:`validate`)."""
        return replace(self, **changes)

    # ---- validation ---------------------------------------------------------------------
    def validate(self) -> Scenario:
        """Check the scenario; raise :class:`ValidationError` naming the field, else return self."""
        self.check_structure()
        n = self.system.n
        _validate_limits(self.limits, self.body)
        _check_plausible(self)
        _validate_lift(self.system, self.limits)
        for which in ("start", "goal"):
            for i, b in enumerate(getattr(self, which).beta):
                if not 0.0 < b < math.pi / 2:
                    raise ValidationError(f"{which}.beta[{i}]",
                                          f"cable elevation must lie in (0, 90) deg, got {math.degrees(b):.3f} deg")
        for i in range(n):
            for key, rng in (("alpha", self.alpha_range), ("beta", self.beta_range)):
                lo, hi = getattr(self.start, key)[i] - rng[i], getattr(self.start, key)[i] + rng[i]
                value = getattr(self.goal, key)[i]
                if not lo - 1e-12 <= value <= hi + 1e-12:
                    raise ValidationError(
                        f"goal.{key}[{i}]",
                        f"{math.degrees(value):.3f} deg lies outside the range around the start, "
                        f"[{math.degrees(lo):.3f}, {math.degrees(hi):.3f}] deg",
                    )
        if max(b + r for b, r in zip(self.start.beta, self.beta_range)) >= math.pi / 2:
            raise ValidationError("ranges.beta", "start beta + range must stay below 90 deg (vertical cable is singular)")
        for which in ("start", "goal"):
            self._validate_configuration(which, getattr(self, which))
        return self

    def check_structure(self) -> Scenario:
        """The checks every computation needs (also on a scenario made by :meth:`replace`, which
        skips :meth:`validate`): components of the right types, sizes and finite numbers.
        Raises :class:`ValidationError` naming the field; returns self."""
        _check_structure(self)
        return self

    def _validate_configuration(self, which: str, cfg: Configuration) -> None:
        lim = self.limits
        bottom = self.cable_body_bottom(np.asarray(cfg.q())[None])[0]
        low = int(np.argmin(bottom))
        if bottom[low] < self.floor + lim.floor_clearance_min:
            raise ValidationError(
                f"{which}.payload",
                f"cable body {low} reaches down to z = {bottom[low]:.4f} m, below the floor at z = {self.floor} m "
                f"+ limits.floor_clearance_min = {lim.floor_clearance_min} m (raise the payload)")
        uav = cfg.uav_positions(self.system)
        for i in range(self.system.n):
            for j in range(i + 1, self.system.n):
                dist = float(np.linalg.norm(uav[i] - uav[j]))
                if dist < lim.uav_separation_min:
                    raise ValidationError(
                        f"{which}",
                        f"UAVs {i} and {j} are {dist:.4f} m apart, below limits.uav_separation_min = {lim.uav_separation_min} m",
                    )
        if not self.obstacles:
            return
        engine = self.distance_engine()
        eta = cable_directions(np.asarray(cfg.alpha), np.asarray(cfg.beta))
        dist = engine.distances(np.asarray(cfg.payload)[None], eta[None])[0]  # (n, n_obs)
        i, k = (int(v) for v in np.unravel_index(np.argmin(dist), dist.shape))
        if dist[i, k] < lim.obstacle_clearance_min:
            raise ValidationError(
                f"{which}",
                f"cable body {i} is {dist[i, k]:.4f} m from obstacles[{k}] "
                f"(needs >= limits.obstacle_clearance_min = {lim.obstacle_clearance_min} m; negative = inside)",
            )

    def cable_body_bottom(self, q: np.ndarray) -> np.ndarray:
        """Height (..., n) in m of the lowest point of each cable body for coordinates q (..., nq)."""
        payload, alpha, beta = self.system.unpack_q(np.asarray(q, dtype=float))
        return cable_body_bottom(payload, cable_directions(alpha, beta), np.asarray(self.system.cable_length),
                                 self.body.half_width, self.body.end_margin)

    # ---- moving obstacles -------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """Whether any obstacle moves."""
        return any(o.moving for o in self.obstacles)

    def obstacles_at(self, t: float) -> tuple[Obstacle, ...]:
        """The obstacles at time ``t`` (s after the start); the same tuple when none moves."""
        return obstacles_at(self.obstacles, t) if self.moving else tuple(self.obstacles)

    def at_time(self, t: float) -> Scenario:
        """This task with every obstacle moved to time ``t`` (s), same velocities: what a
        re-planner starting at ``t`` plans in (its t = 0 is this scenario's ``t``)."""
        return replace(self, obstacles=self.obstacles_at(t)) if self.moving else self

    def __getstate__(self) -> dict[str, Any]:
        """The fields only: a cached distance engine (MuJoCo) stays out of pickles and copies."""
        return {k: v for k, v in self.__dict__.items() if k != "_distance_engine"}

    def distance_engine(self) -> DistanceEngine:
        """Exact distance computer for this scenario's cable bodies and obstacles, built on
        first use and kept with the scenario (frozen: its bodies and obstacles cannot change)."""
        engine = self.__dict__.get("_distance_engine")
        if engine is None:
            engine = DistanceEngine(self.system.cable_length, self.body.half_width, self.body.end_margin,
                                    self.obstacles)
            object.__setattr__(self, "_distance_engine", engine)
        return engine

    # ---- derived quantities ---------------------------------------------------------------
    def thrust_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (nu,) on ``u`` in N."""
        weights = np.asarray(self.system.uav_mass) * self.system.g
        lim = self.limits
        lo = np.stack([-lim.thrust_xy_max_weight * weights, -lim.thrust_xy_max_weight * weights,
                       lim.thrust_z_min_weight * weights], axis=1)
        hi = np.stack([lim.thrust_xy_max_weight * weights, lim.thrust_xy_max_weight * weights,
                       lim.thrust_z_max_weight * weights], axis=1)
        return lo.reshape(-1), hi.reshape(-1)

    def angle_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds (2n,) on ``[a_1, b_1, ..., a_n, b_n]`` (rad)."""
        centre = np.stack([self.start.alpha, self.start.beta], axis=1).reshape(-1)
        half = np.stack([self.alpha_range, self.beta_range], axis=1).reshape(-1)
        return centre - half, centre + half


# ---- parsing -------------------------------------------------------------------------------
_TOP_KEYS = {"name", "source", "system", "start", "goal", "ranges", "limits", "body", "obstacles", "floor"}
_LIMIT_KEYS = {
    "thrust_xy_max_weight", "thrust_z_min_weight", "thrust_z_max_weight", "tilt_max",
    "payload_velocity_max", "uav_separation_min", "obstacle_clearance_min", "tension_min",
    "floor_clearance_min",
}


def _parse(data: dict[str, Any]) -> Scenario:
    if not isinstance(data, dict):
        raise ValidationError("scenario", "must be a table")
    _check_keys("", data, _TOP_KEYS, required={"system", "start", "goal"})
    system_data = _table("system", data["system"])
    _check_keys("system", system_data, {"uav_mass", "payload_mass", "cable_length", "g"},
                required={"uav_mass", "payload_mass", "cable_length"})
    with _within("system"):
        system = System(
            uav_mass=tuple(_number_list("system.uav_mass", system_data["uav_mass"])),
            payload_mass=_number("system.payload_mass", system_data["payload_mass"]),
            cable_length=tuple(_number_list("system.cable_length", system_data["cable_length"])),
            g=_number("system.g", system_data.get("g", 9.81)),
        )
    n = system.n
    start, goal = _configuration("start", data["start"], n), _configuration("goal", data["goal"], n)
    ranges = _table("ranges", data.get("ranges", {}))
    _check_keys("ranges", ranges, {"alpha", "alpha_deg", "beta", "beta_deg"})
    alpha_range = _broadcast("ranges.alpha", _angle("ranges", ranges, "alpha", default=math.radians(5.0)), n)
    beta_range = _broadcast("ranges.beta", _angle("ranges", ranges, "beta", default=math.radians(5.0)), n)
    limits_data = _table("limits", data.get("limits", {}))
    allowed = (_LIMIT_KEYS - {"tilt_max"}) | {"tilt_max", "tilt_max_deg"}
    _check_keys("limits", limits_data, allowed)
    kwargs: dict[str, Any] = {}
    for key in _LIMIT_KEYS - {"tilt_max", "payload_velocity_max"}:
        if key in limits_data:
            kwargs[key] = _number(f"limits.{key}", limits_data[key])
    if "payload_velocity_max" in limits_data:
        v = _number_list("limits.payload_velocity_max", limits_data["payload_velocity_max"])
        if len(v) != 3:
            raise ValidationError("limits.payload_velocity_max", f"needs [vx, vy, vz], got {len(v)} values")
        kwargs["payload_velocity_max"] = tuple(v)
    tilt = _angle("limits", limits_data, "tilt_max", default=None)
    if tilt is not None:
        kwargs["tilt_max"] = _scalar("limits.tilt_max", tilt)
    body_data = _table("body", data.get("body", {}))
    _check_keys("body", body_data, {"half_width", "end_margin"})
    body = CableBody(**{k: _number(f"body.{k}", v) for k, v in body_data.items()})
    obstacles = tuple(_obstacle(f"obstacles[{k}]", o) for k, o in enumerate(_list("obstacles", data.get("obstacles", []))))
    floor = _number("floor", data.get("floor", 0.0))
    name = data.get("name", "unnamed")
    source = data.get("source", "")
    for key, value in (("name", name), ("source", source)):
        if not isinstance(value, str):
            raise ValidationError(key, f"must be a string, got {type(value).__name__}")
    return Scenario(name=name, system=system, start=start, goal=goal, alpha_range=alpha_range,
                    beta_range=beta_range, obstacles=obstacles, limits=Limits(**kwargs), body=body,
                    source=source, floor=floor)


# Plausible ranges (inclusive, SI units, angles in rad): see the module docstring. Strict bounds
# (> 0, tilt < 90 deg) are checked by _validate_limits and the components' own validation.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "system.uav_mass": (0.01, 1000.0),
    "system.payload_mass": (0.001, 1000.0),
    "system.cable_length": (0.05, 100.0),
    "system.g": (0.1, 100.0),
    "coordinate": (-1e4, 1e4),
    "obstacle_size": (1e-3, 1e4),
    "obstacle_speed": (0.0, 10.0),
    "body.half_width": (1e-3, 10.0),
    "body.end_margin": (0.0, 10.0),
    "ranges": (0.0, math.pi),
    "limits.thrust_xy_max_weight": (0.0, 100.0),
    "limits.thrust_z_min_weight": (0.0, 100.0),
    "limits.thrust_z_max_weight": (0.0, 100.0),
    "limits.payload_velocity_max": (0.0, 1000.0),
    "limits.uav_separation_min": (0.0, 1000.0),
    "limits.obstacle_clearance_min": (0.0, 100.0),
    "limits.floor_clearance_min": (0.0, 100.0),
}
MAX_UAVS = 32
MAX_OBSTACLES = 1000


def _check_structure(sc: Scenario) -> None:
    if not isinstance(sc.system, System):
        raise ValidationError("system", f"must be a slung.System, got {type(sc.system).__name__}")
    n = sc.system.n
    if n > MAX_UAVS:
        raise ValidationError("system.uav_mass", f"at most {MAX_UAVS} UAVs, got {n}")
    for key, kind in (("name", str), ("source", str), ("limits", Limits), ("body", CableBody)):
        if not isinstance(getattr(sc, key), kind):
            raise ValidationError(key, f"must be a {kind.__name__}, got {type(getattr(sc, key)).__name__}")
    for which in ("start", "goal"):
        if not isinstance(getattr(sc, which), Configuration):
            raise ValidationError(which, f"must be a Configuration, got {type(getattr(sc, which)).__name__}")
        _check_configuration_values(which, getattr(sc, which), n)
    if not isinstance(sc.obstacles, (tuple, list)):
        raise ValidationError("obstacles", f"must be a tuple of obstacles, got {type(sc.obstacles).__name__}")
    if len(sc.obstacles) > MAX_OBSTACLES:
        raise ValidationError("obstacles", f"at most {MAX_OBSTACLES} obstacles, got {len(sc.obstacles)}")
    for k, obstacle in enumerate(sc.obstacles):
        if not isinstance(obstacle, (Cylinder, Box)):
            raise ValidationError(f"obstacles[{k}]", f"must be a Cylinder or a Box, got {type(obstacle).__name__}")
    for key in ("alpha_range", "beta_range"):
        values = _finite_vector(getattr(sc, key))
        if values is None or values.shape != (n,) or not np.all(values >= 0):
            raise ValidationError(f"ranges.{key.split('_')[0]}", f"needs {n} finite half-widths >= 0, "
                                  f"got {getattr(sc, key)!r}")
    if isinstance(sc.floor, bool) or not isinstance(sc.floor, (int, float, np.integer, np.floating)) \
            or not math.isfinite(sc.floor):
        raise ValidationError("floor", f"must be a finite height (m), got {sc.floor!r}")
    _validate_limits(sc.limits, sc.body)


def _finite_vector(values: Any) -> np.ndarray | None:
    """``values`` as a finite 1-D float array, or None."""
    if isinstance(values, (str, bytes)):
        return None
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return None
    return array if array.ndim == 1 and np.all(np.isfinite(array)) else None


def _check_plausible(sc: Scenario) -> None:
    """Every quantity within :data:`PLAUSIBLE`, and tension_min within reach of the thrust."""
    sys, lim, body = sc.system, sc.limits, sc.body
    values: list[tuple[str, str, Any]] = [
        ("system.uav_mass", "system.uav_mass", sys.uav_mass),
        ("system.payload_mass", "system.payload_mass", sys.payload_mass),
        ("system.cable_length", "system.cable_length", sys.cable_length),
        ("system.g", "system.g", sys.g),
        ("body.half_width", "body.half_width", body.half_width),
        ("body.end_margin", "body.end_margin", body.end_margin),
        ("ranges.alpha", "ranges", sc.alpha_range), ("ranges.beta", "ranges", sc.beta_range),
        ("start.payload", "coordinate", sc.start.payload), ("goal.payload", "coordinate", sc.goal.payload),
        ("floor", "coordinate", sc.floor),
    ]
    values += [(f"limits.{key}", f"limits.{key}", getattr(lim, key)) for key in
               ("thrust_xy_max_weight", "thrust_z_min_weight", "thrust_z_max_weight", "payload_velocity_max",
                "uav_separation_min", "obstacle_clearance_min", "floor_clearance_min")]
    for k, obs in enumerate(sc.obstacles):
        if isinstance(obs, Cylinder):
            values += [(f"obstacles[{k}].center", "coordinate", obs.center),
                       (f"obstacles[{k}].base", "coordinate", obs.base),
                       (f"obstacles[{k}].radius", "obstacle_size", obs.radius),
                       (f"obstacles[{k}].height", "obstacle_size", obs.height)]
        else:
            values += [(f"obstacles[{k}].center", "coordinate", obs.center),
                       (f"obstacles[{k}].half_size", "obstacle_size", obs.half_size)]
        if obs.moving:
            values.append((f"obstacles[{k}].velocity", "obstacle_speed", float(np.linalg.norm(obs.velocity))))
    for where, key, value in values:
        lo, hi = PLAUSIBLE[key]
        array = np.atleast_1d(np.asarray(value, dtype=float))
        bad = np.flatnonzero(~((array >= lo) & (array <= hi)))
        if len(bad):
            index = f"[{bad[0]}]" if np.ndim(value) else ""
            scale, unit = (180.0 / math.pi, " deg") if key == "ranges" else (1.0, "")
            raise ValidationError(f"{where}{index}", f"{array[bad[0]] * scale:g}{unit} lies outside the "
                                  f"plausible range [{lo * scale:g}, {hi * scale:g}]{unit}")
    most = tension_reach(sys, lim)
    if not lim.tension_min < most:
        raise ValidationError("limits.tension_min", f"{lim.tension_min:g} N is more than the UAVs' greatest "
                              f"thrust can hold at rest ({most:.3f} N, the weakest UAV)")


def tension_reach(system: System, lim: Limits) -> float:
    """The greatest cable tension (N) the weakest UAV can hold at rest: its thrust, at most
    ``m g sqrt(2 xy_max^2 + z_max^2)``, balances its weight and the tension, so
    ``T <= m g (1 + sqrt(2 xy_max^2 + z_max^2))``."""
    reach = math.sqrt(2.0 * lim.thrust_xy_max_weight**2 + lim.thrust_z_max_weight**2)
    return min(system.uav_mass) * system.g * (1.0 + reach)


def _check_configuration_values(which: str, cfg: Configuration, n: int) -> None:
    """A configuration built in code (not parsed) has the right lengths and finite numbers."""
    for key, size in (("payload", 3), ("alpha", n), ("beta", n)):
        values = getattr(cfg, key)
        what = "[x, y, z] (m)" if key == "payload" else f"{n} angles (one per UAV)"
        try:
            if isinstance(values, (str, bytes)):
                raise TypeError
            array = np.asarray(values, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise ValidationError(f"{which}.{key}", f"needs {what}, got {values!r}") from None
        if array.shape != (size,):
            raise ValidationError(f"{which}.{key}", f"needs {what}, got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValidationError(f"{which}.{key}", f"must be finite, got {values}")


def _validate_limits(lim: Limits, body: CableBody) -> None:
    for key in _LIMIT_KEYS:
        values = getattr(lim, key)
        try:
            array = np.asarray(values, dtype=float)
            if np.asarray(values).dtype.kind not in "iuf":  # a string that reads as a number is still text
                raise TypeError
        except (TypeError, ValueError, OverflowError):
            raise ValidationError(f"limits.{key}", f"must be a number, got {values!r}") from None
        expected = (3,) if key == "payload_velocity_max" else ()
        if array.shape != expected or not np.all(np.isfinite(array)):
            raise ValidationError(f"limits.{key}", f"must be {'[vx, vy, vz], ' if expected else ''}finite, got {values!r}")
    positive = ("thrust_xy_max_weight", "thrust_z_max_weight", "uav_separation_min")
    for key in positive:
        if not getattr(lim, key) > 0:
            raise ValidationError(f"limits.{key}", f"must be > 0, got {getattr(lim, key)}")
    for key in ("thrust_z_min_weight", "obstacle_clearance_min", "tension_min", "floor_clearance_min"):
        if not getattr(lim, key) >= 0:
            raise ValidationError(f"limits.{key}", f"must be >= 0, got {getattr(lim, key)}")
    if lim.thrust_z_min_weight >= lim.thrust_z_max_weight:
        raise ValidationError("limits.thrust_z_min_weight", "must be below thrust_z_max_weight")
    if not 0 < lim.tilt_max < math.pi / 2:
        raise ValidationError("limits.tilt_max", f"must lie in (0, 90) deg, got {math.degrees(lim.tilt_max):.3f} deg")
    if not all(v > 0 for v in lim.payload_velocity_max):
        raise ValidationError("limits.payload_velocity_max", f"every component must be > 0, got {lim.payload_velocity_max}")
    for key in ("half_width", "end_margin"):
        value = getattr(body, key)
        value = _number(f"body.{key}", value.item() if isinstance(value, (np.integer, np.floating)) else value)
        if not (math.isfinite(value) and value >= 0) or (key == "half_width" and value == 0):
            raise ValidationError(f"body.{key}", f"must be a finite length {'> 0' if key == 'half_width' else '>= 0'}, got {value}")


def lift_shortfall(system: System, lim: Limits) -> str:
    """Why the UAVs cannot lift themselves and the payload, or ``""``: their greatest vertical
    thrusts together must exceed the weight of UAVs and payload, else no plan can leave the start.
    Used by validation and by the planner's pre-solve check (a scenario built with
    ``replace()`` skips validation)."""
    needed = system.total_mass / sum(system.uav_mass)
    if not (math.isfinite(needed) and math.isfinite(lim.thrust_z_max_weight)):
        return (f"the masses ({system.total_mass:g} kg in all) or thrust_z_max_weight "
                f"({lim.thrust_z_max_weight}) are not finite numbers")
    if lim.thrust_z_max_weight > needed:
        return ""
    return (f"the UAVs' greatest thrust, {lim.thrust_z_max_weight:g} x their weight, cannot lift "
            f"UAVs and payload together (needs > {needed:.3f} x)")


def _validate_lift(system: System, lim: Limits) -> None:
    reason = lift_shortfall(system, lim)
    if reason:
        raise ValidationError("limits.thrust_z_max_weight", reason)


def _configuration(which: str, raw: Any, n: int) -> Configuration:
    data = _table(which, raw)
    _check_keys(which, data, {"payload", "alpha", "alpha_deg", "beta", "beta_deg"}, required={"payload"})
    payload = _number_list(f"{which}.payload", data["payload"])
    if len(payload) != 3:
        raise ValidationError(f"{which}.payload", f"needs [x, y, z], got {len(payload)} values")
    alpha = _angle(which, data, "alpha", default=None)
    beta = _angle(which, data, "beta", default=None)
    for key, value in (("alpha", alpha), ("beta", beta)):
        if value is None:
            raise ValidationError(f"{which}.{key}", "is required (radians, or degrees as *_deg)")
        if not isinstance(value, list) or len(value) != n:
            raise ValidationError(f"{which}.{key}", f"needs a list of {n} angles (one per UAV)")
    return Configuration(cast(tuple[float, float, float], tuple(payload)), tuple(alpha), tuple(beta))


def _angle(table: str, data: dict, key: str, default: Any) -> Any:
    if key in data and f"{key}_deg" in data:
        raise ValidationError(f"{table}.{key}", f"give {key} (rad) or {key}_deg (deg), not both")
    if f"{key}_deg" in data:
        raw = data[f"{key}_deg"]
        values = _number_list(f"{table}.{key}_deg", raw) if isinstance(raw, list) else _number(f"{table}.{key}_deg", raw)
        return [math.radians(v) for v in values] if isinstance(values, list) else math.radians(values)
    if key in data:
        raw = data[key]
        return _number_list(f"{table}.{key}", raw) if isinstance(raw, list) else _number(f"{table}.{key}", raw)
    return default


def _obstacle(where: str, raw: Any) -> Obstacle:
    data = _table(where, raw)
    kind = data.get("type", "cylinder")
    with _within(where):
        if kind == "cylinder":
            _check_keys(where, data, {"type", "center", "radius", "height", "base", "velocity"},
                        required={"center", "radius", "height"})
            return Cylinder(cast(tuple[float, float], tuple(_number_list(f"{where}.center", data["center"]))), _number(f"{where}.radius", data["radius"]),
                            _number(f"{where}.height", data["height"]), _number(f"{where}.base", data.get("base", 0.0)),
                            _obstacle_velocity(where, data))
        if kind == "box":
            _check_keys(where, data, {"type", "center", "half_size", "velocity"}, required={"center", "half_size"})
            return Box(cast(tuple[float, float, float], tuple(_number_list(f"{where}.center", data["center"]))),
                       cast(tuple[float, float, float], tuple(_number_list(f"{where}.half_size", data["half_size"]))),
                       _obstacle_velocity(where, data))
    raise ValidationError(f"{where}.type", f"must be 'cylinder' or 'box', got {kind!r}")


def _obstacle_velocity(where: str, data: dict) -> tuple[float, float, float]:
    """An obstacle's optional ``velocity = [vx, vy, vz]`` (m/s), zero when absent."""
    if "velocity" not in data:
        return (0.0, 0.0, 0.0)
    velocity = _number_list(f"{where}.velocity", data["velocity"])
    if len(velocity) != 3:
        raise ValidationError(f"{where}.velocity", f"needs [vx, vy, vz] (m/s), got {len(velocity)} values")
    return cast(tuple[float, float, float], tuple(velocity))


@contextmanager
def _within(prefix: str) -> Iterator[None]:
    """Give errors raised by a component's own validation their full path in the file."""
    try:
        yield
    except ValidationError as exc:
        if exc.field.startswith(prefix):
            raise
        raise ValidationError(f"{prefix}.{exc.field}", exc.reason) from exc


def _check_keys(where: str, data: dict, allowed: Set[str], required: Set[str] = frozenset()) -> None:
    prefix = f"{where}." if where else ""
    for key in data:
        if key not in allowed:
            raise ValidationError(f"{prefix}{key}", f"unknown key; allowed: {', '.join(sorted(allowed))}")
    for key in required:
        if key not in data:
            raise ValidationError(f"{prefix}{key}", "is required")


def _table(where: str, raw: Any) -> dict:
    if not isinstance(raw, dict):
        raise ValidationError(where, f"must be a table, got {type(raw).__name__}")
    return raw


def _list(where: str, raw: Any) -> list:
    if not isinstance(raw, list):
        raise ValidationError(where, f"must be an array of tables, got {type(raw).__name__}")
    return raw


def _number(where: str, raw: Any) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ValidationError(where, f"must be a number, got {type(raw).__name__} {short_repr(raw)}")
    try:
        value = float(raw)
    except OverflowError:  # an integer too large for a float
        raise ValidationError(where, f"must be a finite number, got {short_repr(raw)}") from None
    if not math.isfinite(value):
        raise ValidationError(where, f"must be finite, got {value}")
    return value


def _number_list(where: str, raw: Any) -> list[float]:
    if not isinstance(raw, list):
        raise ValidationError(where, f"must be a list of numbers, got {type(raw).__name__}")
    return [_number(f"{where}[{i}]", v) for i, v in enumerate(raw)]


def _scalar(where: str, value: Any) -> float:
    if isinstance(value, list):
        raise ValidationError(where, "must be a single number")
    return float(value)


def _broadcast(where: str, value: Any, n: int) -> tuple[float, ...]:
    values = value if isinstance(value, list) else [value] * n
    if len(values) != n:
        raise ValidationError(where, f"needs one value or {n} values, got {len(values)}")
    return tuple(float(v) for v in values)


def _angle_entry(key: str, radians: float | tuple[float, ...]) -> dict[str, Any]:
    """Degrees where they convert back to the same radians exactly, else radians."""
    values = list(radians) if isinstance(radians, (tuple, list)) else [radians]
    degrees = [math.degrees(v) for v in values]
    rounded = [round(d, 9) for d in degrees]
    if all(math.radians(r) == v for r, v in zip(rounded, values)):
        out: Any = rounded
        name = f"{key}_deg"
    elif all(math.radians(d) == v for d, v in zip(degrees, values)):
        out, name = degrees, f"{key}_deg"
    else:
        out, name = values, key
    return {name: out if isinstance(radians, (tuple, list)) else out[0]}


def _configuration_dict(cfg: Configuration) -> dict[str, Any]:
    return {"payload": list(cfg.payload), **_angle_entry("alpha", cfg.alpha), **_angle_entry("beta", cfg.beta)}


def _resolve(name_or_path: str | os.PathLike) -> Path:
    path = check_path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise SlungError(f"scenario file {path} does not exist")
        return path
    name = str(name_or_path)
    for directory in scenario_dirs():
        candidate = directory / f"{name}.toml"
        if candidate.exists():
            return candidate
    raise SlungError(f"no scenario named {name!r}; shipped: {', '.join(shipped_scenarios())}")


def scenario_dirs() -> list[Path]:
    """Where named scenarios live: the wheel's copy, and the source tree's ``envs/``."""
    return shipped_dirs("_scenarios", "envs")


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenario files."""
    return sorted({p.stem for d in scenario_dirs() for p in d.glob("*.toml")})
