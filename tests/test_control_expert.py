"""The expert (plan + cascade PID + swing damper) delivers the paper's payloads in MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from slung import Scenario
from slung.control import SwingGains
from slung.sim.flight import fly_plan


@pytest.fixture(scope="module", params=["sim2_plan", "sim1_plan"], ids=["paper-sim2", "paper-sim1"])
def plan(request):
    return request.getfixturevalue(request.param)  # tests/conftest.py: planned once per session


def test_expert_delivers_within_5cm_without_contact_in_mujoco(plan):
    flight = fly_plan(plan, "mujoco")
    m = flight.metrics
    assert m["payload_error_final_m"] < 0.05, m
    assert not flight.collided, m
    assert m["min_clearance_m"] > 0.0
    assert np.all(flight.tension >= 0.0)


def test_expert_delivers_in_the_analytic_backend(plan):
    flight = fly_plan(plan, "analytic")
    assert flight.metrics["payload_error_final_m"] < 0.05, flight.metrics
    assert not flight.collided


class HoverPlan:
    """A "plan" that holds the start configuration of a scenario (for the damper test)."""

    def __init__(self, scenario):
        self.scenario, self.t_final = scenario, 0.0

    def sample(self, t):
        x = np.concatenate([self.scenario.start.q(), np.zeros(self.scenario.system.nq)])
        return np.tile(x, (len(np.atleast_1d(t)), 1))


@pytest.mark.parametrize("gains, settles", [(SwingGains(), True), (SwingGains(0.0, 0.0), False)])
def test_swing_damper_settles_a_swinging_two_uav_payload(gains, settles):
    """Two UAVs leave the payload a free pendulum about the line through them: kicked at
    0.5 m/s it keeps swinging under plain position holding and settles with the damper."""
    import mujoco

    from slung.control import ExpertController, Reference
    from slung.sim.mujoco_backend import MujocoSim

    scenario = Scenario.load("paper-sim1")
    ref = Reference.from_plan(HoverPlan(scenario), 0.02, hold=6.0)
    sim = MujocoSim(scenario)
    sim.set_state(ref.states[:1])
    sim.data.qvel[sim.payload_dof + 1] = 0.5  # across the UAV-UAV line (the UAVs sit on the x axis)
    mujoco.mj_forward(sim.model, sim.data)
    expert = ExpertController(ref, scenario, swing=gains)
    error = []
    for k in range(ref.steps):
        sim.step(expert(np.array([k]), sim.uav_positions(), sim.uav_velocities(), sim.payload_position(),
                        sim.payload_velocity()))
        error.append(np.linalg.norm(sim.payload_position()[0] - ref.states[0, :3]))
    last = max(error[-50:])  # the last second
    assert (last < 0.02) if settles else (last > 0.1), last
