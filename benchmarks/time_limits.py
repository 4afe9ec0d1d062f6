"""Does ``time_limit`` hold? The wall time of whole ``slung.plan`` calls against their limit.

For each case (paper-sim1, paper-sim2, forest-3uav and forest-8uav test 0, and with
``--degenerate`` paper-sim2 with a payload velocity limit of 1e-6 m/s) and each limit, one
untimed call first builds the problem shape (building a shape for the first time is outside
the limit, see ``docs/planner.md``), then ``--runs`` timed calls; a row passes when every call
took at most the limit plus ``--slack`` (0.05 s). Each row also splits the slowest
call's wall time into where it went (``plan.stats``): the preparation before the first solve
(precheck, guess, parameters), IPOPT, verify, and the rest (refinement and put-back rounds'
own preparation, wrapping).

    .venv/bin/python benchmarks/time_limits.py --limits 0.01 0.1 0.5 2 --runs 3 \\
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

SLACK_S = 0.05  # s: the slack beyond a limit the docs promise (wall <= limit + 0.05 s, NLP built)


def cases(degenerate: bool = False) -> dict:
    import slung
    from slung.families import Suite

    sim2 = slung.Scenario.load("paper-sim2")
    found = {"paper-sim1": slung.Scenario.load("paper-sim1"), "paper-sim2": sim2,
             "forest-3uav test 0": Suite.load("forest-3uav").scenario("test", 0),
             "forest-8uav test 0": Suite.load("forest-8uav").scenario("test", 0)}
    if degenerate:
        found["paper-sim2, v_max 1e-6"] = sim2.replace(
            limits=dataclasses.replace(sim2.limits, payload_velocity_max=(1e-6,) * 3))
    return found


def breakdown(plan, wall: float) -> dict:
    """Where one call's ``wall`` s went, from its ``plan.stats``."""
    s = plan.stats
    parts = {"prepare_s": float(s.get("prepare_time_s", 0.0)), "ipopt_s": float(s.get("ipopt_time_s", 0.0)),
             "verify_s": float(s.get("verify_time_s", 0.0))}
    parts["rest_s"] = wall - sum(parts.values())
    parts["refinements"] = int(s.get("refinements", 0) or 0)
    parts["rounds"] = int(s.get("rounds", 0) or 0)
    return parts


def main(argv: list[str] | None = None) -> int:
    import slung

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--limits", type=float, nargs="*", default=[0.01, 0.1, 0.5, 2.0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--slack", type=float, default=SLACK_S)
    parser.add_argument("--degenerate", action="store_true", help="also paper-sim2 at v_max 1e-6 m/s")
    parser.add_argument("--only", nargs="*", default=None, help="case names to run (default: all)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = []
    for name, scenario in cases(args.degenerate).items():
        if args.only and name not in args.only:
            continue
        slung.plan(scenario, time_limit=5.0)  # builds the shape (and the IPOPT instance)
        for limit in args.limits:
            walls, statuses, plans = [], [], []
            for _ in range(args.runs):
                t0 = time.perf_counter()
                plan = slung.plan(scenario, time_limit=limit)
                walls.append(time.perf_counter() - t0)
                statuses.append(plan.status.value)
                plans.append(plan)
            allowed = limit + args.slack
            worst = max(range(len(walls)), key=walls.__getitem__)
            rows.append({"case": name, "limit_s": limit, "wall_s_median": harness.median(walls),
                         "wall_s_max": max(walls), "allowed_s": allowed, "ok": max(walls) <= allowed,
                         "statuses": sorted(set(statuses)), "slowest": breakdown(plans[worst], walls[worst])})
            r = rows[-1]
            b = r["slowest"]
            print(f"{name:<20} limit {limit:>5.2f} s  wall median {r['wall_s_median']:.3f} s, max {r['wall_s_max']:.3f} s"
                  f"  allowed {allowed:.3f} s  {'ok' if r['ok'] else 'OVER'}  {','.join(r['statuses'])}"
                  f"  [prepare {b['prepare_s']:.3f}, ipopt {b['ipopt_s']:.3f}, verify {b['verify_s']:.3f}, "
                  f"rest {b['rest_s']:.3f}; {b['refinements']} refinements]", flush=True)
    if args.json is not None:
        harness.write_json(args.json, rows, argv=sys.argv)
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
