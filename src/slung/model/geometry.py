"""Obstacles, the cable bodies that wrap the system, polytope forms and exact distances.

* Obstacles are vertical cylinders (paper Section 4) or boxes; for the dual (OBCA) collision
  model each is written as a polytope ``{y : A y <= b}`` (a cylinder as the regular prism that
  circumscribes it, so the prism is conservative).
* The system is the union of n cable cuboids (paper eq. (18)-(19)): cuboid i has the body-frame
  form ``{z : G z <= g}`` = ``[-w, w] x [-w, w] x [-e, l_i + e]`` (``w`` the half width, ``e`` the
  end margin) and is posed by the rotation ``R_i`` that takes e3 onto the cable direction
  ``eta_i`` (Rodrigues with angle pi about ``(eta_i + e3)/|eta_i + e3|``, i.e.
  ``R = 2 a a^T - I``) and the translation ``p`` (the payload), so it spans payload to UAV.
* Exact distances between the true shapes (boxes and round cylinders) come from MuJoCo's
  convex collision engine (``mj_geomDistance``), so verification never trusts the prism.
* An obstacle may move at constant ``velocity`` (m/s): its fields give its pose at t = 0 (the
  scenario's start) and :meth:`Cylinder.at` / :meth:`Box.at` its pose at time t.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from slung.errors import ValidationError
from slung.infra.gl_backend import import_mujoco


@dataclass(frozen=True)
class Polytope:
    """``{y in R^3 : A y <= b}``; ``A`` (m, 3), ``b`` (m,)."""

    A: np.ndarray
    b: np.ndarray

    def contains(self, y: np.ndarray, tol: float = 0.0) -> np.ndarray:
        """Whether points y (..., 3) lie inside (within ``tol``)."""
        return np.all(np.asarray(y) @ self.A.T <= self.b + tol, axis=-1)


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder obstacle.

    Args:
        center: (x, y) of the axis (m).
        radius: radius (m), > 0.
        height: height (m), > 0.
        base: z of the bottom face (m).
        velocity: (vx, vy, vz) in m/s; the cylinder is at ``center``/``base`` at t = 0 and
            translates by ``velocity * t`` (a vertical component moves its base).
    """

    center: tuple[float, float]
    radius: float
    height: float
    base: float = 0.0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    kind = "cylinder"

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _velocity(self.velocity))
        object.__setattr__(self, "center", _floats("center", self.center))
        if len(self.center) != 2:
            raise ValidationError("center", f"a cylinder centre is [x, y], got {self.center}")
        for name in ("radius", "height", "base"):
            if isinstance(getattr(self, name), (str, bytes)) or np.ndim(getattr(self, name)) != 0:
                raise ValidationError(name, f"must be a number, got {getattr(self, name)!r}")
        for name in ("radius", "height"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value <= 0:
                raise ValidationError(name, f"must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "base", float(self.base))
        if not all(math.isfinite(c) for c in self.center):
            raise ValidationError("center", f"must be finite, got {self.center}")
        if not math.isfinite(self.base):
            raise ValidationError("base", f"must be finite, got {self.base}")

    @property
    def top(self) -> float:
        return self.base + self.height

    @property
    def moving(self) -> bool:
        """Whether any velocity component is nonzero."""
        return any(self.velocity)

    @property
    def geom_center(self) -> tuple[float, float, float]:
        """World centre (3,) of the solid in m (the axis at mid-height)."""
        return (self.center[0], self.center[1], self.base + 0.5 * self.height)

    def at(self, t: float) -> Cylinder:
        """This cylinder at time ``t`` (s): translated by ``velocity * t``, same velocity."""
        if not self.moving:
            return self
        vx, vy, vz = self.velocity
        t = float(t)
        return replace(self, center=(self.center[0] + vx * t, self.center[1] + vy * t), base=self.base + vz * t)

    def polytope(self, sides: int = 8) -> Polytope:
        """Regular prism with ``sides`` faces circumscribing the cylinder, plus top and bottom."""
        if sides < 3:
            raise ValidationError("sides", f"a prism needs >= 3 sides, got {sides}")
        angles = 2.0 * np.pi * np.arange(sides) / sides
        normals = np.stack([np.cos(angles), np.sin(angles), np.zeros(sides)], axis=1)
        c = np.array([*self.center, 0.0])
        A = np.vstack([normals, [[0, 0, 1.0], [0, 0, -1.0]]])
        b = np.concatenate([normals @ c + self.radius, [self.top, -self.base]])
        return Polytope(A, b)

    def to_dict(self) -> dict:
        return {"type": "cylinder", "center": list(self.center), "radius": self.radius,
                "height": self.height, "base": self.base, **_velocity_entry(self)}


@dataclass(frozen=True)
class Box:
    """An axis-aligned box obstacle: ``center`` (3,) and ``half_size`` (3,) in m; ``velocity``
    (3,) in m/s: at ``center`` at t = 0, translated by ``velocity * t``."""

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)

    kind = "box"

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _velocity(self.velocity))
        center, half = _floats("center", self.center), _floats("half_size", self.half_size)
        if len(center) != 3 or not all(math.isfinite(c) for c in center):
            raise ValidationError("center", f"a box centre is [x, y, z], got {self.center}")
        if len(half) != 3 or not all(math.isfinite(h) and h > 0 for h in half):
            raise ValidationError("half_size", f"must be three numbers > 0, got {self.half_size}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "half_size", half)

    @property
    def moving(self) -> bool:
        """Whether any velocity component is nonzero."""
        return any(self.velocity)

    @property
    def geom_center(self) -> tuple[float, float, float]:
        """World centre (3,) of the solid in m."""
        return self.center

    def at(self, t: float) -> Box:
        """This box at time ``t`` (s): translated by ``velocity * t``, same velocity."""
        if not self.moving:
            return self
        t = float(t)
        cx, cy, cz = self.center
        vx, vy, vz = self.velocity
        return replace(self, center=(cx + vx * t, cy + vy * t, cz + vz * t))

    def polytope(self, sides: int = 8) -> Polytope:  # noqa: ARG002 - same signature as Cylinder
        A = np.vstack([np.eye(3), -np.eye(3)])
        c, h = np.array(self.center), np.array(self.half_size)
        return Polytope(A, np.concatenate([c + h, -(c - h)]))

    def to_dict(self) -> dict:
        return {"type": "box", "center": list(self.center), "half_size": list(self.half_size),
                **_velocity_entry(self)}


Obstacle = Cylinder | Box


def obstacles_at(obstacles, t: float) -> tuple:
    """The obstacles (a sequence) at time ``t`` (s)."""
    return tuple(o.at(t) for o in obstacles)


def _velocity(value) -> tuple[float, float, float]:
    """``value`` as three finite floats (m/s), or a :class:`ValidationError` naming ``velocity``."""
    if isinstance(value, (str, bytes)):
        raise ValidationError("velocity", f"must be [vx, vy, vz] (m/s), got {value!r}")
    velocity = _floats("velocity", value)
    if len(velocity) != 3 or not all(math.isfinite(v) for v in velocity):
        raise ValidationError("velocity", f"must be three finite numbers [vx, vy, vz] (m/s), got {value!r}")
    return (velocity[0] + 0.0, velocity[1] + 0.0, velocity[2] + 0.0)  # -0.0 -> 0.0


def _velocity_entry(obstacle) -> dict:
    """``{"velocity": [..]}`` for a moving obstacle, else nothing (static files stay as they were)."""
    return {"velocity": list(obstacle.velocity)} if obstacle.moving else {}


def reference_point(obstacle) -> np.ndarray:
    """The point (3,) m that moves with an obstacle and fixes its pose: a box's centre, a
    cylinder's axis at its base (what the closed loop's obstacle estimates track)."""
    if isinstance(obstacle, Box):
        return np.asarray(obstacle.center, float)
    return np.array([*obstacle.center, obstacle.base], float)


def cable_box_bounds(length, half_width: float, end_margin: float) -> np.ndarray:
    """The cuboid's body-frame bound vector ``g = [w, w, l + e, w, w, e]`` (..., 6) for cable
    lengths ``length`` (...) (m); the rows of ``G = [I; -I]`` (the CasADi form is in
    :func:`slung.planner.collision.obca_constraints`)."""
    length = np.asarray(length, dtype=float)
    w, e = np.full_like(length, half_width), np.full_like(length, end_margin)
    return np.stack([w, w, length + end_margin, w, w, e], axis=-1)


def cable_box_halfspaces(length: float, half_width: float, end_margin: float) -> Polytope:
    """Body-frame H-form ``G z <= g`` (6 rows) of the cuboid around a cable of ``length``."""
    G = np.vstack([np.eye(3), -np.eye(3)])
    return Polytope(G, cable_box_bounds(length, half_width, end_margin))


def cable_rotation(eta: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) taking e3 onto unit vectors ``eta`` (..., 3) (paper eq. (19),
    angle pi about the bisector of e3 and eta). Singular only for eta = -e3 (cable pointing down)."""
    eta = np.asarray(eta, dtype=float)
    a = eta + np.array([0.0, 0.0, 1.0])
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return 2.0 * a[..., :, None] * a[..., None, :] - np.eye(3)


def cable_box_center(payload: np.ndarray, eta: np.ndarray, length: np.ndarray) -> np.ndarray:
    """World centre (..., n, 3) of each cable cuboid (the cable midpoint: the end margins are
    equal); payload (..., 3), eta (..., n, 3), length (n,)."""
    return np.asarray(payload)[..., None, :] + 0.5 * np.asarray(length, float)[:, None] * eta


def cable_body_bottom(payload: np.ndarray, eta: np.ndarray, length: np.ndarray, half_width: float,
                      end_margin: float) -> np.ndarray:
    """Height (..., n) in m of the lowest point of each cable cuboid; payload (..., 3), eta
    (..., n, 3), length (n,). The cuboid's world z row is ``R^T e3 = eta`` (``R`` symmetric), so
    its lowest corner lies ``w (|eta_x| + |eta_y|)`` below the axis, at the axis' lower end."""
    eta = np.asarray(eta, dtype=float)
    length = np.asarray(length, dtype=float)
    axis_low = np.minimum(-end_margin * eta[..., 2], (length + end_margin) * eta[..., 2])
    return (np.asarray(payload, dtype=float)[..., None, 2] + axis_low
            - half_width * (np.abs(eta[..., 0]) + np.abs(eta[..., 1])))


class DistanceEngine:
    """Exact signed distances between the n cable cuboids and the obstacles (MuJoCo).

    Negative values are penetration depths. Built once per (cable lengths, body size, obstacle
    set) and reused for any number of configurations. The obstacles stand at their t = 0 pose;
    :meth:`distances` with ``times`` moves the moving ones to their pose at each sample's time.
    """

    def __init__(self, cable_lengths, half_width: float, end_margin: float, obstacles) -> None:
        mujoco = import_mujoco()

        self.lengths = np.asarray(cable_lengths, dtype=float)
        self.half_width, self.end_margin = float(half_width), float(end_margin)
        self.obstacles = tuple(obstacles)
        geoms = []
        for i, length in enumerate(self.lengths):
            half_len = 0.5 * length + end_margin
            geoms.append(f'<geom name="cable{i}" type="box" size="{half_width} {half_width} {half_len}"/>')
        for k, obs in enumerate(self.obstacles):
            pos = " ".join(repr(float(c)) for c in obs.geom_center)
            if isinstance(obs, Cylinder):
                geoms.append(f'<geom name="obs{k}" type="cylinder" size="{obs.radius} {0.5 * obs.height}" pos="{pos}"/>')
            else:
                size = " ".join(str(h) for h in obs.half_size)
                geoms.append(f'<geom name="obs{k}" type="box" size="{size}" pos="{pos}"/>')
        xml = f"<mujoco><worldbody>{''.join(geoms)}</worldbody></mujoco>"
        self._mujoco = mujoco
        self._model = mujoco.MjModel.from_xml_string(xml)
        self._data = mujoco.MjData(self._model)
        mujoco.mj_forward(self._model, self._data)
        # the moving obstacles: their geom rows, t = 0 centres (m) and velocities (m/s)
        self._moving = np.array([k for k, o in enumerate(self.obstacles) if o.moving], dtype=int)
        self._centres0 = np.array([self.obstacles[k].geom_center for k in self._moving], float).reshape(-1, 3)
        self._velocities = np.array([self.obstacles[k].velocity for k in self._moving], float).reshape(-1, 3)
        self._poses0 = np.array(self._data.geom_xpos[len(self.lengths):], float)  # every obstacle at t = 0

    def distances(self, payload: np.ndarray, eta: np.ndarray, distmax: float = 10.0,
                  times: np.ndarray | None = None) -> np.ndarray:
        """Signed distances (T, n, n_obstacles) for payload positions (T, 3) and cable unit
        vectors (T, n, 3). Distances beyond ``distmax`` (m) are reported as ``distmax``.
        ``times`` (T,) in s places each moving obstacle at its pose at each sample's time;
        without it every obstacle stands at its t = 0 pose."""
        payload, eta = np.atleast_2d(payload), np.asarray(eta, dtype=float).reshape(-1, len(self.lengths), 3)
        n, n_obs = len(self.lengths), len(self.obstacles)
        out = np.full((payload.shape[0], n, n_obs), float(distmax))
        if n_obs == 0:
            return out
        moved = None
        if times is not None and len(self._moving):
            times = np.asarray(times, dtype=float).reshape(-1)
            if times.shape != (payload.shape[0],) or not np.all(np.isfinite(times)):
                raise ValidationError("times", f"needs {payload.shape[0]} finite times (s), got shape {times.shape}")
            moved = self._centres0[None] + times[:, None, None] * self._velocities[None]  # (T, m, 3)
        rotations = cable_rotation(eta)
        centres = cable_box_center(payload, eta, self.lengths)
        geom_distance, m, d = self._mujoco.mj_geomDistance, self._model, self._data
        rows = n + self._moving
        try:
            for t in range(payload.shape[0]):
                if moved is not None:
                    d.geom_xpos[rows] = moved[t]
                for i in range(n):
                    d.geom_xpos[i] = centres[t, i]
                    d.geom_xmat[i] = rotations[t, i].reshape(-1)
                    for k in range(n_obs):
                        out[t, i, k] = geom_distance(m, d, i, n + k, distmax, None)
        finally:
            if moved is not None:  # back to t = 0 for the next call
                d.geom_xpos[rows] = self._centres0
        return out


    def pair_distances(self, payload: np.ndarray, eta: np.ndarray, cable: np.ndarray, obstacle: np.ndarray,
                       shift: np.ndarray, distmax: float = 10.0) -> np.ndarray:
        """Signed distances (P,) in m of P (cuboid, obstacle) pairs: cuboid ``cable[p]`` (P,) with
        the payload at ``payload[p]`` (P, 3) and its cable's unit vector ``eta[p]`` (P, 3), against
        obstacle ``obstacle[p]`` (P,) displaced by ``shift[p]`` (P, 3) m from its t = 0 pose (an
        obstacle where an estimate puts it, not where its own velocity does)."""
        cable, obstacle = np.asarray(cable, dtype=int).reshape(-1), np.asarray(obstacle, dtype=int).reshape(-1)
        payload, eta = np.asarray(payload, float).reshape(-1, 3), np.asarray(eta, float).reshape(-1, 3)
        shift = np.asarray(shift, float).reshape(-1, 3)
        out = np.full(len(cable), float(distmax))
        if not len(cable):
            return out
        rotations = cable_rotation(eta).reshape(-1, 9)
        centres = payload + 0.5 * self.lengths[cable, None] * eta
        rows = len(self.lengths) + obstacle
        poses = self._poses0[obstacle] + shift
        geom_distance, m, d = self._mujoco.mj_geomDistance, self._model, self._data
        try:
            for p in range(len(cable)):
                i, k = cable[p], rows[p]
                d.geom_xpos[i], d.geom_xmat[i], d.geom_xpos[k] = centres[p], rotations[p], poses[p]
                out[p] = geom_distance(m, d, i, k, distmax, None)
        finally:  # back to t = 0 for the next call
            d.geom_xpos[len(self.lengths):] = self._poses0
        return out


def _floats(name: str, values) -> tuple[float, ...]:
    """``values`` as a tuple of floats, or a :class:`ValidationError` naming ``name``."""
    try:
        return tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValidationError(name, f"must be a list of numbers, got {values!r}") from None
