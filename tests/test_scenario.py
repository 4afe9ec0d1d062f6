"""Scenario files: the paper's two simulations, round trips, strict validation."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slung import Scenario, SlungError, ValidationError
from slung.scenario import shipped_scenarios

PAPER = ["paper-sim1", "paper-sim2"]


@pytest.mark.parametrize("name", PAPER)
def test_paper_scenarios_load_validate_and_round_trip(name, tmp_path):
    scenario = Scenario.load(name)
    assert scenario.validate() is scenario
    path = scenario.save(tmp_path / f"{name}.toml")
    again = Scenario.load(path)
    assert again == scenario
    assert Scenario.from_toml(again.to_toml()) == scenario
    assert "reconstruct" in scenario.source


def test_paper_numbers_are_the_design_tables():
    s1, s2 = Scenario.load("paper-sim1"), Scenario.load("paper-sim2")
    assert s1.system.n == 2 and s2.system.n == 3
    assert s1.system.payload_mass == 0.15 and s2.system.payload_mass == 0.41
    assert s1.start.payload == (0.2, -1.6, 0.5) and s2.goal.payload == (0.0, 1.3, 0.8)
    assert np.allclose(np.degrees(s2.start.alpha), [90, -30, 210])
    assert np.allclose(np.degrees(s1.goal.beta), [68.5, 68.5])
    assert s1.limits.uav_separation_min == 1.09 and s2.limits.uav_separation_min == 1.1
    assert [o.center for o in s2.obstacles] == [(-1.4, -1.0), (0.65, 0.3), (1.4, -0.5), (-2.1, 0.5), (2.1, 0.5)]
    assert math.degrees(s1.limits.tilt_max) == pytest.approx(45.0)


def test_paper_sim1_with_the_papers_d_u_is_rejected():
    data = Scenario.load("paper-sim1").to_dict()
    data["limits"]["uav_separation_min"] = 1.1
    with pytest.raises(ValidationError, match="goal") as info:
        Scenario.from_dict(data)
    assert "uav_separation_min" in str(info.value)


def test_shipped_names_and_unknown_name():
    assert set(PAPER) <= set(shipped_scenarios())
    with pytest.raises(SlungError, match="paper-sim1"):
        Scenario.load("no-such-scenario")


def _data():
    return Scenario.load("paper-sim2").to_dict()


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["system"].__setitem__("payload_mass", -0.4), "system.payload_mass"),
        (lambda d: d["system"].__setitem__("uav_mass", [1.2, 1.2]), "cable_length"),
        (lambda d: d.__setitem__("colour", "red"), "colour"),
        (lambda d: d["limits"].__setitem__("tilt_max_deg", 95.0), "limits.tilt_max"),
        (lambda d: d["limits"].__setitem__("tilt", 0.5), "limits.tilt"),
        (lambda d: d["start"].__setitem__("payload", [0.0, 1.0]), "start.payload"),
        (lambda d: d["start"].__setitem__("alpha", [1.0, 2.0, 3.0]), "start.alpha"),
        (lambda d: d["goal"].__setitem__("beta_deg", [62.5, 62.5, 70.0]), "goal.beta[2]"),
        (lambda d: d["obstacles"][1].__setitem__("radius", "wide"), "obstacles[1].radius"),
        (lambda d: d["obstacles"][0].__setitem__("type", "sphere"), "obstacles[0].type"),
        (lambda d: d["obstacles"][0].__setitem__("center", [0.0, -1.5]), "start"),  # inside an obstacle
        (lambda d: d["obstacles"][0].__setitem__("center", [0.0, 1.3]), "goal"),
        (lambda d: d["limits"].__setitem__("uav_separation_min", 3.0), "start"),
        (lambda d: d["body"].__setitem__("half_width", 0.0), "body.half_width"),
        (lambda d: d["system"].__setitem__("g", float("nan")), "system.g"),
    ],
)
def test_bad_values_name_the_field(mutate, field):
    data = _data()
    mutate(data)
    with pytest.raises(ValidationError) as info:
        Scenario.from_dict(data)
    assert info.value.field == field or info.value.field.endswith(field), str(info.value)


def _paper_sim2_with(**fields):
    import dataclasses

    from slung.scenario import Configuration

    sc = Scenario.load("paper-sim2")
    start, limits = sc.start, sc.limits
    changes = {
        "nan_payload": {"start": Configuration((float("nan"), -1.5, 0.5), start.alpha, start.beta)},
        "short_payload": {"start": Configuration((0.0, -1.5), start.alpha, start.beta)},
        "below_floor": {"start": Configuration((0.0, -1.5, -5.0), start.alpha, start.beta)},
        # a low start and a wide range, so that only the elevation check (not the range) fires
        "goal_below_horizontal": {"start": Configuration(start.payload, start.alpha, (0.1,) * 3),
                                  "beta_range": (0.3,) * 3,
                                  "goal": Configuration(sc.goal.payload, sc.goal.alpha, (-0.05,) * 3)},
        "tension_text": {"limits": dataclasses.replace(limits, tension_min="a")},
        "two_velocities": {"limits": dataclasses.replace(limits, payload_velocity_max=(1.0, 1.0))},
        "infinite_thrust": {"limits": dataclasses.replace(limits, thrust_z_max_weight=float("inf"))},
        "number_obstacle": {"obstacles": (1,)},
        # 1.1 x their own weight: (3 x 1.22 + 0.41) / (3 x 1.22) = 1.112 x carries the payload too
        "too_weak_to_lift": {"limits": dataclasses.replace(limits, thrust_z_max_weight=1.1)},
    }[fields["case"]]
    return sc.replace(**changes)


@pytest.mark.parametrize("case, field", [
    ("nan_payload", "start.payload"), ("short_payload", "start.payload"), ("below_floor", "start.payload"),
    ("goal_below_horizontal", "goal.beta[0]"), ("tension_text", "limits.tension_min"),
    ("two_velocities", "limits.payload_velocity_max"), ("infinite_thrust", "limits.thrust_z_max_weight"),
    ("number_obstacle", "obstacles[0]"), ("too_weak_to_lift", "limits.thrust_z_max_weight"),
])
def test_validate_checks_a_scenario_built_in_code(case, field):
    # replace() skips the file parser's checks; validate() must catch what it would have
    with pytest.raises(ValidationError) as info:
        _paper_sim2_with(case=case).validate()
    assert info.value.field == field, str(info.value)
    if case == "goal_below_horizontal":
        assert "cable elevation" in str(info.value)


def test_non_utf8_scenario_file_names_the_format(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"name = '\xff\xfe'\n\xff")
    with pytest.raises(ValidationError, match="UTF-8"):
        Scenario.load(path)


def test_validation_can_be_skipped_for_solver_tests():
    data = _data()
    data["obstacles"][0]["center"] = [0.0, 1.3]  # goal inside an obstacle
    scenario = Scenario.from_dict(data, validate=False)
    with pytest.raises(ValidationError):
        scenario.validate()


def test_broken_toml_is_a_slung_error():
    with pytest.raises(ValidationError, match="toml"):
        Scenario.from_toml("name = [unclosed")


def _paths(data, prefix=()):
    if isinstance(data, dict):
        for key, value in data.items():
            yield (*prefix, key)
            yield from _paths(value, (*prefix, key))
    elif isinstance(data, list):
        for k, value in enumerate(data):
            yield (*prefix, k)
            yield from _paths(value, (*prefix, k))


PATHS = list(_paths(_data()))
JUNK = st.one_of(
    st.none().map(lambda _: "text"),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10**6, 10**6),
    st.booleans(),
    st.text(max_size=5),
    st.lists(st.floats(-10, 10), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True, database=None)
@given(path=st.sampled_from(PATHS), value=JUNK, delete=st.booleans())
def test_any_corrupted_field_gives_a_slung_error_or_a_valid_scenario(path, value, delete):
    data = copy.deepcopy(_data())
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    if delete and isinstance(parent, dict):
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    try:
        scenario = Scenario.from_dict(data)
    except SlungError as exc:
        assert str(exc)  # names a field: "field: reason"
        assert ":" in str(exc)
    else:
        assert Scenario.from_toml(scenario.to_toml()) == scenario


@settings(max_examples=100, deadline=None, derandomize=True, database=None)
@given(text=st.text(max_size=200))
def test_arbitrary_text_never_raises_anything_but_slung_errors(text):
    try:
        Scenario.from_toml(text)
    except SlungError:
        pass
