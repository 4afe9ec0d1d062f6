"""Plans from any state, the shifted warm start and the re-planner (slung.closedloop.replanning)."""

from __future__ import annotations

import numpy as np
import pytest

import slung
from slung.closedloop.replanning import REPLAN_IPOPT
from slung.errors import ValidationError
from slung.model.kinematics import state_from_positions, uav_positions, uav_velocities
from slung.planner.shift import overlap_weights, shifted_guess

# sim2_plan: tests/conftest.py (planned once per session)


def test_replan_from_the_plans_own_state_reproduces_the_rest_of_it(sim2_plan):
    """From the plan's state at t (no disturbance) the re-plan's t_N is the plan's remaining
    t_N - t within 1 %, warm-started from the shifted plan in a handful of iterations."""
    plan = sim2_plan
    for t in (0.2, 1.0):
        x = plan.sample(np.array([t]))[0]
        again = slung.plan(plan.scenario, initial_state=x, initial_guess=shifted_guess(plan, t), search="straight",
                           options={"ipopt": REPLAN_IPOPT})
        assert again.success, again.message
        remaining = plan.t_final - t
        assert abs(again.t_final - remaining) / remaining < 0.01
        assert again.stats["iterations"] <= 10  # 5 and 9 (a cold plan of paper-sim2 takes 32)
        np.testing.assert_allclose(again.states[0], x)
        assert again.options["initial_state"] == pytest.approx(list(x))
        assert slung.verify(again).ok


def test_plan_from_a_state_in_flight_cold(sim2_plan):
    """Without a warm start, from the straight line out of the state in flight."""
    x = sim2_plan.sample(np.array([1.0]))[0]
    again = slung.plan(sim2_plan.scenario, initial_state=x, search="straight")
    assert again.success
    assert abs(again.t_final - (sim2_plan.t_final - 1.0)) / (sim2_plan.t_final - 1.0) < 0.01


def test_shift_by_zero_is_the_plan_itself(sim2_plan):
    guess = shifted_guess(sim2_plan, 0.0)
    np.testing.assert_allclose(guess["states"], sim2_plan.states, atol=1e-9)
    np.testing.assert_allclose(guess["controls"], sim2_plan.controls, atol=1e-9)
    assert guess["x"].shape == sim2_plan.multipliers["x"].shape
    np.testing.assert_allclose(guess["lam_g"], sim2_plan.multipliers["lam_g"], atol=1e-9)


def test_overlap_weights_average_the_old_thrusts():
    old = np.array([0.0, 1.0, 2.0])
    w = overlap_weights(old, np.array([0.5, 1.0, 1.5]))
    np.testing.assert_allclose(w, [[1.0, 0.0], [0.0, 1.0]])
    w = overlap_weights(old, np.array([0.5, 1.5]))
    np.testing.assert_allclose(w, [[0.5, 0.5]])


@pytest.mark.parametrize("bad, field", [(np.zeros(3), "initial_state"), (np.full(18, np.nan), "initial_state"),
                                        ("x", "initial_state")])
def test_initial_state_is_checked(sim2_plan, bad, field):
    with pytest.raises(ValidationError, match=field):
        slung.plan(sim2_plan.scenario, initial_state=bad)


def test_initial_state_outside_the_velocity_limit_is_infeasible_with_a_reason(sim2_plan):
    x = sim2_plan.states[0].copy()
    x[sim2_plan.scenario.system.nq] = 100.0
    result = slung.plan(sim2_plan.scenario, initial_state=x)
    assert not result.success and "initial_state" in result.message


def test_state_from_positions_inverts_the_kinematics(sim2_plan):
    sys = sim2_plan.scenario.system
    x = sim2_plan.sample(np.array([0.7, 1.9]))
    lengths = np.asarray(sys.cable_length)
    p, a, b = sys.unpack_q(x[:, : sys.nq])
    v, ad, bd = sys.unpack_q(x[:, sys.nq:])
    back = state_from_positions(p, v, uav_positions(p, a, b, lengths), uav_velocities(v, a, b, ad, bd, lengths),
                                near_alpha=a)
    np.testing.assert_allclose(back, x, atol=1e-9)


def test_replanner_delivers_in_closed_loop_and_logs_its_replans(sim2_plan):
    """The analytic simulator flies the re-planner's thrusts from a displaced start (a fixed
    compute delay and a time limit no re-plan reaches keep it reproducible on a slow machine:
    with the 0.2 s default, 6 of 16 re-plans took effect on one): it re-plans, uses its plans
    and delivers."""
    from slung.sim.analytic import AnalyticSim

    plan, dt = sim2_plan, 0.02
    sys = plan.scenario.system
    replanner = slung.Replanner(plan.scenario, plan, dt, slung.ReplanOptions(delay=0.05, period=0.2, time_limit=5.0))
    sim = AnalyticSim(sys, 1, dt=dt / 4, substeps=4)
    x0 = plan.states[0].copy()
    x0[:3] += [0.05, -0.05, 0.03]
    sim.set_state(x0[None], np.array([0]))
    steps = int((plan.t_final + 3.0) / dt)
    for k in range(steps):
        p, pv = sim.payload_position()[0], sim.payload_velocity()[0]
        u, uv = sim.uav_kinematics()
        force = replanner.thrust(k * dt, p, pv, u[0], uv[0])
        sim.step(force.reshape(1, -1))
    assert np.all(np.isfinite(sim.x))
    assert np.linalg.norm(sim.payload_position()[0] - np.asarray(plan.scenario.goal.payload)) < 0.05
    stats = replanner.statistics()
    assert stats["replans"] >= 5 and stats["used_rate"] > 0.5
    assert all(r.t_final > 0 for r in replanner.log)


def test_plot_replans_draws_every_episode(tmp_path):
    from slung.plot.replanning import plot_replans

    rows = [{"t": [0.1, 0.3, 0.5], "wall_s": [0.2, 0.1, 0.3], "iterations": [8, 4, 12], "used": [True, True, False]},
            {"t": [0.1, 0.2], "wall_s": [0.05, 0.06], "iterations": [3, 2], "used": [True, True]}]
    fig = plot_replans(rows, tmp_path / "replans.png", period=0.1)
    assert (tmp_path / "replans.png").stat().st_size > 0
    wall_ax = fig.axes[0]
    assert len(wall_ax.lines) >= 2 * len(rows)
    assert "5 re-plans" in wall_ax.get_title()


def test_constant_velocity_prediction_recovers_the_obstacles_motion():
    """With ``obstacles="constant-velocity"`` a re-plan sees each obstacle where it was measured,
    moving at the velocity of its last two measurements (at the first, the first plan's)."""
    from slung.families import Suite

    scenario = Suite.load("crossing-3uav").scenario("test", 0)
    plan = slung.plan(scenario, options={"verify": False})
    replanner = slung.Replanner(scenario, plan, 0.02, slung.ReplanOptions(obstacles="constant-velocity"))
    first = replanner._world_at(0.5, scenario.obstacles_at(0.5))  # the first plan's prediction
    assert [o.velocity for o in first.obstacles] == [o.velocity for o in plan.scenario.obstacles]
    second = replanner._world_at(0.7, scenario.obstacles_at(0.7))
    for seen, true in zip(second.obstacles, scenario.obstacles_at(0.7), strict=True):
        np.testing.assert_allclose(seen.velocity, true.velocity, atol=1e-9)
        np.testing.assert_allclose(seen.center, true.center, atol=1e-12)
    known = slung.Replanner(scenario, plan, 0.02)._world_at(0.7, None)
    assert known.obstacles == scenario.obstacles_at(0.7)


def test_the_ablation_never_replans(sim2_plan):
    replanner = slung.Replanner(sim2_plan.scenario, sim2_plan, 0.02, slung.ReplanOptions(replan=False))
    x = sim2_plan.states[0]
    sys = sim2_plan.scenario.system
    p, a, b = sys.unpack_q(x[: sys.nq])
    uav = uav_positions(p, a, b, np.asarray(sys.cable_length))
    for k in range(20):
        force = replanner.thrust(0.02 * k, p, np.zeros(3), uav, np.zeros_like(uav))
    assert replanner.log == [] and np.all(np.isfinite(force))
    with pytest.raises(ValidationError, match="replan"):
        slung.ReplanOptions(replan="yes")


def _fly_on_plan(replanner, t: float, offset: float = 0.0) -> np.ndarray:
    """Call the re-planner at ``t`` with the state of its plan in force (no disturbance), the
    team moved ``offset`` m along x; returns the payload position it was given."""
    sys = replanner.scenario.system
    lengths = np.asarray(sys.cable_length)
    x = replanner.plan.sample(np.array([t]))[0]
    p, a, b = sys.unpack_q(x[: sys.nq])
    v, ad, bd = sys.unpack_q(x[sys.nq:])
    p = p + np.array([offset, 0.0, 0.0])
    replanner.thrust(t, p, v, uav_positions(p, a, b, lengths), uav_velocities(v, a, b, ad, bd, lengths))
    return p


def test_an_event_trigger_replans_only_off_the_plan(sim2_plan):
    """With ``trigger`` a payload on its plan causes no re-plan; one 0.2 m off it does."""
    options = slung.ReplanOptions(trigger=0.1, delay=0.0)
    replanner = slung.Replanner(sim2_plan.scenario, sim2_plan, 0.02, options)
    for k in range(1, 11):
        _fly_on_plan(replanner, 0.02 * k * 5)  # the plan in force (made again with the margins)
    assert replanner.log == []
    _fly_on_plan(replanner, 1.1, 0.2)
    assert len(replanner.log) == 1
    with pytest.raises(ValidationError, match="trigger"):
        slung.ReplanOptions(trigger=-1.0)


def test_margins_of_the_replans_remake_the_first_plan(sim2_plan):
    """Every plan a re-planner flies holds its margins: the first one is made again with them."""
    options = slung.ReplanOptions(planner_options={"tension_margin": 0.3})
    replanner = slung.Replanner(sim2_plan.scenario, sim2_plan, 0.02, options)
    first = replanner.plan
    assert first is not sim2_plan and first.success and first.options["tension_margin"] == 0.3
    assert first.options["ipopt"] == slung.closedloop.replanning.REPLAN_IPOPT  # re-centred as a re-plan
    assert first.tensions.min() >= sim2_plan.scenario.limits.tension_min + 0.3 - 1e-3
    assert slung.Replanner(sim2_plan.scenario, first, 0.02, options).plan is first  # has them already


def test_the_first_plan_is_remade_in_its_own_world(sim2_plan):
    """The margins remake the first plan where it was believed to fly, not in the measured world
    the re-planner is given (which may know more, e.g. the true speed of an obstacle)."""
    from slung.model.geometry import Cylinder

    world = sim2_plan.scenario.replace(obstacles=(*sim2_plan.scenario.obstacles,
                                                  Cylinder(center=(9.0, 9.0), radius=0.1, height=1.0)))
    replanner = slung.Replanner(world, sim2_plan, 0.02, slung.ReplanOptions(planner_options={"tension_margin": 0.3}))
    assert replanner.plan.scenario == sim2_plan.scenario and replanner.plan.success


@pytest.mark.parametrize("resume", [True, False])
def test_a_replan_cut_by_its_time_limit_hands_its_iterate_to_the_next(sim2_plan, resume):
    """With ``resume`` the re-plan after one its time limit cut starts from that one's last
    iterate, shifted by the time between their measurements; without, from the plan in force.
    Every logged problem can be solved again (what benchmarks/replan_replay.py does)."""
    from slung.closedloop.replanning import REPLAN_PLANNER_OPTIONS, solve_replan

    options = slung.ReplanOptions(time_limit=1e-4, delay=0.0, resume=resume)
    replanner = slung.Replanner(sim2_plan.scenario, sim2_plan, 0.02, options)
    for t in (0.1, 0.2):
        _fly_on_plan(replanner, t)
    first, second = replanner.log
    assert first.status == second.status == "time_limit"
    assert second.problem.warm_from is (first.plan if resume else replanner.plan)
    assert second.problem.shift == pytest.approx(0.1 if resume else 0.2)
    again = solve_replan(second.problem, REPLAN_PLANNER_OPTIONS, REPLAN_IPOPT)
    assert again.success and again.t_final < sim2_plan.t_final - 0.1


@pytest.mark.parametrize("observer", [True, False])
def test_a_replan_starts_from_the_observers_estimate_or_the_raw_measurement(sim2_plan, observer):
    """A measurement 5 cm off the plan: with the observer the re-plan starts from an estimate
    pulled only part of the way towards it, without it from the measurement itself."""
    replanner = slung.Replanner(sim2_plan.scenario, sim2_plan, 0.02, slung.ReplanOptions(observer=observer, delay=0.0))
    for t in (0.04, 0.06, 0.08):
        _fly_on_plan(replanner, t)
    measured = _fly_on_plan(replanner, 0.1, 0.05)
    (replan,) = replanner.log
    moved = replan.problem.start[0] - (measured[0] - 0.05)  # towards the measurement, 0.05 m off the plan
    if observer:
        assert 0.0 < moved < 0.03
    else:
        assert moved == pytest.approx(0.05, abs=1e-9)


def test_a_replan_from_a_state_past_its_limits_flies_from_the_nearest_admissible_one(sim2_plan):
    """A push can leave the team past a limit (payload faster than allowed, a cable swung out of
    its range): ``slung.plan`` refuses such a start (above), the re-planner plans from the
    nearest state within the bounds (each coordinate clipped: the Euclidean projection onto the
    box of bounds, 1 mm / 1 mrad inside) and gets a plan, not ``infeasible``."""
    from slung.closedloop.replanning import (
        REPLAN_PLANNER_OPTIONS,
        ReplanProblem,
        admissible_start,
        solve_replan,
    )
    from slung.planner.inputs import state_bounds
    from slung.planner.options import check_options

    sc = sim2_plan.scenario
    nq = sc.system.nq
    t = 0.4 * sim2_plan.t_final
    measured = sim2_plan.sample(np.array([t]))[0].copy()
    lo, hi = state_bounds(sc, check_options(REPLAN_PLANNER_OPTIONS))
    measured[nq] = 1.2 * hi[nq]  # the payload 20 % over its velocity limit along x
    measured[3] = hi[3] + 0.05  # the first cable 0.05 rad past its swing range
    assert not slung.plan(sc, initial_state=measured).success
    start = admissible_start(sc, measured, REPLAN_PLANNER_OPTIONS)
    inside = np.isfinite(hi) & (np.arange(len(hi)) >= 3)
    assert np.all(start[inside] < hi[inside]) and np.all(start[inside] > lo[inside])
    np.testing.assert_allclose(start[:3], measured[:3])
    moved = np.abs(start - measured) > 1e-12
    near_a_bound = (measured > hi - 1e-3 - 1e-12) | (measured < lo + 1e-3 + 1e-12)
    assert moved[3] and moved[nq] and not np.any(moved & ~near_a_bound)  # only what was at or past a bound
    assert start[nq] == pytest.approx(hi[nq] - 1e-3) and start[3] == pytest.approx(hi[3] - 1e-3)
    new = solve_replan(ReplanProblem(sc, sim2_plan, t, start), dict(REPLAN_PLANNER_OPTIONS), dict(REPLAN_IPOPT))
    assert new.success, new.message
    np.testing.assert_allclose(new.states[0], start, atol=1e-6)


def test_a_held_teams_replan_is_warm_started_from_where_it_is_held(sim2_plan):
    """A team the fallback stopped is where the plan was when it braked, not where the plan's
    clock says: shifted to the nearest point along the plan, the warm start takes far fewer
    IPOPT iterations than shifted by the time the team has been held (3 s here)."""
    from slung.closedloop.replanning import REPLAN_PLANNER_OPTIONS, ReplanProblem, solve_replan
    from slung.planner.shift import nearest_time

    sc = sim2_plan.scenario
    nq = sc.system.nq
    t_braked = 0.3 * sim2_plan.t_final
    held = sim2_plan.sample(np.array([t_braked]))[0].copy()
    held[nq:] = 0.0  # at rest where the plan was at t_braked
    assert nearest_time(sim2_plan, held[:3]) == pytest.approx(t_braked, abs=sim2_plan.t_final / 199)
    options = dict(REPLAN_PLANNER_OPTIONS)
    near = solve_replan(ReplanProblem(sc, sim2_plan, nearest_time(sim2_plan, held[:3]), held), options,
                        dict(REPLAN_IPOPT))
    clock = solve_replan(ReplanProblem(sc, sim2_plan, t_braked + 3.0, held), options, dict(REPLAN_IPOPT))
    assert near.success, near.message
    assert near.stats["iterations"] * 2 < clock.stats["iterations"]


def test_a_shifted_plan_without_solver_vectors_keeps_its_obstacles(sim2_plan):
    """A plan without (or with mismatched) solver vectors is shifted as a trajectory only, and
    still names the obstacles its NLP held: a re-plan from it keeps that NLP shape instead of
    pruning again (which built a new one in flight, 1-1.5 s)."""
    import dataclasses

    bare = dataclasses.replace(sim2_plan, multipliers={"kept_obstacles": np.array([1])})
    guess = shifted_guess(bare, 0.5)
    assert "x" not in guess and list(guess["kept_obstacles"]) == [1]


def test_a_time_limited_plan_builds_no_nlp_past_its_limit_when_told_not_to(sim2_plan, monkeypatch):
    """With ``refine_past_limit`` off a refinement that needs a new NLP shape (here one more RK4
    sub-step, after a verify that fails on accuracy) when the time left would not cover its
    build ends the call ``time_limit``, that shape not built."""
    from types import SimpleNamespace

    from slung.planner import refine, solve
    from slung.planner.result import PlanStatus

    failed = SimpleNamespace(name="payload_node_error", value=0.1, unit="m", sense="<=", limit=0.05, where="node 3",
                             margin=-0.05)
    monkeypatch.setattr(refine, "verify", lambda plan, substeps: SimpleNamespace(ok=False, failed=[failed]))
    monkeypatch.setattr(solve, "build_fits", lambda budget: False)
    shapes = set(solve._CACHE)
    result = slung.plan(sim2_plan.scenario, initial_guess=shifted_guess(sim2_plan, 0.0), search="straight",
                        time_limit=60.0, options={"ipopt": REPLAN_IPOPT, "refine_past_limit": False})
    assert result.status == PlanStatus.TIME_LIMIT, result.message
    assert "would not cover building" in result.message
    assert set(solve._CACHE) == shapes  # nothing built
