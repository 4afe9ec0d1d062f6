"""The planner's plans on every supported CasADi release: status, t_N within a tolerance of the
pinned release's and IPOPT iterations within a recorded bound, on paper-sim1/-sim2, forest
scenarios, the distance model, pair switching and the floor bound (derivatives on CasADi's VM,
as in every test; tests/data/planner_reference.json).

IPOPT's path depends on the IPOPT / MUMPS / OpenBLAS builds inside CasADi's wheel (3.8.1 and
3.8.2 ship the same IPOPT and MUMPS and differ in their OpenBLAS build, which alone moved
paper-sim1 from 34 to 59 iterations under the old two-in-a-row acceptable stop; see
docs/design-notes/ipopt-defaults.md), so iterations are an upper bound and t_N a tolerance, the
same on every release. Each release the file lists was solved with and met them. A deliberate
change of the NLP or its defaults records the file again, on the pinned release first (its
t_N become the reference) and then on the others (each run adds its release's figures):

    SLUNG_COMPILE=0 .venv/bin/python tests/test_planner_reference.py --record
    SLUNG_COMPILE=0 PYTHONPATH=src:VENV/lib/python3.11/site-packages \\
        .venv/bin/python tests/test_planner_reference.py --record

(VENV: a venv holding only another CasADi release, ``pip install --no-deps casadi==3.7.2``.)
The bound of a case is the paper's bar (35) for the two paper scenarios with the defaults and
otherwise the most iterations any recorded release took plus a fifth (IPOPT's path moves with
the release: a bound at the recorded count would fail on the next build of OpenBLAS).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import casadi
import pytest

import slung
from slung.families import Suite

REFERENCE = Path(__file__).parent / "data" / "planner_reference.json"
RECORDED = json.loads(REFERENCE.read_text())
CASES = RECORDED["cases"]
#: relative tolerance on t_N: the recorded releases differ by up to 0.05 %, 1e-9 perturbations of the
#: guess move paper-sim1's t_N by up to 0.16 % (benchmarks/planner_path_spread.py)
T_FINAL_RTOL = RECORDED["t_final_rtol"]
#: iterations the paper scenarios' cold solves with the defaults may take (the paper's count)
PAPER_BAR = 35


def solve(case: dict):
    name, split, index = case["scenario"], case["split"], case["index"]
    scenario = slung.Scenario.load(name) if split is None else Suite.load(name).scenario(split, index)
    return slung.plan(scenario, search="straight", **case["kwargs"])


def test_the_file_names_the_pinned_release_and_each_recorded_one():
    assert RECORDED["pinned"] in RECORDED["releases"]
    for case in CASES:
        assert set(case["observed"]) == set(RECORDED["releases"])
        assert all(seen["iterations"] <= case["iterations_max"] for seen in case["observed"].values())


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['scenario']}-{c['split']}-{c['index']}-{c['kwargs']}")
def test_plans_are_within_the_recorded_bounds(case):
    plan = solve(case)
    where = f"CasADi {casadi.__version__}; recorded on {', '.join(sorted(RECORDED['releases']))}"
    assert plan.status.value == case["status"], where
    assert plan.stats["iterations"] <= case["iterations_max"], where
    assert plan.t_final == pytest.approx(case["t_final"], rel=T_FINAL_RTOL), where


def iterations_bound(case: dict) -> int:
    """The bound a case's iterations are held to (see the module's docstring)."""
    if case["split"] is None and case["scenario"].startswith("paper-sim") and not case["kwargs"]:
        return PAPER_BAR
    return math.ceil(1.2 * max(seen["iterations"] for seen in case["observed"].values()))


def record() -> None:
    """Solve every case on this release, add its figures to the file (its t_N the reference if
    it is the pinned release) and write the file (temporary file, then rename)."""
    from slung.infra.atomic import atomic_write_text

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from provenance import casadi_build

    release = casadi.__version__
    pinned = release == RECORDED["pinned"]  # starts afresh: the other releases' figures were of the old NLP
    data = dict(RECORDED)
    data["releases"] = {**({} if pinned else data["releases"]), release: casadi_build()}
    cases = []
    for case in CASES:
        plan = solve(case)
        seen = {"status": plan.status.value, "iterations": int(plan.stats["iterations"]),
                "t_final": float(plan.t_final)}
        case = {**case, "observed": {**({} if pinned else case["observed"]), release: seen}}
        if pinned:
            case.update(status=seen["status"], t_final=seen["t_final"])
        case["iterations_max"] = iterations_bound(case)
        cases.append(case)
        print(case, flush=True)
    data["cases"] = cases
    atomic_write_text(REFERENCE, json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        raise SystemExit("usage: SLUNG_COMPILE=0 python tests/test_planner_reference.py --record")
    record()
