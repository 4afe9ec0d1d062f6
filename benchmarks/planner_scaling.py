"""How the planner's cost grows with the team size n and with the obstacle count.

For each n in ``--teams`` it plans ``--count`` scenarios of the suite ``forest-{n}uav``'s test
split (n = 2, 3, 4, 6, 8 ship), and for each obstacle count in ``--obstacles`` as many
three-UAV scenarios of a forest family with that many trees; per row: the NLP size, build time
(first scenario of a shape: differentiation and, with a C compiler, the kernels' compile), the
median solve time and iterations, the success and verified counts, and IPOPT's share of the
solve. ``--timing`` prints IPOPT's own timing statistics for one scenario per row (where the
time goes).

    .venv/bin/python benchmarks/planner_scaling.py --teams 2 3 4 6 8 --count 5 \\
        --obstacles 2 5 10 --json benchmarks/results/planner_scaling.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()


def rows_for(scenarios: list, label: str, timing: bool) -> dict:
    """Plan every scenario (one problem shape); the row's figures."""
    import slung

    walls, iterations, ipopt, verified, success, builds = [], [], [], 0, 0, []
    size = {}
    for k, scenario in enumerate(scenarios):
        t0 = time.perf_counter()
        plan = slung.plan(scenario, options={"ipopt": {"print_timing_statistics": "yes", "print_level": 5}}
                          if timing and k == 0 else None)
        wall = time.perf_counter() - t0
        if plan.stats.get("built_now"):
            builds.append(plan.stats["build_time_s"])
        walls.append(wall - (plan.stats["build_time_s"] if plan.stats.get("built_now") else 0.0))
        iterations.append(plan.stats.get("iterations", 0))
        ipopt.append(plan.stats.get("ipopt_time_s", 0.0))
        success += plan.success
        verified += bool(plan.stats.get("verified"))
        size = {"variables": plan.stats.get("n_variables"), "constraints": plan.stats.get("n_constraints")}
        print(f"  {label} {k}: {plan.status.value}, {plan.stats.get('iterations')} it, {wall:.1f} s", flush=True)
    return {"row": label, "scenarios": len(scenarios), **size,
            "build_s": max(builds) if builds else 0.0, "solve_s_median": harness.median(walls),
            "ipopt_s_median": harness.median(ipopt), "iterations_median": harness.median(iterations),
            "success": success, "verified": verified}


def main(argv: list[str] | None = None) -> int:
    from slung.families import ForestFamily, Suite, sample

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--teams", type=int, nargs="*", default=[2, 3, 4, 6, 8])
    parser.add_argument("--obstacles", type=int, nargs="*", default=[])
    parser.add_argument("--count", type=int, default=5)
    parser.add_argument("--timing", action="store_true", help="IPOPT's timing statistics for the first scenario")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    import numpy as np

    out = []
    for n in args.teams:
        suite = Suite.load(f"forest-{n}uav")
        out.append(rows_for([suite.scenario("test", k) for k in range(args.count)], f"n={n}", args.timing))
        print(json.dumps(out[-1]), flush=True)
    for count in args.obstacles:
        family = ForestFamily(n=3, obstacle_count=(count, count), region_y=(-0.3 * count, 0.3 * count),
                              start_y=(-0.3 * count - 1.2, -0.3 * count - 0.9),
                              goal_y=(0.3 * count + 0.9, 0.3 * count + 1.2), obstacle_spacing_min=1.0)
        scenarios = [sample(family, np.random.default_rng([7, count, k])) for k in range(args.count)]
        out.append(rows_for(scenarios, f"n=3, K={count}", args.timing))
        print(json.dumps(out[-1]), flush=True)
    if args.json is not None:
        harness.write_json(args.json, out, argv=sys.argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
