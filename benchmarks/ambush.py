"""The open loop and the re-planner on the same episodes of a suite, one episode at a time,
each result appended to a JSON-lines file as it comes (a long run on a busy machine keeps what
it has flown), then the summary table and one JSON like ``slung evaluate tracking --json`` (that layout, which
``slung.learn.tracking.evaluate`` reads back, not the harness's; the harness sets the threads).

The first plan of each scenario is made in the suite's believed world (``Suite.believed``:
the ambush suites' crossers standing still) and flown in the true one; the re-planner is not
told the obstacles' velocities (``obstacles="constant-velocity"``). MuJoCo.

    .venv/bin/python benchmarks/ambush.py --suite ambush-3uav --count 20 --seeds 2 \\
        --replan-option clock=cpu --json benchmarks/results/replan-ambush-3uav.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import harness

harness.single_threaded()


def main(argv: list[str] | None = None) -> int:
    import slung
    from slung.closedloop.replan_options import check_replan_options
    from slung.closedloop.replanning import replan_statistics
    from slung.envs import DISTURBANCES, PUSH
    from slung.families import Suite
    from slung.infra.console import key_value
    from slung.learn.tracking import evaluate as te

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="ambush-3uav")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--first", type=int, default=0, help="first scenario index")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--disturbances", choices=["default", "push"], default="default")
    parser.add_argument("--controller", action="append", choices=["tracker-integral", "replan"], default=[])
    parser.add_argument("--replan-option", type=key_value, action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--backend", choices=["analytic", "mujoco"], default="mujoco")
    parser.add_argument("--json", type=Path, required=True)
    args = parser.parse_args(argv)

    suite = Suite.load(args.suite)
    options = dict(DISTURBANCES) if args.disturbances == "default" else dict(PUSH)
    replan = dict(args.replan_option)
    if suite.surprising:
        replan.setdefault("obstacles", "constant-velocity")
    names = args.controller or ["tracker-integral", "replan"]
    controllers = [te.integral_tracker_controller(args.backend) if n == "tracker-integral"
                   else te.replan_controller(args.backend, check_replan_options(replan)) for n in names]
    lines = args.json.with_suffix(".jsonl")
    lines.parent.mkdir(parents=True, exist_ok=True)
    lines.write_text("")
    results, failed, t0 = [], {}, time.perf_counter()
    for i in range(args.first, args.first + args.count):
        truth, first = suite.scenario(args.split, i), slung.plan(suite.believed(args.split, i))
        if not first.success:
            failed[str(i)] = first.status.value
            continue
        for s in range(args.seeds):
            for c in controllers:
                r = te.fly(c, truth, first, 1000 * i + s, options, index=i)
                row = asdict(r)
                if c.meta.get("replans"):
                    row["safety"] = dict(c.meta["replans"][-1].get("safety", {}))
                results.append(r)
                with lines.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                print(f"{c.name} {i}/{s}: {r.termination or 'ok'} delivered={r.delivered} "
                      f"final={r.final_error:.3f} {row.get('safety', '')}", flush=True)
    summary = te.summarise(results)
    print(te.table(summary))
    meta = {"machine": harness.machine(), "command": "python benchmarks/ambush.py " + " ".join(sys.argv[1:]), "suite": args.suite,
            "split": args.split, "first": args.first, "count": args.count, "seeds": args.seeds,
            "options": options, "replan_options": replan, "first_plans_failed": failed,
            "wall_s": time.perf_counter() - t0, "plans_from": "Suite.believed"}
    for c in controllers:
        meta.setdefault("safety", {})[c.name] = te.safety_totals(c)
        if c.name == te.REPLAN:
            meta["replans"] = te.replan_log(c)
            meta["replan_statistics"] = replan_statistics(meta["replans"])
            print("re-plans: " + json.dumps(meta["replan_statistics"]))
        print(f"safety ({c.name}): " + json.dumps(meta["safety"][c.name]))
    te.write_json(args.json, results, summary, meta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
