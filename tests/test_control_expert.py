"""The expert (plan + cascade PID + swing damper) delivers the paper's payloads in MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from slung import Scenario
from slung.control import SwingGains
from slung.envs.scenarios import plan_for
from slung.sim.flight import fly_plan


@pytest.fixture(scope="module", params=["paper-sim2", "paper-sim1"])
def plan(request):
    return plan_for(Scenario.load(request.param))  # cached for the whole test session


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


def test_swing_damper_is_what_settles_the_two_uav_payload(plan):
    """Without the damper the 2-UAV payload keeps swinging (measured +-0.2 m after 5 s)."""
    if plan.scenario.system.n != 2:
        pytest.skip("the free pendulum mode exists with two UAVs")
    plain = fly_plan(plan, "mujoco", swing=SwingGains(0.0, 0.0))
    window = plain.times > plain.times[-1] - 1.0
    swing = np.linalg.norm(plain.payload[window] - plain.goal, axis=-1).max()
    assert swing > 0.05
    assert fly_plan(plan, "mujoco").metrics["payload_error_final_m"] < 0.05
