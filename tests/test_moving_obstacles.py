"""Obstacles moving at constant velocity: the obstacle model, the scenario file, the exact
distances over time and verify measuring a plan against the obstacles where they are."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import slung
from slung.model.geometry import Box, Cylinder
from slung.model.system import cable_directions

# sim2, sim2_plan: tests/conftest.py (planned once per session)


# ---- the obstacle model -------------------------------------------------------------------------
def test_a_moving_obstacle_translates_by_velocity_times_t_and_keeps_its_velocity():
    cyl = Cylinder((1.0, -2.0), 0.3, 2.0, base=0.5, velocity=(0.4, -0.2, 0.1))
    later = cyl.at(2.5)
    assert later.center == pytest.approx((2.0, -2.5)) and later.base == pytest.approx(0.75)
    assert (later.radius, later.height, later.velocity) == (0.3, 2.0, (0.4, -0.2, 0.1))
    assert cyl.moving and later.moving
    composed = cyl.at(1.1).at(1.4)
    assert composed.center == pytest.approx(later.center) and composed.base == pytest.approx(later.base)
    box = Box((0.0, 0.0, 1.0), (0.5, 0.5, 1.0), velocity=[0.0, 1.0, -0.5])
    assert box.at(2.0).center == pytest.approx((0.0, 2.0, 0.0)) and box.at(2.0).half_size == box.half_size
    assert box.at(-1.0).at(1.0).center == pytest.approx(box.center)


def test_a_static_obstacle_is_unchanged_by_time_and_writes_no_velocity():
    cyl, box = Cylinder((1.0, 2.0), 0.2, 1.0), Box((0.0, 0.0, 1.0), (1.0, 1.0, 1.0))
    for obstacle in (cyl, box):
        assert not obstacle.moving and obstacle.velocity == (0.0, 0.0, 0.0)
        assert obstacle.at(7.0) == obstacle
        assert "velocity" not in obstacle.to_dict()
    assert Cylinder((1.0, 2.0), 0.2, 1.0, velocity=(-0.0, 0.0, 0.0)) == cyl


@pytest.mark.parametrize("velocity", [(1.0, 2.0), "fast", (0.0, float("nan"), 0.0), 3.0, (1, 2, 3, 4)])
def test_a_bad_velocity_is_a_validation_error_naming_velocity(velocity):
    for make in (lambda: Cylinder((0.0, 0.0), 0.2, 1.0, velocity=velocity),
                 lambda: Box((0.0, 0.0, 1.0), (1.0, 1.0, 1.0), velocity=velocity)):
        with pytest.raises(slung.ValidationError) as err:
            make()
        assert err.value.field == "velocity"


# ---- the scenario file --------------------------------------------------------------------------
def _with_velocity(sim2, k: int, velocity) -> dict:
    data = sim2.to_dict()
    data["obstacles"][k]["velocity"] = velocity
    return data


def test_velocity_round_trips_through_toml_and_dict(sim2):
    moving = slung.Scenario.from_dict(_with_velocity(sim2, 2, [0.0, 0.5, 0.0]))
    assert moving.moving and not sim2.moving
    assert moving.obstacles[2].velocity == (0.0, 0.5, 0.0)
    assert slung.Scenario.from_toml(moving.to_toml()) == moving
    assert slung.Scenario.from_dict(moving.to_dict()) == moving
    box = moving.replace(obstacles=(Box((3.0, 0.0, 1.0), (0.2, 0.2, 1.0), velocity=(-0.3, 0.0, 0.0)),)).validate()
    assert slung.Scenario.from_toml(box.to_toml()) == box


def test_static_scenario_files_are_written_as_before(sim2):
    text = sim2.to_toml()
    assert "\nvelocity" not in text and all("velocity" not in o for o in sim2.to_dict()["obstacles"])
    assert slung.Scenario.from_toml(text).to_toml() == text


@pytest.mark.parametrize(("velocity", "field"), [
    ([0.0, 0.5], "obstacles[2].velocity"),
    ([0.0, "x", 0.0], "obstacles[2].velocity[1]"),
    (0.5, "obstacles[2].velocity"),
    ([0.0, 12.0, 0.0], "obstacles[2].velocity"),  # implausible: > 10 m/s
])
def test_bad_velocities_in_a_file_name_the_field(sim2, velocity, field):
    with pytest.raises(slung.ValidationError) as err:
        slung.Scenario.from_dict(_with_velocity(sim2, 2, velocity))
    assert err.value.field == field


def test_obstacle_speed_has_a_plausible_range():
    lo, hi = slung.scenario.PLAUSIBLE["obstacle_speed"]
    assert lo == 0.0 and hi == 10.0


def test_obstacles_at_and_at_time_move_every_obstacle(sim2):
    moving = slung.Scenario.from_dict(_with_velocity(sim2, 1, [0.2, -0.1, 0.0]))
    assert moving.obstacles_at(0.0) == moving.obstacles
    assert moving.obstacles_at(3.0)[1].center == pytest.approx((0.65 + 0.6, 0.3 - 0.3))
    assert moving.obstacles_at(3.0)[0] == moving.obstacles[0]  # static ones stay
    shifted = moving.at_time(3.0)
    assert shifted.obstacles == moving.obstacles_at(3.0) and shifted.start == moving.start
    assert shifted.at_time(1.0).obstacles[1].center == pytest.approx(moving.obstacles_at(4.0)[1].center)
    assert sim2.at_time(5.0) == sim2 and sim2.obstacles_at(5.0) == sim2.obstacles


# ---- exact distances over time ------------------------------------------------------------------
def test_distances_at_times_equal_the_obstacles_posed_at_each_time(sim2, rng):
    obstacles = (Cylinder((0.0, 0.0), 0.2, 1.5, base=0.1, velocity=(0.5, -0.3, 0.2)),
                 Box((1.0, 0.5, 1.0), (0.3, 0.2, 0.4), velocity=(-0.4, 0.1, 0.0)),
                 Cylinder((-1.0, 1.0), 0.3, 2.0))
    lengths = (1.5, 1.2)
    engine = slung.model.geometry.DistanceEngine(lengths, 0.2, 0.1, obstacles)
    T = 12
    payload = rng.uniform(-1.0, 1.0, size=(T, 3)) + np.array([0.0, 0.0, 0.5])
    eta = cable_directions(rng.uniform(-np.pi, np.pi, (T, 2)), rng.uniform(0.6, 1.3, (T, 2)))
    times = rng.uniform(0.0, 4.0, T)
    got = engine.distances(payload, eta, times=times)
    for t in range(T):
        posed = slung.model.geometry.DistanceEngine(lengths, 0.2, 0.1, [o.at(times[t]) for o in obstacles])
        np.testing.assert_allclose(got[t], posed.distances(payload[t], eta[t])[0], atol=1e-9)
    # without times every obstacle stands at t = 0, also after a call with times
    np.testing.assert_array_equal(engine.distances(payload, eta),
                                  slung.model.geometry.DistanceEngine(lengths, 0.2, 0.1, obstacles).distances(payload, eta))
    with pytest.raises(slung.ValidationError, match="times"):
        engine.distances(payload, eta, times=times[:-1])


def test_static_obstacles_ignore_times(sim2, rng):
    engine = sim2.distance_engine()
    payload = rng.uniform(-1.0, 1.0, size=(5, 3)) + np.array([0.0, 0.0, 0.5])
    eta = cable_directions(rng.uniform(-np.pi, np.pi, (5, 3)), rng.uniform(0.6, 1.3, (5, 3)))
    np.testing.assert_array_equal(engine.distances(payload, eta, times=np.arange(5.0)), engine.distances(payload, eta))


# ---- verify against the obstacles where they are --------------------------------------------------
def _dense(plan, fraction: float):
    """Time (s) and dense re-simulated coordinates of the plan nearest ``fraction`` of t_N."""
    report = slung.verify(plan)
    j = int(np.argmin(np.abs(report.times - fraction * plan.t_final)))
    return report.times[j], report.states[j, : plan.scenario.system.nq]


def test_a_plan_clear_of_the_obstacles_start_poses_fails_when_one_crosses_it_later(sim2_plan):
    t_hit, q = _dense(sim2_plan, 0.5)
    v = 0.8  # m/s along x, across the team's path (+y)
    crossing = Cylinder((q[0] - v * t_hit, q[1]), 0.15, 3.0, velocity=(v, 0.0, 0.0))
    sc = sim2_plan.scenario
    standing = slung.verify(dataclasses.replace(
        sim2_plan, scenario=sc.replace(obstacles=(*sc.obstacles, dataclasses.replace(crossing, velocity=(0.0, 0.0, 0.0))))))
    assert standing.ok  # where it stands at t = 0 it is out of the way
    report = slung.verify(dataclasses.replace(sim2_plan, scenario=sc.replace(obstacles=(*sc.obstacles, crossing))))
    check = report["obstacle_clearance_min"]
    assert not report.ok and not check.ok and check.value < 0
    assert "obstacle 5" in check.where
    t_worst = report.times[np.argmin(report.clearance[..., 5].min(axis=1))]
    assert abs(t_worst - t_hit) < 0.5


def test_a_plan_clear_at_its_nodes_fails_when_an_obstacle_crosses_a_cable_between_them(sim2_plan):
    sc, sys = sim2_plan.scenario, sim2_plan.scenario.system
    h = sim2_plan.t_final / sim2_plan.nodes
    t_mid, q = _dense(sim2_plan, (12.5 * h) / sim2_plan.t_final)
    payload, alpha, beta = sys.unpack_q(q)
    eta = cable_directions(alpha, beta)
    point = payload + 0.8 * sys.cable_length[0] * eta[0]  # on cable 0, near its UAV
    across = np.array([-eta[0, 1], eta[0, 0], 0.0]) / np.linalg.norm(eta[0, :2])
    velocity = 9.0 * across  # m/s: 0.67 m from the cable at the nodes either side
    small = Box(tuple(point - velocity * t_mid), (0.03, 0.03, 0.03), velocity=tuple(velocity))
    moved = sc.replace(obstacles=(*sc.obstacles, small))
    nodes = sim2_plan.states[:, : sys.nq]
    p, a, b = sys.unpack_q(nodes)
    at_nodes = moved.distance_engine().distances(p, cable_directions(a, b), times=np.arange(sim2_plan.nodes + 1) * h)
    assert at_nodes[..., 5].min() > sc.limits.obstacle_clearance_min + 0.1
    report = slung.verify(dataclasses.replace(sim2_plan, scenario=moved))
    assert not report["obstacle_clearance_min"].ok and report["obstacle_clearance_min"].value < 0
    assert "cable 0, obstacle 5" in report["obstacle_clearance_min"].where


def test_a_static_scenario_verifies_as_before(sim2_plan):
    report = slung.verify(sim2_plan)
    sc, sys = sim2_plan.scenario, sim2_plan.scenario.system
    payload, alpha, beta = sys.unpack_q(report.states[:, : sys.nq])
    np.testing.assert_array_equal(report.clearance, sc.distance_engine().distances(payload, cable_directions(alpha, beta)))
    explicit = sc.replace(obstacles=tuple(dataclasses.replace(o, velocity=(0.0, 0.0, 0.0)) for o in sc.obstacles))
    assert slung.verify(dataclasses.replace(sim2_plan, scenario=explicit)).figures() == report.figures()
    assert report.ok


# ---- the simulators and the environments ----------------------------------------------------------
def _approaching(sim2, speed: float) -> slung.Scenario:
    """paper-sim2 without its forest and with one cylinder 2.5 m to the +x side of the start,
    coming at the team at ``speed`` m/s (standing still for 0)."""
    x, y, _ = sim2.start.payload
    cylinder = Cylinder((x + 2.5, y), 0.2, 3.0, velocity=(-speed, 0.0, 0.0))
    return sim2.replace(obstacles=(cylinder,), name="approaching").validate()


def _hover(scenario, backend: str, steps: int = 300) -> dict:
    """Hold the start (zero setpoint actions) until the episode ends; the last info."""
    env = slung.envs.TransportEnv(scenario=scenario, task="reach", backend=backend, action="setpoint",
                                  time_limit=steps * 0.02, start_noise_pos=0.0, start_noise_angle_deg=0.0)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if terminated or truncated:
            break
    env.close()
    return info


@pytest.mark.parametrize("backend", ["analytic", "mujoco"])
def test_a_moving_obstacle_hits_a_hovering_team_where_the_same_obstacle_standing_does_not(sim2, backend):
    hit = _hover(_approaching(sim2, 0.6), backend)
    assert hit["termination"] == "collision" and "obstacle" in hit["collision"]
    # it covers the 2.5 m less the team's reach (UAV at 1.5 m cos 62.5 deg + rotor + radius) at 0.6 m/s
    assert 2.0 < hit["t"] < 4.0
    standing = _hover(_approaching(sim2, 0.0), backend)
    assert standing["termination"] != "collision" and standing["t"] == pytest.approx(6.0)


def test_the_mujoco_obstacle_is_where_the_clock_puts_it_and_returns_at_set_state(sim2):
    from slung.sim.mujoco_backend import MujocoSim

    scenario = _approaching(sim2, 0.5)
    sim = MujocoSim(scenario)
    geom = sim.model.geom("obstacle_0").id
    start = np.array(scenario.obstacles[0].geom_center)
    np.testing.assert_allclose(sim.data.geom_xpos[geom], start)
    hover = sim.system.hover_control(np.asarray(scenario.start.alpha), np.asarray(scenario.start.beta))
    for _ in range(50):
        sim.step(hover)
    assert sim.sim_time == pytest.approx(1.0)
    np.testing.assert_allclose(sim.data.geom_xpos[geom], start + [-0.5, 0.0, 0.0], atol=1e-9)
    moved = slung.sim.geometry_checks.cable_obstacle_clearance(sim.payload_position(), sim.uav_positions(),
                                                               scenario.obstacles_at(1.0))
    np.testing.assert_allclose(sim.clearance, moved, atol=1e-12)
    sim.set_state(np.concatenate([scenario.start.q(), np.zeros(sim.system.nq)]))
    assert sim.sim_time == 0.0
    np.testing.assert_allclose(sim.data.geom_xpos[geom], start)
    assert 'mocap="true"' in sim.xml and 'mocap' not in MujocoSim(sim2).xml  # static obstacles stay world geoms


def test_checks_at_times_equal_each_copy_against_the_obstacles_at_its_time(rng):
    from slung.envs.observe import closest_points
    from slung.sim.geometry_checks import cable_obstacle_clearance, point_obstacle_distance

    obstacles = (Cylinder((0.0, 0.0), 0.3, 2.0, velocity=(0.5, 0.2, 0.0)), Cylinder((2.0, 1.0), 0.2, 1.5),
                 Box((-1.0, 1.0, 1.0), (0.3, 0.4, 0.5), velocity=(0.0, -0.4, 0.1)))
    B = 16
    payload = rng.uniform(-2.0, 2.0, (B, 3)) + np.array([0.0, 0.0, 1.0])
    uav = payload[:, None] + rng.normal(size=(B, 3, 3))
    times = rng.choice([0.0, 0.5, 1.7, 3.0], B)
    for far in (None, 0.5):
        got = cable_obstacle_clearance(payload, uav, obstacles, far=far, times=times)
        for b in range(B):
            one = cable_obstacle_clearance(payload[b:b + 1], uav[b:b + 1], slung.model.geometry.obstacles_at(obstacles, times[b]), far=far)
            close = one < (np.inf if far is None else far)
            np.testing.assert_allclose(got[b:b + 1][close], one[close], atol=1e-12)
    points = uav
    dist = point_obstacle_distance(points, obstacles, times[:, None])
    vec = closest_points(points, obstacles, times[:, None])
    for b in range(B):
        at = slung.model.geometry.obstacles_at(obstacles, times[b])
        np.testing.assert_allclose(dist[b], point_obstacle_distance(points[b], at), atol=1e-12)
        np.testing.assert_allclose(vec[b], closest_points(points[b], at), atol=1e-12)
    # without times (or static obstacles) nothing changes
    np.testing.assert_array_equal(cable_obstacle_clearance(payload, uav, obstacles[1:2], times=times),
                                  cable_obstacle_clearance(payload, uav, obstacles[1:2]))


def test_vector_copies_at_different_times_see_the_obstacles_where_they_are(sim2):
    from slung.envs.observe import nearest_obstacles

    scenario = _approaching(sim2, 0.6)
    envs = slung.envs.TransportVectorEnv(2, scenario=scenario, task="reach", action="setpoint",
                                         start_noise_pos=0.0, start_noise_angle_deg=0.0)
    envs.reset(seed=0)
    zero = np.zeros(envs.action_space.shape, np.float32)
    for _ in range(130):
        envs.step(zero)
    episodes = envs.episodes
    episodes.reset(np.random.default_rng(0), index=np.array([1]))  # copy 1 back at t = 0
    core = episodes.core
    np.testing.assert_allclose(core.times(), [2.6, 0.0])
    snap = core.snapshot
    for b, t in enumerate(core.times()):
        at = scenario.obstacles_at(t)
        clearance = slung.sim.geometry_checks.cable_obstacle_clearance(snap.payload[b:b + 1], snap.uav[b:b + 1], at)
        if b == 0:  # close: measured exactly
            assert clearance.min() < core._far and snap.clearance[b] == pytest.approx(clearance.min(), abs=1e-5)
        else:  # far (the broad phase's lower bound stands in)
            assert clearance.min() > core._far and snap.clearance[b] > core._far
        expected = nearest_obstacles(snap.payload[b:b + 1].astype(np.float32), at, 1)
        obs = episodes.observation()[b]
        k = 6 + 7 * scenario.system.n
        np.testing.assert_allclose(obs[k:k + 4], expected[0], atol=1e-5)


def test_a_recorded_flight_is_checked_against_the_obstacles_at_its_times(sim2):
    from slung.sim.flight import geometric_collision

    scenario = _approaching(sim2, 0.6)
    q = np.tile(scenario.start.q(), (301, 1))
    payload = q[:, :3]
    uav = np.stack([scenario.start.uav_positions(scenario.system)] * 301)
    times = np.arange(301) * 0.02
    assert geometric_collision(scenario, payload, uav, times)[0]
    assert not geometric_collision(scenario, payload, uav)[0]  # where it stands at t = 0


def test_the_renderer_draws_a_moving_obstacle_where_it_is(sim2):
    from slung.envs.render import Renderer, gl_available

    if not gl_available():
        pytest.skip("no OpenGL context (MUJOCO_GL=egl/osmesa unavailable)")
    scenario = _approaching(sim2, 0.6)
    renderer = Renderer(scenario, 160, 120, camera="top")
    x = np.concatenate([scenario.start.q(), np.zeros(scenario.system.nq)])
    first, later, again = renderer.draw_state(x), renderer.draw_state(x, 3.0), renderer.draw_state(x, 0.0)
    renderer.close()
    assert np.abs(first.astype(int) - later).sum() > 0
    np.testing.assert_array_equal(first, again)
