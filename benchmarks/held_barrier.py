"""A held team's first re-plan, from its fresh wait-then-go guess, under barrier starts side by side.

Flies the re-planner on an ambush suite as ``benchmarks/ambush.py`` does (the first plan made in
the believed world, flown in the true one, MuJoCo, ``disturbances="default"``, seed
``1000 i + s``, ``clock=cpu``), keeps every re-plan problem that starts from a fresh guess (the
fallback holds the team and the re-plan starts from ``wait_then_go_guess``), then solves each
one again without a time limit under the re-plans' IPOPT options with each ``--mu-init`` in
turn (monotone barrier; 1e-5 is ``REPLAN_IPOPT``'s): status, IPOPT iterations, t_N and CPU s.

    .venv/bin/python benchmarks/held_barrier.py --suite ambush-3uav --first 0 --count 16 \\
        --json benchmarks/results/held_barrier-ambush-3uav.json
"""

from __future__ import annotations

import argparse
import sys
import time

import harness

harness.single_threaded()

import numpy as np  # noqa: E402


def held_problems(suite_name: str, split: str, first: int, count: int, seeds: int) -> list[tuple[str, object]]:
    """(episode name, problem) of every fresh-guess re-plan of the flights, in order."""
    import slung
    from slung.closedloop.replan_options import check_replan_options
    from slung.envs import DISTURBANCES
    from slung.families import Suite
    from slung.learn.tracking import evaluate as te

    suite = Suite.load(suite_name)
    controller = te.replan_controller("mujoco", check_replan_options({"obstacles": "constant-velocity", "clock": "cpu"}))
    found = []
    for i in range(first, first + count):
        truth, plan = suite.scenario(split, i), slung.plan(suite.believed(split, i))
        for s in range(seeds):
            te.fly(controller, truth, plan, 1000 * i + s, dict(DISTURBANCES), index=i)
            held = [r.problem for r in controller.meta["replans"][-1]["replans"]
                    if r.problem is not None and r.problem.guess is not None]
            found += [(f"{truth.name} seed {s}", p) for p in held]
            print(f"flew {truth.name} seed {s}: {len(held)} fresh-guess re-plan(s)", flush=True)
    return found


def solve_all(problems: list[tuple[str, object]], starts: list[float]) -> list[dict]:
    """Each problem under every barrier start in turn, no time limit."""
    from slung.closedloop.replanning import REPLAN_IPOPT, REPLAN_PLANNER_OPTIONS, solve_replan

    rows = []
    for name, problem in problems:
        for mu in starts:
            t0 = time.thread_time()
            plan = solve_replan(problem, REPLAN_PLANNER_OPTIONS, {**REPLAN_IPOPT, "mu_init": mu}, 30.0)
            rows.append({"episode": name, "mu_init": mu, "status": plan.status.value,
                         "iterations": int(plan.stats.get("iterations", 0)), "t_final": float(plan.t_final),
                         "cpu_s": time.thread_time() - t0})
            print(f"  {name} mu_init {mu:g}: {plan.status.value} {rows[-1]['iterations']} it, "
                  f"t_N {plan.t_final:.2f} s, {rows[-1]['cpu_s']:.2f} s", flush=True)
    return rows


def summary(rows: list[dict], starts: list[float]) -> dict[str, dict]:
    out = {}
    for mu in starts:
        mine = [r for r in rows if r["mu_init"] == mu]
        its = np.array([r["iterations"] for r in mine], float)
        out[f"{mu:g}"] = {"problems": len(mine), "solved": sum(r["status"] == "solved" for r in mine),
                          "iterations_median": harness.percentile(its, 50),
                          "cpu_median_s": harness.percentile(np.array([r["cpu_s"] for r in mine]), 50)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="ambush-3uav")
    ap.add_argument("--split", default="test")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--count", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--mu-init", type=float, nargs="+", default=[1e-5, 1e-4, 1e-3, 1e-2])
    ap.add_argument("--json", required=True)
    args = ap.parse_args(argv)
    rows = solve_all(held_problems(args.suite, args.split, args.first, args.count, args.seeds), args.mu_init)
    table = summary(rows, args.mu_init)
    print("| mu_init | problems | solved | IPOPT iterations median | CPU s median |\n|---|---|---|---|---|")
    for mu, s in table.items():
        print(f"| {mu} | {s['problems']} | {s['solved']} | {s['iterations_median']:.0f} | {s['cpu_median_s']:.2f} |")
    harness.write_json(args.json, {"summary": table, "rows": rows}, benchmark="held_barrier", argv=sys.argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
