"""Soft swing ranges (planner option ``soft_ranges``) against hard ones, on cold plans and on
plans from a state swung out past a range.

For each task: the cold plan with hard and with soft ranges (IPOPT iterations, t_N, the largest
slack), then from the hard plan's state at each fraction of its flight with the first cable's
first angle moved ``past`` rad beyond its upper range and turning outwards at ``rate`` rad/s (a
gust's swing): the hard plan's status and the soft plan's status, iterations, slacks and
``verify``, each warm-started from its own cold plan shifted to that time (as a re-plan is).
A negative ``past`` moves it to within its range. The hard plan of a start past the range is
refused by the pre-check; the soft one is what a re-plan from that state gets.

    .venv/bin/python benchmarks/soft_ranges.py --scenario paper-sim1 --scenario paper-sim2 --suite forest-3uav \\
        --suite forest-2uav --count 2 --fraction 0.4 --past -0.02 --past 0.02 --past 0.05 --rate 0 \\
        --rate 0.5 --json benchmarks/results/soft_ranges.json
"""

from __future__ import annotations

import argparse
import sys

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

import slung  # noqa: E402
from slung.planner.inputs import range_excess, state_bounds  # noqa: E402
from slung.planner.options import check_options  # noqa: E402
from slung.planner.shift import shifted_guess  # noqa: E402

SOFT = {"soft_ranges": True}


def swung_out(plan: slung.Plan, fraction: float, past: float, rate: float) -> np.ndarray:
    """The plan's state (nx,) at ``fraction`` of its flight with the first cable's first angle
    ``past`` rad beyond its upper range and turning outwards at ``rate`` rad/s."""
    sc = plan.scenario
    nq = sc.system.nq
    x = plan.sample(np.array([fraction * plan.t_final]))[0].copy()
    _, hi = state_bounds(sc, check_options({}))
    x[3], x[nq + 3] = hi[3] + past, rate
    return x


def summary(plan: slung.Plan) -> dict:
    """Status, IPOPT iterations, t_N (s) and, with soft ranges, the slacks (rad) of a plan."""
    row = {"status": plan.status.value, "iterations": int(plan.stats.get("iterations", -1)),
           "t_final": float(plan.t_final) if plan.success else None}
    slack = plan.multipliers.get("range_slack") if plan.multipliers else None
    if slack is not None and plan.success:
        s = np.asarray(slack, float).ravel()
        row |= {"slack_max": float(s.max()), "slack_sum": float(s.sum()),
                "nodes_with_slack": int(np.sum(s > 1e-5)), "verify_ok": bool(slung.verify(plan).ok),
                "excess_after_node_3": float(range_excess(plan.scenario, plan.states, check_options(SOFT))[3:].max())}
    return row


def task_rows(name: str, scenario: slung.Scenario, fractions: list[float], pasts: list[float],
              rates: list[float]) -> list[dict]:
    """The cold comparison and every perturbed start of one task."""
    hard, soft = slung.plan(scenario), slung.plan(scenario, options=SOFT)
    rows = [{"task": name, "start": "cold", "hard": summary(hard), "soft": summary(soft)}]
    if not (hard.success and soft.success):
        return rows
    for fraction in fractions:
        t = fraction * hard.t_final
        for past in pasts:
            for rate in rates:
                x = swung_out(hard, fraction, past, rate)
                rows.append({"task": name, "start": "swung", "fraction": fraction, "past": past, "rate": rate,
                             "hard": summary(slung.plan(scenario, initial_state=x,
                                                        initial_guess=shifted_guess(hard, t, x))),
                             "soft": summary(slung.plan(scenario, initial_state=x, options=SOFT,
                                                        initial_guess=shifted_guess(soft, min(t, 0.99 * soft.t_final), x)))})
                print(name, fraction, past, rate, rows[-1]["hard"]["status"], rows[-1]["soft"]["status"],
                      rows[-1]["soft"]["iterations"], file=sys.stderr)
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", action="append", default=[])
    ap.add_argument("--suite", action="append", default=[])
    ap.add_argument("--split", default="test")
    ap.add_argument("--count", type=int, default=4)
    ap.add_argument("--fraction", type=float, action="append", default=None)
    ap.add_argument("--past", type=float, action="append", default=None)
    ap.add_argument("--rate", type=float, action="append", default=None)
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    rows = []
    for name, scenario in harness.tasks(args.scenario, args.suite, args.split, args.count):
        rows += task_rows(name, scenario, args.fraction or [0.4, 0.7], args.past or [0.02, 0.05],
                          args.rate or [0.0, 0.5])
    harness.write_json(args.json, rows, benchmark="soft_ranges", argv=sys.argv)


if __name__ == "__main__":
    main()
