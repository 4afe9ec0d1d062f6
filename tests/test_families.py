"""Random scenario families and suites: deterministic, valid, split-disjoint."""

from __future__ import annotations

import numpy as np
import pytest

from slung import SlungError, ValidationError
from slung.families import ForestFamily, Suite, sample, shipped_suites


def test_same_seed_same_scenario_and_every_sample_valid():
    family = ForestFamily(n=3)
    a = [sample(family, np.random.default_rng(s)) for s in range(15)]
    b = [sample(family, np.random.default_rng(s)) for s in range(15)]
    assert a == b
    for scenario in a:
        scenario.validate()
        assert len(scenario.obstacles) == 5
    assert len({s.start.payload for s in a}) == 15


@pytest.mark.parametrize("n", [2, 3, 4])
def test_shipped_suites_draw_valid_scenarios_per_split(n):
    suite = Suite.load(f"forest-{n}uav")
    assert f"forest-{n}uav" in shipped_suites()
    for split in ("train", "val", "test"):
        for k in range(3):
            scenario = suite.scenario(split, k)
            assert scenario.system.n == n
            scenario.validate()
    assert suite.scenario("test", 0) != suite.scenario("train", 0)
    assert set(suite.indices("train")).isdisjoint(suite.indices("test"))


def test_known_draw_is_stable_across_machines():
    # pins the generator: a change here changes every user's suite, which must be deliberate
    scenario = Suite.load("forest-3uav").scenario("test", 0)
    assert scenario.start.payload[1] == pytest.approx(-1.7773988362352529, abs=1e-12)
    assert scenario.system.n == 3


def test_bad_family_parameters_name_the_field():
    with pytest.raises(ValidationError, match="family.n"):
        ForestFamily(n=1)
    with pytest.raises(ValidationError, match="family.payload_mass"):
        ForestFamily(payload_mass=(0.5, 0.1))
    with pytest.raises(ValidationError, match="family.colour"):
        ForestFamily.from_dict({"colour": 1})
    with pytest.raises(ValidationError, match="index"):
        Suite.load("forest-2uav").scenario("test", 10**6)


def test_impossible_family_is_a_slung_error():
    crowded = ForestFamily(obstacle_count=(40, 40), obstacle_spacing_min=0.9)
    with pytest.raises(SlungError):
        sample(crowded, np.random.default_rng(0))
