"""The re-planner's state observer (slung.closedloop.estimation): its gains, and that it estimates better
than a raw measurement."""

from __future__ import annotations

import numpy as np
import pytest

import slung
from slung.closedloop.estimation import ObserverNoise, StateObserver, steady_state_gain
from slung.errors import ValidationError
from slung.model.dynamics import Model


def test_the_gain_trusts_the_measurement_more_when_the_model_is_worse():
    trusted = steady_state_gain(0.02, 0.01, 0.05, 0.1)
    doubted = steady_state_gain(0.02, 0.01, 0.05, 50.0)
    assert 0 < trusted[1, 1] < doubted[1, 1] < 1 and 0 < trusted[0, 0] < doubted[0, 0] < 1


def test_the_observer_beats_the_raw_measurement_on_a_swinging_flight(rng):
    """A team swinging under constant thrusts, measured with the environments' noise: the
    estimate's angles and rates are closer to the truth than the measurements."""
    sc = slung.Scenario.load("paper-sim2")
    model, dt = Model(sc.system), 0.02
    x = np.concatenate([sc.start.q(), np.zeros(sc.system.nq)])
    x[3 + 1] += 0.1  # a swing to follow
    u = sc.system.hover_control(np.asarray(sc.start.alpha), np.asarray(sc.start.beta)).reshape(-1)
    observer, nq = StateObserver(sc.system, dt), sc.system.nq
    noise = np.concatenate([np.full(nq, 0.01), np.full(nq, 0.05)])
    noise[3:nq] = noise[nq + 3:] = 0.0  # the angles' own noise follows from the UAVs'
    raw_errors, estimate_errors = [], []
    last = None
    for _ in range(150):
        x = model.rk4_step(x, u, dt)
        measured = x + rng.normal(0.0, 1.0, x.size) * noise
        measured[3:nq] += rng.normal(0.0, 0.014, nq - 3)
        measured[nq + 3:] += rng.normal(0.0, 0.07, nq - 3)
        estimate = observer.update(measured, last)
        last = u
        raw_errors.append(measured - x)
        estimate_errors.append(estimate - x)
    raw, est = (np.sqrt(np.mean(np.square(e[50:]), axis=0)) for e in (raw_errors, estimate_errors))
    assert est[3:nq].mean() < 0.6 * raw[3:nq].mean()  # angles
    assert est[nq + 3:].mean() < 0.8 * raw[nq + 3:].mean()  # angle rates
    assert est[:3].mean() < raw[:3].mean()  # payload position


def test_the_first_measurement_and_a_diverged_prediction_are_taken_as_they_are():
    sc = slung.Scenario.load("paper-sim2")
    observer = StateObserver(sc.system, 0.02)
    x = np.concatenate([sc.start.q(), np.zeros(sc.system.nq)])
    np.testing.assert_array_equal(observer.update(x, None), x)
    wild = np.full(sc.system.nu, 1e300)
    np.testing.assert_array_equal(observer.update(x + 0.01, wild), x + 0.01)


def test_bad_noise_levels_name_their_field():
    with pytest.raises(ValidationError, match="noise.velocity"):
        ObserverNoise(velocity=0.0)
    with pytest.raises(ValidationError, match="observer_noise"):
        slung.ReplanOptions(observer_noise={"bogus": 1.0})
    with pytest.raises(ValidationError, match="observer_noise.position"):
        slung.ReplanOptions(observer_noise={"position": -1.0})
