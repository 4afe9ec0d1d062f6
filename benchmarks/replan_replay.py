"""The re-plans of closed-loop flights, solved again under other settings, side by side.

Flies the re-planner on the tracking evaluation's protocol (MuJoCo, ``disturbances="default"``,
seed ``1000 i + s``) on ``--count`` test scenarios x ``--seeds``, keeps every re-plan's problem
(:class:`slung.closedloop.replanning.ReplanProblem`: the world, the plan in force, the shift, the start the
observer gave), then solves each one again under every ``--variants`` IPOPT option set in turn
(A B A B ..., so that the machine's drift hits them alike) and without a time limit, so that
the tail shows. Per variant: re-plans, IPOPT iterations and whole-re-plan wall time (warm start,
solve and verify) median / p90 / p95, and the failures. ``--save`` / ``--load`` keep the
problems in a pickle (this machine's own cache: no more than the flights, which take minutes).

    .venv/bin/python benchmarks/replan_replay.py --suite forest-3uav --count 4 \\
        --variants defaults previous no-mumps-options stop-on-objective-change \\
        --json benchmarks/results/replan_replay-forest-3uav.json
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402


def variants() -> dict[str, dict]:
    """The IPOPT option sets compared (each replaces the re-plans' own, not merged with it)."""
    from slung.closedloop.replanning import REPLAN_IPOPT

    mumps = ("mumps_permuting_scaling", "mumps_scaling", "mumps_mem_percent")
    return {
        "defaults": dict(REPLAN_IPOPT),
        "previous": {"acceptable_iter": 1, "mu_strategy": "monotone", "mu_init": 1e-5},  # before 2026-12-22
        "no-mumps-options": {k: v for k, v in REPLAN_IPOPT.items() if k not in mumps},
        "stop-on-objective-change": {k: v for k, v in REPLAN_IPOPT.items() if k != "acceptable_obj_change_tol"},
        "mu_init-1e-4": {**REPLAN_IPOPT, "mu_init": 1e-4},
        # the other sparse symmetric indefinite solver inside CasADi's IPOPT wheel (no HSL there)
        "spral": {**{k: v for k, v in REPLAN_IPOPT.items() if k not in mumps}, "linear_solver": "spral"},
    }


def fly(suite: str, split: str, count: int, seeds: int) -> list:
    """Every re-plan problem of the closed-loop flights, in order."""
    from slung.envs import DISTURBANCES
    from slung.learn.tracking import evaluate as te
    from slung.learn.tracking.evaluate_cli import cases_from_planner

    cases, failed = cases_from_planner(suite, split, count, progress=False)
    controller = te.replan_controller("mujoco")
    for index, scenario, plan in cases:
        for seed in range(seeds):
            result = te.fly(controller, scenario, plan, 1000 * index + seed, dict(DISTURBANCES), index=index)
            print(f"flew {scenario.name} seed {seed}: success {result.success}", flush=True)
    return [r.problem for episode in controller.meta["replans"] for r in episode["replans"] if r.problem is not None]


def replay(problems: list, names: list[str]) -> dict[str, list[dict]]:
    """Each problem solved under every variant in turn: per variant its rows."""
    from slung.closedloop.replanning import REPLAN_PLANNER_OPTIONS, solve_replan

    sets = variants()
    rows: dict[str, list[dict]] = {name: [] for name in names}
    for name in names:  # each variant's IPOPT instance built before the clock runs
        solve_replan(problems[0], REPLAN_PLANNER_OPTIONS, sets[name])
    for problem in problems:
        for name in names:
            t0 = time.perf_counter()
            plan = solve_replan(problem, REPLAN_PLANNER_OPTIONS, sets[name])
            rows[name].append({"iterations": int(plan.stats.get("iterations", 0)), "wall_s": time.perf_counter() - t0,
                               "status": plan.status.value})
    return rows


def summary(rows: list[dict]) -> dict:
    its = np.array([r["iterations"] for r in rows], float)
    wall = np.array([r["wall_s"] for r in rows], float)
    out: dict = {"replans": len(rows)}
    for q in (50, 90, 95):
        out[f"iterations_p{q}"] = harness.percentile(its, q)
        out[f"wall_p{q}_s"] = harness.percentile(wall, q)
    out["failed"] = [r["status"] for r in rows if r["status"] != "solved"]
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="forest-3uav")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=4)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--variants", nargs="+", default=["defaults", "previous"], choices=sorted(variants()))
    parser.add_argument("--save", type=Path, default=None, help="pickle the flown problems here")
    parser.add_argument("--load", type=Path, default=None, help="replay the problems of a --save instead of flying")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    if args.load is not None:
        problems = pickle.loads(args.load.read_bytes())
    else:
        problems = fly(args.suite, args.split, args.count, args.seeds)
        if args.save is not None:
            from slung.infra.atomic import atomic_write_bytes

            atomic_write_bytes(args.save, pickle.dumps(problems))
    print(f"{len(problems)} re-plans; replaying under {', '.join(args.variants)}", flush=True)
    rows = replay(problems, args.variants)
    result = {"suite": args.suite, "split": args.split, "count": args.count, "seeds": args.seeds,
              "variants": {name: {"ipopt": variants()[name], **summary(r)} for name, r in rows.items()}}
    print(json.dumps(result["variants"], indent=1))
    if args.json is not None:
        harness.write_json(args.json, result, argv=sys.argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
