"""Disturbances (wind, model mismatch, sensor noise), the residual action mode, the
``solutions=`` scenario pool and the tracking infos of the environments."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import slung  # noqa: F401 - registers the ids
from slung import Scenario, ValidationError
from slung.data import solve_dataset
from slung.envs import DISTURBANCES, EnvConfig
from slung.sim import AnalyticSim, MujocoSim
from slung.sim.analytic import FastModel

HOVER = "slung.data.testing:hover_expert"


def _start(scenario):
    return np.concatenate([scenario.start.q(), np.zeros(scenario.system.nq)])


def _hover(scenario):
    sys = scenario.system
    return sys.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta)).reshape(sys.n, 3)


def test_payload_force_acts_like_extra_gravity_on_the_payload():
    """A downward payload force m_p d plus downward UAV forces m_i d is gravity g + d."""
    sys = Scenario.load("paper-sim2").system
    heavier = dataclasses.replace(sys, g=sys.g + 0.7)
    rng = np.random.default_rng(0)
    x = _start(Scenario.load("paper-sim2")) + rng.normal(0, 0.05, sys.nx)
    u = rng.normal(0, 2, sys.nu) + 10.0
    du = -0.7 * np.repeat(np.asarray(sys.uav_mass), 3) * np.tile([0, 0, 1.0], sys.n)
    f_p = np.array([0.0, 0.0, -0.7 * sys.payload_mass])
    qdd, tension = FastModel(sys).columns(x[:, None], (u + du)[:, None], f_p[:, None])
    qdd_ref, tension_ref = FastModel(heavier).columns(x[:, None], u[:, None])
    np.testing.assert_allclose(qdd, qdd_ref, atol=1e-10)
    np.testing.assert_allclose(tension, tension_ref, atol=1e-10)


def test_per_copy_cable_lengths_place_the_uavs():
    scenario = Scenario.load("paper-sim2")
    sim = AnalyticSim(scenario.system, 2)
    lengths = np.array([[1.4, 1.5, 1.6], [1.5, 1.5, 1.5]])
    sim.set_parameters([0.3, 0.5], lengths)
    sim.set_state(np.tile(_start(scenario), (2, 1)))
    dist = np.linalg.norm(sim.uav_positions() - sim.payload_position()[:, None], axis=-1)
    np.testing.assert_allclose(dist, lengths, atol=1e-12)
    sim.step(np.tile(_hover(scenario).reshape(-1), (2, 1)))
    # the same thrusts hold the nominal 0.41 kg payload: a lighter one rises, a heavier one falls
    assert sim.payload_velocity()[0, 2] > 0 > sim.payload_velocity()[1, 2]
    with pytest.raises(ValidationError, match="payload_mass"):
        sim.set_parameters([0.3, -1.0], lengths)


def test_wind_and_mismatch_agree_between_the_backends():
    """Constant wind on every body and other masses/lengths: analytic and MuJoCo payloads stay
    within 2 cm over 1 s (as the undisturbed parity test)."""
    scenario = Scenario.load("paper-sim2")
    lengths = np.array([1.45, 1.5, 1.53])
    analytic = AnalyticSim(scenario.system, 1, dt=0.002, substeps=10)
    analytic.set_parameters([0.5], lengths[None])
    mj = MujocoSim(scenario, control_dt=0.02)
    mj.set_parameters(0.5, lengths)
    x0 = _start(scenario)[None]
    analytic.set_state(x0)
    mj.set_state(x0)
    hover = _hover(scenario) + np.array([0, 0, 0.3])
    uav_wind, payload_wind = np.tile([0.2, -0.1, 0.0], (3, 1)), np.array([0.15, 0.1, 0.0])
    for _ in range(50):
        analytic.step((hover + uav_wind).reshape(1, -1), payload_force=payload_wind[None])
        mj.set_wind(uav_wind, payload_wind)
        mj.step(hover)
    moved = np.linalg.norm(analytic.payload_position()[0] - x0[0, :3])
    gap = np.linalg.norm(analytic.payload_position()[0] - mj.payload_position()[0])
    assert moved > 0.05 and gap < 0.02


def _episode(env, seed, policy=None):
    obs, _ = env.reset(seed=seed)
    observations, infos = [obs], []
    while True:
        action = env.unwrapped.expert_action() if policy is None else policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        infos.append(info)
        if terminated or truncated:
            return np.array(observations), infos


def test_residual_zero_is_the_expert_and_disturbances_replay_by_seed():
    kw = dict(scenario="paper-sim2", backend="analytic", time_limit=1.0, **DISTURBANCES)
    setpoint = gym.make("slung/Track-v0", action="setpoint", **kw)
    residual = gym.make("slung/Track-v0", action="residual", **kw)
    obs_sp, info_sp = _episode(setpoint, 3)
    obs_res, info_res = _episode(residual, 3, policy=lambda o: np.zeros(residual.action_space.shape, np.float32))
    # float32 observations: the two action paths round the same setpoints differently (~10 ulp)
    np.testing.assert_allclose(obs_res, obs_sp, atol=1e-5)
    assert [i["tracking_error"] for i in info_res] == pytest.approx([i["tracking_error"] for i in info_sp])
    again, _ = _episode(setpoint, 3)
    other, _ = _episode(setpoint, 4)
    np.testing.assert_array_equal(again, obs_sp)
    assert np.abs(other - obs_sp).max() > 1e-3
    assert np.all(residual.unwrapped.expert_action() == 0)


def test_disturbances_change_the_flight_but_not_the_default():
    kw = dict(scenario="paper-sim2", backend="analytic", action="setpoint", time_limit=2.0)
    calm = gym.make("slung/Track-v0", **kw)
    zero = gym.make("slung/Track-v0", **kw, **{k: 0.0 for k in DISTURBANCES})
    windy = gym.make("slung/Track-v0", **kw, wind_gust=0.3)
    _, info_calm = _episode(calm, 0)
    _, info_zero = _episode(zero, 0)
    _, info_windy = _episode(windy, 0)
    assert [i["tracking_error"] for i in info_zero] == [i["tracking_error"] for i in info_calm]
    assert max(abs(a["tracking_error"] - b["tracking_error"]) for a, b in zip(info_windy, info_calm)) > 0.005
    assert not EnvConfig().disturbed and EnvConfig(**DISTURBANCES).disturbed


def test_sensor_noise_reaches_observations_not_rewards():
    kw = dict(scenario="paper-sim2", backend="analytic", action="setpoint", time_limit=0.1)
    calm = gym.make("slung/Track-v0", **kw)
    noisy = gym.make("slung/Track-v0", **kw, sensor_noise_pos=0.01)
    obs_calm, _ = calm.reset(seed=0)
    obs_noisy, info = noisy.reset(seed=0)
    gap = np.abs(obs_noisy - obs_calm)[:6]  # payload - goal, payload velocity
    assert 1e-4 < gap[:3].max() < 0.06 and gap[3:].max() == 0.0
    # the reset info (tracking error) is measured on the true state
    assert info["tracking_error"] == pytest.approx(calm.unwrapped.episodes.reset_info(0)["tracking_error"])


def test_tracking_infos_and_swing_reward():
    env = gym.make("slung/Track-v0", scenario="paper-sim2", backend="analytic", action="setpoint",
                   time_limit=0.5, w_swing=2.0, cable_length_error=0.05)
    _, infos = _episode(env, 1)
    last = infos[-1]
    assert last["tracking_error"] >= 0 and last["swing_deg"] > 0
    assert last["reward_terms"]["swing"] == pytest.approx(-2.0 * 0.02 * np.radians(last["swing_deg"]), rel=1e-6)
    squared = gym.make("slung/Track-v0", scenario="paper-sim2", backend="analytic", action="setpoint",
                       time_limit=0.5, w_swing=2.0, w_swing_sq=30.0, cable_length_error=0.05)
    last = _episode(squared, 1)[1][-1]
    s = np.radians(last["swing_deg"])
    assert last["reward_terms"]["swing"] == pytest.approx(-0.02 * (2.0 * s + 30.0 * s * s), rel=1e-6)


@pytest.mark.parametrize("field,value", [("wind_gust", -1.0), ("payload_mass_error", 1.0),
                                         ("cable_length_error", 2.0), ("sensor_noise_vel", float("nan")),
                                         ("residual_scale", 0.0), ("wind_tau", 0.0), ("w_swing_sq", -1.0)])
def test_bad_disturbance_options_name_the_field(field, value):
    with pytest.raises(ValidationError, match=field):
        EnvConfig(**{field: value})


def test_residual_needs_a_plan():
    with pytest.raises(ValidationError, match="action"):
        gym.make("slung/Reach-v0", scenario="paper-sim2", action="residual")


def test_solutions_folder_draws_scenarios_with_their_plans(tmp_path):
    sols = tmp_path / "sols"
    solve_dataset("forest-3uav", sols, count=3, expert=HOVER, options={"t_final": 1.0}, progress=False, workers=1)
    env = gym.make("slung/Track-v0", solutions=sols, backend="analytic", action="residual", hold=0.5)
    names = set()
    for seed in range(6):
        env.reset(seed=seed)
        names.add(env.unwrapped.scenario.name)
        assert env.unwrapped.episodes.plan.t_final == pytest.approx(1.0)  # the record's plan, not a new one
    assert len(names) > 1
    with pytest.raises(ValidationError, match="solutions"):
        gym.make("slung/Track-v0", solutions=tmp_path / "missing")


def test_residual_force_zero_is_the_force_expert_and_observes_the_plan_thrust():
    kw = dict(scenario="paper-sim2", backend="analytic", time_limit=1.0, **DISTURBANCES)
    force = gym.make("slung/Track-v0", action="force", **kw)
    residual = gym.make("slung/Track-v0", action="residual-force", **kw)
    n = 3
    assert residual.observation_space.shape[0] == force.observation_space.shape[0] + 3 * n
    obs_f, _ = _episode(force, 5)
    obs_r, _ = _episode(residual, 5, policy=lambda o: np.zeros(residual.action_space.shape, np.float32))
    np.testing.assert_allclose(obs_r[:, :obs_f.shape[1]], obs_f, atol=1e-6)
    episodes = residual.unwrapped.episodes
    plan, ref = episodes.plan, episodes.reference
    weight = np.asarray(plan.scenario.system.uav_mass)[:, None] * plan.scenario.system.g
    np.testing.assert_allclose(ref.uav_thrust(0), plan.controls[0].reshape(n, 3), atol=1e-12)
    np.testing.assert_allclose(obs_r[0, -3 * n:], (ref.uav_thrust(0) / weight).reshape(-1), atol=1e-6)
    sys = plan.scenario.system
    hover = ref.uav_thrust(ref.steps)  # after t_N: what holds the final configuration at rest
    assert hover.sum(axis=0) == pytest.approx([0.0, 0.0, (sum(sys.uav_mass) + sys.payload_mass) * sys.g], abs=1e-9)
    from slung.envs import parallel_env

    agents = parallel_env(scenario="paper-sim2", action="residual-force")
    obs, _ = agents.reset(seed=0)
    assert all(o.shape == agents.observation_space(a).shape for a, o in obs.items())


def test_the_preset_is_one_keyword_and_fields_given_beside_it_win():
    env = gym.make("slung/Reach-v0", disturbances="default", wind_gust=0.3)
    config = env.unwrapped.episodes.config
    assert config.wind_gust == 0.3
    assert config.sensor_noise_pos == DISTURBANCES["sensor_noise_pos"] > 0
    # "none" adds no preset; it does not switch off disturbances set otherwise
    calm = gym.make("slung/Reach-v0", disturbances="none", config=EnvConfig(wind_gust=0.2))
    assert calm.unwrapped.episodes.config.wind_gust == 0.2
    with pytest.raises(ValidationError) as info:
        gym.make("slung/Reach-v0", disturbances="storm")
    assert info.value.field == "disturbances"
