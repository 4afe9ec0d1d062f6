"""The paper's Tables 1 and 2 side by side: dual (OBCA) vs distance baseline, RK4 vs Euler.

    .venv/bin/python benchmarks/planner.py                 # both paper scenarios, 5 runs each
    .venv/bin/python benchmarks/planner.py --runs 3 --scenarios paper-sim2 --json out/bench.json
    .venv/bin/python benchmarks/planner.py --scenarios paper-sim1-boxes paper-sim2-boxes \\
        --integrators rk4 --json benchmarks/results/planner-paper-boxes.json
    .venv/bin/python benchmarks/planner.py --suite boxes-3uav --split test --count 30 \\
        --integrators rk4 --json benchmarks/results/planner-boxes-3uav-test.json

For every (scenario, collision model, transcription): the NLP is built once (build time
reported on its own), then solved ``--runs`` times cold (the default straight-line guess, no
warm start) and the median wall time of ``slung.plan`` (guess, obstacle pruning, IPOPT) is
reported with the iterations, t_N and whether :func:`slung.verify` passes. The dual/distance
ratio is taken per run pair inside one process (the two alternate), so machine drift cancels.
With ``--suite`` each of ``--count`` scenarios of the split is planned by both models (again,
timed, when the first solve built an NLP), and one row per model gives the medians over the
scenarios (solve s, iterations, t_N), the solved and verified counts and the median per-scenario
dual/distance time ratio; the per-scenario figures go to the JSON's ``scenarios``.
Writes a harness JSON (``results``: the rows; ``provenance``: commit, the CasADi wheel's
IPOPT / MUMPS / OpenBLAS builds, load; ``scenarios``) and, with
``--plot``, a bar chart through :mod:`slung.plot`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

from provenance import provenance  # noqa: E402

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
    times: dict[str, list[float]] = {"dual": [], "distance": []}
    cpu: dict[str, list[float]] = {"dual": [], "distance": []}
    for r in range(runs):  # alternated, the order reversed every other round (machine drift)
        for c in ("dual", "distance") if r % 2 == 0 else ("distance", "dual"):
            start = time.process_time()
            plans[c] = slung.plan(scenario, collision=c, integrator=integrator, nodes=nodes)
            cpu[c].append(time.process_time() - start)
            times[c].append(plans[c].stats["solve_time_s"])
    ratio = statistics.median(d / b for d, b in zip(times["dual"], times["distance"]))
    rows = []
    for c, plan in plans.items():
        report = slung.verify(plan)
        paper_time, paper_tn = PAPER.get((scenario.name, c), (None, None))
        rows.append({
            "scenario": scenario.name, "collision": c, "integrator": integrator, "nodes": nodes,
            "status": plan.status.value, "solve_time_s": statistics.median(times[c]),
            "solve_time_min_s": min(times[c]), "solve_time_max_s": max(times[c]),
            "solve_time_p90_s": harness.percentile(times[c], 90),
            "solve_cpu_s": statistics.median(cpu[c]), "build_time_s": build[c],
            "iterations": plan.stats["iterations"],
            "t_final": plan.t_final, "verify_ok": report.ok,
            "verify_failed": [k.name for k in report.failed],
            "dual_over_distance_time": ratio, "n_variables": plan.stats["n_variables"],
            "kept_obstacles": len(plan.multipliers.get("kept_obstacles", [])),
            "derivatives": plan.stats.get("derivatives"),
            "paper_solve_time_s": paper_time, "paper_t_final": paper_tn,
        })
    return rows


def timed_plan(scenario, collision: str, integrator: str, nodes: int) -> tuple[slung.Plan, float]:
    """A cold plan and the process CPU time it took (s; IPOPT runs on one thread, so on a shared
    machine this is the figure load does not inflate); solved again when the first call built an
    NLP, so that its times are a solve's."""
    for _ in range(2):
        start = time.process_time()
        plan = slung.plan(scenario, collision=collision, integrator=integrator, nodes=nodes)
        cpu = time.process_time() - start
        if plan.stats.get("build_time_s", 0.0) == 0.0:
            break
    return plan, cpu


def bench_suite(suite_name: str, split: str, count: int, integrator: str, nodes: int,
                save=None) -> tuple[list[dict], list[dict]]:
    """Both models on ``count`` scenarios of a suite split: one summary row per model and the
    per-scenario figures; ``save(rows, per)``, when given, after every scenario (a long run
    interrupted keeps what it measured)."""
    from slung.families import Suite

    suite = Suite.load(suite_name)
    per: list[dict] = []
    for index in range(count):
        scenario = suite.scenario(split, index)
        entry: dict = {"suite": suite_name, "split": split, "index": index}
        for c in ("dual", "distance"):
            plan, cpu = timed_plan(scenario, c, integrator, nodes)
            entry[c] = {"status": plan.status.value, "solve_time_s": plan.stats["solve_time_s"], "solve_cpu_s": cpu,
                        "iterations": plan.stats["iterations"], "t_final": plan.t_final,
                        "verify_ok": bool(plan.success and slung.verify(plan).ok),
                        "n_variables": plan.stats["n_variables"],
                        "kept_obstacles": len(plan.multipliers.get("kept_obstacles", []))}
        per.append(entry)
        print(f"{suite_name} {split} {index}: " + "  ".join(
            f"{c} {entry[c]['status']} {entry[c]['solve_time_s']:.3f} s {entry[c]['iterations']} it "
            f"t_N {entry[c]['t_final']:.3f} verify {entry[c]['verify_ok']}" for c in ("dual", "distance")),
            file=sys.stderr, flush=True)
        if save is not None:
            save(suite_rows(suite_name, split, per, integrator, nodes), per)
    return suite_rows(suite_name, split, per, integrator, nodes), per


def suite_rows(suite_name: str, split: str, per: list[dict], integrator: str, nodes: int) -> list[dict]:
    """One summary row per model over the scenarios planned so far."""
    count = len(per)
    ratio = statistics.median(e["dual"]["solve_time_s"] / e["distance"]["solve_time_s"] for e in per)
    rows = []
    for c in ("dual", "distance"):
        runs = [e[c] for e in per]
        rows.append({
            "scenario": f"{suite_name}/{split}[0:{count}]", "collision": c, "integrator": integrator,
            "nodes": nodes, "status": f"{sum(r['status'] == 'solved' for r in runs)}/{count} solved",
            "solve_time_s": statistics.median(r["solve_time_s"] for r in runs),
            "solve_time_min_s": min(r["solve_time_s"] for r in runs),
            "solve_time_max_s": max(r["solve_time_s"] for r in runs), "build_time_s": float("nan"),
            "solve_cpu_s": statistics.median(r["solve_cpu_s"] for r in runs),
            "iterations": statistics.median(r["iterations"] for r in runs),
            "t_final": statistics.median(r["t_final"] for r in runs),
            "verify_ok": all(r["verify_ok"] for r in runs), "verified": sum(r["verify_ok"] for r in runs),
            "verify_failed": [], "dual_over_distance_time": ratio,
            "n_variables": statistics.median(r["n_variables"] for r in runs),
            "paper_solve_time_s": None, "paper_t_final": None,
        })
    return rows


def format_table(rows: list[dict]) -> str:
    head = (f"{'scenario':<11} {'model':<8} {'integ':<5} {'N':>3} {'status':<8} {'solve s':>8} {'cpu s':>6} "
            f"{'iters':>5} {'build s':>7} {'t_N s':>6} {'verify':<6} {'dual/dist':>9} "
            f"{'paper s':>7} {'paper t_N':>9}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['scenario']:<11} {r['collision']:<8} {r['integrator']:<5} {r['nodes']:>3} "
            f"{r['status']:<8} {r['solve_time_s']:>8.3f} {r['solve_cpu_s']:>6.3f} {r['iterations']:>5} {r['build_time_s']:>7.2f} "
            f"{r['t_final']:>6.3f} {'ok' if r['verify_ok'] else 'FAIL':<6} "
            f"{r['dual_over_distance_time']:>9.2f} {_paper(r['paper_solve_time_s'], 7)} {_paper(r['paper_t_final'], 9)}")
    return "\n".join(lines)


def _paper(value: float | None, width: int) -> str:
    return f"{value:>{width}.2f}" if value is not None else f"{'-':>{width}}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenarios", nargs="+", default=["paper-sim1", "paper-sim2"])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--integrators", nargs="+", default=[c[0] for c in CONFIGS])
    parser.add_argument("--json", type=Path, default=Path("out/bench/planner.json"))
    parser.add_argument("--plot", type=Path, default=None, help="bar chart of the table (PNG)")
    parser.add_argument("--suite", default=None, help="plan --count scenarios of this suite instead of --scenarios")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=30)
    args = parser.parse_args(argv)
    rows: list[dict] = []
    per: list[dict] = []
    args.json.parent.mkdir(parents=True, exist_ok=True)

    def save(rows_now: list[dict], per_now: list[dict]) -> None:
        harness.write_json(args.json, rows_now, benchmark="planner", argv=sys.argv, runs=args.runs,
                           provenance=provenance(), scenarios=per_now)

    for integrator, nodes in CONFIGS:
        if args.suite and integrator in args.integrators:
            some_rows, some_per = bench_suite(args.suite, args.split, args.count, integrator, nodes,
                                              lambda r, p, done=(rows, per): save(done[0] + r, done[1] + p))
            rows, per = rows + some_rows, per + some_per
    for name in [] if args.suite else args.scenarios:
        scenario = slung.Scenario.load(name)
        for integrator, nodes in CONFIGS:
            if integrator in args.integrators:
                rows += bench_pair(scenario, integrator, nodes, args.runs)
                print(f"done {name} {integrator}", file=sys.stderr, flush=True)
    print(format_table(rows))
    save(rows, per)
    if args.plot:
        from slung.plot import plot_benchmark_table

        plot_benchmark_table(rows, args.plot, metrics=["solve_time_s", "iterations", "t_final"],
                             log=["solve_time_s"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
