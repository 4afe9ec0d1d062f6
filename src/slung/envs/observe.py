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

import functools
import itertools
import math

import numpy as np

from slung.infra._reduce import clip
from slung.model.geometry import Box, Cylinder
from slung.sim.geometry_checks import cylinder_table

OBS_BOUND = 100.0  # every observation entry lies in [-OBS_BOUND, OBS_BOUND]
SLOT_FADE = 0.5  # m: a sticky slot fades out over this much before its obstacle leaves the set


class SurfaceVectors:
    """Vectors from points to the closest surface point of each obstacle of a fixed set, its
    tables (cylinders' axes and radii, boxes' corners, velocities) made once: the per-step
    form of :func:`closest_points`.

    Args:
        obstacles: the scenario's obstacles (k).
    """

    def __init__(self, obstacles) -> None:
        self.obstacles = tuple(obstacles)
        self.cylinders = [j for j, o in enumerate(self.obstacles) if isinstance(o, Cylinder)]
        self.boxes = [j for j, o in enumerate(self.obstacles) if isinstance(o, Box)]
        if len(self.cylinders) + len(self.boxes) != len(self.obstacles):  # pragma: no cover - validation admits only the two kinds
            raise TypeError(f"unknown obstacle in {self.obstacles!r}")
        self.moving = any(o.moving for o in self.obstacles)
        self._velocity = np.array([o.velocity for o in self.obstacles], dtype=float).reshape(-1, 3)
        corners = [(np.subtract(o.center, o.half_size), np.add(o.center, o.half_size))
                   for o in (self.obstacles[j] for j in self.boxes)]
        self._box_lo = np.array([c[0] for c in corners], dtype=float).reshape(-1, 3)
        self._box_hi = np.array([c[1] for c in corners], dtype=float).reshape(-1, 3)
        self._cyl = tuple(self.obstacles[j] for j in self.cylinders)
        self._tables: dict[np.dtype, tuple] = {}
        self._rows = [_python_row(o) for o in self.obstacles]  # for :meth:`each`

    def _table(self, dtype) -> tuple:
        """(cylinders' table (5, kc) as in :func:`cylinder_table`, box lo (kb, 3), box hi, velocities (k, 3)) in ``dtype``."""
        table = self._tables.get(dtype)  # keyed by the dtype itself: hashing it costs less than its name
        if table is None:
            table = (cylinder_table(self._cyl, dtype) if self._cyl else None, self._box_lo.astype(dtype),
                     self._box_hi.astype(dtype), self._velocity.astype(dtype))
            self._tables[dtype] = table
        return table

    def __call__(self, points: np.ndarray, times=None) -> np.ndarray:
        """Vectors (..., k, 3) from points (..., 3) to each obstacle's closest surface point (zero
        inside one); ``times`` (s, broadcastable to ``points.shape[:-1]``): the obstacles where they
        are then (None: at t = 0)."""
        points = np.asarray(points)
        cyl_table, lo, hi, velocity = self._table(points.dtype)
        if times is not None and self.moving:  # a vector is unchanged by moving both ends: the point shifted back
            t = np.asarray(times, dtype=points.dtype)[..., None, None]
            at = points[..., None, :] - t * velocity  # (..., k, 3)
        else:
            at = points[..., None, :]  # (..., 1, 3): the same point for every obstacle
        if not self.boxes:
            return self._cylinder_vectors(at, cyl_table)
        at = np.broadcast_to(at, np.broadcast_shapes(at.shape, (len(self.obstacles), 3)))
        out = np.zeros(at.shape, dtype=points.dtype)
        if self.cylinders:
            out[..., self.cylinders, :] = self._cylinder_vectors(at[..., self.cylinders, :], cyl_table)
        box_at = at[..., self.boxes, :]
        out[..., self.boxes, :] = clip(box_at, lo, hi) - box_at
        return out

    def each(self, points: np.ndarray, times=None) -> tuple[list[list[tuple[float, float, float]]], list[list[float]]]:
        """The vectors of :meth:`__call__` for a few points (P, 3) at ``times`` (P,) s, in Python
        numbers (float64): per point, per obstacle; and their squared lengths, alike. For a
        handful of points a loop over the obstacles costs less than the array operations (it is
        the sticky slots' per-step path); the values are the same to float32 rounding
        (``tests/test_env_learning.py``)."""
        moving = self.moving and times is not None
        stamps = np.broadcast_to(np.asarray(times, dtype=float), (len(points),)).tolist() if moving \
            else itertools.repeat(0.0)
        vectors, squares = [], []
        for (px, py, pz), t in zip(np.asarray(points).tolist(), stamps):  # (tolist gives Python floats)
            row, square = [], []
            for cylinder, numbers, (vx, vy, vz) in self._rows:
                x, y, z = (px - t * vx, py - t * vy, pz - t * vz) if moving else (px, py, pz)
                # conditional expressions, not min / max: the same values without a call each
                if cylinder:
                    cx, cy, r, base, top = numbers
                    dx, dy = x - cx, y - cy
                    h = math.hypot(dx, dy)
                    shrink = r / h - 1.0 if h > r else 0.0  # onto the wall
                    ux, uy, uz = dx * shrink, dy * shrink, base - z if z < base else top - z if z > top else 0.0
                else:
                    lx, ly, lz, hx, hy, hz = numbers
                    ux = lx - x if x < lx else hx - x if x > hx else 0.0
                    uy = ly - y if y < ly else hy - y if y > hy else 0.0
                    uz = lz - z if z < lz else hz - z if z > hz else 0.0
                row.append((ux, uy, uz))
                square.append(ux * ux + uy * uy + uz * uz)
            vectors.append(row)
            squares.append(square)
        return vectors, squares

    @staticmethod
    def _cylinder_vectors(at: np.ndarray, table: np.ndarray) -> np.ndarray:
        """Vectors (..., kc, 3) to each cylinder's wall or caps from points ``at`` (..., kc or 1, 3)."""
        d = at[..., :2] - table[:2].T  # (..., kc, 2)
        shrink = np.minimum(1.0, table[2] / np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-12)) - 1.0  # onto the wall
        vec = np.empty((*d.shape[:-1], 3), dtype=d.dtype)
        vec[..., :2] = d * shrink[..., None]
        vec[..., 2] = clip(at[..., 2], table[3], table[4]) - at[..., 2]
        return vec


def _python_row(obstacle) -> tuple[bool, tuple[float, ...], tuple[float, ...]]:
    """(is a cylinder, its numbers: axis x, y, radius, base, top or a box's lo and hi corners,
    its velocity) in Python floats."""
    if isinstance(obstacle, Cylinder):
        numbers = (obstacle.center[0], obstacle.center[1], obstacle.radius, obstacle.base,
                   obstacle.base + obstacle.height)
    else:
        numbers = (*np.subtract(obstacle.center, obstacle.half_size), *np.add(obstacle.center, obstacle.half_size))
    return isinstance(obstacle, Cylinder), tuple(map(float, numbers)), tuple(map(float, obstacle.velocity))


@functools.lru_cache(maxsize=64)  # bounded: callers may pass ever new (moved) obstacle sets
def _surface_vectors(obstacles: tuple) -> SurfaceVectors:
    return SurfaceVectors(obstacles)


def closest_points(points: np.ndarray, obstacles, times=None) -> np.ndarray:
    """Vectors (..., k, 3) from points (..., 3) to the closest surface point of each obstacle
    (zero inside one); ``times`` (s, broadcastable to ``points.shape[:-1]``): the obstacles where
    they are then. A :class:`SurfaceVectors` per obstacle set, cached."""
    return _surface_vectors(tuple(obstacles))(points, times)


def nearest_obstacles(points: np.ndarray, obstacles, count: int, times=None) -> np.ndarray:
    """The ``count`` nearest obstacles of each point (..., 3) as (..., 4 count): vector to the
    closest surface point and a present flag, nearest first, zero-padded; ``times`` as for
    :func:`closest_points`."""
    if not count or not obstacles:
        return np.zeros((*points.shape[:-1], 4 * count), dtype=np.float32)
    return _nearest_of(closest_points(points, obstacles, times), count)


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
        self.surfaces = SurfaceVectors(self.obstacles)
        self._slot = np.full((points, count), -1, dtype=np.int64)  # obstacle index, -1 = free
        self._slot_lists: list[list[int]] | None = None  # the few-point path's copy, when newer than _slot

    @property
    def slot(self) -> np.ndarray:
        """(P, K) the obstacle index each slot shows, -1 where it is free (an array taken before
        a few-point call is not updated by it: ask for it again)."""
        if self._slot_lists is not None:  # the few-point path kept it in Python lists: write them back once
            self._slot[:] = self._slot_lists
            self._slot_lists = None
        return self._slot

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Free every slot of points ``rows`` (all if None)."""
        slot = self.slot
        if rows is None:
            slot[:] = -1
        else:
            slot[rows] = -1

    def __call__(self, points: np.ndarray, times=None) -> np.ndarray:
        """Slot values (P, 4K) float32 for points (P, 3) at ``times`` (P,) s (None: every
        obstacle at t = 0): vector to the obstacle's closest surface point (3) and a present
        flag; updates the sticky assignment."""
        P, K = len(points), self.count
        if not K or not self.obstacles:
            return np.zeros((P, 4 * K), dtype=np.float32)
        if self.mode == "sticky" and P <= _FEW_POINTS:
            return self._sticky_each(*self.surfaces.each(points, times))
        vec = self.surfaces(points, times)  # (P, k, 3)
        if self.mode == "nearest":
            return _nearest_of(vec, K)
        dist = np.einsum("pki,pki->pk", vec, vec)
        order = np.argsort(dist, axis=-1, kind="stable")[:, :min(K, len(self.obstacles))]  # the set, nearest first
        self._assign_batched(order, dist)
        return self._values(vec, dist, order)

    def _sticky_each(self, vec: list[list[tuple[float, float, float]]], squares: list[list[float]]) -> np.ndarray:
        """The sticky slot values (P, 4K) point by point from the vectors and squared distances of
        :meth:`SurfaceVectors.each`, in Python numbers: for a few points a loop over short lists
        costs less than the array operations of :meth:`_assign_batched` and :meth:`_values`, and
        gives the same assignment and values (to float32 rounding)."""
        K, k = self.count, len(self.obstacles)
        m = min(K, k)
        values: list[float] = []
        slots = self._slot_lists if self._slot_lists is not None else self._slot.tolist()
        sqrt = math.sqrt
        for row, dist, slot in zip(vec, squares, slots):
            order = sorted(range(k), key=dist.__getitem__)  # stable, as the batched argsort
            members = order[:m]
            if sorted(slot) != sorted(members):  # the set changed or a slot is free (most steps: neither)
                kept = [o if o in members else -1 for o in slot]
                incoming = iter([o for o in members if o not in kept])  # nearest first
                slot[:] = [o if o >= 0 else next(incoming, -1) for o in kept]  # free slots in order
            outside = sqrt(dist[order[m]]) if m < k else None  # None: every obstacle is in the set
            for o in slot:
                if o < 0:
                    values += (0.0, 0.0, 0.0, 0.0)
                    continue
                w = 1.0 if outside is None else (outside - sqrt(dist[o])) / SLOT_FADE
                w = 1.0 if w > 1.0 else w if w > 0.0 else 0.0
                x, y, z = row[o]
                values += (x * w, y * w, z * w, w)
        self._slot_lists = slots  # kept as lists until the array is asked for (the next few-point call reads them)
        return np.array(values, dtype=np.float32).reshape(len(vec), 4 * K)

    def _assign_batched(self, order: np.ndarray, dist: np.ndarray) -> None:
        """The sticky assignment of every point in array operations."""
        P, k = dist.shape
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
            incoming = np.argsort(rank, axis=-1, kind="stable")[:, :self.count]  # (P, min(K, k))
            count_new = new.sum(axis=-1)
            free = np.argsort(slot >= 0, axis=-1, kind="stable")  # free slots first, in order
            j = np.arange(incoming.shape[1])[None]
            fill = j < count_new[:, None]
            r = np.broadcast_to(rows, fill.shape)[fill]
            slot[r, free[:, :incoming.shape[1]][fill]] = incoming[fill]

    def _values(self, vec: np.ndarray, dist: np.ndarray, order: np.ndarray) -> np.ndarray:
        """Slot values (P, 4K) of the current assignment: weighted vectors and weights."""
        P, k = dist.shape
        K, m = self.count, order.shape[1]
        present = self.slot >= 0
        flat = (np.maximum(self.slot, 0) + k * np.arange(P)[:, None]).ravel()  # each slot's (point, obstacle)
        if m < k:  # the nearest obstacle outside the set bounds each slot's weight
            outside = np.sqrt(np.sort(dist, axis=-1)[:, m])  # (P,): the set is the nearest m
            near = np.sqrt(dist.take(flat)).reshape(P, K)
            weight = clip((outside[:, None] - near) / SLOT_FADE, 0.0, 1.0) * present
        else:
            weight = present
        out = np.empty((P, K, 4), dtype=np.float32)
        out[..., :3] = vec.reshape(-1, 3).take(flat, axis=0).reshape(P, K, 3) * weight[..., None]
        out[..., 3] = weight
        return out.reshape(P, 4 * K)


#: up to this many points the sticky slots are computed point by point (see ObstacleSlots._sticky_each)
_FEW_POINTS = 8


def _nearest_of(vec: np.ndarray, count: int) -> np.ndarray:
    """The ``count`` nearest of the obstacle vectors ``vec`` (..., k, 3) as (..., 4 count):
    vector and a present flag, nearest first, zero-padded."""
    k = vec.shape[-2]
    out = np.zeros((*vec.shape[:-2], count, 4), dtype=np.float32)
    m = min(count, k)
    if k > 1:
        order = np.argsort(np.einsum("...i,...i->...", vec, vec), axis=-1)[..., :m]
        # a flat np.take: take_along_axis builds broadcast index arrays, ~10x slower here
        rows = np.arange(order.size // m).reshape(order.shape[:-1] + (1,)) * k
        vec = np.take(vec.reshape(-1, 3), (order + rows).ravel(), axis=0).reshape(*order.shape, 3)
    out[..., :m, :3] = vec
    out[..., :m, 3] = 1.0
    return out.reshape(*vec.shape[:-2], 4 * count)


def centralised(snap, goal: np.ndarray, weight: float, obstacles, count: int, elapsed: np.ndarray,
                track: dict | None, slots: ObstacleSlots | None = None, times: np.ndarray | None = None,
                dtype=np.float32) -> np.ndarray:
    """Centralised observations (B, dim) in ``dtype`` (layout in the module docstring).

    ``track`` holds the reference pieces: ``payload_ahead`` (B, L, 3), ``uav_pos`` and
    ``uav_vel`` (B, n, 3), optionally ``uav_thrust`` (B, n, 3). ``slots`` (B points) assigns
    the obstacle slots (nearest first if None). ``times`` (B,) s places moving obstacles."""
    B, n = snap.uav.shape[:2]
    L = 0 if track is None else track["payload_ahead"].shape[1]
    thrust = track is not None and "uav_thrust" in track
    integral = track is not None and "payload_integral" in track
    out = np.empty((B, centralised_size(n, count, L, track is not None, thrust, integral)), dtype=dtype)
    rel = snap.uav - snap.payload[:, None]
    k = centralised_slots_at(n)
    out[:, 0:3], out[:, 3:6] = snap.payload - goal, snap.payload_vel  # one pass each, into float32
    out[:, 6:6 + 3 * n], out[:, 6 + 3 * n:6 + 6 * n] = rel.reshape(B, -1), snap.uav_vel.reshape(B, -1)
    out[:, 6 + 6 * n:k] = snap.tension / weight
    out[:, k:k + 4 * count] = payload_slot_values(snap, obstacles, count, slots, times)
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
              track: dict | None, slots: ObstacleSlots | None = None, times: np.ndarray | None = None,
              dtype=np.float32) -> np.ndarray:
    """Per-agent observations (B, n, dim) in ``dtype`` (layout in the module docstring); ``slots``
    (B n points, row b n + i for UAV i of copy b) assigns the obstacle slots; ``times`` (B,) s
    places moving obstacles."""
    B, n = snap.uav.shape[:2]
    L = 0 if track is None else track["payload_ahead"].shape[1]
    thrust = track is not None and "uav_thrust" in track
    integral = track is not None and "payload_integral" in track
    out = np.empty((B, n, agent_size(n, count, L, track is not None, thrust, integral)), dtype=dtype)
    others = _teammates(n)  # (n, n-1): i+1, i+2, ... cyclic
    m = 3 * (n - 1)
    out[..., 0:3], out[..., 3:6] = snap.uav - snap.payload[:, None], snap.uav_vel
    out[..., 6:9], out[..., 9:12] = (snap.payload - goal)[:, None], snap.payload_vel[:, None]
    out[..., 12] = snap.tension / weight
    out[..., 13:13 + m] = (snap.uav[:, others] - snap.uav[:, :, None]).reshape(B, n, m)
    out[..., 13 + m:13 + 2 * m] = snap.uav_vel[:, others].reshape(B, n, m)
    k = agent_slots_at(n)
    out[..., k:k + 4 * count] = uav_slot_values(snap, obstacles, count, slots, times)
    k += 4 * count
    out[..., k] = elapsed[:, None]
    k += 1
    if track is not None:
        out[..., k:k + 3], out[..., k + 3:k + 6] = track["uav_pos"] - snap.uav, track["uav_vel"]
        k += 6
        out[..., k:k + 3 * L] = (track["payload_ahead"] - snap.payload[:, None]).reshape(B, 1, 3 * L)
        k += 3 * L
        if thrust:
            out[..., k:k + 3] = track["uav_thrust"]
            k += 3
        if integral:
            out[..., k:k + 3] = track["payload_integral"][:, None]
    return bounded(out)


def payload_slot_values(snap, obstacles, count: int, slots: ObstacleSlots | None = None,
                        times: np.ndarray | None = None) -> np.ndarray:
    """The payload's obstacle slots (B, 4 count) float32 of a centralised observation (``slots``:
    B points, sticky; None: nearest first); ``times`` (B,) s places moving obstacles."""
    payload32 = snap.payload.astype(np.float32)
    return nearest_obstacles(payload32, obstacles, count, times) if slots is None else slots(payload32, times)


def uav_slot_values(snap, obstacles, count: int, slots: ObstacleSlots | None = None,
                    times: np.ndarray | None = None) -> np.ndarray:
    """Each UAV's obstacle slots (B, n, 4 count) float32 of the per-agent observations
    (``slots``: B n points, row b n + i for UAV i of copy b; None: nearest first)."""
    B, n = snap.uav.shape[:2]
    uav32 = snap.uav.astype(np.float32)
    if slots is None:
        return nearest_obstacles(uav32, obstacles, count, None if times is None else np.asarray(times)[:, None])
    return slots(uav32.reshape(B * n, 3), None if times is None else np.repeat(times, n)).reshape(B, n, -1)


def track_row_size(n: int, lookahead: int, thrust: bool) -> int:
    """The length of the plan's row of a step (:func:`track_pieces`)."""
    return 3 * lookahead + 6 * n + (3 * n if thrust else 0)


def track_pieces(rows: np.ndarray, n: int, lookahead: int, thrust: bool) -> dict:
    """The plan's part of the observations from its rows (B, W) of the steps: the planned payload
    at each look-ahead (3L), the UAVs' planned positions (3n) and velocities (3n) and, with
    ``thrust``, the plan's thrusts / (m_i g) (3n); as the arrays ``track`` of :func:`centralised`."""
    B, a = len(rows), 3 * lookahead
    b = a + 3 * n
    pieces = {"payload_ahead": rows[:, :a].reshape(B, lookahead, 3), "uav_pos": rows[:, a:b].reshape(B, n, 3),
              "uav_vel": rows[:, b:b + 3 * n].reshape(B, n, 3)}
    if thrust:
        pieces["uav_thrust"] = rows[:, b + 3 * n:].reshape(B, n, 3)
    return pieces


def centralised_slots_at(n: int) -> int:
    """Where a centralised observation's obstacle slots begin (after the state and the tensions)."""
    return 6 + 7 * n


def agent_slots_at(n: int) -> int:
    """Where an agent's obstacle slots begin (after its own, the payload's and its teammates' states)."""
    return 13 + 6 * (n - 1)


def _teammates(n: int) -> np.ndarray:
    """(n, n-1) each UAV's teammates in the order i+1, i+2, ... (cyclic)."""
    return (np.arange(n)[:, None] + np.arange(1, n)[None]) % n


def bounded(obs: np.ndarray, nan_free: bool = False) -> np.ndarray:
    """``obs`` with NaN as 0 and every entry clipped to [-OBS_BOUND, OBS_BOUND] (in place);
    ``nan_free``: the caller knows there is no NaN (the pass for one is skipped)."""
    if not nan_free and not np.isfinite(obs).all():
        np.nan_to_num(obs, copy=False, nan=0.0)
    np.maximum(obs, -OBS_BOUND, out=obs)  # two ufuncs: np.clip's dtype checks cost more on small arrays
    return np.minimum(obs, OBS_BOUND, out=obs)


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
