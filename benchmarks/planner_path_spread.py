"""How far IPOPT's iteration count moves under round-off: cold solves from the straight-line guess
with its states multiplied by ``1 + 1e-9 n`` (``n`` standard normal, seeded; seed 0 is the guess
itself), per IPOPT option set (raw options on top of the planner's defaults).

A change of the wheel's OpenBLAS build alone moved paper-sim1 from 34 to 59 iterations under the
old two-in-a-row acceptable stop; perturbations of this size (far below any modelling error)
sample the same spread on one release. Another CasADi release runs from its own site-packages
put first on the path (a venv outside the project's):

    .venv/bin/python benchmarks/planner_path_spread.py --seeds 0 1 2 3 \\
        '{"acceptable_iter": 2}' '{}' --json benchmarks/results/planner_path_spread-3.8.2.json
    PYTHONPATH=src:/tmp/venv-casadi372/lib/python3.11/site-packages .venv/bin/python \\
        benchmarks/planner_path_spread.py --seeds 0 1 2 3 '{"acceptable_iter": 2}' '{}'

Scenarios: the paper's by name, or ``suite:split:index``.
``--json``: a harness JSON, ``results`` the rows printed, ``provenance`` the CasADi wheel's
builds (benchmarks/provenance.py; older files have ``{"meta", "rows"}``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402
from provenance import provenance  # noqa: E402

import slung  # noqa: E402
from slung.families import Suite  # noqa: E402
from slung.planner.guess import straight_line_guess  # noqa: E402

#: relative size of the perturbation of the guess's states
PERTURBATION = 1e-9


def load(name: str) -> slung.Scenario:
    """A shipped scenario, or ``suite:split:index``."""
    if ":" not in name:
        return slung.Scenario.load(name)
    suite, split, index = name.split(":")
    return Suite.load(suite).scenario(split, int(index))


def perturbed_guess(scenario: slung.Scenario, nodes: int, seed: int) -> dict:
    """The straight-line guess, its states perturbed (seed 0: untouched)."""
    guess = straight_line_guess(scenario, nodes)
    if seed:
        noise = np.random.default_rng(seed).standard_normal(guess["states"].shape)
        guess = dict(guess, states=guess["states"] * (1 + PERTURBATION * noise))
    return guess


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sets", nargs="*", help="JSON objects of IPOPT options, one per set ({} = the defaults)")
    parser.add_argument("--scenarios", nargs="+", default=["paper-sim1", "paper-sim2"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3])
    parser.add_argument("--collision", default="dual")
    parser.add_argument("--nodes", type=int, default=25)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    sets = [json.loads(s) for s in args.sets] or [{}]
    rows = []
    for name in args.scenarios:
        scenario = load(name)
        for ipopt in sets:
            for seed in args.seeds:
                start = time.process_time()
                plan = slung.plan(scenario, collision=args.collision, nodes=args.nodes,
                                  initial_guess=perturbed_guess(scenario, args.nodes, seed), options={"ipopt": ipopt})
                rows.append({"scenario": name, "ipopt": ipopt, "seed": seed, "status": plan.status.value,
                             "iterations": int(plan.stats["iterations"]), "t_final": float(plan.t_final),
                             "ipopt_time_s": plan.stats["ipopt_time_s"], "cpu_s": time.process_time() - start})
                print(json.dumps(rows[-1]), flush=True)
    if args.json:
        command = sys.argv if argv is None else [__file__, *argv]
        harness.write_json(args.json, rows, benchmark="planner_path_spread", argv=command, provenance=provenance())
    return 0


if __name__ == "__main__":
    sys.exit(main())
