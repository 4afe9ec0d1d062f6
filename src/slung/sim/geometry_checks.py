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
        table = _cylinder_table(tuple(obstacles[j] for j in cyl))  # (4, kc): cx, cy, r, base, top
        a = payload[:, None, None, :]  # (B, 1, 1, 3)
        d = (uav - payload[:, None, :])[:, :, None, :]  # (B, n, 1, 3)
        cx, cy = table[0] - a[..., 0], table[1] - a[..., 1]
        dxy2 = d[..., 0] ** 2 + d[..., 1] ** 2
        t_axis = _clip((cx * d[..., 0] + cy * d[..., 1]) / np.maximum(dxy2, 1e-12), 0.0, 1.0)
        # the distance along a segment is convex in t: try the point nearest the axis and the
        # points where the segment crosses the top and bottom planes, keep the smallest
        dz = np.where(np.abs(d[..., 2]) > 1e-12, d[..., 2], 1e-12)
        t_top = _clip((table[4] - a[..., 2]) / dz, 0.0, 1.0)
        t_base = _clip((table[3] - a[..., 2]) / dz, 0.0, 1.0)
        dist = None
        for t in (t_axis, t_top, t_base):
            radial = np.hypot(t * d[..., 0] - cx, t * d[..., 1] - cy) - table[2]
            z = a[..., 2] + t * d[..., 2]
            vertical = np.maximum(table[3] - z, z - table[4])
            value = np.where((radial > 0) & (vertical > 0), np.hypot(radial, vertical), np.maximum(radial, vertical))
            dist = value if dist is None else np.minimum(dist, value)
        out[..., cyl] = dist
    boxes = [j for j, o in enumerate(obstacles) if not isinstance(o, Cylinder)]
    if boxes:
        s = np.linspace(0.0, 1.0, samples)
        points = payload[:, None, None, :] + s[None, None, :, None] * (uav - payload[:, None, :])[:, :, None, :]
        out[..., boxes] = point_obstacle_distance(points, [obstacles[j] for j in boxes]).min(axis=2)
    return out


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
