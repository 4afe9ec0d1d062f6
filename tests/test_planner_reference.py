"""Refactoring the planner must not move its plans: the same iterations and t_N (to 1e-9 s) as
recorded in tests/data/planner_reference.json on paper-sim1/-sim2, forest scenarios, the
distance model, pair switching and the floor bound (derivatives on CasADi's VM, as in every
test). A deliberate change of the NLP or its defaults records the file again:

    SLUNG_COMPILE=0 .venv/bin/python tests/test_planner_reference.py --record

IPOPT's path depends on CasADi's release (its IPOPT and MUMPS builds: paper-sim1 took 32
iterations on 3.8.1 and 59 on 3.8.2), so the file names the release it was recorded with and
the test is skipped, saying so, on another one.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import casadi
import pytest

import slung
from slung.families import Suite

REFERENCE = Path(__file__).parent / "data" / "planner_reference.json"
RECORDED = json.loads(REFERENCE.read_text())
CASES = RECORDED["cases"]


def solve(case: dict):
    name, split, index = case["scenario"], case["split"], case["index"]
    scenario = slung.Scenario.load(name) if split is None else Suite.load(name).scenario(split, index)
    return slung.plan(scenario, search="straight", **case["kwargs"])


@pytest.mark.skipif(casadi.__version__ != RECORDED["casadi"],
                    reason=f"recorded with CasADi {RECORDED['casadi']}, this is {casadi.__version__} (record again)")
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['scenario']}-{c['split']}-{c['index']}-{c['kwargs']}")
def test_plans_are_those_recorded(case):
    plan = solve(case)
    assert plan.status.value == case["status"]
    assert plan.stats["iterations"] == case["iterations"]
    assert plan.t_final == pytest.approx(case["t_final"], abs=1e-9)


def record() -> None:
    """Solve every case again and write the file (temporary file, then rename)."""
    from slung.atomic import atomic_write_text

    cases = []
    for case in CASES:
        plan = solve(case)
        cases.append({**case, "status": plan.status.value, "iterations": int(plan.stats["iterations"]),
                      "t_final": float(plan.t_final)})
        print(cases[-1], flush=True)
    atomic_write_text(REFERENCE, json.dumps({"casadi": casadi.__version__, "cases": cases}, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        raise SystemExit("usage: SLUNG_COMPILE=0 python tests/test_planner_reference.py --record")
    record()
