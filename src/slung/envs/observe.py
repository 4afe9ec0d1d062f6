"""Observations of the transport environments (float32, batched (B, dim)).

Centralised (Gymnasium, and PettingZoo's ``state()``), all positions relative, SI units:

        payload - goal (3), payload velocity (3), UAVs - payload (3n), UAV velocities (3n),
    tensions / (m_p g) (n), nearest obstacles to the payload (4K: vector to the closest surface
    point (3) and a presence weight in [0, 1]; :class:`ObstacleSlots` says which obstacle holds
    which slot and how the weight fades), elapsed fraction of the time limit (1),
    track task only: planned payload at each look-ahead step - payload (3L),
    planned UAVs - UAVs (3n), planned UAV velocities (3n), in the residual thrust modes the
    plan's thrusts now / (m_i g) (3n), and with ``observe_integral`` the integral term on the
    payload error / (m_p g) (3).

Per agent i (PettingZoo): own position - payload (3), own velocity (3), payload - goal (3),
payload velocity (3), own tension / (m_p g) (1), each teammate's position - own (3) and
velocity (3) in the order i+1, i+2, ... (cyclic), nearest obstacles to the UAV (4K), elapsed
fraction (1); track task: own planned position - own (3), own planned velocity (3), planned
payload look-ahead - payload (3L), in the residual thrust modes its planned thrust / (m_i g) (3), and
with ``observe_integral`` the integral term / (m_p g) (3).

Moving obstacles are observed where they are at each copy's time (``times``); the sizes do not
change.

Every entry is clipped to [-OBS_BOUND, OBS_BOUND] (:data:`OBS_BOUND` = 100, in the entry's own
unit: m, m/s, or a ratio); within the terminations' bounds (10 m from start and goal, 10 m/s)
nothing but a tension spike on the step that ends an episode comes near it.
"""

from __future__ import annotations

import numpy as np

from slung.infra._reduce import clip
from slung.model.geometry import Box, Cylinder
from slung.sim.geometry_checks import cylinder_table, moving_columns, shift_back

OBS_BOUND = 100.0  # every observation entry lies in [-OBS_BOUND, OBS_BOUND]
SLOT_FADE = 0.5  # m: a sticky slot fades out over this much before its obstacle leaves the set


def closest_points(points: np.ndarray, obstacles, times=None) -> np.ndarray:
    """Vectors (..., k, 3) from points (..., 3) to the closest surface point of each obstacle
    (zero inside one). Vertical cylinders are handled together (one array operation).
    ``times`` (s, broadcastable to ``points.shape[:-1]``): the obstacles where they are then."""
    points = np.asarray(points)
    moving = moving_columns(obstacles, times)
    if moving:  # a vector is unchanged by moving both ends: the point shifted back instead
        out = np.zeros((*points.shape[:-1], len(obstacles), 3), dtype=points.dtype)
        static = [j for j in range(len(obstacles)) if j not in moving]
        if static:
            out[..., static, :] = closest_points(points, [obstacles[j] for j in static])
        times = np.broadcast_to(times, points.shape[:-1])
        for j in moving:
            out[..., j, :] = closest_points(points - shift_back(obstacles[j], times, points.dtype), [obstacles[j]])[..., 0, :]
        return out
    out = np.zeros((*points.shape[:-1], len(obstacles), 3), dtype=points.dtype)
    cyl = [j for j, o in enumerate(obstacles) if isinstance(o, Cylinder)]
    if cyl:
        table = cylinder_table(tuple(obstacles[j] for j in cyl), points.dtype)  # (5, kc): cx, cy, r, base, top
        d = points[..., None, :2] - table[:2].T  # (..., kc, 2)
        r = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
        shrink = np.minimum(1.0, table[2] / np.maximum(r, 1e-12)) - 1.0  # move onto the wall
        vec = np.empty((*points.shape[:-1], len(cyl), 3), dtype=points.dtype)
        vec[..., :2] = d * shrink[..., None]
        vec[..., 2] = clip(points[..., None, 2], table[3], table[4]) - points[..., None, 2]
        out[..., cyl, :] = vec
    for j, obs in enumerate(obstacles):
        if isinstance(obs, Box):
            c, h = np.asarray(obs.center), np.asarray(obs.half_size)
            out[..., j, :] = np.clip(points, c - h, c + h) - points
        elif not isinstance(obs, Cylinder):  # pragma: no cover - validation admits only the two kinds
            raise TypeError(f"unknown obstacle {obs!r}")
    return out


def nearest_obstacles(points: np.ndarray, obstacles, count: int, times=None) -> np.ndarray:
    """The ``count`` nearest obstacles of each point (..., 3) as (..., 4 count): vector to the
    closest surface point and a present flag, nearest first, zero-padded; ``times`` as for
    :func:`closest_points`."""
    out = np.zeros((*points.shape[:-1], count, 4), dtype=np.float32)
    if count and obstacles:
        vec = closest_points(points, obstacles, times)
        m = min(count, len(obstacles))
        if len(obstacles) > 1:
            order = np.argsort(np.einsum("...i,...i->...", vec, vec), axis=-1)[..., :m]
            # a flat np.take: take_along_axis builds broadcast index arrays, ~10x slower here
            k = len(obstacles)
            rows = np.arange(order.size // m).reshape(order.shape[:-1] + (1,)) * k
            vec = np.take(vec.reshape(-1, 3), (order + rows).ravel(), axis=0).reshape(*order.shape, 3)
        out[..., :m, :3] = vec
        out[..., :m, 3] = 1.0
    return out.reshape(*points.shape[:-1], 4 * count)


class ObstacleSlots:
    """Which obstacle each of ``count`` observation slots shows, for P points (B or B n).

    "nearest": the nearest obstacles, nearest first, recomputed every call, present flag 1.
    "sticky": the set is the same (the ``count`` nearest), but an obstacle keeps the slot it
    was given while it stays in the set; a new one takes a free slot (nearest first). The flag
    is a weight, ``min(1, (d_out - d) / SLOT_FADE)`` with d the obstacle's distance and d_out
    that of the nearest obstacle outside the set (1 if none is), and the vector is scaled by
    it: an obstacle fades out as it comes to leave the set and a newcomer fades in, so every
    slot's values are continuous in the point's position (two obstacles swapping places in
    distance change nothing; a slot changes obstacle while its weight is 0).

    Args:
        points: P.
        obstacles: the scenario's obstacles.
        count: slots per point (K).
        mode: "sticky" | "nearest".
    """

    def __init__(self, points: int, obstacles, count: int, mode: str = "sticky") -> None:
        self.obstacles, self.count, self.mode = tuple(obstacles), count, mode
        self.slot = np.full((points, count), -1, dtype=np.int64)  # obstacle index, -1 = free

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Free every slot of points ``rows`` (all if None)."""
        if rows is None:
            self.slot[:] = -1
        else:
            self.slot[rows] = -1

    def __call__(self, points: np.ndarray, times=None) -> np.ndarray:
        """Slot values (P, 4K) float32 for points (P, 3) at ``times`` (P,) s (None: every
        obstacle at t = 0): vector to the obstacle's closest surface point (3) and a present
        flag; updates the sticky assignment."""
        P, K = len(points), self.count
        out = np.zeros((P, K, 4), dtype=np.float32)
        if not K or not self.obstacles:
            return out.reshape(P, 4 * K)
        if self.mode == "nearest":
            return nearest_obstacles(points, self.obstacles, K, times)
        vec = closest_points(points, self.obstacles, times)  # (P, k, 3)
        k = len(self.obstacles)
        dist = np.einsum("pki,pki->pk", vec, vec)
        m = min(K, k)
        order = np.argsort(dist, axis=-1, kind="stable")[:, :m]  # the set, nearest first
        rows = np.arange(P)[:, None]
        member = np.zeros((P, k), dtype=bool)
        member[rows, order] = True
        slot = self.slot
        held = slot >= 0
        keep = held & member[rows, np.maximum(slot, 0)]
        slot[~keep] = -1
        taken = np.zeros((P, k), dtype=bool)
        kept_rows, kept_cols = np.nonzero(keep)
        taken[kept_rows, slot[kept_rows, kept_cols]] = True
        new = member & ~taken  # as many per row as free slots can take
        if new.any():
            rank = np.where(new, dist, np.inf)
            incoming = np.argsort(rank, axis=-1, kind="stable")[:, :K]  # (P, min(K, k))
            count_new = new.sum(axis=-1)
            free = np.argsort(slot >= 0, axis=-1, kind="stable")  # free slots first, in order
            j = np.arange(incoming.shape[1])[None]
            fill = j < count_new[:, None]
            r = np.broadcast_to(rows, fill.shape)[fill]
            slot[r, free[:, :incoming.shape[1]][fill]] = incoming[fill]
        present = slot >= 0
        picked = vec[rows, np.maximum(slot, 0)]  # (P, K, 3)
        if m < k:  # the nearest obstacle outside the set bounds each slot's weight
            outside = np.sqrt(np.min(np.where(member, np.inf, dist), axis=-1))  # (P,)
            near = np.sqrt(dist[rows, np.maximum(slot, 0)])  # (P, K)
            weight = np.clip((outside[:, None] - near) / SLOT_FADE, 0.0, 1.0) * present
        else:
            weight = present.astype(np.float32)
        out[..., :3] = picked * weight[..., None]
        out[..., 3] = weight
        return out.reshape(P, 4 * K)


def centralised(snap, goal: np.ndarray, weight: float, obstacles, count: int, elapsed: np.ndarray,
                track: dict | None, slots: ObstacleSlots | None = None, times: np.ndarray | None = None) -> np.ndarray:
    """Centralised observations (B, dim) float32 (layout in the module docstring).

    ``track`` holds the reference pieces: ``payload_ahead`` (B, L, 3), ``uav_pos`` and
    ``uav_vel`` (B, n, 3), optionally ``uav_thrust`` (B, n, 3). ``slots`` (B points) assigns
    the obstacle slots (nearest first if None). ``times`` (B,) s places moving obstacles."""
    B, n = snap.uav.shape[:2]
    L = 0 if track is None else track["payload_ahead"].shape[1]
    thrust = track is not None and "uav_thrust" in track
    integral = track is not None and "payload_integral" in track
    out = np.empty((B, centralised_size(n, count, L, track is not None, thrust, integral)), dtype=np.float32)
    rel = snap.uav - snap.payload[:, None]
    k = 6 + 6 * n
    out[:, 0:3], out[:, 3:6] = snap.payload - goal, snap.payload_vel  # one pass each, into float32
    out[:, 6:6 + 3 * n], out[:, 6 + 3 * n:k] = rel.reshape(B, -1), snap.uav_vel.reshape(B, -1)
    out[:, k:k + n] = snap.tension / weight
    k += n
    payload32 = snap.payload.astype(np.float32)
    out[:, k:k + 4 * count] = (nearest_obstacles(payload32, obstacles, count, times) if slots is None
                               else slots(payload32, times))
    k += 4 * count
    out[:, k] = elapsed
    k += 1
    if track is not None:
        out[:, k:k + 3 * L] = (track["payload_ahead"] - snap.payload[:, None]).reshape(B, -1)
        k += 3 * L
        out[:, k:k + 3 * n] = (track["uav_pos"] - snap.uav).reshape(B, -1)
        out[:, k + 3 * n:k + 6 * n] = track["uav_vel"].reshape(B, -1)
        k += 6 * n
        if thrust:
            out[:, k:k + 3 * n] = track["uav_thrust"].reshape(B, -1)
            k += 3 * n
        if integral:
            out[:, k:k + 3] = track["payload_integral"]
    return bounded(out)


def per_agent(snap, goal: np.ndarray, weight: float, obstacles, count: int, elapsed: np.ndarray,
              track: dict | None, slots: ObstacleSlots | None = None, times: np.ndarray | None = None) -> np.ndarray:
    """Per-agent observations (B, n, dim) float32 (layout in the module docstring); ``slots``
    (B n points, row b n + i for UAV i of copy b) assigns the obstacle slots; ``times`` (B,) s
    places moving obstacles."""
    B, n = snap.uav.shape[:2]
    uav32 = snap.uav.astype(np.float32)
    if slots is None:
        near = nearest_obstacles(uav32, obstacles, count, None if times is None else np.asarray(times)[:, None])
    else:
        near = slots(uav32.reshape(B * n, 3), None if times is None else np.repeat(times, n)).reshape(B, n, -1)
    rows = []
    for i in range(n):
        others = [(i + j) % n for j in range(1, n)]
        parts = [snap.uav[:, i] - snap.payload, snap.uav_vel[:, i], snap.payload - goal, snap.payload_vel,
                 snap.tension[:, i:i + 1] / weight,
                 (snap.uav[:, others] - snap.uav[:, i:i + 1]).reshape(B, -1), snap.uav_vel[:, others].reshape(B, -1),
                 near[:, i], elapsed[:, None]]
        if track is not None:
            parts += [track["uav_pos"][:, i] - snap.uav[:, i], track["uav_vel"][:, i],
                      (track["payload_ahead"] - snap.payload[:, None]).reshape(B, -1)]
            if "uav_thrust" in track:
                parts.append(track["uav_thrust"][:, i])
            if "payload_integral" in track:
                parts.append(track["payload_integral"])
        rows.append(np.concatenate(parts, axis=-1))
    return bounded(np.stack(rows, axis=1).astype(np.float32))


def bounded(obs: np.ndarray) -> np.ndarray:
    """``obs`` with NaN as 0 and every entry clipped to [-OBS_BOUND, OBS_BOUND] (in place)."""
    if not np.all(np.isfinite(obs)):
        np.nan_to_num(obs, copy=False, nan=0.0)
    return np.clip(obs, -OBS_BOUND, OBS_BOUND, out=obs)


def centralised_size(n: int, count: int, lookahead: int, track: bool, thrust: bool = False,
                     integral: bool = False) -> int:
    """Length of a centralised observation (``thrust``: with the plan's thrusts; ``integral``:
    with the integral term)."""
    extra = 3 * lookahead + 6 * n + (3 * n if thrust else 0) + (3 if integral else 0)
    return 6 + 6 * n + n + 4 * count + 1 + (extra if track else 0)


def agent_size(n: int, count: int, lookahead: int, track: bool, thrust: bool = False, integral: bool = False) -> int:
    """Length of one agent's observation (``thrust``: with its planned thrust; ``integral``:
    with the integral term)."""
    return 13 + 6 * (n - 1) + 4 * count + 1 + ((6 + 3 * lookahead + (3 if thrust else 0) + (3 if integral else 0))
                                               if track else 0)
