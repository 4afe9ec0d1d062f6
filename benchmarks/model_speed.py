"""Throughput of the batched model: ``Model(system).qdd`` on 10^5 states.

Prints a table (median of several runs, in one process) and writes JSON.

    .venv/bin/python benchmarks/model_speed.py [--batch 100000] [--repeats 7] [--out out/bench/model_speed.json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

from slung import Model, System  # noqa: E402


def time_qdd(n: int, batch: int, repeats: int) -> dict:
    system = System.uniform(n, 1.22, 0.41, 1.5)
    model = Model(system)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(batch, system.nq))
    q[:, 4::2] = rng.uniform(0.5, 1.3, (batch, n))
    qd, u = rng.normal(size=(batch, system.nq)), rng.normal(size=(batch, system.nu))
    model.qdd(q[:10], qd[:10], u[:10])  # builds the numpy translation once
    s = harness.stats(harness.timed(lambda: model.qdd(q, qd, u), repeats, warmup=0), suffix="_s")
    return {"n": n, "batch": batch, **s, "states_per_s": batch / s["median_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--out", type=Path, default=Path("out/bench/model_speed.json"))
    args = parser.parse_args()
    rows = [time_qdd(n, args.batch, args.repeats) for n in (2, 3, 4, 6)]
    print(f"Model.qdd on a batch of {args.batch} states (median of {args.repeats})")
    print("| n | median s | min s | max s | states/s |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['median_s']:.3f} | {r['min_s']:.3f} | {r['max_s']:.3f} | {r['states_per_s']:.3g} |")
    harness.write_json(args.out, rows, benchmark="model_speed", argv=sys.argv)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
