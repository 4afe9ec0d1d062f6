"""Reorganising the NLP's declarations (rows, parameters, kinematics) must not move a plan by one
bit: the plans of paper-sim1, paper-sim2 and three forest-3uav test scenarios keep the status,
iterations, t_N and a hash of the solver's vectors (``w``, ``lam_g``, ``lam_x``) and of the
plan's states and controls, each rounded at 1e-12, recorded in
tests/data/plan_fingerprints.json (derivatives on CasADi's VM, as in every test).

A deliberate change of the NLP or of the planner's defaults (IPOPT options included) records
the file again, with one command:

    SLUNG_COMPILE=0 PYTHONHASHSEED=0 .venv/bin/python tests/test_plan_fingerprints.py --record

IPOPT's path depends on CasADi's release (its IPOPT and MUMPS builds), and the last digits on
the BLAS kernels the CPU gets (OpenBLAS picks them by instruction set: on a second machine of
the same packages every case moved at 1e-9, and IPOPT's iterations with it), so the file names
the release it was recorded on (the test is skipped, saying so, on another release) and keeps a
record per CPU (:func:`cpu_key`); ``cases`` is the one for a CPU without its own. Another CPU,
with no change to the planner, adds its own record:

    SLUNG_COMPILE=0 PYTHONHASHSEED=0 .venv/bin/python tests/test_plan_fingerprints.py --add-cpu

The scenarios are planned once per session (:func:`plans`): the cases that share a problem
shape build it once (the planner cache), so the five solves cost about what five plans cost.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # as tests/conftest.py, for the script too

import casadi  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

FINGERPRINTS = Path(__file__).parent / "data" / "plan_fingerprints.json"
CASES = [
    {"scenario": "paper-sim1", "split": None, "index": None},
    {"scenario": "paper-sim2", "split": None, "index": None},
    {"scenario": "forest-3uav", "split": "test", "index": 0},
    {"scenario": "forest-3uav", "split": "test", "index": 1},
    {"scenario": "forest-3uav", "split": "test", "index": 2},
]


def case_id(case: dict) -> str:
    return case["scenario"] if case["split"] is None else f"{case['scenario']}-{case['split']}-{case['index']}"


def digest(values) -> str:
    """sha256 of ``values`` rounded at 1e-12 (as float64, C order; -0.0 written as 0.0)."""
    a = np.round(np.asarray(values, dtype=float), 12) + 0.0
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def fingerprint(case: dict) -> dict:
    """The status, iterations, t_N and hashes of one case's plan (planned with the defaults)."""
    import slung
    from slung.families import Suite

    name, split, index = case["scenario"], case["split"], case["index"]
    scenario = slung.Scenario.load(name) if split is None else Suite.load(name).scenario(split, index)
    plan = slung.plan(scenario, search="straight")
    vectors = plan.multipliers
    return {"status": plan.status.value, "iterations": int(plan.stats["iterations"]),
            "t_final": round(float(plan.t_final), 12),
            "states": digest(plan.states), "controls": digest(plan.controls),
            **{name: digest(vectors[name]) for name in ("x", "lam_g", "lam_x")}}


def cpu_key() -> str:
    """The machine and a hash of the flags its CPU reports (``x86_64-<12 hex>``; the machine
    alone where they cannot be read): the instruction sets decide the BLAS kernels, and so the
    last digits. A finer key than needed; a CPU that reports other flags falls back to the
    default record."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return platform.machine()
    flags = next((line.split(":", 1)[1].split() for line in lines if line.startswith("flags")), None)
    if not flags:
        return platform.machine()
    return f"{platform.machine()}-{hashlib.sha256(' '.join(sorted(flags)).encode()).hexdigest()[:12]}"


def expected_cases() -> dict:
    """The recorded cases of this CPU, else the default record."""
    return RECORDED.get("cpus", {}).get(cpu_key(), RECORDED["cases"])


def recorded() -> dict:
    return json.loads(FINGERPRINTS.read_text()) if FINGERPRINTS.exists() else {"casadi": None, "cases": {}}


RECORDED = recorded()


@pytest.mark.skipif(RECORDED["casadi"] != casadi.__version__,
                    reason=f"recorded with CasADi {RECORDED['casadi']}, this is {casadi.__version__} (record again)")
@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_plans_keep_their_fingerprints(case):
    assert os.environ.get("SLUNG_COMPILE") == "0", "fingerprints are recorded on CasADi's VM"
    expected = expected_cases()[case_id(case)]
    got = fingerprint(case)
    # t_N and iterations first: the most telling message when a plan moved
    assert (got["status"], got["iterations"], got["t_final"]) == (
        expected["status"], expected["iterations"], expected["t_final"])
    assert got == expected


def record(add_cpu: bool = False) -> None:
    """Plan every case again and write the file (temporary file, then rename): the default
    record and this CPU's, every other CPU's dropped (a deliberate change moved them all); with
    ``add_cpu`` only this CPU's record, beside the others."""
    from slung.infra.atomic import atomic_write_text

    cases = {}
    for case in CASES:
        cases[case_id(case)] = fingerprint(case)
        print(case_id(case), cases[case_id(case)], flush=True)
    old = recorded()
    if add_cpu and old["casadi"] != casadi.__version__:
        sys.exit(f"recorded with CasADi {old['casadi']}: record all again (--record), not --add-cpu")
    doc = old if add_cpu else {"casadi": casadi.__version__, "numpy": np.__version__,
                                "machine": platform.machine(), "cases": cases}
    doc["cpus"] = {**(old.get("cpus", {}) if add_cpu else {}), cpu_key(): cases}
    atomic_write_text(FINGERPRINTS, json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    if sys.argv[1:] not in (["--record"], ["--add-cpu"]):
        sys.exit(f"usage: {sys.argv[0]} --record | --add-cpu   (plans every case again and rewrites {FINGERPRINTS.name})")
    if os.environ.get("SLUNG_COMPILE") != "0":
        sys.exit("record on CasADi's VM, as the tests run: SLUNG_COMPILE=0")
    record(add_cpu=sys.argv[1] == "--add-cpu")
