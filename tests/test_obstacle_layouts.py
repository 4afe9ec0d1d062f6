"""The family zoo: every layout draws valid scenarios whose obstacles stand on the floor, and
the forest suites' scenarios are those the earlier generator drew."""

from __future__ import annotations

import numpy as np
import pytest

from slung import ValidationError
from slung.families import ForestFamily, Suite, sample, shipped_suites
from slung.families.obstacle_layouts import LAYOUTS
from slung.model.geometry import Box, Cylinder

CROSSING = ["crossing-2uav", "crossing-3uav", "crossing-4uav"]
ZOO = ["forest-6uav", "forest-8uav", "window-3uav", "boxes-3uav", "wall-3uav", "overhang-3uav",
       "corridor-3uav", "dense-3uav", "mixed-3uav", "heights-3uav", *CROSSING]


def _bottom(obstacle) -> float:
    if isinstance(obstacle, Cylinder):
        return obstacle.base
    return obstacle.center[2] - obstacle.half_size[2]


@pytest.mark.parametrize("name", ZOO)
def test_every_zoo_suite_draws_valid_scenarios_of_one_shape(name):
    suite = Suite.load(name)
    assert name in shipped_suites()
    assert len(suite.indices("test")) >= 30
    scenarios = [suite.scenario("test", k) for k in range(4)]
    for scenario in scenarios:
        scenario.validate()
        assert scenario.system.n == suite.family.n
    assert len({len(s.obstacles) for s in scenarios}) == 1  # one planner problem shape per suite


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_layouts_stand_on_the_floor_except_the_overhang(layout):
    family = ForestFamily(n=3, layout=layout, obstacle_count=(4, 4))
    for seed in range(5):
        obstacles = sample(family, np.random.default_rng(seed)).obstacles
        grounded = obstacles[1:] if layout == "overhang" else obstacles
        assert all(_bottom(o) == pytest.approx(0.0) for o in grounded)
        if layout == "overhang":
            assert _bottom(obstacles[0]) >= family.overhang_base[0]


def test_a_wall_leaves_its_gap_open():
    family = ForestFamily(n=3, layout="wall", obstacle_count=(4, 4), gap_width=(1.5, 1.5))
    for seed in range(5):
        obstacles = sample(family, np.random.default_rng(seed)).obstacles
        left, right = obstacles[0], obstacles[1]
        assert isinstance(left, Box) and isinstance(right, Box)
        gap = (right.center[0] - right.half_size[0]) - (left.center[0] + left.half_size[0])
        assert gap == pytest.approx(1.5)
        # no tree within the spacing of the wall's line
        wall_y = left.center[1]
        assert all(abs(o.center[1] - wall_y) >= family.obstacle_spacing_min - 1e-9 for o in obstacles[2:])


def test_the_forest_suites_draw_what_the_earlier_generator_drew():
    """Pinned values from the generator before the layouts existed (datasets and models rest on them)."""
    scenario = Suite.load("forest-3uav").scenario("test", 0)
    assert scenario.obstacles[0].center == pytest.approx((-1.1786685170699933, 0.39121748123912836), abs=1e-15)
    assert scenario.obstacles[0].radius == pytest.approx(0.19144437617742652, abs=1e-15)
    assert "layout" not in scenario.source  # the family's repr, unchanged for forests


def test_an_unknown_layout_names_the_field():
    with pytest.raises(ValidationError, match="family.layout"):
        ForestFamily(layout="maze")


# ---- obstacles crossing the corridor ---------------------------------------------------------------
def _crossing_time(task, mover) -> tuple[float, float]:
    """Where (fraction of the start-goal line) and when (s) the mover's axis crosses the line."""
    start, goal = np.asarray(task.start.payload[:2]), np.asarray(task.goal.payload[:2])
    c, v = np.asarray(mover.center), np.asarray(mover.velocity[:2])
    # start + f (goal - start) = c + v t, solved for (f, t)
    f, t = np.linalg.solve(np.stack([goal - start, -v], axis=1), c - start)
    return float(f), float(t)


@pytest.mark.parametrize("name", CROSSING)
def test_crossing_suites_are_seeded_split_and_cross_the_path_while_start_and_goal_stay_clear(name):
    from slung.model.system import cable_directions
    from slung.planner.guess import time_lower_bound

    suite = Suite.load(name)
    family = suite.family
    assert family.layout == "crossing" and len(suite.indices("test")) == 100
    assert set(suite.indices("train")).isdisjoint(suite.indices("val"))
    assert set(suite.indices("val")).isdisjoint(suite.indices("test"))
    assert set(suite.indices("train")).isdisjoint(suite.indices("test"))
    assert suite.scenario("test", 3) == Suite.load(name).scenario("test", 3)  # the seed fixes it
    assert suite.scenario("test", 0) != suite.scenario("train", 0)
    for split, k in (("train", 0), ("val", 1), ("test", 0), ("test", 1), ("test", 2)):
        scenario = suite.scenario(split, k).validate()
        assert scenario.moving and scenario.system.n == family.n
        movers = [o for o in scenario.obstacles if o.moving]
        assert len(movers) == family.crossing_count[0] and len(scenario.obstacles) == family.obstacle_count[0]
        bound = time_lower_bound(scenario)
        line = np.subtract(scenario.goal.payload[:2], scenario.start.payload[:2])
        for mover in movers:
            speed = float(np.linalg.norm(mover.velocity))
            assert family.crossing_speed[0] <= speed <= family.crossing_speed[1] and mover.velocity[2] == 0.0
            off_square = np.degrees(np.arcsin(abs(np.dot(mover.velocity[:2], line)) / (speed * np.linalg.norm(line))))
            assert off_square <= family.crossing_angle_deg + 1e-9
            where, when = _crossing_time(scenario, mover)
            assert family.crossing_at[0] <= where <= family.crossing_at[1]
            assert family.crossing_pace[0] * where * bound - 1e-9 <= when <= family.crossing_pace[1] * where * bound + 1e-9
        # start and goal clear of every obstacle at every time up to 3 x the bound (exact, every 0.02 s)
        times = np.arange(0.0, 3.0 * bound, 0.02)
        engine = scenario.distance_engine()
        for cfg in (scenario.start, scenario.goal):
            eta = cable_directions(np.asarray(cfg.alpha), np.asarray(cfg.beta))
            dist = engine.distances(np.tile(cfg.payload, (len(times), 1)), np.tile(eta, (len(times), 1, 1)), times=times)
            assert dist.min() >= scenario.limits.obstacle_clearance_min


def test_crossing_families_name_their_bad_fields():
    with pytest.raises(ValidationError, match="family.crossing_count"):
        ForestFamily(layout="crossing", crossing_count=(0.5, 2))
    with pytest.raises(ValidationError, match="family.crossing_speed"):
        ForestFamily(layout="crossing", crossing_speed=(0.2, 20.0))
    from slung import SlungError

    with pytest.raises(SlungError, match="crossing_count"):
        sample(ForestFamily(layout="crossing", obstacle_count=(1, 1), crossing_count=(2, 2)), np.random.default_rng(0))
    # a corridor too short for any crosser to keep clear of both ends
    with pytest.raises(SlungError, match="clear of the start and the goal"):
        sample(ForestFamily(layout="crossing", start_y=(-0.6, -0.6), goal_y=(0.6, 0.6), region_y=(-0.1, 0.1),
                            obstacle_count=(1, 1), crossing_count=(1, 1)), np.random.default_rng(0))


def test_static_families_draw_as_before_with_the_crossing_fields_added():
    family = ForestFamily(n=3)
    assert "crossing" not in repr(family)  # a scenario's source names its family: unchanged
