"""The choice strings are declared once (slung.choices) and typed in the public signatures."""

from typing import get_args, get_type_hints

import pytest

import slung
from slung import choices
from slung.envs import TransportEnv, config
from slung.errors import ValidationError
from slung.families import SPLITS
from slung.planner import collision, transcription
from slung.planner.transcription import check_integrator
from slung.sim.flight import fly_plan


def test_runtime_tuples_are_the_literal_values():
    assert config.TASKS is choices.TASKS and config.BACKENDS is choices.BACKENDS and config.ACTIONS is choices.ACTIONS
    assert collision.COLLISIONS is choices.COLLISIONS and transcription.INTEGRATORS is choices.INTEGRATORS
    assert SPLITS is choices.SPLITS
    assert choices.COLLISIONS == get_args(choices.Collision) == ("dual", "distance")


def test_public_signatures_use_the_literals():
    hints = get_type_hints(slung.plan)
    assert hints["collision"] == choices.Collision and hints["integrator"] == choices.Integrator
    # the env's hints name Scenario and Plan, imported for type checkers only
    env = get_type_hints(TransportEnv.__init__, localns={"Scenario": slung.Scenario, "Plan": slung.Plan})
    assert (env["task"], env["backend"], env["action"]) == (choices.Task, choices.Backend, choices.Action)
    assert get_type_hints(fly_plan)["backend"] == choices.Backend


@pytest.mark.parametrize("name", choices.INTEGRATORS)
def test_validator_accepts_every_literal_value(name):
    assert check_integrator(name) == name


def test_validator_rejects_a_value_outside_the_literal():
    with pytest.raises(ValidationError, match="integrator"):
        check_integrator("rk5")
