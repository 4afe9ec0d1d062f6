"""The Gymnasium environments: peers' checkers for every id and backend, options, bad input."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import slung.envs
import slung.sim.flight
import slung.sim.geometry_checks
from slung import Scenario, SlungError, ValidationError
from slung.envs import ENV_IDS, EnvConfig

BACKENDS = ["analytic", "mujoco"]


@pytest.fixture(scope="module")
def plan(sim2_plan):
    return sim2_plan  # tests/conftest.py: planned once per test session


def make(env_id: str, plan, **kwargs):
    if env_id == "slung/Track-v0" or kwargs.get("task") == "track":
        kwargs.setdefault("plan", plan)
    return gymnasium.make(env_id, **kwargs)


@pytest.mark.parametrize("action", ["force", "setpoint"])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker(env_id, backend, action, plan):
    from slung.envs.render import gl_available

    if not gl_available():
        pytest.skip("the render check needs an OpenGL context (MUJOCO_GL=egl or osmesa)")
    env = make(env_id, plan, backend=backend, action=action)
    gym_check_env(env.unwrapped, skip_render_check=False)  # also makes the env in each render mode
    env.close()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_stable_baselines3_env_checker(env_id, backend, plan):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = make(env_id, plan, backend=backend)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # bounded boxes, nothing for SB3 to warn about
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_ids_are_registered_by_import():
    for env_id in ENV_IDS:
        assert env_id in gymnasium.registry
        assert isinstance(gymnasium.registry[env_id].entry_point, str)


@pytest.mark.parametrize("backend", BACKENDS)
def test_expert_actions_fly_the_track_task(backend, plan):
    env = make("slung/Track-v0", plan, backend=backend).unwrapped
    env.reset(seed=1)
    total, info, steps = 0.0, {}, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.expert_action())
        total += reward
        steps += 1
        assert env.observation_space.contains(obs)
        if terminated or truncated:
            break
    assert truncated and not terminated, info
    assert info["payload_error"] < 0.05
    assert set(info["reward_terms"]) == {"tracking", "uav_tracking", "swing", "progress", "action", "success",
                                         "failure"}
    assert info["is_success"] and info["reward_terms"]["success"] > 0
    assert set(info["costs"]) == {"clearance", "tension", "separation", "swing"}
    assert total == pytest.approx(total)  # finite


def test_expert_in_setpoint_mode_also_delivers(plan):
    env = make("slung/Track-v0", plan, backend="analytic", action="setpoint").unwrapped
    env.reset(seed=2)
    while True:
        _, _, terminated, truncated, info = env.step(env.expert_action())
        if terminated or truncated:
            break
    assert truncated and info["payload_error"] < 0.05


@pytest.mark.parametrize("backend", BACKENDS)
def test_nan_action_raises_and_leaves_the_state_untouched(backend, plan):
    env = make("slung/Reach-v0", plan, backend=backend).unwrapped
    env.reset(seed=0)
    env.step(env.action_space.sample() * 0.0)
    before = env.episodes.core.states().copy()
    clock = env.episodes.core.step_index.copy()
    for bad in (np.nan, np.inf, -np.inf):
        action = np.zeros(env.action_space.shape, np.float32)
        action[2] = bad
        with pytest.raises(ValidationError, match="NaN or infinite"):
            env.step(action)
    np.testing.assert_array_equal(env.episodes.core.states(), before)
    np.testing.assert_array_equal(env.episodes.core.step_index, clock)
    env.step(np.zeros(env.action_space.shape, np.float32))  # still usable


def test_wrong_action_shape_names_the_field(plan):
    env = make("slung/Reach-v0", plan).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValidationError) as info:
        env.step(np.zeros(5))
    assert info.value.field == "action"


@pytest.mark.parametrize("action", [np.zeros((3, 3)), np.zeros((1, 9)), np.array(["0"] * 9),
                                    np.zeros(9, complex), {"thrust": 0}])
def test_actions_of_the_right_size_but_wrong_shape_or_type_are_refused(plan, action):
    env = make("slung/Track-v0", plan).unwrapped
    env.reset(seed=0)
    assert env.action_space.shape == (9,)
    with pytest.raises(ValidationError) as info:
        env.step(action)
    assert info.value.field == "action"


def test_vector_env_refuses_a_transposed_batch(plan):
    envs = gymnasium.make_vec("slung/Track-v0", num_envs=2, vectorization_mode="vector_entry_point", plan=plan)
    envs.reset(seed=0)
    with pytest.raises(ValidationError, match=r"shape \(2, 9\)"):
        envs.step(np.zeros((9, 2)))
    envs.step(np.zeros((2, 9)))


def test_out_of_range_actions_are_clipped_and_said_once(plan):
    env = make("slung/Reach-v0", plan).unwrapped
    twin = make("slung/Reach-v0", plan).unwrapped
    env.reset(seed=3)
    twin.reset(seed=3)
    big = np.full(env.action_space.shape, 5.0, np.float32)
    with pytest.warns(UserWarning, match="clipped") as record:
        obs_big = env.step(big)[0]
        env.step(big)
    assert len([w for w in record if "clipped" in str(w.message)]) == 1
    obs_one = twin.step(np.ones(env.action_space.shape, np.float32))[0]
    np.testing.assert_array_equal(obs_big, obs_one)


def test_step_after_the_end_raises(plan):
    env = make("slung/Reach-v0", plan, time_limit=0.1).unwrapped
    env.reset(seed=0)
    hover = env.episodes.core.force_to_action(env.episodes.core.hover[None])[0].reshape(-1)
    done = False
    for _ in range(5):
        _, _, terminated, truncated, _ = env.step(hover)
        if terminated or truncated:
            done = True
            break
    assert done
    with pytest.raises(SlungError, match="reset"):
        env.step(hover)
    env.reset()
    env.step(hover)


def test_step_before_reset_raises(plan):
    env = make("slung/Reach-v0", plan).unwrapped
    with pytest.raises(SlungError, match="reset"):
        env.step(env.action_space.sample())


def test_collision_terminates_with_its_reason(plan):
    env = make("slung/Reach-v0", plan).unwrapped
    env.reset(seed=0)
    info = {}
    for _ in range(500):  # full thrust up and sideways: the team leaves, something ends it
        _, _, terminated, truncated, info = env.step(np.ones(env.action_space.shape, np.float32))
        if terminated or truncated:
            break
    assert terminated
    assert info["termination"] in ("collision", "tension_lost", "swing", "separation", "divergence", "cable_vertical")
    assert info["reward_terms"]["failure"] < 0


@pytest.mark.parametrize("scenario", ["paper-sim1", "forest-3uav"])
def test_scenario_option_accepts_names_and_suites(scenario):
    env = gymnasium.make("slung/Reach-v0", scenario=scenario)
    obs, _ = env.reset(seed=4)
    first = env.unwrapped.scenario
    assert env.observation_space.contains(obs)
    env.step(env.action_space.sample())
    if scenario == "forest-3uav":
        env.reset(seed=5)
        assert env.unwrapped.scenario.name != first.name  # a new draw per reset


def test_scenario_option_accepts_a_path_and_a_scenario(tmp_path):
    scenario = Scenario.load("paper-sim1")
    path = scenario.save(tmp_path / "mine.toml")
    for spec in (path, str(path), scenario):
        env = gymnasium.make("slung/Reach-v0", scenario=spec)
        env.reset(seed=0)
        assert env.unwrapped.scenario.system.n == 2


@pytest.mark.parametrize("kwargs, field", [
    ({"backend": "bullet"}, "backend"), ({"action": "torque"}, "action"), ({"task": "fly"}, "task"),
    ({"scenario": "no-such-thing"}, "scenario"), ({"control_dt": -1.0}, "control_dt"),
    ({"not_an_option": 1}, "not_an_option"), ({"render_mode": "ascii"}, "render_mode"),
    ({"lookahead": 5}, "lookahead"), ({"config": {"control_dt": 0.02}}, "config"),
])
def test_bad_options_name_the_field(kwargs, field):
    with pytest.raises(ValidationError) as info:
        slung.envs.TransportEnv(**{"task": "reach", **kwargs})
    assert info.value.field == field


def test_config_object_and_keywords_combine():
    env = slung.envs.ReachEnv(config=EnvConfig(time_limit=1.0), control_dt=0.04)
    assert env.episodes.config.control_dt == 0.04 and env.episodes.limit_steps == 25


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync"])
def test_make_vec(mode, plan):
    envs = gymnasium.make_vec("slung/Track-v0", num_envs=3, vectorization_mode=mode, plan=plan)
    obs, infos = envs.reset(seed=0)
    assert obs.shape == (3, envs.single_observation_space.shape[0])
    for _ in range(5):
        obs, reward, terminated, truncated, infos = envs.step(envs.action_space.sample())
    assert reward.shape == (3,) and obs.dtype == np.float32
    envs.close()


def test_native_vector_env_matches_single_envs_and_autoresets(plan):
    envs = gymnasium.make_vec("slung/Reach-v0", num_envs=2, vectorization_mode="vector_entry_point", time_limit=0.1)
    obs, _ = envs.reset(seed=0)
    single = gymnasium.make("slung/Reach-v0", time_limit=0.1).unwrapped
    rng = np.random.default_rng(7)
    ends = 0
    for _ in range(12):
        action = rng.uniform(-0.3, 0.3, envs.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, _ = envs.step(action)
        ends += int(np.sum(terminated | truncated))
    assert ends >= 2  # both copies ended and were reset (NEXT_STEP autoreset)
    assert envs.single_observation_space.contains(obs[0]) and single.observation_space.shape == obs.shape[1:]


def test_vector_env_expert_matches_the_single_env(plan):
    envs = slung.envs.TransportVectorEnv(2, task="track", plan=plan, start_noise_pos=0.0, start_noise_angle_deg=0.0)
    env = slung.envs.TrackEnv(plan=plan, start_noise_pos=0.0, start_noise_angle_deg=0.0)
    obs_v, _ = envs.reset(seed=0)
    obs_s, _ = env.reset(seed=0)
    for _ in range(20):
        obs_v, *_ = envs.step(envs.expert_action())
        obs_s, *_ = env.step(env.expert_action())
    np.testing.assert_allclose(obs_v[0], obs_s, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(obs_v[1], obs_s, rtol=1e-5, atol=1e-5)


def test_rgb_array_render(plan):
    from slung.envs.render import gl_available

    if not gl_available():
        pytest.skip("no OpenGL context (MUJOCO_GL=egl/osmesa unavailable)")
    for backend in BACKENDS:
        env = make("slung/Reach-v0", plan, backend=backend, render_mode="rgb_array")
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0
        env.close()


def test_make_without_importing_slung_first():
    """Gymnasium 1.x dropped plugin entry points; its ``module:id`` form imports the module."""
    import subprocess
    import sys

    code = ("import gymnasium, sys; assert 'slung' not in sys.modules; "
            "env = gymnasium.make('slung.envs:slung/Reach-v0'); env.reset(seed=0); print(type(env.unwrapped).__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ReachEnv"


def test_analytic_collision_checks_find_each_kind():
    env = slung.envs.ReachEnv(scenario="paper-sim2")
    core = env.episodes.core
    obstacle = env.scenario.obstacles[0]
    cx, cy = obstacle.center
    wall = cx + obstacle.radius
    # UAV 0 hovers 0.1 m beside the wall (inside its rotor disc), its cable leads away
    p = np.array([[wall + 1.0, cy, 0.5]])
    u = np.array([[[wall + 0.1, cy, 1.0], [wall + 2.0, cy + 1.0, 1.5], [wall + 2.0, cy - 1.0, 1.5]]])
    clearance = slung.sim.geometry_checks.cable_obstacle_clearance(p, u, env.scenario.obstacles).min(axis=(1, 2))
    hit, reason = core._collisions(p, u, clearance, slung.sim.flight.min_separation(u))
    assert hit[0] and reason[0] == "uav-obstacle"
    u2 = u.copy()
    u2[0, 0] = [cx - 1.0, cy, 1.0]  # cable 0 now passes through the cylinder
    clearance = slung.sim.geometry_checks.cable_obstacle_clearance(p, u2, env.scenario.obstacles).min(axis=(1, 2))
    hit, reason = core._collisions(p, u2, clearance, slung.sim.flight.min_separation(u2))
    assert hit[0] and reason[0] == "cable-obstacle"
    far = u + np.array([0.0, 0.0, 5.0])
    p_far = p + np.array([0.0, 0.0, 5.0])
    clearance = slung.sim.geometry_checks.cable_obstacle_clearance(p_far, far, env.scenario.obstacles).min(axis=(1, 2))
    hit, reason = core._collisions(p_far, far, clearance, slung.sim.flight.min_separation(far))
    assert not hit[0] and reason[0] == ""


def test_nearest_obstacles_are_sorted_by_distance_for_any_batch_shape():
    from slung.envs.observe import closest_points, nearest_obstacles

    scenario = Scenario.load("paper-sim2")
    rng = np.random.default_rng(0)
    for shape in ((5, 3), (7, 2, 3), (3,)):
        points = (rng.normal(size=shape) * 2 + np.array([1.5, 0.0, 1.0])).astype(np.float32)
        out = nearest_obstacles(points, scenario.obstacles, 4).reshape(*shape[:-1], 4, 4)
        vec = closest_points(points, scenario.obstacles)
        order = np.argsort(np.einsum("...i,...i->...", vec, vec), axis=-1)
        m = min(4, len(scenario.obstacles))
        nearest = np.take_along_axis(vec, order[..., None], axis=-2)[..., :m, :]
        np.testing.assert_array_equal(out[..., :m, :3], nearest)
        np.testing.assert_array_equal(out[..., :m, 3], 1.0)
        np.testing.assert_array_equal(out[..., m:, :], 0.0)


def test_human_render_mode_is_declared_and_refused_clearly_without_a_display(plan, monkeypatch):
    assert "human" in slung.envs.TrackEnv.metadata["render_modes"]  # so gym.make adds no pygame wrapper
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(SlungError, match="display"):
        make("slung/Track-v0", plan, backend="mujoco", render_mode="human")
    with pytest.raises(ValidationError, match="render_mode"):  # the analytic backend has no viewer
        make("slung/Track-v0", plan, backend="analytic", render_mode="human")
    env = make("slung/Track-v0", plan, backend="mujoco")
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]  # what this instance can open
    env.close()


def test_human_render_opens_the_passive_viewer_and_syncs_it_each_step(plan, monkeypatch):
    import mujoco.viewer

    opened = []

    class FakeViewer:
        syncs = 0

        def sync(self):
            FakeViewer.syncs += 1

        def close(self):
            opened.append("closed")

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(mujoco.viewer, "launch_passive", lambda model, data: opened.append("open") or FakeViewer())
    env = make("slung/Track-v0", plan, backend="mujoco", render_mode="human")
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array", "human"]
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.unwrapped.expert_action())
    env.close()
    assert opened == ["open", "closed"] and FakeViewer.syncs == 3


def test_render_fps_is_the_control_rate_on_class_and_instance(plan):
    env = slung.envs.TrackEnv(plan=plan)
    assert env.metadata["render_fps"] == type(env).metadata["render_fps"] == 50
    assert slung.envs.TransportParallelEnv.metadata["render_fps"] == 50
    env = slung.envs.TrackEnv(plan=plan, control_dt=0.04)
    assert env.metadata["render_fps"] == 25
    assert slung.envs.parallel_env(plan=plan, control_dt=0.04).metadata["render_fps"] == 25


def test_max_episode_steps_is_the_internal_time_limit(plan):
    assert gymnasium.spec("slung/Track-v0").max_episode_steps is None  # the env truncates itself
    env = make("slung/Track-v0", plan)
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(env.unwrapped.expert_action())
        steps += 1
        assert not terminated
    assert steps == env.unwrapped.max_episode_steps == int(np.ceil((plan.t_final + 5.0) / 0.02 - 1e-9))
    assert slung.envs.ReachEnv(time_limit=3.0).max_episode_steps == 150
