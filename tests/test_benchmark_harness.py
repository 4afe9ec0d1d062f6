"""benchmarks/harness.py: numpy's percentiles, the A-B alternation's order, the JSON layout."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import harness  # noqa: E402


def test_percentiles_are_numpys(rng):
    values = rng.normal(size=37)
    for q in (0, 50, 90, 95, 100):
        assert np.isclose(harness.percentile(values, q), np.percentile(values, q))
    s = harness.stats(values, "wall_", "_s")
    assert s["samples"] == 37 and np.isclose(s["wall_median_s"], np.median(values))
    assert np.isnan(harness.median([]))


def test_alternate_reverses_the_order_every_other_round():
    calls: list[str] = []
    got = harness.alternate({"a": lambda: calls.append("a") or 1.0, "b": lambda: calls.append("b") or 2.0},
                            rounds=3, warmup=1, clock=lambda result, wall: result)
    assert calls == ["a", "b", "a", "b", "b", "a", "a", "b"]
    assert [s for s, _ in got["a"]] == [1.0] * 3 and harness.paired_ratio([1, 2], [2, 4]) == 2.0


def test_write_json_records_the_machine(tmp_path):
    path = harness.write_json(tmp_path / "sub" / "x.json", [{"n": 2, "v": np.float64(0.5)}],
                              benchmark="x", argv=["benchmarks/x.py", "--runs", "1"], runs=1)
    doc = json.loads(path.read_text())
    assert doc["benchmark"] == "x" and doc["command"] == "benchmarks/x.py --runs 1" and doc["runs"] == 1
    assert {"cpu", "cores", "python", "commit", "libraries", "threads"} <= set(doc["machine"])
    assert harness.results_of(doc) == [{"n": 2, "v": 0.5}] and harness.results_of([1]) == [1]
    assert [p.name for p in path.parent.iterdir()] == ["x.json"]  # no temporary file left


#: the harness itself, the modules the scripts import, and scripts that time nothing
#: (ship_student.py writes a student's model card from evaluation JSONs)
NOT_SCRIPTS = {"harness.py", "provenance.py", "tables.py", "ship_student.py"}
#: scripts still being moved onto the harness elsewhere; a name here that imports it fails below
PENDING: set[str] = set()
IMPORTS_HARNESS = re.compile(r"^import harness$", re.M)


def test_every_benchmark_script_imports_the_harness():
    """A new script under benchmarks/ sets its threads, times and writes JSON through the harness."""
    scripts = sorted(p for p in harness.REPO.joinpath("benchmarks").glob("*.py") if p.name not in NOT_SCRIPTS)
    assert len(scripts) > 20
    missing = {p.name for p in scripts if not IMPORTS_HARNESS.search(p.read_text(encoding="utf-8"))}
    assert missing <= PENDING, f"{sorted(missing - PENDING)}: `import harness` (benchmarks/harness.py)"
    done = PENDING - missing
    assert not done, f"{sorted(done)} import the harness now: take them off PENDING"
