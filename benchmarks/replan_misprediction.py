"""When the plan is wrong about the world: crossing obstacles faster than the first plan predicted.

Each case of a crossing suite's test split is flown in the true world (the suite's scenario),
but its first plan is made in a world where every moving obstacle moves at ``--speed-factor``
times its true velocity (0.5: the planner under-predicted the crossers' speed by half). The
plan tracker with its integral term flies that plan as it is (open loop with respect to the
world); the re-planner re-plans from the measured state in the world as it is measured now
(``obstacles="known"``: the true velocities, or ``"constant-velocity"``: estimated from the
last two measured poses). MuJoCo, the tracking evaluation's disturbances and seeds.

    .venv/bin/python benchmarks/replan_misprediction.py --suite crossing-3uav --count 20 --seeds 2 \\
        --json benchmarks/results/replan-misprediction-crossing-3uav.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import harness

harness.single_threaded()


def mispredicted(scenario, factor: float):
    """``scenario`` with every moving obstacle's velocity scaled by ``factor``."""
    obstacles = tuple(dataclasses.replace(o, velocity=tuple(factor * v for v in o.velocity)) if o.moving else o
                      for o in scenario.obstacles)
    return scenario.replace(obstacles=obstacles)


def main(argv: list[str] | None = None) -> int:
    import slung
    from slung.closedloop.replan_options import ReplanOptions
    from slung.closedloop.replanning import replan_statistics
    from slung.envs import DISTURBANCES
    from slung.families import Suite
    from slung.learn.tracking import evaluate as te

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="crossing-3uav")
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--speed-factor", type=float, default=0.5)
    parser.add_argument("--obstacles", choices=["known", "constant-velocity"], default="constant-velocity")
    parser.add_argument("--backend", choices=["analytic", "mujoco"], default="mujoco")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    suite = Suite.load(args.suite)
    cases, failed = [], 0
    for i in range(args.count):
        truth = suite.scenario("test", i)
        first = slung.plan(mispredicted(truth, args.speed_factor))
        if first.success:
            cases.append((i, truth, first))
        else:
            failed += 1
    controllers = [te.integral_tracker_controller(args.backend),
                   te.replan_controller(args.backend, ReplanOptions(obstacles=args.obstacles))]
    results = te.evaluate(controllers, cases, range(args.seeds), dict(DISTURBANCES), progress=False)
    summary = te.summarise(results)
    print(te.table(summary))
    replans = te.replan_log(controllers[1])
    print("re-plans: " + json.dumps(replan_statistics(replans)))
    if args.json is not None:
        meta = {"suite": args.suite, "speed_factor": args.speed_factor, "obstacles": args.obstacles,
                "scenarios": [i for i, _, _ in cases], "first_plans_failed": failed, "seeds": args.seeds,
                "replans": replans, "replan_statistics": replan_statistics(replans)}
        te.write_json(args.json, results, summary, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
