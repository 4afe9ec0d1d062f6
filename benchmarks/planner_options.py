"""IPOPT options for cold solves: a side-by-side sweep on the paper scenarios or a suite split.

Each option set (a JSON object of raw IPOPT options, on top of the planner's defaults) solves
every scenario cold; the first set is always ``{}`` (the defaults), so each row is read against
it in the same process. A set's key ``"planner"`` holds planner options instead (``slung.plan``'s
``options``), e.g. ``'{"planner": {"node_prune_margin": 0.5}}'``. For the paper scenarios each solve is repeated ``--runs`` times after a
first, untimed one (the NLP build) and the median IPOPT time is printed; for a suite split each
scenario is solved once and the iterations (deterministic), t_N and verify are summed up.

    .venv/bin/python benchmarks/planner_options.py '{"mu_target": 3e-5}' '{"perturb_always_cd": "yes"}'
    .venv/bin/python benchmarks/planner_options.py --suite forest-3uav --split val --count 16 \\
        '{"mu_target": 1e-5}' [--planner-of warmstart-forest-3uav]
    .venv/bin/python benchmarks/planner_options.py --suite forest-3uav --split val --count 24 \\
        '{"planner": {"node_prune_margin": 0.5}}'

``--planner-of MODEL`` plans with that warm-start model's planner setup (nodes, options) instead
of the defaults: the NLP its evaluation's cold starts solve.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import NamedTuple

import harness

harness.single_threaded()


def split_set(option_set: dict) -> tuple[dict, dict]:
    """(IPOPT options, planner options) of one option set."""
    ipopt = {k: v for k, v in option_set.items() if k != "planner"}
    return ipopt, dict(option_set.get("planner", {}))


def paper_rows(sets: list[dict], runs: int) -> None:
    """Median IPOPT time, iterations, t_N and verify per option set and paper scenario."""
    import slung

    scenarios = {name: slung.Scenario.load(name) for name in ("paper-sim1", "paper-sim2")}
    for scenario in scenarios.values():
        slung.plan(scenario)
    for option_set in sets:
        ipopt, planner = split_set(option_set)
        cells = []
        for name, scenario in scenarios.items():
            times = []
            for _ in range(runs):
                plan = slung.plan(scenario, options={**planner, "ipopt": ipopt})
                times.append(plan.stats["ipopt_time_s"])
            cells.append(f"{name} {statistics.median(times):.2f} s {plan.stats['iterations']} it "
                         f"{plan.status.value} t_N {plan.t_final:.3f} verify {'ok' if slung.verify(plan).ok else 'FAIL'}")
        print(json.dumps(option_set), " | ".join(cells), flush=True)


class SuiteRow(NamedTuple):
    """One scenario's cold solve under one option set."""

    iterations: int
    t_final: float
    status: str
    verified: bool
    ipopt_s: float
    solved_again: bool  # pairs switched back on or an obstacle put back


def suite_rows(sets: list[dict], suite_name: str, split: str, start: int, count: int, time_limit: float,
               planner_of: str | None) -> None:
    """Per option set: iterations, t_N and status of each scenario, then the medians and the
    IPOPT time summed over the scenarios."""
    import numpy as np

    import slung
    from slung import policies
    from slung.families import Suite

    suite = Suite.load(suite_name)
    kw = policies.load(planner_of).planner_kwargs() if planner_of else {"options": {}}
    rows: dict[str, list[SuiteRow]] = {json.dumps(s): [] for s in sets}
    for i in range(start, start + count):
        scenario = suite.scenario(split, i)
        for option_set in sets:
            ipopt, planner = split_set(option_set)
            options = {**kw["options"], **planner, "ipopt": ipopt}
            plan = slung.plan(scenario, time_limit=time_limit, **{**kw, "options": options})
            rows[json.dumps(option_set)].append(SuiteRow(
                int(plan.stats.get("iterations", -1)), float(plan.t_final), plan.status.value,
                bool(slung.verify(plan).ok), float(plan.stats.get("ipopt_time_s", 0.0)),
                int(plan.stats.get("rounds", 1)) > 1 or bool(plan.stats.get("obstacles_added"))))
    base_t = np.array([r.t_final for r in rows[json.dumps({})]])
    for key, rs in rows.items():
        it = [r.iterations for r in rs]
        change = (np.array([r.t_final for r in rs]) - base_t) / base_t
        print(f"{key}: iterations median {statistics.median(it):.1f} mean {np.mean(it):.1f}; solved "
              f"{sum(r.status == 'solved' for r in rs)}/{len(rs)}; verify {sum(r.verified for r in rs)}/{len(rs)}; "
              f"t_N vs defaults > 1 % slower {int((change > 0.01).sum())}, > 1 % faster "
              f"{int((change < -0.01).sum())}, max {change.max():+.1%}; IPOPT {sum(r.ipopt_s for r in rs):.1f} s; "
              f"solved more than once {sum(r.solved_again for r in rs)}")
        print(f"    iterations {it}\n    t_N {[round(r.t_final, 3) for r in rs]}", flush=True)


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="benchmarks/planner_options.py", description=__doc__.split("\n\n")[0])
    p.add_argument("sets", nargs="*", help='JSON objects of IPOPT options, one per set ("planner": {...} '
                   'for planner options)')
    p.add_argument("--runs", type=int, default=3, help="timed cold solves per paper scenario and set")
    p.add_argument("--suite", default=None, help="a suite instead of the paper scenarios")
    p.add_argument("--split", default="val", choices=["train", "val", "test"])
    p.add_argument("--start", type=int, default=0)
    p.add_argument("--count", type=int, default=16)
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--planner-of", default=None, metavar="MODEL", help="a warm-start model's planner setup (suites)")
    args = p.parse_args(argv)
    sets = [{}] + [json.loads(s) for s in args.sets]
    if args.suite is None:
        paper_rows(sets, args.runs)
    else:
        suite_rows(sets, args.suite, args.split, args.start, args.count, args.time_limit, args.planner_of)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
