"""What an RL learner relies on: a reward that pays for flying well, a success flag, bounded
values under random actions, stable obstacle slots, SB3-style prediction, clean input errors."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest

import slung.envs  # noqa: F401 - registers the ids
from slung import Scenario, ValidationError
from slung.envs import task as tasks
from slung.envs.episodes import Episodes
from slung.envs.observe import OBS_BOUND, ObstacleSlots

MODES = ("force", "setpoint", "residual", "residual-force", "residual-tracker")


@pytest.fixture(scope="module")
def scenario():
    return Scenario.load("paper-sim2")


@pytest.fixture(scope="module")
def plan(sim2_plan):
    return sim2_plan  # tests/conftest.py: planned once per test session


def episode(env, policy, seed: int = 0) -> tuple[float, int, dict]:
    """(return, steps, last info) of one episode of ``policy(env, obs)``."""
    obs, _ = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(env, obs))
        total += reward
        steps += 1
        if terminated or truncated:
            return total, steps, info


def zero(env, obs):
    return np.zeros(env.action_space.shape, np.float32)


def expert(env, obs):
    return env.unwrapped.expert_action()


# ---- reward -----------------------------------------------------------------------------------
def test_progress_reward_ranks_the_expert_above_hover_above_an_early_failure(plan):
    env = gymnasium.make("slung/Track-v0", plan=plan)
    rng = np.random.default_rng(0)
    flown = {"expert": episode(env, expert), "hover": episode(env, zero),
             "random": episode(env, lambda e, o: rng.uniform(-1, 1, e.action_space.shape).astype(np.float32))}
    assert flown["expert"][2]["is_success"] and flown["hover"][2]["termination"] == ""
    assert flown["random"][2]["termination"] not in ("", "success")
    assert flown["expert"][0] > flown["hover"][0] + 10.0 > flown["random"][0] + 10.0, flown


def test_every_step_flown_is_worth_more_than_failing(plan):
    env = gymnasium.make("slung/Track-v0", plan=plan)
    rng = np.random.default_rng(1)
    env.reset(seed=1)
    cfg = env.unwrapped.episodes.config
    going_on, failing = [], []
    for _ in range(800):
        _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        (failing if terminated else going_on).append(reward)
        if terminated or truncated:
            env.reset()
    # only the action penalty and a step away from the goal (the progress term, capped) are negative
    floor = cfg.w_action * cfg.control_dt + cfg.w_progress * cfg.divergence_speed * cfg.control_dt / 2.8
    assert failing and min(going_on) >= -floor
    assert max(failing) < min(going_on) - 0.9 * cfg.failure_penalty


def test_reach_arrival_pays_at_least_what_hovering_on_at_the_goal_would(scenario, plan):
    eps = Episodes(scenario, "reach", "analytic", "force", 1, plan=plan)
    cfg, steps_left = eps.config, np.array([eps.limit_steps - 10])
    snap = eps.core.snapshot if eps.core.snapshot is not None else None
    eps.reset(np.random.default_rng(0))
    snap = eps.core.snapshot
    terms = tasks.rewards(snap, scenario, cfg, np.zeros((1, 9)), np.array([tasks.SUCCESS]), None,
                          np.array([True]), np.zeros(1), steps_left)
    assert terms["success"][0] >= cfg.success_bonus + steps_left[0] * cfg.w_goal * cfg.control_dt


def test_legacy_reward_is_kept_as_an_option(plan):
    env = gymnasium.make("slung/Track-v0", plan=plan, reward="legacy")
    _, _, info = episode(env, expert)
    terms = info["reward_terms"]
    assert "progress" not in terms and terms["tracking"] < 0 and terms["success"] == 0.0
    with pytest.raises(ValidationError, match="reward"):
        gymnasium.make("slung/Track-v0", plan=plan, reward="dense")


# ---- success ----------------------------------------------------------------------------------
@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
@pytest.mark.parametrize("env_id", ["slung/Track-v0", "slung/Reach-v0"])
def test_is_success_at_the_end_of_every_task_and_backend(env_id, backend, plan):
    env = gymnasium.make(env_id, plan=plan, backend=backend)
    _, _, info = episode(env, expert)
    assert info["is_success"] is True, info
    if env_id == "slung/Reach-v0":
        assert info["termination"] == "success"
    _, _, info = episode(env, lambda e, o: np.ones(e.action_space.shape, np.float32))
    assert info["is_success"] is False and info["termination"] != ""


def test_is_success_is_the_tracking_evaluations_delivery(scenario, plan):
    from slung.learn.tracking.evaluate import fly, tracker_controller

    for seed in (0, 3):
        result = fly(tracker_controller("analytic"), scenario, plan, seed, {"disturbances": "default"})
        env = gymnasium.make("slung/Track-v0", plan=plan, action="residual-tracker", disturbances="default")
        _, _, info = episode(env, zero, seed)
        assert info["is_success"] == result.delivered


def test_delivery_needs_the_whole_settle_window_close():
    window = tasks.DeliveryWindow(2, 3)
    for d in ([0.2, 0.0], [0.0, 0.0], [0.0, 0.0], [0.1, 0.0]):
        window.add(np.array(d))
    mean = window.mean()  # the last three distances
    assert mean == pytest.approx([0.1 / 3, 0.0])
    assert list(tasks.delivered(mean, np.array([True, False]))) == [True, False]


# ---- numerical safety -------------------------------------------------------------------------
def test_near_vertical_cable_ends_the_episode_with_its_own_reason(scenario, plan):
    eps = Episodes(scenario, "track", "analytic", "force", 1, plan=plan)
    eps.reset(np.random.default_rng(0))
    x = eps.core.states()
    x[0, 4] = math.radians(84.0)  # cable 0's elevation, above the 80 deg bound, below the singular 90
    eps.core.reset(x, np.array([0]))
    _, terminated, _, info = eps.step(np.zeros((1, 9)))
    one = eps.info_of(info, 0)
    assert terminated[0] and one["termination"] == "cable_vertical" and one["reward_terms"]["failure"] < 0


@pytest.mark.parametrize("env_id", ["slung/Track-v0", "slung/Reach-v0"])
def test_random_actions_keep_every_value_finite_and_bounded(env_id, plan):
    modes = MODES if env_id == "slung/Track-v0" else ("force", "setpoint")
    for action in modes:  # 2e4 batched steps in all, resets included
        env = gymnasium.make_vec(env_id, num_envs=100, vectorization_mode="vector_entry_point", plan=plan,
                                 action=action, time_limit=0.6)
        rng = np.random.default_rng(2)
        env.reset(seed=2)
        ends = 0
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)
            for _ in range(20000 // (100 * len(modes))):
                obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
                assert np.isfinite(obs).all() and np.abs(obs).max() <= OBS_BOUND
                assert np.isfinite(reward).all() and np.abs(reward).max() <= env.unwrapped.reward_bound
                ends += int((terminated | truncated).sum())
        assert ends > 0


def test_a_diverged_state_gives_bounded_observations_and_reward(scenario, plan):
    eps = Episodes(scenario, "track", "analytic", "force", 1, plan=plan)
    eps.reset(np.random.default_rng(0))
    x = eps.core.states()
    x[0, eps.core.scenario.system.nq:eps.core.scenario.system.nq + 3] = 5.2e9  # payload velocity m/s
    eps.core.reset(x, np.array([0]))
    reward, terminated, _, info = eps.step(np.zeros((1, 9)))
    assert np.abs(eps.observation()).max() <= OBS_BOUND and np.abs(eps.agent_observations()).max() <= OBS_BOUND
    assert terminated[0] and abs(reward[0]) <= eps.reward_bound
    assert eps.info_of(info, 0)["termination"] == "divergence"


def test_sticky_obstacle_slots_do_not_jump_when_two_obstacles_swap_places(scenario):
    obstacles = scenario.obstacles
    # a walk past the obstacles, all of them in the slots: their order in distance changes on the
    # way, the set does not
    points = np.stack([np.linspace(-0.5, 2.5, 301), np.linspace(0.5, -0.8, 301), np.full(301, 0.8)], -1)
    jumps = {}
    for mode in ("sticky", "nearest"):
        slots = ObstacleSlots(1, obstacles, len(obstacles), mode)
        values = np.stack([slots(p[None].astype(np.float32))[0].reshape(-1, 4) for p in points])
        step = np.linalg.norm(np.diff(values[..., :3], axis=0), axis=-1)  # (300, K) m per slot
        jumps[mode] = step.max()
    assert jumps["nearest"] > 0.5  # nearest-first: a slot switches obstacle mid-walk
    assert jumps["sticky"] < 0.1, jumps  # a slot only moves with the point (1 cm steps)


def test_sticky_slots_fade_as_the_nearest_set_changes(scenario):
    # K = 2 of 5 obstacles: the set changes on the way, each slot's values stay continuous
    points = np.stack([np.linspace(-2.5, 2.5, 501), np.linspace(0.5, -1.0, 501), np.full(501, 0.8)], -1)
    sticky, nearest = ObstacleSlots(1, scenario.obstacles, 2, "sticky"), ObstacleSlots(1, scenario.obstacles, 2, "nearest")
    got = np.stack([sticky(p[None].astype(np.float32))[0].reshape(2, 4) for p in points])
    ref = np.stack([nearest(p[None].astype(np.float32))[0].reshape(2, 4) for p in points])
    assert np.linalg.norm(np.diff(ref[..., :3], axis=0), axis=-1).max() > 0.5
    assert np.linalg.norm(np.diff(got, axis=0), axis=-1).max() < 0.15  # 1 cm steps
    assert ((got[..., 3] >= 0) & (got[..., 3] <= 1)).all() and (got[..., 3] == 1).mean() > 0.5


def test_sticky_slots_hold_the_nearest_set(scenario, rng):
    slots = ObstacleSlots(50, scenario.obstacles, 3, "sticky")
    for _ in range(5):
        points = rng.uniform([-2.5, -2, 0], [2.5, 2, 2], (50, 3)).astype(np.float32)
        values = slots(points).reshape(50, 3, 4)
        nearest = slung.envs.observe.nearest_obstacles(points, scenario.obstacles, 3).reshape(50, 3, 4)
        full = values[..., 3] == 1  # a slot at full weight shows one of the nearest set
        got = np.linalg.norm(values[..., :3], axis=-1)
        want = np.linalg.norm(nearest[..., :3], axis=-1)
        assert all(np.isclose(got[p, s], want[p], atol=1e-6).any() for p, s in zip(*np.nonzero(full)))
        assert full.mean() > 0.5


def test_sticky_slots_of_a_few_points_equal_the_batched_form(scenario, rng):
    # few points go through a loop in Python numbers (float64), many through array operations (in
    # the points' float32): the same walk through both gives the same assignment and values to
    # float32 rounding (a weight's slope, 1 / SLOT_FADE, doubles it), boxes and moving obstacles included
    from slung.model.geometry import Box

    obstacles = (*scenario.obstacles, Box(center=(0.5, 1.0, 0.6), half_size=(0.3, 0.2, 0.6), velocity=(0.0, -0.4, 0.0)))
    few, many = ObstacleSlots(3, obstacles, 3), ObstacleSlots(12, obstacles, 3)
    start = rng.uniform([-2.5, -2, 0], [2.5, 2, 2], (3, 3))
    for step in range(60):
        points = (start + 0.05 * step * np.array([1.0, -0.5, 0.1])).astype(np.float32)
        times = np.full(3, 0.1 * step)
        got = few(points, times)
        want = many(np.tile(points, (4, 1)), np.tile(times, 4))[:3]
        np.testing.assert_array_equal(few.slot, many.slot[:3])
        np.testing.assert_allclose(got, want, atol=1e-5)
    assert (few.slot >= 0).all() and len(np.unique(few.slot[0])) == 3


# ---- conventions ------------------------------------------------------------------------------
def test_force_mode_zero_action_hovers(plan):
    env = gymnasium.make("slung/Reach-v0", plan=plan)
    obs, _ = env.reset(seed=0)
    for _ in range(150):  # 3 s
        obs2, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert not terminated
    assert np.linalg.norm(obs2[:3] - obs[:3]) < 0.1 and np.linalg.norm(obs2[3:6]) < 0.1


@pytest.mark.parametrize("action", MODES)
def test_expert_action_flies_the_expert_in_every_mode(action, plan):
    env = gymnasium.make("slung/Track-v0", plan=plan, action=action)
    obs, _ = env.reset(seed=0)
    first = env.unwrapped.expert_action()
    assert first.shape == env.action_space.shape and np.abs(first).max() <= 1.0
    if action in ("force", "setpoint", "residual-tracker"):
        assert np.abs(first).max() > 0  # a real action, not a placeholder
    _, _, info = episode(env, expert)
    assert info["is_success"], info


def test_reach_expert_without_a_plan_plans_it(plan):
    env = gymnasium.make("slung/Reach-v0")  # no plan=: planned (cached) on the first call
    env.reset(seed=0)
    action = env.unwrapped.expert_action()
    assert action.shape == env.action_space.shape and np.abs(action).max() > 0


@pytest.mark.parametrize("env_id", ["slung/Track-v0", "slung/Reach-v0"])
def test_reset_info_is_that_of_the_reset_state(env_id, plan):
    env = gymnasium.make(env_id, plan=plan)
    obs, info = env.reset(seed=0)
    assert info["cost"] == pytest.approx(sum(info["costs"].values())) and info["cost"] > 0  # start tension
    assert info["payload_error"] == pytest.approx(np.linalg.norm(obs[:3]), abs=1e-5)
    _, _, _, _, step_info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert set(info) == set(step_info) and set(info["reward_terms"]) == set(step_info["reward_terms"])


def test_render_modes_are_truthful_and_sizes_pass_through_make(plan):
    from slung.envs.render import gl_available

    env = gymnasium.make("slung/Track-v0", plan=plan)
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert slung.envs.TransportParallelEnv.metadata["render_modes"] == ["rgb_array"]
    with pytest.raises(ValidationError, match="render_mode"):  # analytic: no viewer (gymnasium.make
        slung.envs.TrackEnv(plan=plan, render_mode="human")  # would wrap rgb_array in HumanRendering)
    for bad in ({"width": 0}, {"height": 1.5}, {"camera": "side"}):
        with pytest.raises(ValidationError, match=next(iter(bad))):
            gymnasium.make("slung/Track-v0", plan=plan, render_mode="rgb_array", **bad)
    if not gl_available():
        pytest.skip("rendering needs an OpenGL context")
    env = gymnasium.make("slung/Track-v0", plan=plan, render_mode="rgb_array", width=160, height=120, camera="top")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3)
    renderer = env.unwrapped._renderer
    path, renderer.path = renderer.path, None
    without = env.render()
    renderer.path = path
    assert (frame != without).any(axis=-1).sum() > 20  # the planned path is drawn


def test_evaluate_policy_runs_a_shipped_policy():
    from stable_baselines3.common.evaluation import evaluate_policy

    policy = slung.policies.load("track-ppo-tracker-forest-3uav")
    env = policy.make_env(scenario="paper-sim2", backend="analytic")
    mean, std = evaluate_policy(policy, env, n_eval_episodes=2)
    assert np.isfinite(mean) and np.isfinite(std)
    action, state = policy.predict(np.zeros((2, policy.obs_size), np.float32), None, np.ones(2, bool))
    assert action.shape == (2, policy.act_size) and state is None


def test_shipped_policies_keep_their_nearest_first_slots():
    policy = slung.policies.load("track-ppo-tracker-forest-3uav")
    assert "obstacle_slots" not in policy.env_kwargs  # written before the option existed
    env = policy.make_env(scenario="paper-sim2", backend="analytic")
    assert env.unwrapped.episodes.config.obstacle_slots == "nearest"


# ---- bad input (one test per defect) ----------------------------------------------------------
def test_a_ragged_list_action_names_the_field(plan):
    env = gymnasium.make("slung/Track-v0", plan=plan).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValidationError, match="action"):
        env.step([[0.0, 0.0, 0.0], [0.0, 0.0], [0.0]])


def test_pettingzoo_step_none_names_the_field(plan):
    env = slung.envs.parallel_env(plan=plan)
    env.reset(seed=0)
    with pytest.raises(ValidationError, match="actions"):
        env.step(None)


@pytest.mark.parametrize("seed", [-1, 1.5, "abc", True])
@pytest.mark.parametrize("kind", ["gym", "vector", "pettingzoo"])
def test_bad_reset_seeds_name_the_field(kind, seed, plan):
    if kind == "gym":
        env = gymnasium.make("slung/Track-v0", plan=plan).unwrapped
    elif kind == "vector":
        env = gymnasium.make_vec("slung/Track-v0", num_envs=2, vectorization_mode="vector_entry_point", plan=plan)
    else:
        env = slung.envs.parallel_env(plan=plan)
    with pytest.raises(ValidationError, match="seed"):
        env.reset(seed=seed)
    env.reset(seed=np.int64(3))  # a numpy integer is a seed


def test_unknown_reset_options_are_refused_or_said(plan):
    env = gymnasium.make("slung/Track-v0", plan=plan).unwrapped
    with pytest.raises(ValidationError, match="options"):
        env.reset(options={"difficulty": 3})
    env.reset(options={})  # an empty dict is fine (Gymnasium's checker passes one)
    par = slung.envs.parallel_env(plan=plan)
    with pytest.warns(UserWarning, match="difficulty"):  # PettingZoo's API test passes an arbitrary key
        par.reset(options={"difficulty": 3})


# ---- the long bars (python benchmarks/env_random_steps.py prints the same figures) ----------------
def _random_steps(env_id: str, backend: str, action: str, steps: int, envs: int) -> int:
    env = gymnasium.make_vec(env_id, num_envs=envs, vectorization_mode="vector_entry_point", backend=backend,
                             action=action)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    bound, ends = env.unwrapped.reward_bound, 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for _ in range(steps // envs):
            obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            assert np.isfinite(obs).all() and np.abs(obs).max() <= OBS_BOUND
            assert np.isfinite(reward).all() and np.abs(reward).max() <= bound
            ends += int((terminated | truncated).sum())
    return ends


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["slung/Track-v0", "slung/Reach-v0"])
def test_a_million_random_steps_of_the_batched_analytic_env(env_id):
    modes = ("force", "setpoint")
    assert sum(_random_steps(env_id, "analytic", m, 1_000_000 // len(modes), 1000) for m in modes) > 1000


@pytest.mark.slow
def test_a_hundred_thousand_random_mujoco_steps():
    assert _random_steps("slung/Track-v0", "mujoco", "force", 100_000, 10) > 100
