"""How far the expert can be trusted on a suite split: success, verify, the floor, and local optima.

Every scenario is planned by :func:`slung.plan` with ``--search`` (``best`` by default: the
guesses straight, over, left, right and ``--restarts`` random detours); every attempt is
recorded, so one run gives three methods side by side on the same scenarios:

* ``straight``: the first attempt alone, i.e. ``slung.plan(scenario, search="straight")``;
* ``best``: the fastest success among straight / over / left / right (``slung.plan_best``;
  its wall time is the sum of those four attempts);
* ``reference``: the fastest success among all attempts, random restarts included, against
  which the t_N gap of the other two is measured.

With ``--search auto`` (``slung.plan``'s default) the detours run only where the straight line
fails, and the figures are those of that default.

For every success it re-runs :func:`slung.verify` (which ``plan`` already ran: success means
verified) and records the lowest cable body above the floor.

    .venv/bin/python benchmarks/expert_quality.py --suite forest-3uav --split test --count 200 \\
        --search auto --json benchmarks/results/expert-forest-3uav-test.json
    .venv/bin/python benchmarks/expert_quality.py --merge a.json b.json --json ab.json   # chunks as one
    .venv/bin/python benchmarks/expert_quality.py --suite forest-3uav --split test --count 30 --restarts 8

``--workers`` solves scenarios in parallel processes (each builds its own NLP once).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import harness

harness.single_threaded()

GUESSES = ("straight", "over", "left", "right")


def solve_one(job: tuple[str, str, int, str, int, float | None]) -> dict:
    """Plan one scenario of a suite split; the attempts and the checks."""
    import slung
    from slung.families import Suite

    suite, split, index, search, restarts, limit = job
    scenario = Suite.load(suite).scenario(split, index)
    t0 = time.perf_counter()
    best = slung.plan(scenario, search=search, restarts=restarts, seed=index, time_limit=limit)
    wall = time.perf_counter() - t0
    only = [{"guess": "straight", "status": best.status.value, "t_final": best.t_final,
             "iterations": best.stats.get("iterations", 0), "wall_s": wall}]
    record = {"index": index, "wall_s": wall, "attempts": best.stats.get("search", only),
              "refinements": best.stats.get("refinements", 0), "build_s": best.stats.get("build_time_s", 0.0)}
    record["chosen"] = {"status": best.status.value, "t_final": best.t_final, "success": best.success}
    if best.success:
        report = slung.verify(best)
        record["chosen"]["verify"] = report.ok
        record["chosen"]["floor_clearance_m"] = report["floor_clearance_min"].value
    return record


def summarise(records: list[dict], restarts: int) -> dict:
    """Success, verify and t_N-gap figures of the three methods over ``records``."""
    def fastest(attempts: list[dict]) -> float | None:
        ok = [a["t_final"] for a in attempts if a["status"] == "solved"]
        return min(ok) if ok else None

    rows = {"straight": [], "best": [], "reference": []}
    walls = {"straight": [], "best": []}
    for r in records:
        attempts = r["attempts"]
        straight = [a for a in attempts if a["guess"] == "straight"]
        four = [a for a in attempts if a["guess"] in GUESSES]
        rows["straight"].append(fastest(straight))
        rows["best"].append(fastest(four))
        rows["reference"].append(fastest(attempts))
        walls["straight"].append(sum(a["wall_s"] for a in straight))
        walls["best"].append(sum(a["wall_s"] for a in four))
    out = {"scenarios": len(records), "restarts": restarts,
           "wall_s_median": harness.median(r["wall_s"] for r in records),
           "wall_s_max": max(r["wall_s"] for r in records),
           "refined": sum(r.get("refinements", 0) > 0 for r in records)}
    for method in ("straight", "best"):
        gaps = [100.0 * (t - ref) / ref for t, ref in zip(rows[method], rows["reference"], strict=True)
                if t is not None and ref is not None]
        out[method] = {
            "success": sum(t is not None for t in rows[method]),
            "gap_pct_median": harness.median(gaps) if gaps else None,
            "gap_pct_p90": _quantile(gaps, 0.9),
            "gap_pct_max": max(gaps) if gaps else None,
            "wall_s_median": harness.median(walls[method]),
            "wall_s_total": sum(walls[method]),
        }
    out["reference_success"] = sum(t is not None for t in rows["reference"])
    chosen = [r["chosen"] for r in records if r["chosen"]["success"]]
    out["chosen_verified"] = sum(bool(c.get("verify")) for c in chosen)
    out["chosen_success"] = len(chosen)
    out["lowest_floor_clearance_m"] = min((c["floor_clearance_m"] for c in chosen), default=None)
    return out


def _quantile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="forest-3uav")
    parser.add_argument("--split", default="test")
    parser.add_argument("--first", type=int, default=0, help="first scenario index within the split")
    parser.add_argument("--count", type=int, default=30)
    parser.add_argument("--search", choices=("straight", "auto", "best"), default="best")
    parser.add_argument("--restarts", type=int, default=0, help="random detours after the others")
    parser.add_argument("--time-limit", type=float, default=None, help="s per scenario, all attempts together")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--merge", type=Path, nargs="+", default=None,
                        help="no solving: the summary of the records of these earlier --json files together")
    args = parser.parse_args(argv)
    if args.merge:
        return merge(args.merge, args.json)
    jobs = [(args.suite, args.split, args.first + k, args.search, args.restarts, args.time_limit)
            for k in range(args.count)]
    records = []
    with ProcessPoolExecutor(args.workers) if args.workers > 1 else _Serial() as pool:
        for k, record in enumerate(pool.map(solve_one, jobs), 1):
            records.append(record)
            c = record["chosen"]
            print(f"[{k}/{len(jobs)}] {args.suite} {args.split} {record['index']}: {c['status']} "
                  f"t_N {c['t_final']:.3f} s, verify {c.get('verify')}, {record['wall_s']:.1f} s", flush=True)
    summary = summarise(records, args.restarts)
    print(json.dumps(summary, indent=2))
    if args.json is not None:
        harness.write_json(args.json, {"suite": args.suite, "split": args.split, "summary": summary,
                                       "records": records}, argv=sys.argv)
    return 0


def merge(paths: list[Path], out: Path | None) -> int:
    """Summarise the records of several runs (chunks of one split) as one; every run must share
    the suite, split and restarts, and no scenario may appear twice."""
    runs = [harness.results_of(harness.read_json(p)) for p in paths]
    keys = {(r["suite"], r["split"], r["summary"]["restarts"]) for r in runs}
    if len(keys) != 1:
        raise SystemExit(f"--merge: the runs differ in suite, split or restarts: {sorted(keys)}")
    records = sorted((rec for r in runs for rec in r["records"]), key=lambda rec: rec["index"])
    indices = [rec["index"] for rec in records]
    if len(set(indices)) != len(indices):
        raise SystemExit("--merge: a scenario appears in more than one run")
    suite, split, restarts = keys.pop()
    summary = summarise(records, restarts)
    print(json.dumps({"indices": f"{len(indices)} scenarios, {indices[0]}..{indices[-1]}", **summary}, indent=2))
    if out is not None:
        harness.write_json(out, {"suite": suite, "split": split, "summary": summary, "records": records,
                                 "merged": [str(p) for p in paths]}, argv=sys.argv)
    return 0


class _Serial:
    """``map`` in this process (the context-manager shape of an executor)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    @staticmethod
    def map(fn, jobs):
        return map(fn, jobs)


if __name__ == "__main__":
    sys.exit(main())
