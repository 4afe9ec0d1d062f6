"""The safety guard's check: how far the cable bodies of a reference stay from the obstacles
where an estimate puts them, measured as the planner and :func:`slung.verify` measure it.

:class:`ObstacleTrack` holds where the obstacles are and how fast they are believed to move.
:class:`BodyCheck` measures the cable cuboids (the bodies the planner keeps clear, paper eq.
(18)-(19)) against the obstacles' true shapes there, in two phases:

* a vectorised lower bound for every (sample, cable, obstacle): the distance of the cuboid's
  axis segment (``-e .. l + e`` along the cable) from the solid, less the half diagonal
  ``w sqrt(2)`` of its cross-section (every point of the cuboid lies that close to its axis).
  Cylinders are exact to 1e-4 m (:func:`slung.sim.geometry_checks.segment_cylinder_distance`);
  boxes are sampled, less half the sample spacing;
* the exact signed distance (MuJoCo's ``mj_geomDistance``,
  :meth:`slung.model.geometry.DistanceEngine.pair_distances`) for the pairs whose bound comes
  within ``exact_within`` m (:data:`EXACT_WITHIN`, or :data:`EXACT_ABOVE` m above the clearance
  the caller compares with, whichever is larger). Clearances below ``exact_within`` are
  therefore exact, the others are lower bounds, never above the truth.
"""

from __future__ import annotations

import math

import numpy as np

from slung.control.reference import Reference
from slung.model.geometry import Cylinder, DistanceEngine, reference_point
from slung.model.system import cable_directions
from slung.sim.geometry_checks import (
    cylinder_table,
    point_obstacle_distance,
    segment_cylinder_distance,
)

FAR = 10.0  # m: the clearance reported without obstacles
EXACT_WITHIN = 0.3  # m: pairs whose lower bound is below this are measured exactly
EXACT_ABOVE = 0.1  # m: and those within this of the threshold a caller compares clearances with
BOX_SAMPLES = 16  # points per cable axis for a box's lower bound
RIM_REFINE = 12  # golden-section steps: a cylinder's segment distance exact to ~1e-4 m


class ObstacleTrack:
    """Where the obstacles are (their reference points, :func:`slung.model.geometry.reference_point`)
    and how fast they move: ``known`` velocities, or estimated from two measurements at least
    ``spacing`` s apart (the first plan's belief until then)."""

    def __init__(self, obstacles, prior_velocities: np.ndarray, known: bool, spacing: float = 0.1) -> None:
        self.shapes = tuple(obstacles)
        self.known, self.spacing = bool(known), float(spacing)
        self._prior = np.asarray(prior_velocities, float).reshape(len(self.shapes), 3)
        self.origins = np.array([reference_point(o) for o in self.shapes]).reshape(len(self.shapes), 3)
        self.reset()

    def reset(self) -> None:
        self.t = 0.0
        self.centres = self.origins.copy()
        self.velocities = self._prior.copy()
        self._previous: tuple[float, np.ndarray] | None = None

    def observe(self, t: float, obstacles) -> None:
        """The obstacles as measured at ``t`` (s): None keeps them moving as estimated."""
        if obstacles is None:
            return
        centres = np.array([reference_point(o) for o in obstacles]).reshape(len(self.shapes), 3)
        if self.known:
            self.velocities = np.array([o.velocity for o in obstacles], float).reshape(-1, 3)
        elif self._previous is not None and t - self._previous[0] >= self.spacing - 1e-9:
            self.velocities = (centres - self._previous[1]) / (t - self._previous[0])
        if self._previous is None or t - self._previous[0] >= self.spacing - 1e-9:
            self._previous = (t, centres)
        self.t, self.centres = float(t), centres

    def at(self, times: np.ndarray) -> np.ndarray:
        """Reference points (T, m, 3) at episode ``times`` (T,) s, moved as estimated."""
        return self.centres[None] + (np.asarray(times, float) - self.t)[:, None, None] * self.velocities[None]

    def shifts(self, times: np.ndarray) -> np.ndarray:
        """Displacements (T, m, 3) in m of the obstacles at ``times`` (T,) s from the poses they
        were given at construction."""
        return self.at(times) - self.origins[None]


class BodyCheck:
    """Clearance of the n cable cuboids of ``system`` (``body``: their half width and end margin)
    from the obstacle shapes ``obstacles`` wherever an :class:`ObstacleTrack` of them puts them
    (the module docstring: exact below ``exact_within`` m, a lower bound above). ``threshold``
    (m): the clearance the caller compares the check's results with, which must be exact
    around it."""

    def __init__(self, system, body, obstacles, threshold: float = 0.0) -> None:
        self.system, self.shapes = system, tuple(obstacles)
        self.lengths = np.asarray(system.cable_length, float)
        self.half_width, self.end_margin = float(body.half_width), float(body.end_margin)
        self.exact_within = max(EXACT_WITHIN, float(threshold) + EXACT_ABOVE)
        self.cylinders = [k for k, o in enumerate(self.shapes) if isinstance(o, Cylinder)]
        self.boxes = [k for k, o in enumerate(self.shapes) if not isinstance(o, Cylinder)]
        self._engine: DistanceEngine | None = None

    @property
    def engine(self) -> DistanceEngine:
        """The exact phase's MuJoCo model (built on first use: a check far from every obstacle needs none)."""
        if self._engine is None:
            self._engine = DistanceEngine(self.lengths, self.half_width, self.end_margin, self.shapes)
        return self._engine

    def __call__(self, track: ObstacleTrack, times: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Least clearance (T,) in m over cables and obstacles, coordinates ``q`` (T, nq) at
        episode ``times`` (T,) s, every obstacle where ``track`` estimates it then."""
        times = np.asarray(times, float).reshape(-1)
        if not self.shapes:
            return np.full(len(times), FAR)
        return self.pairs(track, times, q).min(axis=(1, 2))

    def pairs(self, track: ObstacleTrack, times: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Clearances (T, n, m) in m of every cable cuboid from every obstacle (see :meth:`__call__`)."""
        times = np.asarray(times, float).reshape(-1)
        payload, alpha, beta = self.system.unpack_q(np.asarray(q, float).reshape(len(times), -1))
        eta = cable_directions(alpha, beta)  # (T, n, 3)
        shifts = track.shifts(times)  # (T, m, 3)
        bound = self.lower_bound(payload, eta, shifts)
        t, i, k = np.nonzero(bound < self.exact_within)
        if len(t):
            bound[t, i, k] = self.engine.pair_distances(payload[t], eta[t, i], i, k, shifts[t, k])
        return bound

    def lower_bound(self, payload: np.ndarray, eta: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        """(T, n, m) m: each cuboid's axis segment's distance from each displaced solid, less
        ``w sqrt(2)``; payload (T, 3), eta (T, n, 3), shifts (T, m, 3)."""
        T, n = eta.shape[:2]
        e = self.end_margin
        start = payload[:, None, :] - e * eta  # (T, n, 3)
        end = payload[:, None, :] + (self.lengths + e)[None, :, None] * eta
        out = np.empty((T, n, len(self.shapes)))
        if self.cylinders:
            out[..., self.cylinders] = self._cylinders(start, end, shifts[:, self.cylinders])
        if self.boxes:
            out[..., self.boxes] = self._boxes(start, end, shifts[:, self.boxes])
        return out - self.half_width * math.sqrt(2.0)

    def _cylinders(self, start: np.ndarray, end: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        """(T, n, kc) segment distances from the cylinders moved by ``shifts`` (T, kc, 3)."""
        T, n = start.shape[:2]
        cx, cy, r, base, top = cylinder_table(tuple(self.shapes[k] for k in self.cylinders))
        moved = np.stack([cx + shifts[..., 0], cy + shifts[..., 1], np.broadcast_to(r, shifts.shape[:2]),
                          base + shifts[..., 2], top + shifts[..., 2]])  # (5, T, kc)
        table = np.repeat(moved, n, axis=1)[:, :, None, :]  # (5, T n, 1, kc): one row per segment
        flat = segment_cylinder_distance(start.reshape(-1, 3), end.reshape(-1, 1, 3), table, RIM_REFINE)
        return flat.reshape(T, n, -1)

    def _boxes(self, start: np.ndarray, end: np.ndarray, shifts: np.ndarray) -> np.ndarray:
        """(T, n, kb) sampled segment distances from the boxes moved by ``shifts`` (T, kb, 3),
        less half the sample spacing (a distance is 1-Lipschitz along the segment)."""
        s = np.linspace(0.0, 1.0, BOX_SAMPLES)
        points = start[:, :, None, :] + s[None, None, :, None] * (end - start)[:, :, None, :]  # (T, n, S, 3)
        half_spacing = 0.5 * np.linalg.norm(end - start, axis=-1) / (BOX_SAMPLES - 1)  # (T, n)
        out = np.empty((*start.shape[:2], len(self.boxes)))
        for j, k in enumerate(self.boxes):
            moved = points - shifts[:, None, None, j, :]
            out[..., j] = point_obstacle_distance(moved, [self.shapes[k]])[..., 0].min(axis=-1) - half_spacing
        return out


def reference_clearance(check: BodyCheck, track: ObstacleTrack, reference: Reference, origin: float, t: float,
                        horizon: float, check_dt: float) -> float:
    """The least clearance (m) of ``reference`` (its clock started at episode time ``origin``)
    over episode times [t, t + horizon] every ``check_dt`` (the plan's end held after t_N)."""
    times = t + np.arange(0.0, horizon + 1e-9, check_dt)
    k = reference.index(np.round((times - origin) / reference.dt))
    return float(check(track, times, reference.states[k, : check.system.nq]).min())
