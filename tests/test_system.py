"""System validation and state layout."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slung import System, ValidationError


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(uav_mass=(1.0,), payload_mass=0.2, cable_length=(1.0,)), "uav_mass"),
        (dict(uav_mass=(1.0, -1.0), payload_mass=0.2, cable_length=(1.0, 1.0)), "uav_mass[1]"),
        (dict(uav_mass=(1.0, 1.0), payload_mass=0.0, cable_length=(1.0, 1.0)), "payload_mass"),
        (dict(uav_mass=(1.0, 1.0), payload_mass=0.2, cable_length=(1.0, math.nan)), "cable_length[1]"),
        (dict(uav_mass=(1.0, 1.0), payload_mass=0.2, cable_length=(1.0,)), "cable_length"),
        (dict(uav_mass=(1.0, 1.0), payload_mass=0.2, cable_length=(1.0, 1.0), g=-9.81), "g"),
        (dict(uav_mass="heavy", payload_mass=0.2, cable_length=(1.0, 1.0)), "uav_mass"),
        (dict(uav_mass=(1.0, True), payload_mass=0.2, cable_length=(1.0, 1.0)), "uav_mass[1]"),
    ],
)
def test_invalid_systems_name_the_field(kwargs, field):
    with pytest.raises(ValidationError) as info:
        System(**kwargs)
    assert info.value.field == field


def test_uniform_rejects_small_teams():
    with pytest.raises(ValidationError, match="n"):
        System.uniform(1, 1.0, 0.1, 1.0)


def test_layout_helpers_round_trip():
    system = System.uniform(4, 1.2, 0.3, 1.5)
    assert (system.nq, system.nx, system.nu) == (11, 22, 12)
    payload, alpha, beta = np.array([1.0, 2, 3]), np.arange(4.0), np.arange(4.0) + 10
    q = system.pack_q(payload, alpha, beta)
    assert q[system.alpha_index(2)] == 2.0 and q[system.beta_index(2)] == 12.0
    for got, want in zip(system.unpack_q(q), (payload, alpha, beta)):
        np.testing.assert_array_equal(got, want)
    assert system.parameters().shape == (2 * 4 + 2,)
    assert system.total_mass == pytest.approx(4 * 1.2 + 0.3)
