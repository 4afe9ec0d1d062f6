"""A held team's re-plan: the plan in force shifted to where along it the team is held, against
shifted by the plan's clock (the time the team has been held on top).

For each task and braking point (a fraction of the plan's flight), the team at rest where the
plan was then; one re-plan (the re-planner's options, no time limit) warm-started from the plan
shifted to :func:`slung.planner.shift.nearest_time` (what a held re-plan now uses) and
from the plan shifted by the braking time plus each ``--held`` time (what it used before):
status and IPOPT iterations.

    .venv/bin/python benchmarks/held_warm_start.py --scenario paper-sim2 --suite forest-3uav \\
        --suite forest-2uav --count 2 --json benchmarks/results/held_warm_start.json
"""

from __future__ import annotations

import argparse
import sys

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

import slung  # noqa: E402
from slung.closedloop.replanning import (  # noqa: E402
    REPLAN_IPOPT,
    REPLAN_PLANNER_OPTIONS,
    ReplanProblem,
    admissible_start,
    solve_replan,
)
from slung.planner.shift import nearest_time  # noqa: E402


def replan_row(scenario: slung.Scenario, plan: slung.Plan, start: np.ndarray, shift: float) -> dict:
    """Status and iterations of one re-plan from ``start`` warm-started from ``plan`` shifted by ``shift`` s."""
    new = solve_replan(ReplanProblem(scenario, plan, shift, start), dict(REPLAN_PLANNER_OPTIONS), dict(REPLAN_IPOPT))
    return {"shift": shift, "status": new.status.value, "iterations": int(new.stats.get("iterations", -1))}


def task_rows(name: str, scenario: slung.Scenario, fractions: list[float], held: list[float]) -> list[dict]:
    plan = slung.plan(scenario)
    if not plan.success:
        return [{"task": name, "plan": plan.status.value}]
    nq = scenario.system.nq
    rows = []
    for fraction in fractions:
        t_braked = fraction * plan.t_final
        x = plan.sample(np.array([t_braked]))[0].copy()
        x[nq:] = 0.0  # braked to rest where the plan was
        start = admissible_start(scenario, x, REPLAN_PLANNER_OPTIONS)
        row = {"task": name, "braked_at": t_braked,
               "nearest": replan_row(scenario, plan, start, nearest_time(plan, start[:3])),
               "clock": {f"{h:g}": replan_row(scenario, plan, start, t_braked + h) for h in held}}
        print(name, fraction, row["nearest"], row["clock"], file=sys.stderr, flush=True)
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append", default=[])
    ap.add_argument("--suite", action="append", default=[])
    ap.add_argument("--split", default="test")
    ap.add_argument("--count", type=int, default=2)
    ap.add_argument("--fraction", type=float, action="append", default=None)
    ap.add_argument("--held", type=float, action="append", default=None, help="seconds held (default 1 and 3)")
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    rows = []
    for name, scenario in harness.tasks(args.scenario, args.suite, args.split, args.count):
        rows += task_rows(name, scenario, args.fraction or [0.3, 0.5], args.held or [1.0, 3.0])
    harness.write_json(args.json, rows, benchmark="held_warm_start", argv=sys.argv)


if __name__ == "__main__":
    main()
