"""How far the expert's solutions depart from the cold guess, and how much of that a model
predicts: the figures behind the library warm start.

Per node: RMS over the solved scenarios of the payload's departure from the straight-line
cold guess (x: sideways, y: along, z). On the model's own validation scenarios: RMS payload
error (m, over nodes and axes) of (a) the cold guess, (b) the training mean of the departures,
(c) the trajectory network, (d) the library candidate it selects (leaving the scenario's own solution out).

    .venv/bin/python benchmarks/warmstart_data.py --data out/datasets/forest-3uav-train \
        --model warmstart-forest-3uav
"""

from __future__ import annotations

import argparse
import sys

import harness

harness.single_threaded()


def main(argv: list[str]) -> int:
    import numpy as np
    import torch

    from slung import policies
    from slung.data import load_solutions
    from slung.learn.warmstart import library
    from slung.learn.warmstart.targets import build_targets, planner_setup

    p = argparse.ArgumentParser(prog="benchmarks/warmstart_data.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default="out/datasets/forest-3uav-train")
    p.add_argument("--model", default="warmstart-forest-3uav")
    args = p.parse_args(argv)

    torch.set_num_threads(1)
    sols = load_solutions(args.data)
    targets, layout = build_targets(sols, planner_setup(sols))
    model = policies.load(args.model)
    R, N, nx = len(targets.global_x), layout.nodes, layout.nx
    dev = targets.fixed_y[:, layout.ix: layout.iu].reshape(R, N + 1, nx)[:, :, :3]  # solution - cold
    rms_node = np.sqrt(np.mean(dev**2, axis=0))  # (N+1, 3)
    print(f"{R} solved scenarios; payload departure from the cold guess, RMS per node (m):")
    for name, k in (("x (sideways)", 0), ("y (along)", 1), ("z", 2)):
        print(f"  {name:13s} " + " ".join(f"{v:.2f}" for v in rms_node[:, k]))

    ids = {int(s): r for r, s in enumerate(targets.scenario_ids)}
    val = np.array([ids[s] for s in model.card.get("val_rows", []) if s in ids])
    train = np.setdiff1d(np.arange(R), val)
    if not len(val):
        print("the model's validation scenarios are not in this dataset")
        return 0
    f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    with torch.no_grad():
        y = model.trajectory.out.inverse(model.trajectory(f32(targets.global_x[val]), f32(targets.obstacle_x[val])))
    net = y.double().numpy()[:, layout.ix: layout.iu].reshape(len(val), N + 1, nx)[:, :, :3]
    lib = []
    for r in val:
        sc = sols.scenario(int(np.flatnonzero(sols.global_index == targets.scenario_ids[r])[0]))
        own = np.flatnonzero(model.bank["scenario_ids"].numpy() == targets.scenario_ids[r])
        row, _ = library.select(model, sc, exclude=int(own[0]) if len(own) else None)  # not itself
        lib.append(library.candidates(model, sc)[1][row, :, :3] - _cold_payload(sc, layout))
    rms = lambda e: float(np.sqrt(np.mean(e**2)))  # noqa: E731
    truth = dev[val]
    print(f"on the model's {len(val)} validation scenarios, RMS payload error over nodes and axes (m):")
    print(f"  cold guess {rms(truth):.3f} | training mean {rms(truth - dev[train].mean(axis=0)):.3f} | "
          f"trajectory network {rms(truth - net):.3f} | library selection {rms(truth - np.array(lib)):.3f}")
    return 0


def _cold_payload(scenario, layout):
    from slung.planner.guess import straight_line_guess

    return straight_line_guess(scenario, layout.nodes)["states"][:, :3]


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
