"""The re-planner as the environments' expert (``expert="replan"``): spaces, delivery, per-copy
re-planners, moving obstacles, bad options, PettingZoo."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import slung.envs
from slung import Scenario, ValidationError
from slung.closedloop.replan_options import ReplanOptions, check_replan_options
from slung.closedloop.replanning import Replanner
from slung.envs.episodes import Episodes
from slung.envs.replan_expert import ReplanExpert

# a fixed compute delay and a time limit no re-plan reaches: the run does not depend on the
# machine's speed (with the 0.2 s default, 3 of 32 re-plans took effect on a slow one)
FIXED = {"delay": 0.05, "time_limit": 5.0}


@pytest.fixture(scope="module")
def plan(sim2_plan):
    return sim2_plan  # tests/conftest.py: planned once per test session


def fly(env) -> dict:
    """Fly ``env`` (reset) with its expert to the end; the last info."""
    while True:
        _, _, terminated, truncated, info = env.step(env.unwrapped.expert_action())
        if terminated or truncated:
            return info


@pytest.mark.parametrize("env_id", ["slung/Track-v0", "slung/Reach-v0"])
def test_gymnasium_checker_passes_and_spaces_do_not_change(env_id, plan):
    env = gymnasium.make(env_id, plan=plan, expert="replan", replan_options=FIXED)
    gym_check_env(env.unwrapped, skip_render_check=True)
    same = gymnasium.make(env_id, plan=plan)
    assert env.observation_space == same.observation_space and env.action_space == same.action_space
    env.reset(seed=0)
    a = env.unwrapped.expert_action()
    assert env.action_space.contains(a) and np.isfinite(a).all()
    env.close()
    same.close()


def test_track_force_replan_expert_delivers_and_replans(plan):
    env = gymnasium.make("slung/Track-v0", plan=plan, expert="replan", replan_options=FIXED)
    env.reset(seed=0)
    info = fly(env)
    assert info["is_success"] and info["termination"] == ""
    replanner = env.unwrapped.episodes.replanners.replanners[0]
    used = [r for r in replanner.log if np.isfinite(r.effective_at)]
    assert len(replanner.log) >= 10 and len(used) >= 10  # re-planned along the plan, and flew the new plans
    assert all(abs(r.effective_at - r.t - 0.05) < 1e-9 for r in used)  # the fixed delay
    # the expert's action is the re-planner's thrust: a new episode starts its re-planner again
    env.reset(seed=1)
    assert replanner.log == [] and replanner.plan is replanner._first
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("action", ["residual-force", "residual-tracker"])
def test_residual_modes_fly_the_replanner(action, plan):
    env = gymnasium.make("slung/Track-v0", plan=plan, action=action, expert="replan", replan_options=FIXED)
    env.reset(seed=0)
    assert fly(env)["is_success"]
    env.close()


def test_residual_base_is_computed_once_per_step(plan):
    """residual-force: the expert's correction and the step use the same base (its PID advances once)."""
    episodes = Episodes(Scenario.load("paper-sim2"), action="residual-force", plan=plan, expert="replan",
                        replan_options=FIXED)
    episodes.reset(np.random.default_rng(0))
    calls = []
    original = episodes._expert_force_action
    episodes._expert_force_action = lambda: calls.append(1) or original()
    for _ in range(3):
        episodes.step(episodes.expert_action())
    assert len(calls) == 3


def test_each_copy_has_its_own_replanner_and_clock(plan):
    episodes = Episodes(Scenario.load("paper-sim2"), num=2, plan=plan, expert="replan", replan_options=FIXED)
    episodes.reset(np.random.default_rng(0))
    for _ in range(8):
        episodes.step(episodes.expert_action())
    first, second = episodes.replanners.replanners
    assert first is not second and len(first.log) == len(second.log) == 1  # each re-planned at t = 0.1 s
    episodes.reset(np.random.default_rng(1), index=[1])  # copy 1 starts again, copy 0 flies on
    for _ in range(6):  # copy 1 at t = 0 .. 0.1 s, copy 0 at 0.16 .. 0.26 s
        episodes.step(episodes.expert_action())
    assert [r.t for r in first.log] == pytest.approx([0.1, 0.2])
    assert [r.t for r in second.log] == pytest.approx([0.1])


def test_moving_obstacles_are_given_where_they_are_now(plan, monkeypatch):
    scenario = Scenario.load("paper-sim2")
    moved = (dataclasses.replace(scenario.obstacles[0], velocity=(0.0, 0.5, 0.0)), *scenario.obstacles[1:])
    scenario = scenario.replace(obstacles=moved)
    seen = []
    monkeypatch.setattr(Replanner, "thrust", lambda self, t, *state: seen.append((t, state[4])) or np.zeros((3, 3)))
    expert = ReplanExpert(scenario, plan, 2, 0.02, 5.0, ReplanOptions())
    episodes = Episodes(scenario, num=2, plan=plan)
    episodes.reset(np.random.default_rng(0))
    expert.thrust(episodes.core.observed, np.array([0, 10]), np.ones((3, 3)))
    assert [t for t, _ in seen] == pytest.approx([0.0, 0.2])
    assert seen[1][1][0].center == pytest.approx((-1.4, -1.0 + 0.5 * 0.2))
    assert seen[1][1][1] == scenario.obstacles[1]


def test_a_diverged_copy_gets_the_fallback(plan):
    episodes = Episodes(Scenario.load("paper-sim2"), plan=plan)
    episodes.reset(np.random.default_rng(0))
    observed = dataclasses.replace(episodes.core.observed, payload=np.full((1, 3), np.nan))
    expert = ReplanExpert(episodes.scenario, plan, 1, 0.02, 5.0, ReplanOptions())
    hover = episodes.core.hover
    np.testing.assert_array_equal(expert.thrust(observed, np.array([0]), hover)[0], hover)
    assert expert.replanners[0].log == []


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"expert": "mpc"}, "expert"),
    ({"expert": "replan", "action": "setpoint"}, "expert"),
    ({"expert": "replan", "action": "residual"}, "expert"),
    ({"replan_options": {"delay": 0.05}}, "replan_options"),  # read by expert="replan" only
    ({"expert": "replan", "replan_options": [("delay", 0.05)]}, "replan_options"),
    ({"expert": "replan", "replan_options": {"dela": 0.05}}, "replan_options.dela"),
    ({"expert": "replan", "replan_options": {"delay": -1.0}}, "replan_options.delay"),
    ({"expert": "replan", "replan_options": {"period": 0}}, "replan_options.period"),
    ({"expert": "replan", "replan_options": {"obstacles": "psychic"}}, "replan_options.obstacles"),
    ({"expert": "replan", "replan_options": {"ipopt": 5}}, "replan_options.ipopt"),
    ({"expert": "replan", "replan_options": {"planner_options": {"steps": "many"}}},
     "replan_options.planner_options.steps"),
])
def test_bad_expert_options_name_the_field(kwargs, field, plan):
    with pytest.raises(ValidationError) as err:
        gymnasium.make("slung/Track-v0", plan=plan, **kwargs)
    assert err.value.field == field


def test_replan_options_take_a_dict_or_replan_options():
    assert check_replan_options(None) == ReplanOptions()
    assert check_replan_options({"delay": 0.05, "period": 0.2}) == ReplanOptions(delay=0.05, period=0.2)
    options = ReplanOptions(time_limit=0.3)
    assert check_replan_options(options) is options


def test_pettingzoo_replan_expert_actions(plan):
    env = slung.envs.parallel_env(scenario="paper-sim2", plan=plan, expert="replan", replan_options=FIXED)
    env.reset(seed=0)
    for _ in range(6):  # past the first re-plan at t = 0.1 s
        actions = env.expert_actions()
        assert set(actions) == set(env.agents)
        for agent, a in actions.items():
            assert a.shape == env.action_space(agent).shape == (3,) and env.action_space(agent).contains(a)
        env.step(actions)
    assert len(env.episodes.replanners.replanners[0].log) == 1
    with pytest.raises(ValidationError, match="expert"):
        slung.envs.parallel_env(scenario="paper-sim2", plan=plan, action="setpoint", expert="replan")
