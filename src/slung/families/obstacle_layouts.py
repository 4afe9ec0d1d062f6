"""Obstacle layouts of the scenario families (:mod:`slung.families`), each drawn from one generator.

A layout places ``count`` obstacles between the start region (-y) and the goal region (+y):

* ``forest``: vertical cylinders standing on the floor, centres at least
  ``obstacle_spacing_min`` apart (the forest suites);
* ``boxes``: axis-aligned boxes standing on the floor, half widths from ``obstacle_radius``;
* ``mixed``: cylinders and boxes at random, radii / half widths from ``obstacle_radius``;
* ``wall``: a wall across the corridor (two boxes, ``wall_thickness`` thick, ``obstacle_height``
  tall, standing on the floor) at a y drawn from ``region_y``, with a gap of ``gap_width`` at an
  x drawn from ``region_x``, and ``count - 2`` forest cylinders beside it;
* ``overhang``: one box hanging over the corridor (its underside at ``overhang_base``, as wide
  as ``region_x``) and ``count - 1`` forest cylinders under and around it;
* ``crossing``: ``count - m`` forest cylinders and ``m`` (drawn from ``crossing_count``) moving
  cylinders that cross the straight start-goal line, within ``crossing_angle_deg`` of square
  to it, at ``crossing_speed`` m/s, at the fraction ``crossing_at`` of the way and at the time
  the team would be there: ``crossing_pace`` x that fraction of the straight-line time bound
  (:func:`slung.planner.guess.time_lower_bound`). Each keeps clear of the start and the goal
  configurations (exact distances, d_s plus a margin) for :data:`CROSSING_HORIZON` x that
  bound; the corridor must be long enough for that (a crossing draw that finds no such
  obstacle in :data:`_CROSSER_DRAWS` tries is a :class:`SlungError`).

* ``ambush``: the ``crossing`` layout with the standing cylinders kept at least ``lane_width``
  (m) from the straight start-goal line (a free lane, so that a plan that believes the crossers
  standing where they are at t = 0 flies straight down it, and meets them: the ambush suites,
  ``believed_speed = 0``).

Each layout is called as ``layout(family, rng, count, task)``, ``task`` the drawn scenario
without its obstacles (its start, goal, team and limits; only ``crossing`` reads it).

Every obstacle's base is the floor (``0``) unless the layout says otherwise, so that nothing
can be passed under through the ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from slung.errors import SlungError
from slung.model.geometry import Box, Cylinder, DistanceEngine, Obstacle
from slung.model.system import cable_directions
from slung.planner.guess import time_lower_bound

_MAX_DRAWS = 1000
CROSSING_HORIZON = 3.0  # x the straight-line time bound: how long a crosser keeps clear of start and goal
CROSSING_MARGIN = 0.1  # m beyond d_s that a crosser keeps from the start and goal configurations
_CROSSER_DRAWS = 200
_CLEAR_DT = 0.05  # s between the times a crosser is checked against start and goal


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _centre(family, rng: np.random.Generator, taken: list[tuple[float, float]]) -> tuple[float, float]:
    """A centre in the region at least ``obstacle_spacing_min`` from every one in ``taken``."""
    for _ in range(_MAX_DRAWS):
        c = (_uniform(rng, family.region_x), _uniform(rng, family.region_y))
        if all(math.dist(c, o) >= family.obstacle_spacing_min for o in taken):
            return c
    raise SlungError("family.obstacle_spacing_min leaves no room for the obstacles; lower it")


def _placed(family, rng: np.random.Generator, count: int, make: Callable[[tuple[float, float]], Obstacle],
            taken: list[tuple[float, float]] | None = None) -> tuple[Obstacle, ...]:
    """``count`` obstacles, each a centre drawn (spaced from the others and ``taken``) and then
    ``make(centre)`` drawing its size: the draw order of the forest suites, so that their
    scenarios stay the same."""
    taken = list(taken or [])
    out = []
    for _ in range(count):
        c = _centre(family, rng, taken)
        taken.append(c)
        out.append(make(c))
    return tuple(out)


def _trees(family, rng: np.random.Generator, count: int,
           taken: list[tuple[float, float]] | None = None) -> tuple[Obstacle, ...]:
    """``count`` cylinders standing on the floor."""
    return _placed(family, rng, count,
                   lambda c: Cylinder(c, _uniform(rng, family.obstacle_radius), family.obstacle_height), taken)


def _standing_box(family, c: tuple[float, float], half_x: float, half_y: float) -> Box:
    h = family.obstacle_height
    return Box((c[0], c[1], 0.5 * h), (half_x, half_y, 0.5 * h))


def forest(family, rng: np.random.Generator, count: int, _task=None) -> tuple[Obstacle, ...]:
    return _trees(family, rng, count)


def boxes(family, rng: np.random.Generator, count: int, _task=None) -> tuple[Obstacle, ...]:
    def box(c: tuple[float, float]) -> Obstacle:
        half_x = _uniform(rng, family.obstacle_radius)
        return _standing_box(family, c, half_x, _uniform(rng, family.obstacle_radius))

    return _placed(family, rng, count, box)


def mixed(family, rng: np.random.Generator, count: int, _task=None) -> tuple[Obstacle, ...]:
    def either(c: tuple[float, float]) -> Obstacle:
        size = _uniform(rng, family.obstacle_radius)
        if rng.uniform() < 0.5:
            return Cylinder(c, size, family.obstacle_height)
        return _standing_box(family, c, size, _uniform(rng, family.obstacle_radius))

    return _placed(family, rng, count, either)


def wall(family, rng: np.random.Generator, count: int, _task=None) -> tuple[Obstacle, ...]:
    if count < 2:
        raise SlungError("family.obstacle_count: a wall layout needs >= 2 obstacles (the wall's two halves)")
    y = _uniform(rng, family.region_y)
    gap = _uniform(rng, family.gap_width)
    x_gap = _uniform(rng, (family.region_x[0] / 2, family.region_x[1] / 2))
    half_t, h = 0.5 * family.wall_thickness, family.obstacle_height
    left_end, right_end = family.region_x[0] - 3.0, family.region_x[1] + 3.0  # beyond the region
    a, b = x_gap - 0.5 * gap, x_gap + 0.5 * gap
    halves = (Box((0.5 * (left_end + a), y, 0.5 * h), (0.5 * (a - left_end), half_t, 0.5 * h)),
              Box((0.5 * (b + right_end), y, 0.5 * h), (0.5 * (right_end - b), half_t, 0.5 * h)))
    # the rest stand clear of the wall and its gap, so the gap stays open
    line = [(float(x), y) for x in np.arange(left_end, right_end, 0.25)]
    return halves + _trees(family, rng, count - 2, taken=line)


def overhang(family, rng: np.random.Generator, count: int, _task=None) -> tuple[Obstacle, ...]:
    if count < 1:
        raise SlungError("family.obstacle_count: an overhang layout needs >= 1 obstacle (the overhang)")
    y = _uniform(rng, family.region_y)
    base = _uniform(rng, family.overhang_base)
    depth, x0, x1 = family.wall_thickness, family.region_x[0] - 1.0, family.region_x[1] + 1.0
    roof = Box((0.5 * (x0 + x1), y, base + 0.25), (0.5 * (x1 - x0), 0.5 * depth, 0.25))
    return (roof,) + _trees(family, rng, count - 1)


def crossing(family, rng: np.random.Generator, count: int, task) -> tuple[Obstacle, ...]:
    movers = int(rng.integers(family.crossing_count[0], family.crossing_count[1] + 1))
    if movers > count:
        raise SlungError(f"family.crossing_count: {movers} crossing obstacles but family.obstacle_count "
                         f"gives {count} obstacles in all")
    return _trees(family, rng, count - movers) + tuple(_crosser(family, rng, task) for _ in range(movers))


def ambush(family, rng: np.random.Generator, count: int, task) -> tuple[Obstacle, ...]:
    movers = int(rng.integers(family.crossing_count[0], family.crossing_count[1] + 1))
    if movers > count:
        raise SlungError(f"family.crossing_count: {movers} crossing obstacles but family.obstacle_count "
                         f"gives {count} obstacles in all")
    start, goal = np.asarray(task.start.payload[:2], float), np.asarray(task.goal.payload[:2], float)
    trees: list[Obstacle] = []
    for _ in range(count - movers):
        for _ in range(_MAX_DRAWS):
            tree = _trees(family, rng, 1, taken=[(t.center[0], t.center[1]) for t in trees])[0]
            if _line_distance(np.asarray(tree.center), start, goal) >= family.lane_width:
                trees.append(tree)
                break
        else:
            raise SlungError("family.lane_width leaves no room in the region for the standing cylinders; "
                             "widen region_x or narrow the lane")
    return tuple(trees) + tuple(_crosser(family, rng, task) for _ in range(movers))


def _line_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance (m) from ``point`` (2,) to the segment from ``a`` to ``b`` (2,)."""
    d = b - a
    s = float(np.clip(np.dot(point - a, d) / max(float(np.dot(d, d)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(point - (a + s * d)))


def _crosser(family, rng: np.random.Generator, task) -> Cylinder:
    """One cylinder crossing the straight start-goal line (see the module docstring)."""
    start, goal = np.asarray(task.start.payload[:2], float), np.asarray(task.goal.payload[:2], float)
    path = goal - start
    along = path / max(float(np.linalg.norm(path)), 1e-9)
    across = np.array([-along[1], along[0]])
    bound = time_lower_bound(task)
    for _ in range(_CROSSER_DRAWS):  # the same draws in every try: the result is a function of the seed
        fraction = _uniform(rng, family.crossing_at)
        speed = _uniform(rng, family.crossing_speed)
        angle = math.radians(_uniform(rng, (-family.crossing_angle_deg, family.crossing_angle_deg)))
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        pace = _uniform(rng, family.crossing_pace)
        radius = _uniform(rng, family.obstacle_radius)
        direction = side * (math.cos(angle) * across + math.sin(angle) * along)
        velocity = speed * direction
        t_cross = pace * fraction * bound  # s: when the team, on the straight line, would be there
        centre = start + fraction * path - velocity * t_cross
        mover = Cylinder((float(centre[0]), float(centre[1])), radius, family.obstacle_height,
                         velocity=(float(velocity[0]), float(velocity[1]), 0.0))
        if clear_of_ends(task, mover, CROSSING_HORIZON * bound):
            return mover
    raise SlungError(f"family: no crossing obstacle keeps clear of the start and the goal in {_CROSSER_DRAWS} "
                     "draws; lengthen the corridor (start_y, goal_y) or narrow crossing_at")


def clear_of_ends(task, obstacle: Obstacle, horizon: float, margin: float = CROSSING_MARGIN) -> bool:
    """Whether ``obstacle`` stays at least d_s + ``margin`` (m) from the start and the goal
    configurations of ``task`` at every time in [0, ``horizon``] s (exact distances every
    :data:`_CLEAR_DT` s, the step's travel added to the margin)."""
    times = np.arange(0.0, horizon + _CLEAR_DT, _CLEAR_DT)
    speed = float(np.linalg.norm(obstacle.velocity))
    need = task.limits.obstacle_clearance_min + margin + 0.5 * speed * _CLEAR_DT
    lengths = np.asarray(task.system.cable_length, float)
    reach = float(lengths.max()) + task.body.end_margin + 2.0 * task.body.half_width  # horizontal, from the payload
    engine = None
    for cfg in (task.start, task.goal):
        where = np.asarray(obstacle.at(0.0).geom_center[:2]) + times[:, None] * np.asarray(obstacle.velocity[:2])
        gap = np.linalg.norm(where - np.asarray(cfg.payload[:2]), axis=1) - _footprint(obstacle) - reach
        close = gap < need  # only these times can be too close: measure them exactly
        if not close.any():
            continue
        engine = engine or DistanceEngine(lengths, task.body.half_width, task.body.end_margin, [obstacle])
        eta = cable_directions(np.asarray(cfg.alpha), np.asarray(cfg.beta))
        k = int(close.sum())
        dist = engine.distances(np.tile(cfg.payload, (k, 1)), np.tile(eta, (k, 1, 1)), times=times[close])
        if dist.min() < need:
            return False
    return True


def _footprint(obstacle: Obstacle) -> float:
    """Horizontal radius (m) of the smallest vertical cylinder around the obstacle's axis."""
    if isinstance(obstacle, Cylinder):
        return obstacle.radius
    return math.hypot(obstacle.half_size[0], obstacle.half_size[1])


LAYOUTS: dict[str, Callable[..., tuple[Obstacle, ...]]] = {
    "forest": forest, "boxes": boxes, "mixed": mixed, "wall": wall, "overhang": overhang, "crossing": crossing,
    "ambush": ambush,
}
