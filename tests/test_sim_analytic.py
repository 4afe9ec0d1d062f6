"""Analytic backend: the batched Newton-Euler form equals the symbolic Euler-Lagrange model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slung import Model, Scenario, System, ValidationError
from slung.sim import AnalyticSim, FastModel


def random_states(system: System, rng: np.random.Generator, count: int):
    n = system.n
    q = np.concatenate([rng.uniform(-1, 1, (count, 3)), np.stack(
        [rng.uniform(-math.pi, math.pi, (count, n)), rng.uniform(0.3, 1.3, (count, n))], -1).reshape(count, 2 * n)], -1)
    qd = rng.normal(0, 0.5, (count, system.nq))
    u = rng.normal(0, 5, (count, system.nu)) + np.tile([0, 0, 15.0], n)
    return np.concatenate([q, qd], -1), u


@pytest.mark.parametrize("n", [2, 3, 5])
def test_fast_model_matches_symbolic_model(n, rng):
    system = System(tuple(rng.uniform(0.8, 1.5, n)), 0.3, tuple(rng.uniform(1.0, 2.0, n)))
    x, u = random_states(system, rng, 64)
    fast, ref = FastModel(system), Model(system)
    qdd, tension = fast.accelerations_and_tensions(x, u)
    q, qd = system.split_x(x)
    np.testing.assert_allclose(qdd, ref.qdd(q, qd, u), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tension, ref.tension(q, qd, u), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fast.uav_positions(x), ref.uav_positions(q), atol=1e-12)
    np.testing.assert_allclose(fast.uav_velocities(x), ref.uav_velocities(q, qd), atol=1e-12)


def test_unbatched_inputs_give_unbatched_outputs(rng):
    system = Scenario.load("paper-sim2").system
    x, u = random_states(system, rng, 3)
    fast = FastModel(system)
    np.testing.assert_allclose(fast.rk4_step(x[1], u[1], 0.01), fast.rk4_step(x, u, 0.01)[1], atol=1e-14)
    qdd, tension = fast.accelerations_and_tensions(x[0], u[0])
    assert qdd.shape == (system.nq,) and tension.shape == (system.n,)


def test_rk4_step_matches_symbolic_rk4(rng):
    system = Scenario.load("paper-sim1").system
    x, u = random_states(system, rng, 8)
    np.testing.assert_allclose(FastModel(system).rk4_step(x, u, 0.01), Model(system).rk4_step(x, u, 0.01),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("rate", [0.05, 1.0, 5.0, 20.0])
def test_rk4_step_matches_symbolic_rk4_at_every_angle_rate(rate, rng):
    """The RK4 stages rotate cos/sin by Taylor polynomials whose length depends on the largest
    angle increment, and compute them afresh past the longest one: angle rates (rad/s) whose
    increments over dt = 0.02 s fall in each tier and beyond it give symbolic RK4's step."""
    system = Scenario.load("paper-sim2").system
    x, u = random_states(system, rng, 8)
    x[:, system.nq + 3:] = rng.uniform(-rate, rate, (8, 2 * system.n))
    np.testing.assert_allclose(FastModel(system).rk4_step(x, u, 0.02), Model(system).rk4_step(x, u, 0.02),
                               rtol=1e-9, atol=1e-9)


def test_a_nan_state_steps_to_nan_without_raising(rng):
    # NaN angle increments fail every Taylor tier's test; they must take the exact path
    system = Scenario.load("paper-sim2").system
    x, u = random_states(system, rng, 2)
    x[0, system.nq + 3] = np.nan
    with np.errstate(invalid="ignore"):
        out = FastModel(system).rk4_step(x, u, 0.02)
    assert np.isnan(out[0]).any()
    np.testing.assert_allclose(out[1], Model(system).rk4_step(x[1:], u[1:], 0.02)[0], rtol=1e-9, atol=1e-9)


def test_batched_sim_steps_copies_independently(rng):
    scenario = Scenario.load("paper-sim2")
    system = scenario.system
    x, u = random_states(system, rng, 4)
    batch = AnalyticSim(system, 4, dt=0.01, substeps=2)
    batch.set_state(x)
    batch.step(u)
    for b in range(4):
        one = AnalyticSim(system, 1, dt=0.01, substeps=2)
        one.set_state(x[b:b + 1])
        one.step(u[b:b + 1])
        np.testing.assert_allclose(batch.x[b], one.x[0], atol=1e-12)
    assert np.allclose(batch.time, 0.02)


def test_hover_stays_at_rest():
    scenario = Scenario.load("paper-sim2")
    system = scenario.system
    sim = AnalyticSim(system, 2, dt=0.01, substeps=2)
    x0 = np.concatenate([scenario.start.q(), np.zeros(system.nq)])
    sim.set_state(np.tile(x0, (2, 1)))
    u = system.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta))
    for _ in range(50):
        sim.step(np.tile(u, (2, 1)))
    np.testing.assert_allclose(sim.x, np.tile(x0, (2, 1)), atol=1e-9)
    assert np.all(sim.tension > 0)


@pytest.mark.parametrize("kwargs, field", [({"num": 0}, "num"), ({"dt": 0.0}, "dt"), ({"substeps": 1.5}, "substeps")])
def test_bad_sim_arguments_name_the_field(kwargs, field):
    with pytest.raises(ValidationError) as info:
        AnalyticSim(Scenario.load("paper-sim1").system, **kwargs)
    assert info.value.field == field


@pytest.mark.parametrize("name", ["paper-sim1", "paper-sim2"])
def test_rk4_at_the_control_rate_is_accurate(name):
    """The env integrates one RK4 step per 20 ms control period: against 1 ms steps over 2 s of
    hover plus a varying input the payload differs by < 1e-6 m (measured ~5e-9 m)."""
    from slung.sim.flight import ANALYTIC_STEP

    scenario = Scenario.load(name)
    system = scenario.system
    x0 = np.concatenate([scenario.start.q(), np.zeros(system.nq)])[None]
    hover = system.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta)).reshape(system.n, 3)
    coarse = AnalyticSim(system, 1, dt=ANALYTIC_STEP, substeps=1)
    fine = AnalyticSim(system, 1, dt=0.001, substeps=20)
    for sim in (coarse, fine):
        sim.set_state(x0)
    for k in range(100):
        du = np.zeros_like(hover)
        du[0] = [0.5 * np.sin(2 * np.pi * k * 0.02), 0.3, 0.5]
        du[1, 2] = -0.3
        for sim in (coarse, fine):
            sim.step((hover + du).reshape(1, -1))
    assert np.linalg.norm(coarse.payload_position() - fine.payload_position()) < 1e-6


def test_carried_trig_matches_fresh_trig_over_a_long_flight():
    """The simulator rotates the cos/sin of its angles from step to step instead of calling
    trig functions; over 600 steps of a swinging team it stays on the plain RK4 path."""
    scenario = Scenario.load("paper-sim2")
    sys = scenario.system
    rng = np.random.default_rng(5)
    x0 = np.concatenate([scenario.start.q(), np.zeros(sys.nq)])
    x = np.tile(x0, (16, 1)) + rng.normal(0, 0.05, (16, sys.nx))
    hover = sys.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta))
    sim = AnalyticSim(sys, 16, dt=0.02)
    sim.set_state(x)
    plain = x.copy()
    for k in range(600):
        u = np.tile(hover, (16, 1)) + np.sin(0.05 * k) * rng.normal(0, 0.5, (16, sys.nu))
        sim.step(u)
        plain = sim.model.rk4_step(plain, u, 0.02)
        pos, _ = sim.uav_kinematics()
    np.testing.assert_allclose(sim.x, plain, atol=1e-9)
    np.testing.assert_allclose(pos, sim.model.uav_positions(plain), atol=1e-9)
