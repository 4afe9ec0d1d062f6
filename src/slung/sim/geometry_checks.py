"""Fast, batched clearance checks between the team and the obstacles (numpy).

The planner's exact cuboid distances (:class:`slung.model.geometry.DistanceEngine`) are too slow to
run at every control step of many environments; these checks sample each cable segment at
``samples`` points and measure point-to-obstacle distances in closed form (vertical cylinders,
boxes). For a segment of length l the sampled distance exceeds the true one by at most
``l / (2 (samples - 1))`` of arc, about 5 cm for 1.5 m and 16 samples; the point-to-shape part
is exact.

Moving obstacles: with ``times`` each copy (or point) is measured against the obstacles where
they are at its time. A distance is unchanged by moving both shapes by the same amount, so a
moving obstacle is measured at its t = 0 pose against the team shifted back by
``velocity * t``: one batched call per moving obstacle, whatever the copies' times.
"""

from __future__ import annotations

import numpy as np

from slung.infra._reduce import clip, max_last
from slung.model.geometry import Box, Cylinder


def moving_columns(obstacles, times) -> list[int]:
    """Indices of the moving obstacles when ``times`` is given, else none (all at t = 0)."""
    return [] if times is None else [j for j, o in enumerate(obstacles) if o.moving]


def shift_back(obstacle, times, dtype) -> np.ndarray:
    """The displacement ``velocity * t`` (..., 3) of ``obstacle`` at ``times`` (...) in m."""
    return (np.asarray(times, dtype=float)[..., None] * np.asarray(obstacle.velocity)).astype(dtype)


def point_obstacle_distance(points: np.ndarray, obstacles, times=None) -> np.ndarray:
    """Signed distances (..., k) from points (..., 3) to each obstacle (negative inside).
    Vertical cylinders are handled together (one array operation). ``times`` (s), broadcastable
    to ``points.shape[:-1]``: each point against the obstacles where they are at its time."""
    points = _as_float(points)
    moving = moving_columns(obstacles, times)
    if moving:
        out = np.empty((*points.shape[:-1], len(obstacles)), dtype=points.dtype)
        static = [j for j in range(len(obstacles)) if j not in moving]
        if static:
            out[..., static] = point_obstacle_distance(points, [obstacles[j] for j in static])
        times = np.broadcast_to(times, points.shape[:-1])
        for j in moving:
            shift = shift_back(obstacles[j], times, points.dtype)
            out[..., j] = point_obstacle_distance(points - shift, [obstacles[j]])[..., 0]
        return out
    out = np.empty((*points.shape[:-1], len(obstacles)), dtype=points.dtype)
    cyl = [j for j, o in enumerate(obstacles) if isinstance(o, Cylinder)]
    if cyl:
        cx, cy, r, base, top = cylinder_table(tuple(obstacles[j] for j in cyl), points.dtype)
        px, py, pz = points[..., 0, None], points[..., 1, None], points[..., 2, None]
        ex, ey = px - cx, py - cy
        radial = np.sqrt(ex * ex + ey * ey) - r
        vertical = np.maximum(base - pz, pz - top)
        ro, vo = np.maximum(radial, 0.0), np.maximum(vertical, 0.0)
        out[..., cyl] = np.sqrt(ro * ro + vo * vo) + np.minimum(np.maximum(radial, vertical), 0.0)
    for k, obs in enumerate(obstacles):
        if isinstance(obs, Box):
            delta = np.abs(points - np.asarray(obs.center)) - np.asarray(obs.half_size)
            outside = np.linalg.norm(np.maximum(delta, 0.0), axis=-1)
            out[..., k] = np.where(np.all(delta <= 0, axis=-1), delta.max(axis=-1), outside)
        elif not isinstance(obs, Cylinder):  # pragma: no cover - validation admits only the two kinds
            raise TypeError(f"unknown obstacle {obs!r}")
    return out


def cable_obstacle_clearance(payload: np.ndarray, uav: np.ndarray, obstacles, samples: int = 16,
                             refine: int = 0, far: float | None = None, times=None) -> np.ndarray:
    """Smallest distance (B, n, k) from each cable segment (payload (B, 3) -> UAV (B, n, 3)) to
    each obstacle; (B, n, 0) without obstacles. ``times`` (B,) or a scalar (s): each copy
    against the obstacles where they are at its time (at t = 0 without it).

    Vertical cylinders in closed form at three candidate points of the segment (nearest the axis
    in the horizontal plane, crossing the top plane, crossing the bottom plane): exact when the
    closest point is on the side wall or a cap, an overestimate when it is near a rim (1 % of
    random cables by more than 5 cm; the sign is always right, so a cable cutting a cylinder is
    always found). ``refine`` > 0 adds that many golden-section steps between the candidates
    (convexity brackets the minimum): 12 make it exact to ~1e-4 m at ~4x the cost. Boxes by
    sampling ``samples`` points per segment.

    ``far`` (m) is a broad phase for many copies: a cylinder that every copy's team is
    certainly further than ``far`` from (by the payload's horizontal distance to its axis less
    the longest horizontal extent of a cable) is not measured, and that lower bound (> ``far``) is returned for it.
    Distances below ``far`` stay exact; callers that only compare clearances with thresholds
    below ``far`` (contacts, constraint costs) lose nothing.
    """
    payload, uav = _as_float(payload), _as_float(uav)
    k = len(obstacles)
    out = np.empty((*uav.shape[:-1], k), dtype=uav.dtype)
    if not k:
        return out
    moving = moving_columns(obstacles, times)
    if moving:
        static = [j for j in range(k) if j not in moving]
        if static:
            out[..., static] = cable_obstacle_clearance(payload, uav, [obstacles[j] for j in static], samples,
                                                        refine, far)
        times = np.broadcast_to(times, payload.shape[:-1])
        for j in moving:
            shift = shift_back(obstacles[j], times, uav.dtype)
            out[..., j] = cable_obstacle_clearance(payload - shift, uav - shift[:, None], [obstacles[j]], samples,
                                                   refine, far)[..., 0]
        return out
    cyl = [j for j, o in enumerate(obstacles) if isinstance(o, Cylinder)]
    if cyl:
        table = cylinder_table(tuple(obstacles[j] for j in cyl), uav.dtype)
        if far is None:
            out[..., cyl] = segment_cylinder_distance(payload, uav, table, refine)
        else:
            _broad_phase_cylinders(out, payload, uav, table, np.asarray(cyl), refine, far)
    boxes = [j for j, o in enumerate(obstacles) if not isinstance(o, Cylinder)]
    if boxes:
        s = np.linspace(0.0, 1.0, samples)
        points = payload[:, None, None, :] + s[None, None, :, None] * (uav - payload[:, None, :])[:, :, None, :]
        out[..., boxes] = point_obstacle_distance(points, [obstacles[j] for j in boxes]).min(axis=2)
    return out


def _broad_phase_cylinders(out: np.ndarray, payload: np.ndarray, uav: np.ndarray, table: np.ndarray,
                           columns: np.ndarray, refine: int, far: float) -> None:
    """Fill ``out[..., columns]`` (B, n, kc): exact distances for the cylinders some copy may be
    within ``far`` of, the lower bound for the others (see :func:`cable_obstacle_clearance`)."""
    rel = uav[..., :2] - payload[:, None, :2]
    # every point of a cable lies within its horizontal extent of the payload's vertical line
    reach = np.sqrt(max_last(np.einsum("bni,bni->bn", rel, rel)))  # (B,) m
    ex, ey = payload[:, 0, None] - table[0], payload[:, 1, None] - table[1]
    bound = np.sqrt(ex * ex + ey * ey) - table[2] - reach[:, None]  # (B, kc) <= every cable's distance
    close = bound <= far  # (B, kc)
    out[..., columns] = bound[:, None, :]
    for j in np.flatnonzero(close.any(axis=0)):
        rows = np.flatnonzero(close[:, j])
        one = np.ascontiguousarray(table[:, j:j + 1])
        if 2 * rows.size > len(close):  # most copies: measure them all, no gather
            out[:, :, columns[j]] = segment_cylinder_distance(payload, uav, one, refine)[..., 0]
        else:
            out[rows, :, columns[j]] = segment_cylinder_distance(payload[rows], uav[rows], one, refine)[..., 0]


def segment_cylinder_distance(payload: np.ndarray, uav: np.ndarray, table: np.ndarray, refine: int = 0) -> np.ndarray:
    """Signed distances (B, n, kc) of the segments payload (B, 3) -> uav (B, n, 3) from the
    vertical cylinders of ``table`` (5, kc): rows cx, cy, r, base, top, each (kc,) or broadcastable
    to (B, n, kc) (a cylinder moved per copy); ``refine`` golden-section steps make it exact near
    a rim too (see :func:`cable_obstacle_clearance`)."""
    cx0, cy0, r, base, top = table
    px, py, pz = (payload[:, None, None, i] for i in range(3))  # (B, 1, 1)
    d = uav - payload[:, None, :]
    dx, dy, dz = (d[:, :, None, i] for i in range(3))  # (B, n, 1)
    cx, cy = cx0 - px, cy0 - py  # axis relative to the payload, (B, 1, kc)

    def sdf(t):  # signed distance of a capped cylinder: |max(d, 0)| + min(max(d_r, d_z), 0)
        ex, ey = t * dx - cx, t * dy - cy
        radial = np.sqrt(ex * ex + ey * ey) - r
        z = pz + t * dz
        vertical = np.maximum(base - z, z - top)
        ro, vo = np.maximum(radial, 0.0), np.maximum(vertical, 0.0)
        return np.sqrt(ro * ro + vo * vo) + np.minimum(np.maximum(radial, vertical), 0.0)

    inv = 1.0 / np.maximum(dx * dx + dy * dy, 1e-12)
    t_axis = clip((cx * dx + cy * dy) * inv, 0.0, 1.0)
    inv_dz = 1.0 / np.where(np.abs(dz) > 1e-12, dz, 1e-12)
    t_top = clip((top - pz) * inv_dz, 0.0, 1.0)
    t_base = clip((base - pz) * inv_dz, 0.0, 1.0)
    # the distance along a segment is convex in t: try the point nearest the axis and the
    # points where the segment crosses the top and bottom planes, keep the smallest
    candidates = (t_axis, t_top, t_base)
    values = [sdf(t) for t in candidates]
    best = np.minimum(np.minimum(values[0], values[1]), values[2])
    if not refine:
        return best
    # convexity: the minimum lies between the sampled t next to the best one (0 and 1 included)
    shape = best.shape
    ts = np.stack([np.zeros(shape), *(np.broadcast_to(t, shape) for t in candidates), np.ones(shape)])
    fs = np.stack([sdf(np.zeros(shape)), *values, sdf(np.ones(shape))])
    t_best = np.take_along_axis(ts, np.argmin(fs, axis=0)[None], 0)[0]
    below = np.where(ts < t_best, ts, -np.inf).max(axis=0)
    above = np.where(ts > t_best, ts, np.inf).min(axis=0)
    lo = np.where(np.isfinite(below), below, t_best)
    hi = np.where(np.isfinite(above), above, t_best)
    golden = 0.5 * (np.sqrt(5.0) - 1.0)
    a, b = hi - golden * (hi - lo), lo + golden * (hi - lo)
    fa, fb = sdf(a), sdf(b)
    for _ in range(refine):
        left = fa < fb  # the minimum is in [lo, b]
        hi, lo = np.where(left, b, hi), np.where(left, lo, a)
        probe = np.where(left, hi - golden * (hi - lo), lo + golden * (hi - lo))  # one new point
        f_probe = sdf(probe)
        fa, fb = np.where(left, f_probe, fb), np.where(left, fa, f_probe)
        a, b = np.where(left, probe, b), np.where(left, a, probe)
    return np.minimum(best, np.minimum(fa, fb))


_TABLES: dict = {}
_TABLES_MAX = 256


def cylinder_table(cylinders: tuple, dtype=np.float64) -> np.ndarray:
    """Rows cx, cy, r, base, top (5, kc) of the cylinders, cached per obstacle set and dtype."""
    key = (cylinders, np.dtype(dtype).str)
    table = _TABLES.get(key)
    if table is None:
        if len(_TABLES) >= _TABLES_MAX:  # bounded: callers may pass ever new (moved) obstacle sets
            _TABLES.clear()
        table = np.array([[c.center[0], c.center[1], c.radius, c.base, c.base + c.height] for c in cylinders],
                         dtype=dtype).T.copy()
        _TABLES[key] = table
    return table


def _as_float(a) -> np.ndarray:
    # float32 inputs stay float32 (half the memory traffic for the batched env checks)
    a = np.asarray(a)
    return a if a.dtype in (np.float32, np.float64) else a.astype(np.float64)
