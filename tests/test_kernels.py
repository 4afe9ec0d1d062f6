"""The planner's derivatives assembled from per-interval and per-node kernels
(slung.planner.kernels) against CasADi's own derivatives of the whole NLP."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import slung
from slung.model import compiled
from slung.planner import ProblemShape, kernels
from slung.planner.problem import Planner

SHAPES = [ProblemShape(2, 2, 10, 4, "dual", "rk4"), ProblemShape(3, 1, 8, 3, "dual", "euler", steps=2),
          ProblemShape(3, 2, 3, 4, "distance", "rk4"), ProblemShape(2, 0, 10, 3, "dual", "rk4"),
          ProblemShape(2, 1, 10, 3, "dual", "rk4", interior_points=0, angle_rate_rows=True),
          ProblemShape(4, 1, 3, 3, "distance", "euler", steps=2, cable_samples=2, interior_points=1),
          ProblemShape(2, 1, 10, 1, "dual", "euler"),  # N = 1: no interior node
          ProblemShape(2, 1, 10, 3, "dual", "rk4", moving=True, soft_ranges=True)]  # the range slacks in both kernels


def _values(f: ca.Function, *args) -> list[np.ndarray]:
    out = f(*args)
    return [ca.DM(v).full() for v in (out if isinstance(out, (list, tuple)) else [out])]


def _assert_same_derivatives(planner: Planner, derivatives: dict[str, ca.Function], rng) -> None:
    # CasADi differentiating the whole padded NLP itself (no derivative functions passed in)
    reference = ca.nlpsol("reference", "ipopt", planner._padded_nlp(), {"print_time": False, "ipopt": {"sb": "yes"}})
    x = rng.normal(size=planner.nw + 1)
    p, lam_g = rng.normal(size=planner.np), rng.normal(size=planner.lbg.size)
    for name, args in (("grad_f", (x, p)), ("jac_g", (x, p)), ("hess_lag", (x, p, 0.7, lam_g))):
        ours = _values(derivatives[name], *args)
        theirs = _values(reference.get_function({"grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g",
                                                 "hess_lag": "nlp_hess_l"}[name]), *args)
        for a, b in zip(ours, theirs, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(b).max()), err_msg=name)


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: f"{s.collision}-{s.integrator}-n{s.n}-obs{s.n_obstacles}-N{s.nodes}{'-soft' if s.soft_ranges else ''}"
                         f"-ip{s.interior_points}{'-rates' if s.angle_rate_rows else ''}")
def test_kernel_derivatives_equal_casadis_own_for_the_whole_nlp(shape, rng):
    """Uncompiled kernels, so no compiler is needed: the assembly (gather, map, scatter-add of
    overlapping Hessian blocks, the objective's own Hessian) is what is checked."""
    planner = Planner(shape)
    assert not planner.compiled  # tests run with SLUNG_COMPILE=0 (conftest): the same kernels on the VM
    _assert_same_derivatives(planner, planner.derivatives(), rng)


@pytest.fixture(scope="module")
def sim2():
    return slung.Scenario.load("paper-sim2")


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SLUNG_CACHE_DIR", str(tmp_path))
    return tmp_path / "kernels"


@pytest.mark.skipif(compiled.c_compiler() is None, reason="no C compiler on this machine (set CC)")
def test_compiled_kernels_give_the_same_derivatives_and_are_compiled_once(private_cache, monkeypatch, rng):
    monkeypatch.setenv("SLUNG_COMPILE", "1")
    shape = ProblemShape(2, 1, 10, 3, "dual", "rk4")
    planner = Planner(shape)
    assert planner.compiled
    libraries = list(private_cache.glob("*.so"))
    assert len(libraries) == 1
    _assert_same_derivatives(planner, planner._derivatives, rng)
    again = Planner(shape)  # a second build (another process alike) loads the same library
    assert again.compiled and list(private_cache.glob("*.so")) == libraries


@pytest.mark.skipif(compiled.c_compiler() is None, reason="no C compiler on this machine (set CC)")
def test_a_damaged_cached_library_is_compiled_again(private_cache, monkeypatch):
    shape = ProblemShape(2, 1, 10, 2, "dual", "euler")
    on_vm = Planner(shape)  # SLUNG_COMPILE=0: gives the kernels without compiling them
    functions = kernels.kernel_functions(on_vm.interval_block()[0], on_vm.node_block()[0])
    library = compiled.library_path(compiled.kernel_source(functions), compiled.c_compiler())
    library.parent.mkdir(parents=True)
    library.write_bytes(b"\x7fELF truncated")  # as a crash before the disk had it could leave it
    monkeypatch.setenv("SLUNG_COMPILE", "1")
    repaired = Planner(shape)
    assert repaired.compiled and library.stat().st_size > 1000
    assert not list(private_cache.glob(".*.tmp"))  # slung.infra.atomic's temporary files


def test_a_plan_says_which_derivatives_it_used(sim2):
    plan = slung.plan(sim2, nodes=4, options={"interior_points": 0})
    assert plan.stats["derivatives"] == "virtual machine"


def test_an_unknown_compile_mode_is_an_error_naming_the_variable(monkeypatch):
    monkeypatch.setenv("SLUNG_COMPILE", "yes")
    with pytest.raises(ValueError, match="SLUNG_COMPILE"):
        compiled.wanted()


def test_a_cc_with_arguments_is_used_as_a_command(monkeypatch):
    monkeypatch.setenv("CC", "env CCACHE_DISABLE=1 gcc")
    command = compiled.c_compiler()
    assert command is not None and command[0].endswith("env") and command[1:] == ["CCACHE_DISABLE=1", "gcc"]


def test_without_a_compiler_auto_uses_the_virtual_machine_and_1_is_an_error(monkeypatch):
    monkeypatch.setattr(compiled, "c_compiler", lambda: None)
    monkeypatch.setenv("SLUNG_COMPILE", "auto")
    assert not compiled.wanted()
    monkeypatch.setenv("SLUNG_COMPILE", "1")
    with pytest.raises(RuntimeError, match="no C compiler"):
        compiled.wanted()


def test_a_failing_compiler_under_auto_warns_and_falls_back(private_cache, monkeypatch, tmp_path):
    broken = tmp_path / "cc"
    broken.write_text("#!/bin/sh\necho 'cc: broken on purpose' >&2\nexit 1\n")
    broken.chmod(0o755)
    monkeypatch.setenv("CC", str(broken))
    monkeypatch.setenv("SLUNG_COMPILE", "auto")
    with pytest.warns(UserWarning, match="broken on purpose"):
        planner = Planner(ProblemShape(3, 0, 10, 3, "dual", "euler"))
    assert not planner.compiled and planner._derivatives is not None
    assert not list(private_cache.glob("*.so"))  # nothing half-written


@pytest.mark.skipif(compiled.c_compiler() is None, reason="no C compiler on this machine (set CC)")
def test_compiled_model_functions_give_the_numpy_values(private_cache, monkeypatch, rng):
    """The model's compiled functions (accelerations, tensions, RK4 rollouts) against the numpy
    batch and CasADi's VM, on a batch small enough to be compiled and on one that is not."""
    from slung.model.dynamics import COMPILED_BATCH_MAX, Model

    sc = slung.Scenario.load("paper-sim2")
    monkeypatch.setenv("SLUNG_COMPILE", "1")
    fast = Model(sc.system)
    assert fast.numeric.compiled and list(private_cache.glob("*.so"))
    monkeypatch.setenv("SLUNG_COMPILE", "0")
    reference = Model(sc.system)
    assert not reference.numeric.compiled
    for count in (7, COMPILED_BATCH_MAX + 1):
        q = sc.start.q() + rng.normal(0.0, 0.2, (count, sc.system.nq))
        qd, u = rng.normal(0.0, 1.0, (count, sc.system.nq)), rng.normal(5.0, 3.0, (count, sc.system.nu))
        for got, want in zip(fast.accelerations_and_tensions(q, qd, u), reference.accelerations_and_tensions(q, qd, u),
                             strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    x0 = np.concatenate([sc.start.q(), np.zeros(sc.system.nq)])
    hover = sc.system.hover_control(np.asarray(sc.start.alpha), np.asarray(sc.start.beta))
    controls = np.stack([hover * 1.01, hover * 0.99, hover])
    np.testing.assert_allclose(fast.rollout(x0, controls, 0.01, 5), reference.rollout(x0, controls, 0.01, 5),
                               rtol=1e-12, atol=1e-12)


def test_a_solve_evaluates_only_the_kernels_derivatives(sim2):
    """IPOPT's derivatives come from the kernels alone: CasADi is never asked for its own
    gradient of the Lagrangian (the multipliers of p), which compiled kernels could only give
    by finite differences."""
    from slung.planner.shift import planner_of

    plan = slung.plan(sim2, nodes=4, options={"interior_points": 0})
    solvers = list(planner_of(plan)._solvers.values())
    assert solvers and all(s.stats().get("n_call_nlp_grad", 0) == 0 for s in solvers)
    assert all(s.stats()["n_call_nlp_jac_g"] > 0 for s in solvers if s.stats().get("iter_count"))
