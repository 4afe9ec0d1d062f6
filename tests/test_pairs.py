"""Switching (node, obstacle, cuboid) pairs of the dual model off by bounds (slung.planner.pairs)."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

import slung
from slung.model.geometry import Cylinder
from slung.planner import PlanStatus, ProblemShape, get_planner, pairs
from slung.planner.problem import Planner


@pytest.mark.parametrize("shape", [ProblemShape(2, 2, 10, 4, "dual", "rk4"),
                                   ProblemShape(3, 3, 6, 3, "dual", "euler", steps=2, interior_points=1)])
def test_triple_rows_are_the_rows_that_hold_the_triples_multipliers(shape):
    planner = Planner(shape)
    jac = ca.DM(ca.jacobian(planner.g, planner.nlp["x"]).sparsity(), 1).full() != 0
    for k in range(1, shape.nodes):
        for o in range(shape.n_obstacles):
            for i in range(shape.n):
                z0 = planner.triple_index(k, o, i)
                holding = np.flatnonzero(jac[:, z0: z0 + planner.per_triple].any(axis=1))
                assert holding.tolist() == list(range(planner.g.numel()))[planner.triple_rows(k, o, i)]


def test_far_pairs_look_at_the_window_of_nodes_either_side():
    d = np.full((9, 1, 2), 5.0)
    d[4, 0, 0] = 0.1  # cuboid 0 near the obstacle at node index 4 only
    far = pairs.far_pairs(d, 0.5, window=2)
    assert far[:, 0, 1].all()
    assert far[:, 0, 0].tolist() == [True, True, False, False, False, False, False, True, True]
    assert pairs.far_pairs(d, 0.5, window=0)[:, 0, 0].sum() == 8


@pytest.fixture(scope="module")
def blocked():
    """paper-sim1 with one more obstacle where its default plan's second UAV passes, ~0.6 m
    from the straight-line guess: a pair switched off at the guess that the first solve hits."""
    sim1 = slung.Scenario.load("paper-sim1")
    return dataclasses.replace(sim1, obstacles=(*sim1.obstacles, Cylinder(center=(-1.05, -0.66), radius=0.15,
                                                                          height=2.0, base=0.0)))


def test_pairs_the_solution_comes_near_are_switched_on_again(blocked):
    plan = slung.plan(blocked, options={"node_prune_margin": 0.3})
    assert plan.success, plan.message
    assert plan.stats["rounds"] >= 2 and plan.stats["pairs_off"] > 0
    report = slung.verify(plan)
    assert report.ok, report
    # the multipliers of the pairs left off are exactly zero
    z = np.concatenate([plan.multipliers["obca_lambda"], plan.multipliers["obca_mu"]], axis=-1)
    assert (np.abs(z).sum(axis=-1) == 0).sum() == plan.stats["pairs_off"]


def test_without_a_margin_every_pair_stays_on(blocked):
    plan = slung.plan(blocked)
    assert plan.stats["rounds"] == 1 and plan.stats["pairs_off"] == 0
    assert plan.success and slung.verify(plan).ok


def test_the_last_round_has_every_pair_on(blocked, monkeypatch):
    monkeypatch.setattr(pairs, "MAX_ROUNDS", 2)
    plan = slung.plan(blocked, options={"node_prune_margin": 0.3})
    assert plan.stats["rounds"] == 2 and plan.stats["pairs_off"] == 0
    assert plan.success and slung.verify(plan).ok


def _fake_clock(monkeypatch) -> list[float]:
    """The time limit's clock, as a list whose one entry the test moves forward."""
    from slung.planner import rounds

    clock = [0.0]
    monkeypatch.setattr(rounds.TimeBudget, "clock", staticmethod(lambda: clock[0]))
    return clock


def _slow_rounds(monkeypatch):
    """Every IPOPT solve takes the whole time limit and more (on the limit's clock)."""
    from slung.planner import rounds

    clock, real = _fake_clock(monkeypatch), rounds.solve_round

    def slow(*args, **kwargs):
        result = real(*args, **kwargs)
        clock[0] += 1e6
        return result

    monkeypatch.setattr(rounds, "solve_round", slow)


def test_a_time_limit_reached_near_a_switched_off_pair_is_not_a_success(blocked, monkeypatch):
    _slow_rounds(monkeypatch)
    plan = slung.plan(blocked, options={"node_prune_margin": 0.3}, time_limit=30.0)
    assert plan.status is PlanStatus.TIME_LIMIT and not plan.success
    assert plan.stats["rounds"] == 1 and "switched-off" in plan.message


def test_a_time_limit_reached_near_a_left_out_obstacle_is_not_a_success(monkeypatch):
    _slow_rounds(monkeypatch)
    plan = slung.plan(slung.Scenario.load("paper-sim1"), options={"prune_margin": 0.5}, time_limit=30.0)
    assert plan.status is PlanStatus.TIME_LIMIT and not plan.success
    assert "left out" in plan.message and "obstacles_added" not in plan.stats


def test_a_re_plans_nlp_build_counts_against_the_time_limit(monkeypatch):
    """paper-sim1 with prune_margin 0.5 is planned again with two obstacles put back, in an NLP
    of another shape: when building that NLP takes the rest of the limit, the re-plan's solve
    gets no time and the plan is a ``time_limit`` one (when only IPOPT's time counted, it was
    solved)."""
    from slung.planner import solve

    clock, real = _fake_clock(monkeypatch), solve.get_planner
    builds = []

    def slow_build(shape):
        builds.append(shape)
        if len(builds) > 1:
            clock[0] += 100.0
        return real(shape)

    monkeypatch.setattr(solve, "get_planner", slow_build)
    plan = slung.plan(slung.Scenario.load("paper-sim1"), options={"prune_margin": 0.5}, time_limit=30.0)
    assert len(builds) == 2 and builds[1].n_obstacles > builds[0].n_obstacles
    assert plan.status is PlanStatus.TIME_LIMIT and not plan.success


def test_solves_under_a_time_limit_reuse_their_ipopt_instance():
    from slung.planner.solve import check_options, get_planner, problem_shape

    sim2 = slung.Scenario.load("paper-sim2")
    first = slung.plan(sim2, time_limit=60.0)
    planner = get_planner(problem_shape(sim2, len(first.multipliers["kept_obstacles"]), 25, "dual", "rk4",
                                        check_options(None)))
    before = len(planner._solvers)
    slung.plan(sim2, time_limit=60.0)
    assert len(planner._solvers) == before


def test_a_margin_of_zero_still_gives_a_plan_that_passes_verify():
    plan = slung.plan(slung.Scenario.load("paper-sim2"), options={"node_prune_margin": 0.0})
    assert plan.success and slung.verify(plan).ok
    assert plan.stats["pairs_off"] > 0


def test_an_obstacle_left_out_that_the_plan_comes_near_is_put_back():
    """With a small ``prune_margin`` the straight-line guess keeps two of paper-sim1's obstacles
    out of the NLP and the first plan passes through one of them: plan() plans again from it
    with the obstacles it hits, until it hits none that were left out."""
    sim1 = slung.Scenario.load("paper-sim1")
    plan = slung.plan(sim1, options={"prune_margin": 0.5})
    assert plan.success, plan.message
    assert plan.stats["obstacles_added"], plan.stats
    kept = set(plan.multipliers["kept_obstacles"].tolist())
    assert set(plan.stats["obstacles_added"]) <= kept
    report = slung.verify(plan)
    assert report.ok, report


def test_auto_switches_pairs_off_only_for_large_teams():
    from slung.planner.options import check_options
    from slung.planner.rounds import AUTO_PAIR_MARGIN, AUTO_PAIR_TEAM, pair_margin

    opts = check_options(None)
    small = get_planner(ProblemShape(AUTO_PAIR_TEAM - 1, 1, 10, 3, "dual", "euler", interior_points=0))
    large = get_planner(ProblemShape(AUTO_PAIR_TEAM, 1, 10, 3, "dual", "euler", interior_points=0))
    assert pair_margin(small, opts) is None and pair_margin(large, opts) == AUTO_PAIR_MARGIN
    assert pair_margin(large, {**opts, "node_prune_margin": None}) is None
