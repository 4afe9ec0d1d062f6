"""Fast, batched clearance checks between the team and the obstacles (numpy).

The planner's exact cuboid distances (:class:`slung.geometry.DistanceEngine`) are too slow to
run at every control step of many environments; these checks sample each cable segment at
``samples`` points and measure point-to-obstacle distances in closed form (vertical cylinders,
boxes). For a segment of length l the sampled distance exceeds the true one by at most
``l / (2 (samples - 1))`` of arc, about 5 cm for 1.5 m and 16 samples; the point-to-shape part
is exact.
"""

from __future__ import annotations

import numpy as np

from slung.geometry import Box, Cylinder


def point_obstacle_distance(points: np.ndarray, obstacles) -> np.ndarray:
    """Signed distances (..., k) from points (..., 3) to each obstacle (negative inside)."""
    points = np.asarray(points, dtype=float)
    out = np.empty((*points.shape[:-1], len(obstacles)))
    for k, obs in enumerate(obstacles):
        if isinstance(obs, Cylinder):
            radial = np.hypot(points[..., 0] - obs.center[0], points[..., 1] - obs.center[1]) - obs.radius
            vertical = np.maximum(obs.base - points[..., 2], points[..., 2] - (obs.base + obs.height))
        elif isinstance(obs, Box):
            delta = np.abs(points - np.asarray(obs.center)) - np.asarray(obs.half_size)
            outside = np.linalg.norm(np.maximum(delta, 0.0), axis=-1)
            out[..., k] = np.where(np.all(delta <= 0, axis=-1), delta.max(axis=-1), outside)
            continue
        else:  # pragma: no cover - scenario validation admits only the two kinds
            raise TypeError(f"unknown obstacle {obs!r}")
        out[..., k] = np.where(
            (radial > 0) & (vertical > 0), np.hypot(radial, vertical), np.maximum(radial, vertical)
        )
    return out


def cable_obstacle_clearance(payload: np.ndarray, uav: np.ndarray, obstacles, samples: int = 16) -> np.ndarray:
    """Smallest distance (B, n, k) from each cable segment (payload (B, 3) -> UAV (B, n, 3)) to
    each obstacle; (B, n, 0) without obstacles.

    Vertical cylinders in closed form at three candidate points of the segment (nearest the axis
    in the horizontal plane, crossing the top plane, crossing the bottom plane): exact when the
    closest point is on the side wall, a slight overestimate near a rim. Boxes by sampling
    ``samples`` points per segment.
    """
    payload, uav = np.asarray(payload, float), np.asarray(uav, float)
    k = len(obstacles)
    out = np.empty((*uav.shape[:-1], k))
    if not k:
        return out
    cyl = [j for j, o in enumerate(obstacles) if isinstance(o, Cylinder)]
    if cyl:
        out[..., cyl] = _cylinder_clearance(payload, uav, _cylinder_table(tuple(obstacles[j] for j in cyl)))
    boxes = [j for j, o in enumerate(obstacles) if not isinstance(o, Cylinder)]
    if boxes:
        s = np.linspace(0.0, 1.0, samples)
        points = payload[:, None, None, :] + s[None, None, :, None] * (uav - payload[:, None, :])[:, :, None, :]
        out[..., boxes] = point_obstacle_distance(points, [obstacles[j] for j in boxes]).min(axis=2)
    return out


def _cylinder_clearance(payload: np.ndarray, uav: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Segment-to-cylinder distances (B, n, kc) for the cylinder ``table`` (5, kc)."""
    cx0, cy0, r, base, top = table
    px, py, pz = (payload[:, None, None, i] for i in range(3))  # (B, 1, 1)
    d = uav - payload[:, None, :]
    dx, dy, dz = (d[:, :, None, i] for i in range(3))  # (B, n, 1)
    cx, cy = cx0 - px, cy0 - py  # axis relative to the payload, (B, 1, kc)
    inv = 1.0 / np.maximum(dx * dx + dy * dy, 1e-12)
    t_axis = _clip((cx * dx + cy * dy) * inv, 0.0, 1.0)
    inv_dz = 1.0 / np.where(np.abs(dz) > 1e-12, dz, 1e-12)
    t_top = _clip((top - pz) * inv_dz, 0.0, 1.0)
    t_base = _clip((base - pz) * inv_dz, 0.0, 1.0)
    # the distance along a segment is convex in t: try the point nearest the axis and the
    # points where the segment crosses the top and bottom planes, keep the smallest
    best = None
    for t in (t_axis, t_top, t_base):
        ex, ey = t * dx - cx, t * dy - cy
        radial = np.sqrt(ex * ex + ey * ey) - r
        z = pz + t * dz
        vertical = np.maximum(base - z, z - top)
        ro, vo = np.maximum(radial, 0.0), np.maximum(vertical, 0.0)
        # signed distance of a capped cylinder: |max(d, 0)| + min(max(d_r, d_z), 0)
        value = np.sqrt(ro * ro + vo * vo) + np.minimum(np.maximum(radial, vertical), 0.0)
        best = value if best is None else np.minimum(best, value)
    return best


_TABLES: dict = {}


def _cylinder_table(cylinders: tuple) -> np.ndarray:
    table = _TABLES.get(cylinders)
    if table is None:
        table = np.array([[c.center[0], c.center[1], c.radius, c.base, c.base + c.height] for c in cylinders]).T
        _TABLES[cylinders] = table
    return table


def _clip(x, lo, hi):
    # np.clip on small arrays costs ~10 us of dtype checks; two ufuncs cost ~1 us
    return np.minimum(np.maximum(x, lo), hi)
