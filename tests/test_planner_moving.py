"""The planner with moving obstacles: node k's clearance rows see each obstacle at t_k."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import slung
from slung.model.geometry import Cylinder


@pytest.fixture(scope="module")
def static_plan():
    plan = slung.plan(slung.Scenario.load("paper-sim1"))
    assert plan.success
    return plan


@pytest.fixture(scope="module")
def crossing(static_plan):
    """paper-sim1 with a cylinder moving along x at 0.4 m/s that is where the static plan's
    payload crosses y = 0 when it does (~3 s in; placed from the plan, whose path moves with
    IPOPT's release and defaults)."""
    base = static_plan.scenario
    t = np.linspace(0.0, static_plan.t_final, 601)
    payload = static_plan.sample(t)[:, :3]
    i = int(np.argmin(np.abs(payload[:, 1])))
    crosser = Cylinder(center=(float(payload[i, 0] - 0.4 * t[i]), 0.0), radius=0.15, height=2.0,
                       velocity=(0.4, 0.0, 0.0))
    return base, base.replace(obstacles=(*base.obstacles, crosser))


def test_a_plan_around_a_moving_obstacle_verifies_over_time(crossing, static_plan):
    base, moving = crossing
    plan = slung.plan(moving)
    assert plan.success, plan.message
    report = slung.verify(plan)
    assert report.ok, report.table()
    # the static plan, flown among the moving obstacle, is hit: the motion is what the NLP avoided
    static = static_plan
    hit = slung.verify(dataclasses.replace(static, scenario=moving))
    assert [c.name for c in hit.failed] == ["obstacle_clearance_min"]


def test_the_node_rows_move_the_obstacle_with_t_final(crossing):
    """The same primal point with a longer t_N puts the crosser elsewhere at every node: the
    clearance rows of that obstacle change, those of the static ones do not."""
    from slung.planner.inputs import parameters
    from slung.planner.options import check_options
    from slung.planner.shift import planner_of

    _, moving = crossing
    plan = slung.plan(moving, options={"verify": False})
    planner = planner_of(plan)
    assert planner.shape.moving
    kept = [int(k) for k in plan.multipliers["kept_obstacles"]]
    p = parameters(planner, moving, kept, check_options(None))
    g = planner.constraint_function()
    w = np.array(plan.multipliers["x"], float)
    w_late = w.copy()
    planner.layout.w.t_final.view(w_late)[0] += 1.0
    before, after = np.asarray(g(w, p)).ravel(), np.asarray(g(w_late, p)).ravel()
    crosser = kept.index(len(moving.obstacles) - 1)
    static = [o for o, k in enumerate(kept) if k != len(moving.obstacles) - 1][0]
    clearance_row = lambda o: planner.triple_rows(5, o, 0).start  # noqa: E731
    assert abs(after[clearance_row(crosser)] - before[clearance_row(crosser)]) > 1e-3
    assert after[clearance_row(static)] == pytest.approx(before[clearance_row(static)], abs=1e-12)
