"""MuJoCo backend: the generated model, slack-capable cables, contacts, and parity with the
analytic backend."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from slung import Scenario, ValidationError
from slung.sim import AnalyticSim, MujocoSim, build_mjcf
from slung.sim.flight import slack_cables


def start_state(scenario: Scenario) -> np.ndarray:
    return np.concatenate([scenario.start.q(), np.zeros(scenario.system.nq)])[None]


def hover_force(scenario: Scenario) -> np.ndarray:
    sys = scenario.system
    return sys.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta)).reshape(sys.n, 3)


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_mjcf_has_bodies_tendons_obstacles(name):
    scenario = Scenario.load(name)
    model = mujoco.MjModel.from_xml_string(build_mjcf(scenario))
    n = scenario.system.n
    assert model.ntendon == n
    assert model.nu == 4 * n
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)}
    assert {f"obstacle_{k}" for k in range(len(scenario.obstacles))} <= names
    body = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"uav_{i}") for i in range(n)]
    np.testing.assert_allclose(model.body_mass[body], scenario.system.uav_mass)
    payload = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
    assert model.body_mass[payload] == pytest.approx(scenario.system.payload_mass)
    np.testing.assert_allclose(model.tendon_range[:, 1], scenario.system.cable_length)


def test_hover_holds_the_payload_on_taut_cables():
    scenario = Scenario.load("paper-sim2")
    sim = MujocoSim(scenario)
    x0 = start_state(scenario)
    sim.set_state(x0)
    for _ in range(50):
        sim.step(hover_force(scenario))
    assert np.linalg.norm(sim.payload_position()[0] - x0[0, :3]) < 0.01
    lengths = sim.cable_lengths()[0]
    np.testing.assert_allclose(lengths, scenario.system.cable_length, atol=2e-3)
    assert np.all(sim.tension > 0) and not slack_cables(sim).any()
    assert not sim.collided[0]


def test_cables_go_slack_and_never_push():
    scenario = Scenario.load("paper-sim2")
    sim = MujocoSim(scenario)
    sim.set_state(start_state(scenario))
    sim.data.qvel[sim.payload_dof + 2] = 2.0  # throw the payload up towards the hovering UAVs
    mujoco.mj_forward(sim.model, sim.data)
    tensions = []
    for _ in range(5):
        sim.step(hover_force(scenario))
        tensions.append(sim.tension[0].copy())
    assert np.all(np.array(tensions) >= 0.0)
    assert slack_cables(sim).all()
    assert np.all(sim.cable_lengths() < np.asarray(scenario.system.cable_length) - 0.01)


def test_uav_driven_into_an_obstacle_is_a_collision():
    scenario = Scenario.load("paper-sim2")
    sim = MujocoSim(scenario)
    sim.set_state(start_state(scenario))
    target = np.array([*scenario.obstacles[0].center])
    force = hover_force(scenario)
    for _ in range(150):
        uav = sim.uav_positions()[0, 0]
        push = np.clip(4.0 * (target - uav[:2]) - 2.0 * sim.uav_velocities()[0, 0, :2], -6, 6)
        force[0, :2] = push
        sim.step(force)
        if sim.collided[0]:
            break
    assert sim.collided[0]
    assert "obstacle" in sim.collision_reason


def test_bad_control_rate_names_the_field():
    with pytest.raises(ValidationError) as info:
        MujocoSim(Scenario.load("paper-sim1"), control_dt=0.003)
    assert info.value.field == "control_dt"


def test_non_finite_force_is_rejected():
    scenario = Scenario.load("paper-sim1")
    sim = MujocoSim(scenario)
    sim.set_state(start_state(scenario))
    with pytest.raises(ValidationError):
        sim.step(np.full((2, 3), np.nan))


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_parity_with_the_analytic_backend_over_one_second(name):
    """Same start, taut cables, hover thrust plus a small varying input for 1 s: the two
    backends' payloads stay within 2 cm (measured: 3 mm for sim2, 4 mm for sim1)."""
    scenario = Scenario.load(name)
    sys = scenario.system
    x0 = start_state(scenario)
    analytic = AnalyticSim(sys, 1, dt=0.002, substeps=10)
    analytic.set_state(x0)
    mj = MujocoSim(scenario, control_dt=0.02)
    mj.set_state(x0)
    hover = hover_force(scenario)
    gap, moved = 0.0, 0.0
    for k in range(50):
        du = np.zeros_like(hover)
        du[0] = [0.3 * np.sin(2 * np.pi * k * 0.02), 0.2, 0.3]
        du[1, 2] = -0.2
        analytic.step((hover + du).reshape(1, -1))
        mj.step(hover + du)
        assert np.all(analytic.tension > 0) and not slack_cables(mj).any()  # taut throughout
        gap = max(gap, np.linalg.norm(analytic.payload_position()[0] - mj.payload_position()[0]))
        moved = max(moved, np.linalg.norm(analytic.payload_position()[0] - x0[0, :3]))
    assert moved > 0.05  # the input moved the payload: the agreement is not trivial
    assert gap < 0.02


def test_state_round_trip_through_bodies():
    scenario = Scenario.load("paper-sim2")
    sim = MujocoSim(scenario)
    x = start_state(scenario).copy()
    x[0, scenario.system.nq:] = 0.0
    sim.set_state(x)
    back = sim.x
    wrap = np.remainder(back[0, 3:9:2] - x[0, 3:9:2] + np.pi, 2 * np.pi) - np.pi  # azimuths modulo 2 pi
    np.testing.assert_allclose(wrap, 0.0, atol=1e-6)
    back[0, 3:9:2] = x[0, 3:9:2]
    np.testing.assert_allclose(back, x, atol=1e-6)


def test_state_keeps_the_azimuths_it_was_set_with_beyond_pi():
    """The backend reads its state through kinematics.state_from_positions: an azimuth set
    beyond pi reads back as set, not 2 pi apart as the arcsin/arctan2 form of old did."""
    scenario = Scenario.load("paper-sim2")
    sim = MujocoSim(scenario)
    x = start_state(scenario).copy()
    x[0, scenario.system.nq:] = 0.0
    x[0, 3] += 2 * np.pi  # the same configuration, the first cable's azimuth one turn on
    sim.set_state(x)
    np.testing.assert_allclose(sim.x, x, atol=1e-6)
