"""time_limit as a deadline: IPOPT stops before an iteration that would end past it, one IPOPT instance serves
every limit, and a task no flight could cover is refused before solving (the wall-time figures
are in benchmarks/time_limits.py, never asserted here)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

import slung
from slung.planner import PlanStatus
from slung.planner.inputs import solve_inputs
from slung.planner.options import check_options
from slung.planner.result import map_status
from slung.planner.rounds import NOT_STARTED
from slung.planner.solve import get_planner, problem_shape, straight_line_guess


@pytest.fixture(scope="module")
def sim2():
    return slung.Scenario.load("paper-sim2")


def _planner_and_args(sim2):
    opts = check_options(None)
    kept = list(range(len(sim2.obstacles)))
    planner = get_planner(problem_shape(sim2, len(kept), 25, "dual", "rk4", opts))
    args, _, _ = solve_inputs(planner, sim2, kept, straight_line_guess(sim2, 25), opts)
    return planner, {**args, "lbg": planner.lbg, "ubg": planner.ubg}


def test_a_passed_deadline_does_not_start_ipopt(sim2):
    planner, args = _planner_and_args(sim2)
    solver = planner.get_solver({})
    out = planner.solve(solver, args, deadline=time.perf_counter() - 1.0)
    assert "skipped" in out
    assert map_status(NOT_STARTED["return_status"]) is PlanStatus.TIME_LIMIT
    planner.solve(solver, args, deadline=None)  # the next solve has no deadline left over
    assert map_status(solver.stats()["return_status"]) is PlanStatus.SOLVED


def test_every_time_limit_shares_one_ipopt_instance(sim2):
    slung.plan(sim2, time_limit=30.0)
    planner = get_planner(problem_shape(sim2, len(sim2.obstacles), 25, "dual", "rk4", check_options(None)))
    instances = len(planner._solvers)
    for limit in (20.0, 25.0, 0.01):
        slung.plan(sim2, time_limit=limit)
    assert len(planner._solvers) == instances


def test_a_tiny_limit_gives_a_time_limit_plan_not_a_success(sim2):
    plan = slung.plan(sim2, time_limit=0.01)
    assert plan.status is PlanStatus.TIME_LIMIT and not plan.success


def test_a_task_beyond_any_flight_is_refused_before_solving(sim2):
    crawl = sim2.replace(limits=dataclasses.replace(sim2.limits, payload_velocity_max=(1e-6,) * 3))
    plan = slung.plan(crawl, time_limit=10.0)
    assert plan.status is PlanStatus.INFEASIBLE and "limits.payload_velocity_max" in plan.message
    assert plan.stats["iterations"] == 0


def test_stats_describe_the_call_they_come_from(sim2):
    slung.plan(sim2)  # the shape is built now, if not before
    again = slung.plan(sim2)
    assert again.stats["build_time_s"] == 0.0 and not again.stats["built_now"]
    assert again.stats["shape_build_time_s"] > 0.0


def test_the_deadline_stops_before_an_iteration_that_would_end_past_it(sim2):
    """Kept by anticipation: with this NLP's iteration time measured, IPOPT stops at the last
    callback from which one more iteration would end past the deadline, and is not started at
    all when its start-up alone would (the starting point comes back, a time_limit status)."""
    planner, args = _planner_and_args(sim2)
    solver = planner.get_solver({})
    planner.solve(solver, args, deadline=None)  # measures the start-up, the iterations, the return
    d = planner.deadline
    assert d.lead_s > 0 and d.step_s > 0 and d.tail_s >= 0
    planner.solve(solver, args, deadline=time.perf_counter() + d.lead_s + 0.5 * d.step_s)
    stats = solver.stats()
    assert stats["return_status"] == "User_Requested_Stop" and stats["iter_count"] == 0
    out = planner.solve(solver, args, deadline=time.perf_counter() + 0.1 * d.lead_s)
    assert "skipped" in out and np.array_equal(out["x"], args["x0"])
    assert np.all(np.isfinite(out["g"])) and np.isfinite(out["f"][0])


def test_a_limit_too_short_to_start_gives_the_guess_with_a_time_limit_status(sim2):
    slung.plan(sim2)  # the NLP measured
    plan = slung.plan(sim2, time_limit=1e-4)
    assert plan.status is PlanStatus.TIME_LIMIT and plan.stats["iterations"] == 0
    assert np.all(np.isfinite(plan.states)) and np.isfinite(plan.stats["objective"])
