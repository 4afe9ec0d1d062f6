"""Throughput of solution-dataset generation: solves per minute and outcomes by status.

Solves ``--count`` scenarios of a suite's split from scratch (a fresh folder each run, so
nothing is resumed) with the real expert (``slung.plan`` + ``slung.verify``) and prints a
table: records per status with shares, verified share, wall time, solves per minute, mean
solve time in a worker and median t_N of the solved plans. Writes a harness JSON (``results``:
the runs; ``args``, ``options``; ``machine``).

    .venv/bin/python benchmarks/datasets.py [--suite forest-3uav] [--count 20] [--workers 2]
        [--backend process|ray] [--nodes N] [--collision dual|distance] [--integrator rk4|euler]
        [--repeats 1]
        [--json out/bench/datasets.json]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

from slung.data import load_solutions, solve_dataset  # noqa: E402
from slung.data.records import STATUSES  # noqa: E402


def one_run(args: argparse.Namespace, options: dict[str, Any]) -> dict[str, Any]:
    """Generate into a fresh temporary folder; return the run's figures."""
    with tempfile.TemporaryDirectory(prefix="slung-bench-") as tmp:
        out = Path(tmp) / "d"
        summary = solve_dataset(args.suite, out, split=args.split, count=args.count,
                                workers=args.workers, backend=args.backend, options=options,
                                time_limit=args.time_limit,
                                progress=not args.no_progress)
        sols = load_solutions(out)
        solved = sols.status == "solved"
        return {
            **summary.to_dict(),
            "verified": int(np.sum(sols["verify/ok"])),
            "median_t_final_s": harness.median(sols.t_final[solved]),
            "median_iterations": harness.median(sols["stats/iterations"][solved]),
        }


def table(runs: list[dict[str, Any]], args: argparse.Namespace) -> str:
    """Per status counts of the last run, and the medians of rate and times over runs."""
    last = runs[-1]
    produced = last["produced"]
    lines = [f"suite {args.suite} split {args.split}: {args.count} problems, {args.workers} workers "
             f"({args.backend}), "
             f"{len(runs)} run(s)", f"{'status':<12} {'count':>6} {'share':>8}", "-" * 28]
    for status in STATUSES:
        k = last["statuses"].get(status, 0)
        lines.append(f"{status:<12} {k:6d} {100.0 * k / produced:7.1f}%")
    lines.append(f"{'verify ok':<12} {last['verified']:6d} {100.0 * last['verified'] / produced:7.1f}%")
    rate = harness.median(r["rate_per_min"] for r in runs)
    lines += ["-" * 28,
              f"solves/min (median)     {rate:8.2f}",
              f"wall s (median)         {harness.median(r['wall_s'] for r in runs):8.1f}",
              f"mean solve s in worker  {harness.median(r['mean_solve_s'] for r in runs):8.2f}",
              f"median t_N of solved s  {last['median_t_final_s']:8.3f}",
              f"median iterations       {last['median_iterations']:8.1f}"]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="forest-3uav")
    parser.add_argument("--split", default="train", choices=["train", "val", "test"])
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backend", choices=["process", "ray"], default="process")
    parser.add_argument("--nodes", type=int, default=None)
    parser.add_argument("--collision", choices=["dual", "distance"], default=None)
    parser.add_argument("--integrator", choices=["rk4", "euler"], default=None)
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--json", type=Path, default=Path("out/bench/datasets.json"))
    args = parser.parse_args()
    options = {k: getattr(args, k) for k in ("nodes", "collision", "integrator") if getattr(args, k) is not None}
    runs = [one_run(args, options) for _ in range(args.repeats)]
    print(table(runs, args))
    harness.write_json(args.json, runs, benchmark="datasets", argv=sys.argv,
                       args=vars(args) | {"json": str(args.json)}, options=options)
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
