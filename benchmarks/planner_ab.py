"""Cold solves of the paper scenarios from two source trees, alternately, for a side-by-side ratio.

    git worktree add /tmp/old REV
    .venv/bin/python benchmarks/planner_ab.py /tmp/old . --rounds 2 --runs 3
    .venv/bin/python benchmarks/planner_ab.py . . --env-a SLUNG_COMPILE=0 --env-b SLUNG_COMPILE=1

Each round runs one fresh process per tree (the older tree first), in which both paper scenarios
are planned once (the NLP build) and then ``--runs`` times cold; it prints per tree and scenario
the median IPOPT wall time, the iterations, ms per iteration, t_N, build time and whether
:func:`slung.verify` passes. Alternating the trees round by round lets machine drift cancel.
``--env-a`` / ``--env-b`` set environment variables for the first / second tree's processes
(the same tree twice with different settings compares the settings).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import harness

CHILD = r"""
import json, statistics, sys
sys.path.insert(0, sys.argv[1])
import slung
out = {}
for name in sys.argv[3:]:
    scenario = slung.Scenario.load(name)
    plan = slung.plan(scenario)
    times = []
    for _ in range(int(sys.argv[2])):
        plan = slung.plan(scenario)
        times.append(plan.stats["ipopt_time_s"])
    out[name] = {"ipopt_s": statistics.median(times), "iterations": plan.stats["iterations"],
                 "t_final": plan.t_final, "build_s": plan.stats["build_time_s"], "verify_ok": slung.verify(plan).ok}
print(json.dumps(out))
"""


def run_tree(tree: Path, runs: int, scenarios: list[str], extra_env: dict[str, str]) -> dict:
    harness.single_threaded()
    env = {**os.environ, **extra_env}
    env.pop("PYTHONPATH", None)
    done = subprocess.run([sys.executable, "-c", CHILD, str(tree / "src"), str(runs), *scenarios],
                          capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("trees", nargs=2, type=Path, help="two checkouts (each with src/slung)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--runs", type=int, default=3, help="cold solves per scenario and process")
    parser.add_argument("--scenarios", nargs="+", default=["paper-sim1", "paper-sim2"])
    for side in ("a", "b"):
        parser.add_argument(f"--env-{side}", action="append", default=[], metavar="VAR=VALUE",
                            help=f"environment of the {'first' if side == 'a' else 'second'} tree's processes "
                                 "(repeat for several)")
    args = parser.parse_args(argv)
    envs = [dict(item.split("=", 1) for item in items) for items in (args.env_a, args.env_b)]
    labels = [f"{side}: {t}{' ' + ' '.join(e) if e else ''}"
              for side, t, e in zip("ab", args.trees, (args.env_a, args.env_b))]
    # one process per tree and round, the trees' order reversed every other round
    rounds = harness.alternate(
        {label: (lambda tree=tree, env=env: run_tree(tree.resolve(), args.runs, args.scenarios, env))
         for tree, env, label in zip(args.trees, envs, labels)}, args.rounds, warmup=0)
    results = {label: [row for _, row in got] for label, got in rounds.items()}
    for label, rows in results.items():
        for r, row in enumerate(rows):
            for name, s in row.items():
                print(f"round {r} {label:<20} {name:<11} ipopt {s['ipopt_s']:6.2f} s  {s['iterations']:4d} it  "
                      f"{1e3 * s['ipopt_s'] / max(s['iterations'], 1):5.1f} ms/it  t_N {s['t_final']:.3f}  "
                      f"build {s['build_s']:5.1f} s  verify {'ok' if s['verify_ok'] else 'FAIL'}", flush=True)
    a, b = labels
    for name in args.scenarios:
        ratio = harness.paired_ratio([x[name]["ipopt_s"] for x in results[a]], [y[name]["ipopt_s"] for y in results[b]])
        print(f"{name}: {b} / {a} IPOPT time, median over rounds: {ratio:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
