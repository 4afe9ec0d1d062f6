"""The single environment's fast paths fly what the general ones fly: the compiled one-copy
analytic step (:func:`slung.sim.analytic.single_step_function`) against the numpy model, and
the MuJoCo backend's inlined attitude law for all UAVs against the per-UAV one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slung import Scenario
from slung.sim.analytic import AnalyticSim, single_step_function


@pytest.fixture(scope="module")
def scenario():
    return Scenario.load("paper-sim2")


def test_compiled_single_step_matches_the_numpy_model(scenario, monkeypatch):
    from slung.model.compiled import c_compiler

    if c_compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("SLUNG_COMPILE", "1")  # the suite runs on the VM; this test compiles (private cache)
    single_step_function.cache_clear()
    try:
        system = scenario.system
        fast, slow = AnalyticSim(system, 1, dt=0.02, substeps=2), AnalyticSim(system, 1, dt=0.02, substeps=2)
        assert fast._single is not None
        slow._single = None
        x0 = np.concatenate([scenario.start.q(), np.zeros(system.nq)])[None]
        u = system.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta))[None] * 1.05
        for sim in (fast, slow):
            sim.set_parameters(np.array([0.9 * system.payload_mass]), np.asarray(system.cable_length)[None] * 1.02)
            sim.set_state(x0)
        for _ in range(50):
            fast.step(u)
            slow.step(u)
        np.testing.assert_allclose(fast.x, slow.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.tension, slow.tension, rtol=0, atol=1e-10)
        np.testing.assert_allclose(fast.uav_kinematics()[0], slow.uav_kinematics()[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.time, slow.time)
        fast.step(u, payload_force=np.ones((1, 3)))  # an external payload force: the numpy model
    finally:
        single_step_function.cache_clear()


def test_no_compiled_step_on_the_vm_or_for_a_batch(scenario):
    assert single_step_function(scenario.system.n) is None  # SLUNG_COMPILE=0 in the tests
    assert AnalyticSim(scenario.system, 4)._single is None


def test_inlined_attitude_law_is_bit_identical(scenario):
    from slung.sim.mujoco_backend import MujocoSim

    sim = MujocoSim(scenario)
    n = scenario.system.n
    rng = np.random.default_rng(3)
    for k in range(300):
        q = rng.normal(size=(n, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        w, f = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) * 5
        if k % 50 == 0:
            f[0] = 0.0  # the no-thrust branch
        sim.yaw = rng.normal(size=n)
        per_uav = []
        for i in range(n):
            per_uav += sim._attitude_law(i, q[i].tolist(), w[i].tolist(), f[i].tolist())
        inlined = sim._attitude_controls(q.ravel().tolist(), w.ravel().tolist(), f.tolist(),
                                         [(math.cos(y), math.sin(y)) for y in sim.yaw])
        assert inlined == per_uav
