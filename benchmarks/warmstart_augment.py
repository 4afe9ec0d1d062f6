"""Does training on symmetric images help a warm start? Two models side by side.

Both models are trained on the same solutions folder with the same seed (so the same
validation scenarios): one on the solutions only, one also on their mirror images and UAV
relabellings (``slung train warmstart --augment``, :mod:`slung.learn.warmstart.symmetry`). Printed: the
trajectory net's validation MSE (normalised) and RMS payload error (m) on the validation
scenarios, then the IPOPT iterations of the cold solve, of each model's primal-dual warm start
and of the library warm start on the first ``--count`` of them (median and ratio to cold).

    .venv/bin/python benchmarks/warmstart_augment.py --data out/datasets/forest-3uav-train --count 16
"""

from __future__ import annotations

import argparse
import sys

import harness

harness.single_threaded()


def main(argv: list[str]) -> int:
    import numpy as np
    import torch
    from tqdm.auto import tqdm

    from slung.data import load_solutions
    from slung.learn.warmstart.evaluate import solve_method
    from slung.learn.warmstart.model import train_warmstart
    from slung.learn.warmstart.targets import Targets, build_targets, planner_setup

    p = argparse.ArgumentParser(prog="benchmarks/warmstart_augment.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default="out/datasets/forest-3uav-train")
    p.add_argument("--count", type=int, default=16, help="validation scenarios to solve")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)

    torch.set_num_threads(1)
    sols = load_solutions(args.data)
    setup = planner_setup(sols)
    augmented, layout = build_targets(sols, setup, augment=True)
    o = augmented.originals
    plain = Targets(augmented.global_x[o], augmented.obstacle_x[o], augmented.fixed_y[o], augmented.triple_x,
                    augmented.triple_y, augmented.triple_row, augmented.scenario_ids[o])
    N, nx = layout.nodes, layout.nx
    models = {}
    for name, targets in (("solutions only", plain), ("with images", augmented)):
        model, report = train_warmstart(targets, layout, setup, seed=args.seed, progress=False)
        models[name] = model
        rows = {int(s): r for r, s in enumerate(plain.scenario_ids)}
        val = np.array([rows[s] for s in model.card["val_rows"]])
        with torch.no_grad():
            y = model.trajectory.out.inverse(model.trajectory(torch.as_tensor(plain.global_x[val], dtype=torch.float32),
                                                              torch.as_tensor(plain.obstacle_x[val], dtype=torch.float32)))
        pred = y.double().numpy()[:, layout.ix: layout.iu].reshape(len(val), N + 1, nx)[:, :, :3]
        truth = plain.fixed_y[val, layout.ix: layout.iu].reshape(len(val), N + 1, nx)[:, :, :3]
        print(f"{name}: {report.n_train} + {report.n_val} scenarios, {model.card['trajectory_rows']} trajectory rows, "
              f"val MSE {report.trajectory.val_loss:.4f}, RMS payload error {np.sqrt(np.mean((pred - truth) ** 2)):.3f} m",
              flush=True)

    first = next(iter(models.values()))
    its: dict[str, list[int]] = {"cold": [], **{f"learned ({k})": [] for k in models}, "library": []}
    for sid in tqdm(first.card["val_rows"][: args.count], desc="val scenarios"):
        sc = sols.scenario(int(np.flatnonzero(sols.index == int(sid))[0]))  # the record's own scenario
        cold, _, _ = solve_method(first, sc, "cold", None, 60.0)
        its["cold"].append(cold.stats["iterations"])
        for k, m in models.items():
            plan, _, _ = solve_method(m, sc, "learned-primal-dual", None, 60.0)
            its[f"learned ({k})"].append(plan.stats["iterations"] if plan.success else -1)
        plan, _, _ = solve_method(first, sc, "library-primal-dual", None, 60.0)
        its["library"].append(plan.stats["iterations"] if plan.success else -1)
    cold = float(np.median(its["cold"]))
    print(f"IPOPT iterations on {len(its['cold'])} validation scenarios (median, ratio to cold; -1: failed):")
    for k, v in its.items():
        print(f"  {k:28s} {np.median(v):6.1f}  {cold / np.median(v):.2f}x  | {' '.join(map(str, v))}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
