"""The ambush suites: a first plan made in the believed world (crossers standing still) meets a
crosser in the true world, on every scenario checked (a few per split here, the evaluated
test scenarios in the slow test)."""

from __future__ import annotations

import dataclasses

import pytest

import slung
from slung.families import Suite, believed_world

AMBUSHES = ("ambush-2uav", "ambush-3uav", "ambush-4uav")


def _first_plan_meets_a_crosser(suite: Suite, split: str, index: int) -> None:
    truth, believed = suite.scenario(split, index), suite.believed(split, index)
    assert truth.moving and not believed.moving  # the belief: every crosser standing still
    plan = slung.plan(believed)
    assert plan.success, f"{suite.name}/{split}/{index}: {plan.status.value}"
    assert slung.verify(plan).ok  # safe in the world it was made in ...
    report = slung.verify(dataclasses.replace(plan, scenario=truth))  # ... and flown in the true one
    assert "obstacle_clearance_min" in [c.name for c in report.failed], f"{suite.name}/{split}/{index}"
    assert report["obstacle_clearance_min"].value < truth.limits.obstacle_clearance_min  # within d_s of it


@pytest.mark.parametrize("name", AMBUSHES)
@pytest.mark.parametrize("split", ["train", "val", "test"])
def test_the_first_plan_meets_a_crosser_in_the_true_world(name, split):
    _first_plan_meets_a_crosser(Suite.load(name), split, 0)


@pytest.mark.slow
@pytest.mark.parametrize("name", AMBUSHES)
def test_every_evaluated_first_plan_meets_a_crosser(name):
    suite = Suite.load(name)
    for index in range(20):
        _first_plan_meets_a_crosser(suite, "test", index)


def test_a_belief_scales_the_movers_and_only_them():
    suite = Suite.load("ambush-3uav")
    truth = suite.scenario("test", 1)
    assert suite.surprising and not Suite.load("crossing-3uav").surprising
    assert believed_world(truth, 1.0) is truth
    half = believed_world(truth, 0.5)
    for o, h in zip(truth.obstacles, half.obstacles, strict=True):
        assert h.center == o.center and h.velocity == tuple(0.5 * v for v in o.velocity)
    with pytest.raises(slung.ValidationError, match="believed_speed"):
        dataclasses.replace(suite.family, believed_speed=2.0)


def test_the_ambush_lane_is_free_of_standing_cylinders():
    import numpy as np

    from slung.families.obstacle_layouts import _line_distance

    suite = Suite.load("ambush-3uav")
    for index in range(5):
        sc = suite.scenario("train", index)
        a, b = np.asarray(sc.start.payload[:2]), np.asarray(sc.goal.payload[:2])
        for o in sc.obstacles:
            if not o.moving:
                assert _line_distance(np.asarray(o.center), a, b) >= suite.family.lane_width
