"""Stand-in experts for testing the data machinery without a solver (fast, deterministic).

``fake_expert(options)`` returns plans whose arrays and status are a pure function of the
scenario, so two runs (or two backends) give the same records. Options:

* ``sleep`` (s): time each solve takes;
* ``setup_sleep`` (s): time building the expert takes (once per worker: a slow start-up);
* ``hang`` (list of indices): these solves never return (for the worker-level guard);
* ``crash`` (list of indices): these kill their worker process (for crash handling);
* ``nodes`` (int): number of intervals N of the fake plans (default 10).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slung.data.expert import Solve
from slung.data.records import scenario_features
from slung.scenario import Scenario

_STATUSES = ("solved", "solved", "solved", "infeasible", "max_iter")


@dataclass
class FakePlan:
    """The fields of :class:`slung.Plan` that records read."""

    status: str
    success: bool
    message: str
    t_final: float
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    tensions: np.ndarray
    multipliers: dict[str, np.ndarray]
    stats: dict[str, Any] = field(default_factory=dict)
    options: dict[str, Any] | None = None  # what the planner claims it used (stored as ``plan/options``)


@dataclass
class FakeReport:
    ok: bool
    rows: list[dict[str, Any]]


def _index(scenario: Scenario) -> int:
    return int(scenario.name.rsplit("/", 1)[-1])


def fake_expert(options: dict[str, Any]) -> Solve:
    """A deterministic fake planner (see the module docstring for ``options``)."""
    time.sleep(float(options.get("setup_sleep", 0.0)))
    sleep = float(options.get("sleep", 0.0))
    hang = set(options.get("hang", ()))
    crash = set(options.get("crash", ()))
    nodes = int(options.get("nodes", 10))

    def solve(scenario: Scenario, time_limit: float | None) -> tuple[FakePlan, FakeReport]:
        index = _index(scenario)
        if index in crash:
            os._exit(17)  # a worker dying without a word, as a segfaulting solver would
        if index in hang:
            time.sleep(1e6)  # ignores time_limit on purpose: only the worker guard can stop it
        time.sleep(sleep)
        features = scenario_features(scenario)
        seed = int(abs(features.sum()) * 1e6) % (2**32)
        rng = np.random.default_rng(seed)
        n, nx, nu = scenario.system.n, scenario.system.nx, scenario.system.nu
        status = _STATUSES[seed % len(_STATUSES)]
        t_final = float(3.0 + rng.uniform())
        plan = FakePlan(
            status=status, success=status == "solved", message=f"fake {status}", t_final=t_final,
            times=np.linspace(0.0, t_final, nodes + 1), states=rng.normal(size=(nodes + 1, nx)),
            controls=rng.normal(size=(nodes, nu)), tensions=rng.uniform(size=(nodes + 1, n)),
            multipliers={"dynamics": rng.normal(size=(nodes, nx))},
            stats={"iterations": int(rng.integers(10, 100)), "solve_time_s": sleep,
                   "build_time_s": 0.0, "objective": t_final, "constraint_violation": 1e-9},
        )
        report = FakeReport(ok=status == "solved",
                            rows=[{"name": "min clearance", "value": float(rng.uniform()), "ok": True}])
        return plan, report

    return solve


def hover_expert(options: dict[str, Any]) -> Solve:
    """A physically consistent stand-in plan: hold the start configuration at rest.

    States are the start state at every node, controls the thrusts that hold it
    (:func:`slung.control.start_hover_force`), so a tracking controller can fly it; status
    ``"solved"``. For demonstrations tests that must not wait for the planner. Options:
    ``nodes`` (int, default 10), ``t_final`` (s, default 2.0), ``plan_options`` (dict: the
    plan's ``options``; :func:`replan_ready_options` makes a :class:`~slung.Replanner` take the
    plan as its first plan without solving it again).
    """
    from slung.control import start_hover_force

    nodes = int(options.get("nodes", 10))
    t_final = float(options.get("t_final", 2.0))
    plan_options = options.get("plan_options")

    def solve(scenario: Scenario, time_limit: float | None) -> tuple[FakePlan, FakeReport]:
        q = scenario.start.q()
        x = np.concatenate([q, np.zeros_like(q)])
        force = start_hover_force(scenario).reshape(-1)
        n = scenario.system.n
        plan = FakePlan(
            status="solved", success=True, message="hover at the start", t_final=t_final,
            times=np.linspace(0.0, t_final, nodes + 1), states=np.tile(x, (nodes + 1, 1)),
            controls=np.tile(force, (nodes, 1)), tensions=np.zeros((nodes, n)), multipliers={},
            stats={"iterations": 0, "solve_time_s": 0.0, "build_time_s": 0.0, "objective": t_final,
                   "constraint_violation": 0.0}, options=plan_options)
        return plan, FakeReport(ok=True, rows=[])

    return solve


def replan_ready_options() -> dict[str, Any]:
    """Plan options under which :class:`~slung.Replanner` takes a plan as its first plan as it is
    (the re-plans' margins and IPOPT options): its preflight solve, which builds the NLP, is
    skipped, so tests of the re-planner as an expert need no planner build."""
    from slung.closedloop.replanning import REPLAN_IPOPT, REPLAN_PLANNER_OPTIONS

    return {**{k: v for k, v in REPLAN_PLANNER_OPTIONS.items() if k.endswith("_margin")}, "ipopt": dict(REPLAN_IPOPT)}


def broken_expert(options: dict[str, Any]) -> Solve:
    """An expert that cannot be built in a worker process (as with a package missing on a remote
    node), though it builds in the parent: raises, or with ``options["exit"]`` kills the worker."""
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        if options.get("exit"):
            os._exit(3)
        raise RuntimeError("this expert cannot be built in a worker")
    return fake_expert(options)
