"""Fuzzing the closed loop's input boundary (hypothesis): the arguments of
:class:`slung.ReplanOptions`, :class:`slung.Replanner`, :meth:`slung.Replanner.thrust` and
:func:`slung.plan` (seed, restarts, nodes, initial_guess, initial_state, time_limit, options,
IPOPT options) must give a valid result or a :class:`slung.SlungError`, never another
exception or a hang.

:func:`slung.plan` is fuzzed up to its solve: everything it checks and prepares runs (options,
the guess, the initial state, the precheck), and the solve itself is replaced by a stub, so a
valid case costs milliseconds. A fast subset runs by default; ``-m slow`` runs >= 5,000 cases.
``SLUNG_FUZZ_REPORT=PATH`` adds the counts per target to that JSON (as tests/test_fuzz.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import slung
import slung.planner.solve as solve_module
from slung.scenario import Scenario
from test_fuzz import COMMON, COUNTS, FIXED, _report, outcome  # noqa: F401 - _report: the module's JSON counts

SIM2 = Scenario.load("paper-sim2")
NX, N = SIM2.system.nx, SIM2.system.n

ODD = [None, True, False, 0, -1, 1, 2, 10**9, 10**400, -(10**30), 2**63, 0.0, -0.0, 1e-300, 1e-6, 0.02, 0.1,
       0.5, 1.0, 5.0, 1e9, 1e300, float("nan"), float("inf"), float("-inf"), 1j, 1 + 2j, "a", "", "0.1", b"x",
       [], {}, [1.0], [[1.0]], (0.1,), {"x": 1}, object(), np.float32(0.1), np.int64(3), np.bool_(True),
       np.array(0.1), np.array([np.nan])]
SCALARS = st.one_of(st.sampled_from(ODD), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(-(10**20), 10**20), st.text(max_size=6), st.complex_numbers(max_magnitude=1e3))


def arrays(shape):
    """Arrays near ``shape`` (sometimes another shape, dtype, NaN, complex, a ragged list)."""
    good = st.lists(st.floats(-5, 5), min_size=int(np.prod(shape)), max_size=int(np.prod(shape))).map(
        lambda v: np.reshape(np.array(v, float), shape))
    return st.one_of(
        good, good,
        good.map(lambda a: np.where(np.arange(a.size).reshape(a.shape) == 0, np.nan, a)),
        good.map(lambda a: a + 1j), good.map(lambda a: a.astype(np.float32)),
        good.map(lambda a: a.tolist()), good.map(lambda a: a.reshape(-1)[:-1] if a.size > 1 else a[None]),
        good.map(lambda a: a * 1e300), good.map(lambda a: a.astype(str)),
        st.just([[1.0], [1.0, 2.0]]), SCALARS)


# ---- ReplanOptions ------------------------------------------------------------------------------
OPTION_FIELDS = [f for f in slung.ReplanOptions.__dataclass_fields__]
IPOPT_NAMES = ["tol", "max_iter", "mu_strategy", "linear_solver", "bogus_opt", "print_level", "mu_init",
               "acceptable_iter", "hessian_approximation", "max_wall_time", "", "sb"]
IPOPT = st.one_of(st.dictionaries(st.sampled_from(IPOPT_NAMES), SCALARS, max_size=3),
                  st.dictionaries(st.sampled_from(IPOPT_NAMES), st.sampled_from(
                      [1e-6, 3, "monotone", "mumps", "yes", 5, 1e-8, "adaptive", 0, -1]), max_size=3), SCALARS)
PLANNER = st.one_of(st.dictionaries(st.sampled_from(["steps", "tension_margin", "verify", "bogus", "ipopt",
                                                     "verify_substeps", "floor"]), SCALARS, max_size=2), SCALARS)
OPTION_VALUES = {"ipopt": IPOPT, "planner_options": PLANNER,
                 "observer_noise": st.one_of(st.dictionaries(st.sampled_from(["position", "velocity", "x"]),
                                                             SCALARS, max_size=2), SCALARS)}
OPTIONS = st.dictionaries(st.sampled_from(OPTION_FIELDS + ["bogus"]),
                          st.one_of(SCALARS, st.sampled_from(["measured", "known", "constant-velocity"])),
                          max_size=4).flatmap(
    lambda d: st.fixed_dictionaries({k: OPTION_VALUES.get(k, st.just(v)) for k, v in d.items()}))


def options_case(fields):
    from slung.closedloop.replan_options import check_replan_options

    if set(fields) <= set(OPTION_FIELDS):  # the dataclass itself (unknown keywords: Python's TypeError)
        outcome("ReplanOptions", lambda: slung.ReplanOptions(**fields), 10)
    outcome("ReplanOptions as a dict", lambda: check_replan_options(fields), 10)


test_fuzz_replan_options = settings(max_examples=60, **FIXED)(given(OPTIONS)(options_case))
test_fuzz_replan_options_slow = pytest.mark.slow(settings(max_examples=1500, **COMMON)(given(OPTIONS)(options_case)))


# ---- Replanner ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def first_plan():
    """paper-sim2's plan remade as a re-planner makes it (so a Replanner built on it solves nothing)."""
    plan = slung.plan(SIM2)
    return slung.Replanner(SIM2, plan, 0.02).plan


SAFE_OPTIONS = st.dictionaries(st.sampled_from([f for f in OPTION_FIELDS if f not in ("ipopt", "planner_options")]),
                               st.one_of(SCALARS, st.sampled_from(["measured", "known"])), max_size=3)
REPLANNER = st.fixed_dictionaries({
    "scenario": st.sampled_from(["sim2", "sim2", "sim1", None, "paper-sim2", 5]),
    "plan": st.sampled_from(["plan", "plan", "plan", None, "x.npz", 3]),
    "dt": st.one_of(st.sampled_from([0.02, 0.01, 0.05]), SCALARS),
    "options": st.one_of(st.none(), SAFE_OPTIONS, SCALARS),
    "gains": st.one_of(st.none(), st.none(), SCALARS),
    "hold": st.one_of(st.sampled_from([5.0, 0.0, 2.0]), SCALARS)})


def replanner_case(first_plan, args):
    lookup = {"sim2": SIM2, "sim1": Scenario.load("paper-sim1"), "plan": first_plan}
    kwargs = {k: lookup.get(v, v) if isinstance(v, str) else v for k, v in args.items()}
    outcome("Replanner", lambda: slung.Replanner(**kwargs), 30)


def test_fuzz_replanner(first_plan):
    settings(max_examples=40, **FIXED)(given(REPLANNER)(lambda args: replanner_case(first_plan, args)))()


@pytest.mark.slow
def test_fuzz_replanner_slow(first_plan):
    settings(max_examples=800, **COMMON)(given(REPLANNER)(lambda args: replanner_case(first_plan, args)))()


# ---- thrust -------------------------------------------------------------------------------------
THRUST = st.fixed_dictionaries({
    "times": st.lists(st.one_of(st.floats(0, 30), st.floats(0, 30), SCALARS), min_size=1, max_size=4),
    "payload": arrays((3,)), "payload_vel": arrays((3,)), "uav": arrays((N, 3)), "uav_vel": arrays((N, 3))})


def thrust_case(first_plan, args, replan: bool):
    replanner = slung.Replanner(SIM2, first_plan, 0.02, slung.ReplanOptions(replan=replan, time_limit=0.05))

    def fly():
        forces = [replanner.thrust(t, args["payload"], args["payload_vel"], args["uav"], args["uav_vel"])
                  for t in args["times"]]
        assert all(np.all(np.isfinite(f)) and f.shape == (N, 3) for f in forces)
        return forces
    outcome(f"thrust (replan={replan})", fly, 30)


def test_fuzz_thrust(first_plan):
    settings(max_examples=60, **FIXED)(given(THRUST)(lambda args: thrust_case(first_plan, args, False)))()
    settings(max_examples=10, **FIXED)(given(THRUST)(lambda args: thrust_case(first_plan, args, True)))()


@pytest.mark.slow
def test_fuzz_thrust_slow(first_plan):
    settings(max_examples=1200, **COMMON)(given(THRUST)(lambda args: thrust_case(first_plan, args, False)))()
    settings(max_examples=100, **COMMON)(given(THRUST)(lambda args: thrust_case(first_plan, args, True)))()


# ---- slung.plan's arguments ---------------------------------------------------------------------
GUESS = st.one_of(st.none(), SCALARS, st.dictionaries(
    st.sampled_from(["t_final", "states", "controls", "x", "lam_g", "lam_x", "kept_obstacles", "bogus"]),
    st.one_of(SCALARS, arrays((26, NX)), arrays((25, 3 * N)), arrays((7,))), max_size=3))
PLAN_ARGS = st.fixed_dictionaries({}, optional={
    "seed": SCALARS, "restarts": st.one_of(st.integers(-3, 5), SCALARS), "nodes": st.one_of(st.integers(-2, 60), SCALARS),
    "initial_guess": GUESS, "initial_state": st.one_of(arrays((NX,)), st.none()),
    "time_limit": SCALARS, "search": st.sampled_from(["straight", "auto", "best", "x", 3]),
    "collision": st.sampled_from(["dual", "distance", "x", None]), "integrator": st.sampled_from(["rk4", "euler", 1]),
    "options": st.one_of(st.none(), SCALARS, st.fixed_dictionaries({}, optional={"ipopt": IPOPT, "steps": SCALARS,
                                                                                 "verify": SCALARS}))})


def plan_case(args):
    outcome("slung.plan arguments", lambda: slung.plan(SIM2, **args), 30)


@pytest.fixture
def no_solve(monkeypatch):
    """slung.plan up to its solve: the attempt returns the guess as a failed plan."""
    from slung.planner.assemble import failed_plan
    from slung.planner.result import PlanStatus

    def stub(scenario, guess, opts, record, budget, prepare):
        np.asarray(guess["states"], float)
        return failed_plan(scenario, PlanStatus.ERROR, "stub", record["nodes"], record)

    monkeypatch.setattr(solve_module, "plan_from", stub)


def test_fuzz_plan_arguments(no_solve):
    settings(max_examples=80, **FIXED)(given(PLAN_ARGS)(plan_case))()


@pytest.mark.slow
def test_fuzz_plan_arguments_slow(no_solve):
    settings(max_examples=1600, **COMMON)(given(PLAN_ARGS)(plan_case))()
