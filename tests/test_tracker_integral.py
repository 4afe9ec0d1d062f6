"""The integral term on the payload error, one update rule for the re-planner and the envs:
action "residual-tracker-integral" (base = plan tracker + integral) and option observe_integral.

The plan is the hover stand-in made under the re-plans' options, so a Replanner takes it as its
first plan as it is (no NLP is built) and flies, with ``replan=False``, "tracker + integral".
"""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest

import slung.envs  # noqa: F401 - registers the ids
from slung import ValidationError
from slung.control import PayloadIntegral
from slung.data import load_solutions, solve_dataset
from slung.data.testing import replan_ready_options
from slung.envs import DISTURBANCES
from slung.envs.episodes import Episodes


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    out = tmp_path_factory.mktemp("integral") / "sols"
    solve_dataset("forest-3uav", out, count=1, expert="slung.data.testing:hover_expert", progress=False, workers=1,
                  options={"t_final": 1.0, "plan_options": replan_ready_options()})
    sols = load_solutions(out)
    plan = sols.plan(0)
    states = plan.states.copy()
    states[:, 0] += np.linspace(0.0, 0.3, len(states))  # a payload moving 0.3 m along x: the error changes
    return sols.scenario(0), dataclasses.replace(plan, states=states)


def _env(case, action="residual-tracker-integral", **kwargs):
    scenario, plan = case
    options = {**DISTURBANCES, "time_limit": 0.6, "wind_gust": 1.0, **kwargs}
    return gymnasium.make("slung/Track-v0", scenario=scenario, plan=plan, backend="analytic", action=action,
                          expert="replan", replan_options={"replan": False}, **options)


def test_update_rule_is_clipped_euler():
    integral = PayloadIntegral(2, 0.02, gain=6.0, limit=0.05)
    value = integral.update(np.array([[0.1, 0.0, -0.1], [1.0, 1.0, 1.0]]))
    np.testing.assert_allclose(value, [[0.012, 0.0, -0.012], [0.05, 0.05, 0.05]])
    integral.reset([1])
    np.testing.assert_allclose(integral.value[1], 0.0)
    np.testing.assert_allclose(integral.value[0], [0.012, 0.0, -0.012])


@pytest.mark.parametrize("flown", ["zero", "random"])
def test_env_integral_is_the_replanners_along_the_flight(case, flown):
    """Whatever flies (zero residual, or random corrections), the env's integral is the
    re-planner's after its update in the same state, the observation ends with it / (m_p g),
    and with ``replan=False`` the re-planner's thrust is the base: its label is zero."""
    env = _env(case, observe_integral=True)
    obs, _ = env.reset(seed=3)
    episodes = env.unwrapped.episodes
    replanner = episodes.replanners.replanners[0]
    rng = np.random.default_rng(0)
    seen = []
    done = False
    while not done:
        label = env.unwrapped.expert_action()
        np.testing.assert_allclose(episodes.integral.value[0], replanner.integral, atol=1e-12)
        np.testing.assert_allclose(obs[-3:], replanner.integral / episodes.weight, atol=1e-6)
        np.testing.assert_allclose(label, 0.0, atol=1e-6)
        seen.append(replanner.integral)
        action = np.zeros(env.action_space.shape, np.float32) if flown == "zero" else \
            rng.uniform(-0.5, 0.5, env.action_space.shape).astype(np.float32)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    assert len(seen) == 30 and np.abs(seen[-1]).max() > 1e-3  # the gusts and mass error built it up
    env.close()


@pytest.mark.parametrize("expert_integral", ["own", "base"])
def test_expert_integral_chooses_whose_integral_the_label_holds(case, expert_integral):
    """With the re-planner's integral made to differ from the env's, its label holds the
    difference ("own") or not ("base": the re-planner's thrust with the base's integral)."""
    env = _env(case, expert_integral=expert_integral)
    env.reset(seed=2)
    episodes = env.unwrapped.episodes
    for _ in range(5):
        env.step(env.unwrapped.expert_action())
    replanner = episodes.replanners.replanners[0]
    replanner._integral.value += 0.5  # N on every axis: what its own flight would have built
    label = env.unwrapped.expert_action()
    assert np.abs(episodes.integral.value - replanner.integral).min() > 0.4
    if expert_integral == "own":
        assert np.abs(label).min() > 0.05
    else:
        np.testing.assert_allclose(label, 0.0, atol=1e-6)
    env.close()


def test_zero_residual_is_tracker_plus_integral(case):
    """The base is the plan tracker's base (residual-tracker) plus the integral on every UAV."""
    a, b = _env(case), _env(case, action="residual-tracker")
    a.reset(seed=5)
    b.reset(seed=5)
    ea, eb = a.unwrapped.episodes, b.unwrapped.episodes
    for _ in range(20):
        zero = np.zeros(a.action_space.shape, np.float32)
        base_a, base_b = ea._residual_base(), eb._residual_base()
        integral = ea.integral_now()
        expected = eb.core.force_to_action(_force(eb, base_b) + integral[:, None])
        np.testing.assert_allclose(base_a, expected, atol=1e-6)
        a.step(zero)
        # b flies what a flies: the same states
        b.step(np.clip((base_a - base_b) / eb.config.residual_scale, -1, 1).reshape(b.action_space.shape)
               .astype(np.float32))
    assert np.abs(ea.integral.value).max() > 1e-3
    a.close()
    b.close()


def _force(episodes, action):
    """The thrusts (B, n, 3) N of a thrust action (the inverse of force_to_action, unclipped)."""
    core = episodes.core
    return core.u_zero + action * np.where(action >= 0.0, core.u_up, core.u_down)


def test_copies_keep_their_own_integral_through_a_partial_reset(case):
    scenario, plan = case
    episodes = Episodes(scenario, action="residual-tracker-integral", num=2, plan=plan,
                        config=slung.envs.EnvConfig(**{**DISTURBANCES, "wind_gust": 1.0}))
    episodes.reset(np.random.default_rng(0))
    for _ in range(10):
        episodes.step(np.zeros((2, 9)))
    episodes.integral_now()
    kept = episodes.integral.value[1].copy()
    episodes.reset(np.random.default_rng(1), index=[0])
    episodes.observation()
    np.testing.assert_array_equal(episodes.integral.value[1], kept)  # copy 1 did not step: no update
    assert not np.array_equal(episodes.integral.value[0], kept)


def test_the_observation_changes_only_when_asked(case):
    plain, seen = _env(case, action="residual-tracker"), _env(case, action="residual-tracker", observe_integral=True)
    assert seen.observation_space.shape[0] == plain.observation_space.shape[0] + 3
    assert _env(case).observation_space == plain.observation_space  # the mode alone keeps the layout
    plain.close()
    seen.close()


@pytest.mark.parametrize("kwargs, field", [({"observe_integral": 1}, "observe_integral"),
                                           ({"integral_gain": 5.0}, "integral_gain"),
                                           ({"expert_integral": "theirs"}, "expert_integral"),
                                           ({"action": "residual-tracker", "expert_integral": "base"},
                                            "expert_integral")])
def test_bad_integral_options_name_the_field(case, kwargs, field):
    with pytest.raises(ValidationError, match=field):
        _env(case, **kwargs)


def test_reach_has_no_plan_error_to_integrate(case):
    with pytest.raises(ValidationError, match="observe_integral"):
        gymnasium.make("slung/Reach-v0", scenario=case[0], observe_integral=True)


def test_no_residual_in_the_hold_when_asked(case):
    """residual_in_hold=False: from the plan's t_N (1 s, step 50) on the action is ignored."""
    a = _env(case, residual_in_hold=False, time_limit=1.3)
    b = _env(case, time_limit=1.3)
    a.reset(seed=4)
    b.reset(seed=4)
    rng = np.random.default_rng(1)
    for k in range(65):
        action = rng.uniform(-1, 1, a.action_space.shape).astype(np.float32)
        oa = a.step(action)[0]
        ob = b.step(action if k < 50 else np.zeros_like(action))[0]
        np.testing.assert_array_equal(oa, ob)
    a.close()
    b.close()


def test_card_metrics_need_the_same_episodes(tmp_path):
    from slung.errors import SlungError
    from slung.learn.tracking.card import evaluation_markdown
    from slung.learn.tracking.evaluate import EpisodeResult, summarise, write_json

    def row(name, index, seed, delivered=True):
        return EpisodeResult(name, f"s{index}", index, seed, 10, "", "", delivered, delivered, False, False,
                             0.1, 2.0, 1.0, 3.0, 0.02, 0.1)

    rows = [row(n, i, s) for n in ("student", "base") for i in (0, 1) for s in (0, 1)]
    meta = {"command": "slung evaluate tracking ...", "suite": "forest-3uav", "split": "test", "scenarios": [0, 1],
            "seeds": 2, "backend": "mujoco", "options": {}}
    write_json(tmp_path / "a.json", rows, summarise(rows), meta)
    text = evaluation_markdown([tmp_path / "a.json"], ["student", "base"])
    assert "| student | 4 |" in text and "| base | 4 |" in text and "2 scenarios x 2 seeds" in text
    write_json(tmp_path / "b.json", rows[:3] + rows[4:], summarise(rows), meta)  # the student flew one fewer
    with pytest.raises(SlungError, match="same episodes"):
        evaluation_markdown([tmp_path / "b.json"], ["student", "base"])
    with pytest.raises(SlungError, match="no rows of expert"):
        evaluation_markdown([tmp_path / "a.json"], ["student", "expert"])
