"""The paper's Tables 1 and 2 side by side: dual (OBCA) vs distance baseline, RK4 vs Euler.

    .venv/bin/python benchmarks/planner.py                 # both paper scenarios, 5 runs each
    .venv/bin/python benchmarks/planner.py --runs 3 --scenarios paper-sim2 --json out/bench.json

For every (scenario, collision model, transcription): the NLP is built once (build time
reported on its own), then solved ``--runs`` times cold (the default straight-line guess, no
warm start) and the median wall time of ``slung.plan`` (guess, obstacle pruning, IPOPT) is
reported with the iterations, t_N and whether :func:`slung.verify` passes. The dual/distance
ratio is taken per run pair inside one process (the two alternate), so machine drift cancels.
Writes a JSON table and, with ``--plot``, a bar chart through :mod:`slung.plot`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import harness

harness.single_threaded()

import slung  # noqa: E402

PAPER = {  # (computation time s, t_N s) from the paper's Tables 1-2 (i7-8700)
    ("paper-sim1", "dual"): (4.68, 5.56), ("paper-sim1", "distance"): (95.84, 5.14),
    ("paper-sim2", "dual"): (5.04, 3.28), ("paper-sim2", "distance"): (44.48, 3.05),
}
CONFIGS = (("rk4", 25), ("euler", 40))


def bench_pair(scenario, integrator: str, nodes: int, runs: int) -> list[dict]:
    """Alternate dual and distance solves ``runs`` times; one row per collision model."""
    plans = {c: slung.plan(scenario, collision=c, integrator=integrator, nodes=nodes)  # builds
             for c in ("dual", "distance")}
    build = {c: p.stats["shape_build_time_s"] for c, p in plans.items()}
    solves = harness.alternate(
        {c: (lambda c=c: slung.plan(scenario, collision=c, integrator=integrator, nodes=nodes))
         for c in ("dual", "distance")},
        runs, warmup=0, clock=lambda plan, wall: plan.stats["solve_time_s"])
    times = {c: [s for s, _ in got] for c, got in solves.items()}
    plans = {c: got[-1][1] for c, got in solves.items()}
    ratio = harness.paired_ratio(times["distance"], times["dual"])
    rows = []
    for c, plan in plans.items():
        report = slung.verify(plan)
        paper_time, paper_tn = PAPER[(scenario.name, c)]
        rows.append({
            "scenario": scenario.name, "collision": c, "integrator": integrator, "nodes": nodes,
            "status": plan.status.value, "solve_time_s": harness.median(times[c]),
            "solve_time_min_s": min(times[c]), "solve_time_max_s": max(times[c]),
            "solve_time_p90_s": harness.percentile(times[c], 90),
            "build_time_s": build[c], "iterations": plan.stats["iterations"],
            "t_final": plan.t_final, "verify_ok": report.ok,
            "verify_failed": [k.name for k in report.failed],
            "dual_over_distance_time": ratio, "n_variables": plan.stats["n_variables"],
            "kept_obstacles": len(plan.multipliers.get("kept_obstacles", [])),
            "derivatives": plan.stats.get("derivatives"),
            "paper_solve_time_s": paper_time, "paper_t_final": paper_tn,
        })
    return rows


def format_table(rows: list[dict]) -> str:
    head = (f"{'scenario':<11} {'model':<8} {'integ':<5} {'N':>3} {'status':<8} {'solve s':>8} "
            f"{'iters':>5} {'build s':>7} {'t_N s':>6} {'verify':<6} {'dual/dist':>9} "
            f"{'paper s':>7} {'paper t_N':>9}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['scenario']:<11} {r['collision']:<8} {r['integrator']:<5} {r['nodes']:>3} "
            f"{r['status']:<8} {r['solve_time_s']:>8.3f} {r['iterations']:>5} {r['build_time_s']:>7.2f} "
            f"{r['t_final']:>6.3f} {'ok' if r['verify_ok'] else 'FAIL':<6} "
            f"{r['dual_over_distance_time']:>9.2f} {r['paper_solve_time_s']:>7.2f} {r['paper_t_final']:>9.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=["paper-sim1", "paper-sim2"])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--integrators", nargs="+", default=[c[0] for c in CONFIGS])
    parser.add_argument("--json", type=Path, default=Path("out/bench/planner.json"))
    parser.add_argument("--plot", type=Path, default=None, help="bar chart of the table (PNG)")
    args = parser.parse_args(argv)
    rows = []
    for name in args.scenarios:
        scenario = slung.Scenario.load(name)
        for integrator, nodes in CONFIGS:
            if integrator in args.integrators:
                rows += bench_pair(scenario, integrator, nodes, args.runs)
                print(f"done {name} {integrator}", file=sys.stderr, flush=True)
    print(format_table(rows))
    harness.write_json(args.json, rows, benchmark="planner", argv=sys.argv, runs=args.runs)
    if args.plot:
        from slung.plot import plot_benchmark_table

        plot_benchmark_table(rows, args.plot, metrics=["solve_time_s", "iterations", "t_final"],
                             log=["solve_time_s"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
