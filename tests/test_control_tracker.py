"""The plan tracker: thrust feed-forward with PDs on the payload and the cables, and the
``residual-tracker`` action mode built on it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import slung  # noqa: F401 - registers the ids
from slung import ValidationError
from slung.control import PlanTracker, TrackerGains
from slung.envs import DISTURBANCES
from slung.learn.tracking.evaluate import TRACKER, tracker_controller


@pytest.fixture(scope="module")
def env_kw():
    return dict(scenario="paper-sim2", backend="analytic", time_limit=1.0, **DISTURBANCES)


def _sensed(reference, k, rng):
    B, n = len(k), reference.uav_pos.shape[1]
    return (reference.uav(k)[0] + rng.normal(0, 0.1, (B, n, 3)), rng.normal(0, 0.3, (B, n, 3)),
            reference.payload_pos(k) + rng.normal(0, 0.1, (B, 3)), rng.normal(0, 0.3, (B, 3)))


def test_equal_gains_make_it_a_pd_on_the_uav_positions(env_kw):
    ref = gym.make("slung/Track-v0", **env_kw).unwrapped.episodes.reference
    k = np.array([0, 7, 30, ref.steps + 5])  # beyond the table the final state is held
    uav, uav_vel, payload, payload_vel = _sensed(ref, k, np.random.default_rng(0))
    force = PlanTracker(ref, TrackerGains(3.0, 2.0, 3.0, 2.0))(k, uav, uav_vel, payload, payload_vel)
    pos_ref, vel_ref = ref.uav(k + 1)
    expected = ref.uav_thrust(k) + 3.0 * (pos_ref - uav) + 2.0 * (vel_ref - uav_vel)
    np.testing.assert_allclose(force, expected, atol=1e-12)


def test_targets_are_the_plan_one_step_ahead_and_its_thrust_now(env_kw):
    ref = gym.make("slung/Track-v0", **env_kw).unwrapped.episodes.reference
    k = np.array([0, 7, ref.steps - 1, ref.steps, ref.steps + 5])
    targets = ref.targets(k)
    pos, vel = ref.uav(k + 1)
    for got, want in zip(targets, (pos, vel, ref.payload_pos(k + 1), ref.payload_vel(k + 1), ref.uav_thrust(k))):
        np.testing.assert_array_equal(got, want)


def test_a_cable_error_moves_only_its_own_uav(env_kw):
    ref = gym.make("slung/Track-v0", **env_kw).unwrapped.episodes.reference
    k = np.array([10])
    pos_ref, vel_ref = ref.uav(k + 1)
    p_ref, v_ref = ref.payload_pos(k + 1), ref.payload_vel(k + 1)
    tracker = PlanTracker(ref)
    on_plan = tracker(k, pos_ref, vel_ref, p_ref, v_ref)
    np.testing.assert_allclose(on_plan, ref.uav_thrust(k), atol=1e-12)  # no error, pure feed-forward
    moved = pos_ref.copy()
    moved[0, 1] += [0.1, 0.0, 0.0]
    push = tracker(k, moved, vel_ref, p_ref, v_ref) - on_plan
    np.testing.assert_allclose(push[0, 1], [-0.1 * tracker.gains.kp_cable, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(push[0, [0, 2]], 0.0, atol=1e-12)


def test_bad_gains_name_the_field():
    with pytest.raises(ValidationError, match="kd_cable"):
        TrackerGains(kd_cable=-1.0)


def test_residual_tracker_zero_flies_the_tracker_and_observes_the_plan_thrust(env_kw):
    force = gym.make("slung/Track-v0", action="force", **env_kw)
    residual = gym.make("slung/Track-v0", action="residual-tracker", **env_kw)
    assert residual.observation_space.shape[0] == force.observation_space.shape[0] + 3 * 3
    episodes = force.unwrapped.episodes
    tracker = PlanTracker(episodes.reference)
    force.reset(seed=3)
    residual.reset(seed=3)
    for _ in range(20):
        s, k = episodes.core.observed, episodes.core.step_index
        action = episodes.core.force_to_action(tracker(k, s.uav, s.uav_vel, s.payload, s.payload_vel)).reshape(-1)
        _, _, _, _, info_f = force.step(action)
        _, _, _, _, info_r = residual.step(np.zeros(residual.action_space.shape, np.float32))
        assert info_r["tracking_error"] == pytest.approx(info_f["tracking_error"], abs=1e-12)
    np.testing.assert_allclose(residual.unwrapped.episodes.core.snapshot.payload, episodes.core.snapshot.payload,
                               atol=1e-12)


def test_the_evaluation_flies_the_tracker_alone(env_kw):
    from slung.envs.scenarios import plan_for

    sc = slung.Scenario.load("paper-sim2")
    controller = tracker_controller("analytic")
    env = controller.make_env(sc, plan_for(sc), {"time_limit": 0.2})
    obs, _ = env.reset(seed=0)
    assert controller.name == TRACKER and not np.any(controller.act(env, obs))


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_gymnasium_env_checker_in_residual_tracker_mode(backend):
    from gymnasium.utils.env_checker import check_env

    env = gym.make("slung/Track-v0", scenario="paper-sim2", backend=backend, action="residual-tracker")
    check_env(env.unwrapped, skip_render_check=True)


def test_team_size_defaults_leave_three_uavs_as_they_were():
    assert TrackerGains.for_team(3) == TrackerGains()
    assert not TrackerGains.for_team(3).across and not TrackerGains.for_team(3).radial
    assert TrackerGains.for_team(2).across and not TrackerGains.for_team(2).radial
    assert TrackerGains.for_team(6).radial and not TrackerGains.for_team(6).across
    # four cables already over-determine the payload's place: the soft radial gain from four on
    assert TrackerGains.for_team(4).radial and TrackerGains.for_team(5) == TrackerGains.for_team(8)
    with pytest.raises(ValidationError, match="kp_payload_across"):
        TrackerGains(kp_payload_across=-1.0)


def test_two_uav_across_gains_act_on_the_swing_mode_alone():
    ref = gym.make("slung/Track-v0", scenario="paper-sim1", backend="analytic", time_limit=1.0).unwrapped.episodes.reference
    k = np.array([ref.steps])  # hovering over the goal
    pos_ref, vel_ref = ref.uav(k + 1)
    p_ref, v_ref = ref.payload_pos(k + 1), ref.payload_vel(k + 1)
    line = pos_ref[0, 1] - pos_ref[0, 0]
    line[2] = 0.0
    line /= np.linalg.norm(line)
    across = np.array([-line[1], line[0], 0.0])
    gains = TrackerGains.for_team(2)
    two, base = PlanTracker(ref), PlanTracker(ref, TrackerGains())
    assert two.gains == gains
    for direction, kp in ((line, gains.kp_payload), (across, gains.kp_payload_across)):
        # the payload 5 mm off its planned place, the UAVs on theirs: the cables lean by as much
        push = two(k, pos_ref, vel_ref, p_ref + 0.005 * direction, v_ref) - ref.uav_thrust(k)
        expected = (gains.kp_cable - gains.kp_payload if direction is line
                    else gains.kp_cable_across - kp) * 0.005 * direction
        np.testing.assert_allclose(push[0], np.stack([expected, expected]), atol=1e-9)
    # 10 cm off: what the across gains add to the base ones is bounded
    push = two(k, pos_ref, vel_ref, p_ref + 0.1 * across, v_ref) - base(k, pos_ref, vel_ref, p_ref + 0.1 * across, v_ref)
    np.testing.assert_allclose(push[0], np.stack([-gains.across_force_max * across] * 2), atol=1e-9)
    off = pos_ref + 0.05 * line  # along the line the two-UAV gains are the base ones
    np.testing.assert_allclose(two(k, off, vel_ref, p_ref, v_ref), base(k, off, vel_ref, p_ref, v_ref), atol=1e-12)


def test_radial_cable_gains_soften_a_cable_length_error_alone(env_kw):
    ref = gym.make("slung/Track-v0", **env_kw).unwrapped.episodes.reference
    k = np.array([10])
    pos_ref, vel_ref = ref.uav(k + 1)
    p_ref, v_ref = ref.payload_pos(k + 1), ref.payload_vel(k + 1)
    tracker = PlanTracker(ref, TrackerGains(kp_cable_radial=5.0))
    on_plan = tracker(k, pos_ref, vel_ref, p_ref, v_ref)
    cable = pos_ref[0, 0] - p_ref[0]
    radial = cable / np.linalg.norm(cable)
    tangent = np.cross(radial, [0.0, 0.0, 1.0])
    tangent /= np.linalg.norm(tangent)
    for direction, kp in ((radial, 5.0), (tangent, tracker.gains.kp_cable)):
        moved = pos_ref.copy()
        moved[0, 0] += 0.03 * direction  # a cable 3 cm long, or leaning
        push = tracker(k, moved, vel_ref, p_ref, v_ref) - on_plan
        np.testing.assert_allclose(push[0, 0], -kp * 0.03 * direction, atol=1e-9)
        np.testing.assert_allclose(push[0, 1:], 0.0, atol=1e-12)


def test_paper_sim1_two_uavs_are_delivered_in_the_analytic_backend():
    """Tracker + integral term (the re-planner's ablation) on paper-sim1 with the preset's
    payload-mass and cable-length mismatch and sensor noise. Under the preset's gusts as well
    this 0.15 kg payload is not delivered reliably yet (docs/design-notes/team-size-gains.md)."""
    from slung.envs.scenarios import plan_for
    from slung.learn.tracking.evaluate import fly, integral_tracker_controller

    sc = slung.Scenario.load("paper-sim1")
    plan = plan_for(sc)
    options = {**DISTURBANCES, "wind_gust": 0.0}
    result = fly(integral_tracker_controller("analytic"), sc, plan, 1, options)
    assert result.delivered and result.termination == "", result
    assert result.final_error < 0.02
