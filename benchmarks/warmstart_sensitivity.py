"""Which half of a primal-dual warm start matters: IPOPT iterations from mixed points.

For each held-out scenario the cold solution is the truth; IPOPT (with the warm-start options
of the learned primal-dual method) then starts from

* ``oracle``: the true primal and multipliers;
* ``true primal + model multipliers``: the true trajectory with the model's multipliers;
* ``model primal + true multipliers``: the model's trajectory with the true multipliers;
* ``model (learned-primal-dual)``: the model's point;
* ``library-primal-dual``: the library warm start (:mod:`slung.learn.warmstart.library`);
* ``a of the way to the model``: every primal and dual entry moved the fraction ``a`` (``--blend``)
  from the truth to the model's prediction, the oracle's obstacle set kept: how close a prediction
  must come before IPOPT converges in few iterations;

and the iterations are printed beside the cold solve's (median over the scenarios).

    .venv/bin/python benchmarks/warmstart_sensitivity.py --model warmstart-forest-3uav --split val --count 8
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import harness

harness.single_threaded()


def main(argv: list[str]) -> int:
    import numpy as np
    import torch
    from tqdm.auto import tqdm

    import slung
    from slung import policies
    from slung.families import Suite
    from slung.learn.warmstart.evaluate import METHOD_IPOPT
    from slung.learn.warmstart.library import library_guess
    from slung.learn.warmstart.targets import primal_guess
    from slung.planner.solve import check_options, choose_obstacles

    p = argparse.ArgumentParser(prog="benchmarks/warmstart_sensitivity.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="warmstart-forest-3uav")
    p.add_argument("--suite", default="forest-3uav")
    p.add_argument("--split", default="val", choices=["train", "val", "test"])
    p.add_argument("--count", type=int, default=8)
    p.add_argument("--blend", type=float, nargs="*", default=[0.1, 0.25, 0.5],
                   help="fractions of the way from the truth to the model's point")
    args = p.parse_args(argv)

    torch.set_num_threads(1)
    model, suite = policies.load(args.model), Suite.load(args.suite)
    lay, kw = model.layout, model.planner_kwargs()
    opts = check_options(model.setup.options)

    def solve(sc, guess, ipopt):
        return slung.plan(sc, initial_guess=guess, **{**kw, "options": {**kw["options"], "ipopt": ipopt}})

    def from_canonical(sc, canon, kept=None):
        primal = primal_guess(sc, lay, canon.x_fixed)
        kept = choose_obstacles(sc, primal, opts, "dual") if kept is None else kept
        return {**primal, **lay.assemble(canon, kept)}

    def blend(true, pred, a):
        fields = ("x_fixed", "lam_x_fixed", "lam_g_fixed", "x_tri", "lam_x_tri", "lam_g_tri")
        return dataclasses.replace(true, **{f: getattr(true, f) + a * (getattr(pred, f) - getattr(true, f))
                                            for f in fields})

    warm = METHOD_IPOPT["learned-primal-dual"]
    its: dict[str, list[int]] = {}
    for i in tqdm(range(args.count), desc="scenarios"):
        sc = suite.scenario(args.split, i)
        cold = solve(sc, None, {})
        if not cold.success:
            continue
        m = cold.multipliers
        true = lay.split(m["x"], m["lam_g"], m["lam_x"], m["kept_obstacles"])
        kept_true = np.flatnonzero(true.kept)
        pred = model.predict_canonical(sc)
        points = {
            "oracle": from_canonical(sc, true, kept_true),
            "true primal + model multipliers": from_canonical(
                sc, dataclasses.replace(pred, x_fixed=true.x_fixed, x_tri=true.x_tri), kept_true),
            "model primal + true multipliers": from_canonical(
                sc, dataclasses.replace(true, x_fixed=pred.x_fixed, x_tri=pred.x_tri)),
            "model (learned-primal-dual)": from_canonical(sc, pred),
            "library-primal-dual": library_guess(model, sc),
            **{f"{a:g} of the way to the model": from_canonical(sc, blend(true, pred, a), kept_true)
               for a in args.blend},
        }
        its.setdefault("cold", []).append(int(cold.stats["iterations"]))
        for name, guess in points.items():
            its.setdefault(name, []).append(int(solve(sc, guess, warm).stats["iterations"]))
    print(f"| start ({args.split}, {len(its.get('cold', []))} scenarios) | IPOPT iterations median | per scenario |")
    print("|---|---|---|")
    for name, v in its.items():
        print(f"| {name} | {np.median(v):.0f} | {' '.join(map(str, v))} |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
