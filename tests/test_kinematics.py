"""The kinematics and the integration rules, each written once (slung.model.kinematics,
slung.model.integrators), against independent forms."""

import casadi as ca
import numpy as np

from slung.model import kinematics
from slung.model.dynamics import Model
from slung.model.fast_model import FastModel
from slung.model.integrators import euler_step, rk4_step
from slung.model.system import System

RNG = np.random.default_rng(0)


def _angles(shape):
    return RNG.uniform(-np.pi, np.pi, shape), RNG.uniform(-1.2, 1.2, shape)


def test_cable_directions_are_unit_and_match_casadi():
    alpha, beta = _angles((5, 3))
    eta = kinematics.cable_directions(alpha, beta)
    np.testing.assert_allclose(np.linalg.norm(eta, axis=-1), 1.0, rtol=0, atol=1e-15)
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    symbolic = ca.Function("eta", [a, b], [kinematics.cable_directions(a, b)])
    np.testing.assert_allclose(np.array(symbolic(alpha[2, 1], beta[2, 1])).ravel(), eta[2, 1], atol=1e-15)
    np.testing.assert_allclose(eta[..., 2], np.sin(beta))  # the elevation alone sets the height


def test_uav_positions_lie_on_the_cables_and_velocities_differentiate_them():
    payload, lengths = RNG.normal(size=(4, 3)), np.array([0.8, 1.0, 1.3])
    alpha, beta = _angles((4, 3))
    xi = kinematics.uav_positions(payload, alpha, beta, lengths)
    np.testing.assert_allclose(np.linalg.norm(xi - payload[:, None], axis=-1), np.broadcast_to(lengths, (4, 3)))
    vp, ald, bed, h = RNG.normal(size=(4, 3)), RNG.normal(size=(4, 3)), RNG.normal(size=(4, 3)), 1e-6
    plus = kinematics.uav_positions(payload + h * vp, alpha + h * ald, beta + h * bed, lengths)
    minus = kinematics.uav_positions(payload - h * vp, alpha - h * ald, beta - h * bed, lengths)
    np.testing.assert_allclose(kinematics.uav_velocities(vp, alpha, beta, ald, bed, lengths),
                               (plus - minus) / (2 * h), atol=1e-8)


def test_models_share_the_kinematics():
    system = System(uav_mass=[1.0, 1.1, 0.9], payload_mass=0.5, cable_length=[1.0, 1.2, 0.9])
    x = np.concatenate([RNG.normal(size=3), RNG.uniform(-1, 1, 6), RNG.normal(size=9)])
    q, qd = system.split_x(x)
    model, fast = Model(system), FastModel(system)
    np.testing.assert_array_equal(model.uav_positions(q), fast.uav_positions(x))
    np.testing.assert_allclose(model.uav_velocities(q, qd), fast.uav_velocities(x), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(model.cable_directions(q), fast.eta(x))


def test_rules_have_their_order_on_a_linear_system():
    a = np.array([[0.0, 1.0], [-4.0, -0.3]])  # a damped oscillator, x' = A x

    def rate(x):
        return x @ a.T

    x0, t = np.array([1.0, 0.0]), 1.0
    w, v = np.linalg.eig(a)
    exact = np.real(v @ np.diag(np.exp(w * t)) @ np.linalg.solve(v, x0))
    errors = {}
    for step in (euler_step, rk4_step):
        for count in (50, 100):
            x = x0
            for _ in range(count):
                x = step(rate, x, t / count)
            errors[step.__name__, count] = np.linalg.norm(x - exact)
    assert 1.8 < errors["euler_step", 50] / errors["euler_step", 100] < 2.2  # first order
    assert 14 < errors["rk4_step", 50] / errors["rk4_step", 100] < 18  # fourth order: 2^4


def test_rules_build_the_same_numbers_symbolically():
    a = np.array([[0.0, 1.0], [-4.0, -0.3]])
    xs = ca.SX.sym("x", 2)
    symbolic = ca.Function("step", [xs], [rk4_step(lambda x: ca.mtimes(ca.DM(a), x), xs, 0.1)])
    x0 = np.array([0.3, -0.2])
    np.testing.assert_allclose(np.array(symbolic(x0)).ravel(), rk4_step(lambda x: a @ x, x0, 0.1), atol=1e-15)


def test_the_old_names_warn_and_give_the_one_form():
    import warnings

    import pytest

    from slung.model.dynamics import cable_direction_symbolic
    from slung.planner.collision import cable_unit_symbolic
    from slung.sim.mujoco_backend import state_from_bodies

    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    for old in (cable_direction_symbolic, cable_unit_symbolic):
        with pytest.warns(DeprecationWarning, match="kinematics.cable_directions"):
            eta = old(a, b)
        both = ca.Function("both", [a, b], [eta, kinematics.cable_directions(a, b)])
        old_eta, new_eta = both(0.3, -0.7)
        np.testing.assert_array_equal(np.asarray(old_eta), np.asarray(new_eta))
    payload, velocity = RNG.normal(size=(2, 3)), RNG.normal(size=(2, 3))
    uav, uav_velocity = payload[:, None] + RNG.normal(size=(2, 3, 3)), RNG.normal(size=(2, 3, 3))
    with pytest.warns(DeprecationWarning, match="kinematics.state_from_positions"):
        old = state_from_bodies(payload, velocity, uav, uav_velocity)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(old, kinematics.state_from_positions(payload, velocity, uav, uav_velocity))
