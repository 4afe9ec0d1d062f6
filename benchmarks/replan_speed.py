"""How fast are warm re-plans? Chains of re-plans along a plan, IPOPT option sets side by side.

For each scenario, a plan from the start; then a chain of re-plans ``--period`` s apart, each
from the newest plan's own state ``period`` later (plus Gaussian noise of ``--noise`` m and m/s
on the payload's position and velocity, the sensor noise's order; brought inside the bounds as
the re-planner does, :func:`slung.closedloop.replanning.admissible_start`) with the newest plan shifted
as the warm start, until less than ``--min-remaining`` s are left. Every option set runs the
same chains, one chain of each in turn (A B A B ...), so that the machine's drift hits them
alike. Per option set: re-plans, IPOPT iterations median / p95, whole ``slung.plan`` wall time
median / p95 (verify included, on the re-planner's 5 steps per interval), and the chains'
failures.

    .venv/bin/python benchmarks/replan_speed.py --suite forest-3uav --count 3 \\
        --variants replan adaptive --json benchmarks/results/replan_speed-forest-3uav.json

``OVER_REPLAN``'s variants change one linear-solver setting of the re-planner's options.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

#: IPOPT options of each variant, over the planner's own (slung.closedloop.replanning.REPLAN_IPOPT is "replan")
VARIANTS = {
    "adaptive": {"acceptable_iter": 1},
    "replan": None,  # the re-planner's defaults
    "monotone-1e-4": {"acceptable_iter": 1, "mu_strategy": "monotone", "mu_init": 1e-4},
}
#: the re-planner's IPOPT options with one linear-solver setting changed (MUMPS' fill-reducing
#: ordering, its pivot tolerance, IPOPT's iterative refinement): where a re-plan's time goes
OVER_REPLAN = {
    "mumps-amd": {"mumps_pivot_order": 0}, "mumps-amf": {"mumps_pivot_order": 2},
    "mumps-qamd": {"mumps_pivot_order": 6}, "mumps-metis": {"mumps_pivot_order": 5},
    "mumps-pivtol-1e-8": {"mumps_pivtol": 1e-8}, "no-refinement": {"min_refinement_steps": 0},
}


def chain(scenario, first, ipopt: dict, period: float, noise: float, min_remaining: float, seed: int) -> list[dict]:
    """One chain of re-plans (see the module docstring): per re-plan its iterations, wall time
    (s), status and t_N."""
    import slung
    from slung.closedloop.replanning import REPLAN_PLANNER_OPTIONS, admissible_start
    from slung.planner.shift import shifted_guess

    rng = np.random.default_rng(seed)
    nq = scenario.system.nq
    plan, rows = first, []
    while plan.t_final - period > min_remaining:
        x = plan.sample(np.array([period]))[0].copy()
        x[:3] += noise * rng.standard_normal(3)
        x[nq: nq + 3] += noise * rng.standard_normal(3)
        x = admissible_start(scenario, x)
        guess = shifted_guess(plan, period, x)
        t0 = time.perf_counter()
        new = slung.plan(scenario, nodes=first.nodes, initial_state=x, initial_guess=guess, search="straight",
                         options={**REPLAN_PLANNER_OPTIONS, "ipopt": ipopt})
        rows.append({"iterations": int(new.stats.get("iterations", 0)), "wall_s": time.perf_counter() - t0,
                     "status": new.status.value, "t_final": float(new.t_final)})
        if not new.success:
            break
        plan = new
    return rows


def summary(rows: list[dict]) -> dict:
    its = np.array([r["iterations"] for r in rows], float)
    wall = np.array([r["wall_s"] for r in rows], float)
    return {"replans": len(rows), "iterations_median": harness.median(its), "iterations_p95": harness.percentile(its, 95),
            "wall_median_s": harness.median(wall), "wall_p95_s": harness.percentile(wall, 95),
            "failed": [r["status"] for r in rows if r["status"] != "solved"]}


def main(argv: list[str] | None = None) -> int:
    import slung
    from slung.closedloop.replanning import REPLAN_IPOPT
    from slung.families import Suite

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="forest-3uav")
    parser.add_argument("--split", default="test")
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--count", type=int, default=3)
    parser.add_argument("--period", type=float, default=0.1)
    parser.add_argument("--noise", type=float, default=0.01)
    parser.add_argument("--min-remaining", type=float, default=0.4)
    parser.add_argument("--nodes", type=int, default=25, help="N of the first plan and so of every re-plan")
    parser.add_argument("--variants", nargs="+", default=["replan", "adaptive"], choices=sorted([*VARIANTS, *OVER_REPLAN]))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    suite = Suite.load(args.suite)
    rows: dict[str, list[dict]] = {v: [] for v in args.variants}
    for i in range(args.first, args.first + args.count):
        scenario = suite.scenario(args.split, i)
        first = slung.plan(scenario, nodes=args.nodes)
        if not first.success:
            print(f"{scenario.name}: no first plan ({first.status.value}), left out")
            continue
        for variant in args.variants:
            if variant in OVER_REPLAN:
                ipopt = {**REPLAN_IPOPT, **OVER_REPLAN[variant]}
            else:
                ipopt = REPLAN_IPOPT if VARIANTS[variant] is None else VARIANTS[variant]
            got = chain(scenario, first, ipopt, args.period, args.noise, args.min_remaining, seed=i)
            rows[variant] += got
            print(f"{scenario.name} {variant}: {json.dumps(summary(got))}", flush=True)
    result = {"suite": args.suite, "split": args.split, "first": args.first, "count": args.count, "nodes": args.nodes,
              "period": args.period, "noise": args.noise, "variants": {v: summary(r) for v, r in rows.items() if r}}
    print(json.dumps(result["variants"], indent=1))
    if args.json is not None:
        harness.write_json(args.json, result, argv=sys.argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
