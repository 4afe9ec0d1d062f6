"""Soft ranges (planner option ``soft_ranges``): a plan from a state past its swing ranges or its
payload velocity limit is the least-violating one, not ``infeasible``, and a plan from within
them is the hard ranges' plan."""

import dataclasses

import numpy as np
import pytest

import slung
from slung.closedloop.replanning import REPLAN_PLANNER_OPTIONS, admissible_start
from slung.planner.inputs import range_excess, state_bounds
from slung.planner.options import check_options

SOFT = {"soft_ranges": True}


def _swung_out(plan, past: float = 0.05, rate: float = 0.5) -> np.ndarray:
    """The plan's state at 40 % of its flight with the first cable's azimuth ``past`` rad beyond
    its range and still turning outwards at ``rate`` rad/s (a gust's swing across two UAVs)."""
    sc = plan.scenario
    nq = sc.system.nq
    x = plan.sample(np.array([0.4 * plan.t_final]))[0].copy()
    _, hi = state_bounds(sc, check_options({}))
    x[3], x[nq + 3] = hi[3] + past, rate
    return x


def test_a_plan_from_a_state_past_its_ranges_is_the_least_violating_one(sim2_plan):
    """Hard ranges refuse the start; soft ranges fly from it as it is and come back within the
    ranges at once: a slack only at the first two nodes (the swing carries on outwards over the
    first interval), none after, and ``verify`` holds the plan to that slack."""
    sc = sim2_plan.scenario
    x = _swung_out(sim2_plan)
    assert not slung.plan(sc, initial_state=x, initial_guess=sim2_plan).success
    soft = slung.plan(sc, initial_state=x, initial_guess=sim2_plan, options=SOFT)
    assert soft.success, soft.message
    np.testing.assert_allclose(soft.states[0], x, atol=1e-9)  # not projected: the measured state
    slack = soft.multipliers["range_slack"][:, 0]  # rad past the swing ranges
    excess = range_excess(sc, soft.states, check_options(SOFT))[:, 0]
    assert slack[0] >= 0.05 - 1e-6 and np.all(slack >= -1e-9)
    assert np.all(excess[1:] <= slack[1:] + 1e-6)  # the nodes keep to the widened ranges
    assert np.all(slack[3:] < 1e-5) and np.all(excess[3:] < 1e-5)  # regained within three nodes
    assert slack.sum() < 3 * 0.05  # least-violating: far less than holding the start's excess
    assert np.all(soft.multipliers["range_slack"][1:, 1] < 1e-5)  # the velocity limit not touched
    report = slung.verify(soft)
    assert report.ok, report.table()
    stripped = dataclasses.replace(soft, multipliers={k: v for k, v in soft.multipliers.items() if k != "range_slack"})
    assert not slung.verify(stripped)["swing_range_excess"].ok  # verify read the slack


def test_a_plan_from_a_start_above_the_velocity_limit_slows_down_at_once(sim2_plan):
    """A push: the payload 0.1 m/s above its velocity limit. Hard ranges refuse the start; soft
    ones brake back under the limit within two nodes, and ``verify`` holds the plan to that."""
    sc = sim2_plan.scenario
    nq = sc.system.nq
    t = 0.4 * sim2_plan.t_final
    x = sim2_plan.sample(np.array([t]))[0].copy()
    axis = int(np.argmax(np.abs(x[nq: nq + 3])))
    x[nq + axis] = np.sign(x[nq + axis]) * (sc.limits.payload_velocity_max[axis] + 0.1)
    assert not slung.plan(sc, initial_state=x).success
    soft = slung.plan(sc, initial_state=x, options=SOFT)
    assert soft.success, soft.message
    np.testing.assert_allclose(soft.states[0], x, atol=1e-9)
    slack = soft.multipliers["range_slack"][:, 1]  # m/s past the velocity limit
    assert slack[0] >= 0.1 - 1e-6
    assert np.all(slack[3:] < 1e-5)
    assert np.all(range_excess(sc, soft.states, check_options(SOFT))[3:] < 1e-5)
    assert slung.verify(soft).ok


def test_soft_ranges_within_the_ranges_give_the_hard_plan(sim1_plan):
    """An exact penalty: where the hard ranges can be kept, the soft plan keeps them (no slack)
    and is as fast."""
    soft = slung.plan(sim1_plan.scenario, options=SOFT)
    assert soft.success, soft.message
    assert soft.multipliers["range_slack"].shape == (soft.nodes + 1, 2)
    assert soft.multipliers["range_slack"].max() < 1e-5
    assert soft.t_final == pytest.approx(sim1_plan.t_final, rel=2e-3)


def test_the_replanner_keeps_a_swung_out_start_with_soft_ranges(sim2_plan):
    """With soft ranges a re-plan starts from the measured state (the plan regains the ranges);
    with hard ones the angles and the payload velocity are brought inside first."""
    sc = sim2_plan.scenario
    nq = sc.system.nq
    x = _swung_out(sim2_plan)
    x[nq] = sc.limits.payload_velocity_max[0] + 0.2
    hard = admissible_start(sc, x, REPLAN_PLANNER_OPTIONS)
    soft = admissible_start(sc, x, {**REPLAN_PLANNER_OPTIONS, **SOFT})
    assert hard[3] < x[3] - 0.04 and hard[nq] < sc.limits.payload_velocity_max[0]
    np.testing.assert_array_equal(soft, x)


def test_soft_ranges_is_checked():
    with pytest.raises(slung.ValidationError, match="options.soft_ranges"):
        check_options({"soft_ranges": "yes"})


def test_the_replanner_softens_the_ranges_only_from_outside_them(sim2_plan):
    """``ReplanOptions.soft_ranges="outside"``: a re-plan from within the ranges keeps them hard;
    one from past a swing range and the velocity limit plans from the state as measured and
    gets a plan (the least-violating one), not ``infeasible``."""
    from slung.closedloop.replan_options import ReplanOptions
    from slung.closedloop.replanning import REPLAN_IPOPT, Replanner, ReplanProblem, solve_replan

    sc = sim2_plan.scenario
    nq = sc.system.nq
    replanner = Replanner(sc, sim2_plan, 0.02, ReplanOptions(soft_ranges="outside"))
    t = 0.4 * sim2_plan.t_final
    within = sim2_plan.sample(np.array([t]))[0]
    assert not replanner._options_from(within)["soft_ranges"]
    pushed = _swung_out(sim2_plan)
    pushed[nq] = sc.limits.payload_velocity_max[0] + 0.1
    options = replanner._options_from(pushed)
    assert options["soft_ranges"]
    new = solve_replan(ReplanProblem(sc, sim2_plan, t, admissible_start(sc, pushed, options)), options,
                       dict(REPLAN_IPOPT), time_limit=None)
    assert new.success, new.message
    np.testing.assert_allclose(new.states[0], pushed, atol=1e-9)


def test_replan_soft_ranges_are_checked():
    from slung.closedloop.replan_options import ReplanOptions

    with pytest.raises(slung.ValidationError, match="soft_ranges"):
        ReplanOptions(soft_ranges="sometimes")
    with pytest.raises(slung.ValidationError, match="planner_options.soft_ranges"):
        ReplanOptions(planner_options={"soft_ranges": True})
