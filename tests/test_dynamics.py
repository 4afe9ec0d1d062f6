"""The one symbolic model against an independent Newton derivation, energy and hover."""

from __future__ import annotations

import numpy as np
import pytest

from newton_reference import newton_qdd
from slung import Model, System
from slung.model.dynamics import symbolic_model

N_RANGE = [2, 3, 4, 5, 6]


def random_system(n: int, rng: np.random.Generator) -> System:
    return System(tuple(rng.uniform(0.5, 2.0, n)), float(rng.uniform(0.1, 1.0)), tuple(rng.uniform(0.8, 2.0, n)))


def random_state(system: System, rng: np.random.Generator, count: int):
    q = np.empty((count, system.nq))
    q[:, :3] = rng.uniform(-2, 2, (count, 3))
    q[:, 3::2] = rng.uniform(-np.pi, np.pi, (count, system.n))
    q[:, 4::2] = rng.uniform(0.2, 1.3, (count, system.n))
    qd = rng.normal(0, 1.0, (count, system.nq))
    u = rng.normal(0, 10.0, (count, system.nu))
    return q, qd, u


@pytest.mark.parametrize("n", N_RANGE)
def test_model_matches_newton_derivation(n, rng):
    system = random_system(n, rng)
    model = Model(system)
    q, qd, u = random_state(system, rng, 50)
    qdd, tension = model.accelerations_and_tensions(q, qd, u)
    for k in range(len(q)):
        ref_qdd, ref_tension = newton_qdd(system, q[k], qd[k], u[k])
        scale = 1.0 + np.abs(ref_qdd).max()
        np.testing.assert_allclose(qdd[k], ref_qdd, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(tension[k], ref_tension, rtol=0, atol=1e-9 * (1 + np.abs(ref_tension).max()))


def test_batched_numpy_path_equals_casadi_pointwise(rng):
    system = random_system(3, rng)
    model = Model(system)
    q, qd, u = random_state(system, rng, 5000)  # more than one chunk
    batched = model.qdd(q, qd, u)
    fn = symbolic_model(3).qdd
    for k in (0, 4095, 4096, 4999):
        pointwise = np.asarray(fn(q[k], qd[k], u[k], system.parameters())).ravel()
        np.testing.assert_allclose(batched[k], pointwise, rtol=1e-12, atol=1e-12)


def test_leading_batch_dimensions_and_broadcasting(rng):
    system = random_system(2, rng)
    model = Model(system)
    q, qd, u = random_state(system, rng, 12)
    out = model.qdd(q.reshape(3, 4, -1), qd.reshape(3, 4, -1), u[0])  # u broadcast
    assert out.shape == (3, 4, system.nq)
    np.testing.assert_allclose(out.reshape(12, -1)[5], model.qdd(q[5], qd[5], u[0]))


def rk4_rollout(system, x0: np.ndarray, u: np.ndarray, dt: float, steps: int) -> np.ndarray:
    """Final state of ``steps`` RK4 steps of the symbolic model, run inside CasADi's VM
    (mapaccum) so that 5 s at 1e-3 s costs a fraction of a second for any n."""
    import casadi as ca

    from slung.model.dynamics import symbolic_model

    f = symbolic_model(system.n).f
    x = ca.SX.sym("x", system.nx)
    theta = ca.DM(system.parameters())
    k1 = f(x, u, theta)
    k2 = f(x + 0.5 * dt * k1, u, theta)
    k3 = f(x + 0.5 * dt * k2, u, theta)
    k4 = f(x + dt * k3, u, theta)
    step = ca.Function("step", [x], [x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return np.asarray(step.mapaccum(steps)(x0))[:, -1]


@pytest.mark.parametrize("n", [2, 3, 5, 6])
def test_energy_conserved_without_input(n, rng):
    system = random_system(n, rng)
    model = Model(system)
    q, qd, _ = random_state(system, rng, 3)
    q[:, 2] += 5.0  # keep U away from zero so a relative figure means something
    x = np.concatenate([q, 0.5 * qd], axis=-1)
    e0 = model.energy(*system.split_x(x))
    x1 = np.stack([rk4_rollout(system, xi, np.zeros(system.nu), 1e-3, 5000) for xi in x])  # 5 s
    e1 = model.energy(*system.split_x(x1))
    assert np.all(np.isfinite(e1))
    assert np.all(np.abs(e1 - e0) <= 1e-6 * np.abs(e0))


def test_numpy_rk4_step_matches_the_casadi_rollout(rng):
    system = random_system(3, rng)
    model = Model(system)
    q, qd, _ = random_state(system, rng, 1)
    x = np.concatenate([q[0], 0.5 * qd[0]])
    u = np.tile([0.2, -0.1, 12.0], 3)
    xn = x.copy()
    for _ in range(50):
        xn = model.rk4_step(xn, u, 1e-3)
    np.testing.assert_allclose(xn, rk4_rollout(system, x, u, 1e-3, 50), atol=1e-10)


def test_energy_with_constant_thrust_is_conserved_as_work(rng):
    # a constant force is conservative: T + U - sum u_i . xi_i stays constant
    system = random_system(3, rng)
    model = Model(system)
    alpha, beta = np.array([0.3, 2.4, 4.5]), np.array([1.0, 1.1, 1.05])
    u = system.hover_control(alpha, beta)
    x = np.concatenate([system.pack_q(np.array([0, 0, 1.0]), alpha, beta), rng.normal(0, 0.3, system.nq)])

    def total(x):
        q, qd = system.split_x(x)
        return model.energy(q, qd) - np.sum(u.reshape(-1, 3) * model.uav_positions(q))

    e0 = total(x)
    x = rk4_rollout(system, x, u, 1e-3, 2000)
    assert abs(total(x) - e0) <= 1e-8 * max(1.0, abs(e0))


def even_formation(n: int, beta: float = 1.05):
    alpha = 0.4 + 2 * np.pi * np.arange(n) / n
    return alpha, np.full(n, beta)


@pytest.mark.parametrize("n", N_RANGE)
def test_hover_is_an_equilibrium_with_positive_tensions(n, rng):
    system = System.uniform(n, 1.22, 0.41, 1.5)
    model = Model(system)
    alpha, beta = even_formation(n)
    q = system.pack_q(np.array([0.3, -0.2, 0.8]), alpha, beta)
    u = system.hover_control(alpha, beta)
    qdd, tension = model.accelerations_and_tensions(q, np.zeros(system.nq), u)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-9)
    assert np.all(tension > 0)
    vertical = np.sum(tension * model.cable_directions(q)[:, 2])
    assert vertical == pytest.approx(system.payload_mass * system.g, rel=1e-12)


def test_hover_of_unequal_team(rng):
    system = System((1.0, 1.3, 1.6), 0.5, (1.2, 1.5, 1.8))
    alpha, beta = np.array([0.0, 2.0, 4.0]), np.array([0.9, 1.0, 1.1])
    q = system.pack_q(np.zeros(3), alpha, beta)
    qdd = Model(system).qdd(q, np.zeros(system.nq), system.hover_control(alpha, beta))
    np.testing.assert_allclose(qdd, 0.0, atol=1e-9)


def test_uav_kinematics_match_symbolic(rng):
    system = random_system(4, rng)
    model = Model(system)
    q, qd, _ = random_state(system, rng, 3)
    sym = symbolic_model(4)
    for k in range(3):
        pos = np.asarray(sym.uav_pos(q[k], system.parameters())).T
        vel = np.asarray(sym.uav_vel(q[k], qd[k], system.parameters())).T
        np.testing.assert_allclose(model.uav_positions(q[k]), pos, atol=1e-12)
        np.testing.assert_allclose(model.uav_velocities(q[k], qd[k]), vel, atol=1e-12)
        energy = float(sym.energy(q[k], qd[k], system.parameters()))
        assert model.energy(q[k], qd[k]) == pytest.approx(energy, rel=1e-12)


def test_wrong_shapes_raise_named_errors():
    from slung import ValidationError

    model = Model(System.uniform(2, 1.0, 0.2, 1.0))
    with pytest.raises(ValidationError, match="^u:"):
        model.qdd(np.zeros(7), np.zeros(7), np.zeros(5))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_implicit_residual_and_tension_match_the_model(n, rng):
    """The planner's d'Alembert-form residual vanishes at the model's qdd, equals M a - h at
    any trial a, and gives the model's tensions."""
    sys = System.uniform(n, payload_mass=1.2, uav_mass=0.6, cable_length=1.1)
    model, sm, theta = Model(sys), symbolic_model(n), sys.parameters()
    for _ in range(5):
        angles = np.stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0.2, 1.3, n)], axis=1)  # alpha, beta
        q = np.concatenate([rng.normal(size=3), angles.ravel()])
        qd = rng.normal(scale=0.5, size=sys.nq)
        u = np.tile([0.5, -0.3, 9.0], n) + rng.normal(scale=0.5, size=sys.nu)
        qdd = model.qdd(q, qd, u)
        residual, tension = (np.asarray(v).ravel() for v in sm.implicit(q, qd, qdd, u, theta))
        np.testing.assert_allclose(residual, 0.0, atol=1e-9)
        np.testing.assert_allclose(tension, model.tension(q, qd, u), atol=1e-9)
        trial = rng.normal(size=sys.nq)
        expected = np.asarray(sm.mass_matrix(q, theta) @ trial - sm.bias(q, qd, u, theta)).ravel()
        np.testing.assert_allclose(np.asarray(sm.implicit(q, qd, trial, u, theta)[0]).ravel(), expected, atol=1e-9)


def test_the_casadi_rollouts_are_the_numpy_rk4_steps():
    """Model.rollout / interval_rollouts (dynamics.rk4_interval, one CasADi call per interval)
    give the states of Model.rk4_step step by step, to the last bit."""
    import slung
    from slung.model.dynamics import Model

    sc = slung.Scenario.load("paper-sim2")
    model = Model(sc.system)
    x0 = np.concatenate([sc.start.q(), np.zeros(sc.system.nq)])
    hover = sc.system.hover_control(np.asarray(sc.start.alpha), np.asarray(sc.start.beta))
    controls = np.stack([hover * 1.01, hover * 0.99, hover])
    states = [x0]
    for u in controls:
        for _ in range(5):
            states.append(model.rk4_step(states[-1], u, 0.01))
    np.testing.assert_array_equal(model.rollout(x0, controls, 0.01, 5), np.array(states))
    pieces = model.interval_rollouts(np.array(states[:-1:5]), controls, 0.01, 5)
    np.testing.assert_array_equal(pieces.reshape(-1, x0.size), np.array(states[1:]))
