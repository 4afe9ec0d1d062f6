"""Train a student of another network on a finished DAgger run's labels: the labels of its
iterations 0..K, the run's training settings, only ``--net`` (and ``--activation``) changed.

A DAgger student of this project's tracking task fits its labels about as well as a linear fit
(``docs/design-notes/dagger-students.md``), so a smaller network can act as the run's own
student did at a fraction of its inference cost. This script asks that of the labels already
collected: no roll-out, no expert call; the student it writes is flown and compared like any
other (``slung evaluate tracking --policy FILE``).

    .venv/bin/python benchmarks/dagger_retrain.py out/runs/dagger-ma40-forest-3uav --iteration 1 \\
        --net 64,64 --out out/students/track-dagger-ma40-forest-3uav-64.pt
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="the DAgger run folder (config.json, iter-KK/)")
    parser.add_argument("--iteration", type=int, required=True, help="K: the labels of iterations 0..K")
    parser.add_argument("--net", required=True, help="hidden layer sizes, e.g. 64,64")
    parser.add_argument("--activation", default=None, help="tanh | relu | elu (default: the run's)")
    parser.add_argument("--out", type=Path, required=True, help="the student's policy file")
    args = parser.parse_args()

    from slung.learn.tracking.dagger import (
        CONFIG,
        DaggerConfig,
        iteration_dir,
        read_iteration,
        train_student,
    )

    config = DaggerConfig(**json.loads((args.run / CONFIG).read_text()))
    net = {**config.net, "net_arch": [int(h) for h in args.net.split(",")]}
    if args.activation:
        net["activation"] = args.activation
    config = dataclasses.replace(config, net=net)
    records = [rec for k in range(args.iteration + 1) for rec in read_iteration(iteration_dir(args.run, k))]
    began = time.perf_counter()
    tp, report = train_student(config, records, args.iteration)
    tp.card.update({"dagger_iteration": args.iteration, "retrained_from": str(args.run),
                    "retrain_command": "python benchmarks/dagger_retrain.py " + " ".join(sys.argv[1:])})
    path = tp.save(args.out)
    print(f"wrote {path}: net {net['net_arch']}, {len(records)} roll-outs, val MSE {report.val_mse:.4g} "
          f"(linear fit {report.linear_val_mse:.4g}), {report.epochs} epochs, {time.perf_counter() - began:.0f} s")


if __name__ == "__main__":
    main()
