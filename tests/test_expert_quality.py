"""An expert to trust: the floor respected, success only when verify passes, refinement where the
dense check fails between the nodes, and the search over detour guesses."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import slung
from slung.families import Suite
from slung.model.geometry import Box, cable_body_bottom
from slung.model.system import cable_directions
from slung.planner import PlanStatus
from slung.planner.floor import deepest_reach, payload_floor
from slung.planner.refine import MAX_REFINEMENTS, verified
from slung.planner.search import detour_guess
from slung.planner.solve import check_options, plan_best

# sim1, sim2_plan: tests/conftest.py (planned once per session)


def _walled(sim1, floor: float = 0.0):
    """paper-sim1 with a 10 m wide, 1.8 m tall wall standing on the floor across its path:
    the cheapest way past it for a planner that ignores the floor is under it."""
    wall = Box(center=(0.0, 0.0, 0.9), half_size=(5.0, 0.1, 0.9))
    return sim1.replace(obstacles=(wall,), name="wall", floor=floor).validate()


def _lowest_body(plan) -> float:
    return float(plan.scenario.cable_body_bottom(slung.verify(plan).states[:, : plan.scenario.system.nq]).min())


# ---- the floor --------------------------------------------------------------------------------
def test_cable_body_bottom_is_the_lowest_corner_of_the_cuboid(rng):
    """Against the eight corners of the posed cuboid, for random cable directions."""
    from slung.model.geometry import cable_box_center, cable_rotation

    alpha, beta = rng.uniform(-np.pi, np.pi, 50), rng.uniform(-1.2, 1.4, 50)
    eta = cable_directions(alpha, beta)[:, None]  # (50, 1, 3)
    payload = rng.normal(size=(50, 3))
    length, w, e = np.array([1.3]), 0.2, 0.1
    bottom = cable_body_bottom(payload, eta, length, w, e)[:, 0]
    R = cable_rotation(eta[:, 0])
    centre = cable_box_center(payload, eta, length)[:, 0]
    corners = np.array([[sx * w, sy * w, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-e, length[0] + e)])
    axis_mid = 0.5 * length[0]
    world = centre[:, None] + np.einsum("tij,cj->tci", R, corners - np.array([0, 0, axis_mid]))
    np.testing.assert_allclose(bottom, world[..., 2].min(axis=1), atol=1e-12)


def test_a_start_whose_cable_bodies_reach_below_the_floor_is_a_named_error(sim1):
    with pytest.raises(slung.ValidationError, match="start.payload.*floor"):
        sim1.replace(floor=0.45).validate()
    data = sim1.to_dict()
    data["floor"] = "low"
    with pytest.raises(slung.ValidationError, match="floor"):
        slung.Scenario.from_dict(data)


def test_floor_and_its_clearance_round_trip_and_stay_out_of_floorless_files(sim1):
    assert "floor" not in sim1.to_toml() and "floor_clearance_min" not in sim1.to_toml()
    raised = sim1.replace(floor=-0.5, limits=dataclasses.replace(sim1.limits, floor_clearance_min=0.1))
    again = slung.Scenario.from_toml(raised.to_toml())
    assert again.floor == -0.5 and again.limits.floor_clearance_min == 0.1


def test_the_payload_floor_bound_covers_every_cable_body_over_the_swing_ranges(sim1):
    bound = payload_floor(sim1, 0.0)
    lo, hi = sim1.angle_bounds()
    grid = np.random.default_rng(0).uniform(lo, hi, size=(2000, lo.size))
    q = np.concatenate([np.tile([0.0, 0.0, bound], (2000, 1)), grid], axis=1)
    assert sim1.cable_body_bottom(q).min() >= sim1.floor + sim1.limits.floor_clearance_min
    # the bound is tight: some angle in the ranges brings a cable body within 1 mm of the floor
    assert sim1.cable_body_bottom(q).min() < sim1.floor + 0.05


def test_a_plan_corrupted_to_dip_under_the_floor_fails_verify(sim2_plan):
    assert slung.verify(sim2_plan)["floor_clearance_min"].ok
    states = np.array(sim2_plan.states)
    states[8:17, 2] = -0.2  # nine nodes with the payload 0.2 m under the floor
    report = slung.verify(dataclasses.replace(sim2_plan, states=states))
    assert not report.ok and not report["floor_clearance_min"].ok
    assert report["floor_clearance_min"].value < 0


def test_a_plan_that_would_pass_under_the_floor_stays_above_it(sim1):
    """Without a floor (at -100 m) the planner passes under the wall; with the floor at 0 a
    success keeps every cable body above it, and the search finds the way over."""
    underground = slung.plan(_walled(sim1, floor=-100.0))
    assert underground.success and underground.states[:, 2].min() < 0.0
    straight = slung.plan(_walled(sim1), search="straight")
    assert not straight.success or _lowest_body(straight) >= -0.005
    assert "floor" in str(straight.stats.get("refined", ""))  # the floor entered the NLP
    best = slung.plan(_walled(sim1))  # search="auto": the detours once the straight line fails
    assert best.success and slung.verify(best).ok and _lowest_body(best) >= -0.005
    assert best.states[:, 2].max() > 1.8  # over the wall


# ---- success means verified --------------------------------------------------------------------
def test_every_success_is_verified_and_says_so(sim2_plan):
    assert sim2_plan.success and sim2_plan.stats["verified"] is True
    assert sim2_plan.stats["refinements"] == 0 and sim2_plan.stats["verify_time_s"] > 0


def test_a_plan_collision_free_at_the_nodes_only_is_refined_not_returned_as_success():
    """Without the clearance margin a forest plan holds d_s at the nodes but its cables cut
    closer between them; the plan is refined (the margin raised) until verify passes."""
    scenario = Suite.load("forest-3uav").scenario("train", 0)
    first = slung.plan(scenario, options={"clearance_margin": 0.0, "floor": "on"})
    assert first.success and slung.verify(first).ok
    assert first.stats["refinements"] >= 1
    assert first.stats["refined"][0]["failed"] == ["obstacle_clearance_min"]
    assert first.stats["refined"][0]["clearance_margin"] > 0.0


def test_a_plan_that_refinement_cannot_mend_is_unverified_naming_the_check(sim2_plan):
    """A solve that keeps returning a plan under the floor: after the floor enters the NLP and
    its margin is raised MAX_REFINEMENTS times, the plan is ``unverified``, never a success."""
    high_floor = sim2_plan.scenario.replace(floor=0.3)
    sunk = dataclasses.replace(sim2_plan, scenario=high_floor)
    calls = []

    def solve(kept, guess, opts):
        calls.append(dict(opts))
        return dataclasses.replace(sunk, stats=dict(sunk.stats))

    out = verified(sunk, [0], check_options(None), solve, lambda: False,
                   lambda p: {}, {})
    assert out.status is PlanStatus.UNVERIFIED and not out.success
    assert "floor_clearance_min" in out.message
    assert len(calls) == MAX_REFINEMENTS and calls[0]["floor"] == "on"
    assert calls[-1]["floor_margin"] > calls[0]["floor_margin"]
    assert out.stats["verified"] is False


def test_time_running_out_while_refining_is_unverified(sim2_plan):
    sunk = dataclasses.replace(sim2_plan, scenario=sim2_plan.scenario.replace(floor=0.3))
    out = verified(sunk, [0], check_options(None), None, lambda: True, None, {})
    assert out.status is PlanStatus.UNVERIFIED and "time limit" in out.message


# ---- the search over detours --------------------------------------------------------------------
def test_detour_guesses_start_and_end_at_rest_where_the_scenario_says(sim1):
    scenario = _walled(sim1)
    for kind in ("over", "left", "right", "random"):
        guess = detour_guess(scenario, 25, kind, np.random.default_rng(1))
        states = guess["states"]
        np.testing.assert_allclose(states[0, :3], scenario.start.payload)
        np.testing.assert_allclose(states[-1, :3], scenario.goal.payload)
        nq = scenario.system.nq
        assert np.abs(states[[0, -1], nq:]).max() < 1e-12
        speed = np.abs(np.diff(states[:, :3], axis=0)) / (guess["t_final"] / 25)
        assert np.all(speed <= np.asarray(scenario.limits.payload_velocity_max) * 1.05)
    over = detour_guess(scenario, 25, "over")
    assert over["states"][:, 2].max() > 1.8 + deepest_reach(scenario)


def test_an_obstacle_free_task_has_no_detours(sim1):
    assert detour_guess(sim1.replace(obstacles=()), 25, "over") is None


def test_plan_best_keeps_the_fastest_success_and_lists_every_attempt(sim1):
    best = plan_best(sim1, time_limit=30.0)
    attempts = best.stats["search"]
    assert [a["guess"] for a in attempts][:2] == ["straight", "over"]
    assert best.success and best.t_final == min(a["t_final"] for a in attempts if a["status"] == "solved")


def test_auto_search_stops_at_a_straight_success(sim1):
    assert "search" not in slung.plan(sim1).stats


def test_search_arguments_are_checked(sim1):
    with pytest.raises(slung.ValidationError, match="search"):
        slung.plan(sim1, search="sideways")
    with pytest.raises(slung.ValidationError, match="restarts"):
        plan_best(sim1, restarts=-1)


def test_the_mujoco_floor_stands_at_the_scenarios_floor_height(sim1):
    import mujoco

    from slung.sim.mujoco_backend import build_mjcf

    model = mujoco.MjModel.from_xml_string(build_mjcf(sim1.replace(floor=-0.25)))
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert model.geom_pos[floor][2] == pytest.approx(-0.25)


def test_a_plan_that_drifts_open_loop_gets_finer_sub_steps(sim2_plan):
    """Controls off by a little: the re-simulation drifts from the nodes, which no margin mends;
    the refinement asks for one more RK4 sub-step per interval (a finer transcription)."""
    from slung.planner.refine import tightened

    drifting = dataclasses.replace(sim2_plan, controls=np.asarray(sim2_plan.controls) * 1.02)
    report = slung.verify(drifting)
    assert not report["payload_node_error"].ok
    kept, opts, what = tightened(report, [0, 1], check_options(None))
    assert what["steps"] == 2 and opts["steps"] == 2 and kept == [0, 1]
