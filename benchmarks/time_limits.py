"""Does ``time_limit`` hold? The wall time of whole ``slung.plan`` calls against their limit.

For each case (paper-sim1, paper-sim2, forest-4uav test 0, and paper-sim2 with a payload
velocity limit of 1e-6 m/s, a degenerate problem) and each limit, one untimed call first builds
the problem shape (building a shape for the first time is outside the limit, see
``docs/planner.md``), then ``--runs`` timed calls; a row passes when every call took at most
the limit plus the documented slack, ``max(0.1 limit, SLACK_S)``.

    .venv/bin/python benchmarks/time_limits.py --limits 0.05 0.5 2 10 --runs 3 \\
        --json benchmarks/results/time_limits.json
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

SLACK_S = 0.2  # s: the slack the docs promise beyond a limit (or 10 % of it, whichever is larger)


def cases() -> dict:
    import slung
    from slung.families import Suite

    sim2 = slung.Scenario.load("paper-sim2")
    crawl = sim2.replace(limits=dataclasses.replace(sim2.limits, payload_velocity_max=(1e-6,) * 3))
    return {"paper-sim1": slung.Scenario.load("paper-sim1"), "paper-sim2": sim2,
            "forest-4uav test 0": Suite.load("forest-4uav").scenario("test", 0),
            "paper-sim2, v_max 1e-6": crawl}


def main(argv: list[str] | None = None) -> int:
    import slung

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--limits", type=float, nargs="*", default=[0.05, 0.5, 2.0, 10.0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = []
    for name, scenario in cases().items():
        slung.plan(scenario, time_limit=1.0)  # builds the shape (and the IPOPT instance)
        for limit in args.limits:
            walls, statuses = [], []
            for _ in range(args.runs):
                t0 = time.perf_counter()
                plan = slung.plan(scenario, time_limit=limit)
                walls.append(time.perf_counter() - t0)
                statuses.append(plan.status.value)
            allowed = limit + max(0.1 * limit, SLACK_S)
            rows.append({"case": name, "limit_s": limit, "wall_s_median": harness.median(walls),
                         "wall_s_max": max(walls), "allowed_s": allowed, "ok": max(walls) <= allowed,
                         "statuses": sorted(set(statuses))})
            r = rows[-1]
            print(f"{name:<24} limit {limit:>6.2f} s  wall median {r['wall_s_median']:.3f} s, max {r['wall_s_max']:.3f} s"
                  f"  allowed {allowed:.3f} s  {'ok' if r['ok'] else 'OVER'}  {','.join(r['statuses'])}", flush=True)
    if args.json is not None:
        harness.write_json(args.json, rows, argv=sys.argv)
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
