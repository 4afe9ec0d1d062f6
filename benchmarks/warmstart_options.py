"""IPOPT options for learned primal-dual warm starts: a sweep on held-out scenarios.

For every option set, the model's primal-dual guess of each scenario is solved once (the
IPOPT instances are built before timing) and the iterations, wall time and status recorded;
the cold solve of the same scenarios is the reference. Use the ``val`` split to choose, and
keep the ``test`` split for ``slung evaluate warmstart``.

    .venv/bin/python benchmarks/warmstart_options.py --model warmstart-forest-3uav \
        --suite forest-3uav --split val --count 20 --mu-init 1e-4,1e-3,1e-2,1e-1 \
        [--start 0] [--method library-primal-dual] [--monotone] [--slack-push 1e-3,1e-2,1e-1] \
        [--ipopt warm_start_bound_push=1e-3,1e-2] [--verify]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()


PUSH_OPTIONS = ("warm_start_bound_push", "warm_start_bound_frac", "warm_start_mult_bound_push",
                "warm_start_slack_bound_push", "warm_start_slack_bound_frac")


def main(argv: list[str]) -> int:
    import numpy as np
    import torch
    from tqdm.auto import tqdm

    import slung
    from slung import policies
    from slung.families import Suite
    from slung.infra.console import key_value  # the CLI's KEY=VALUE parser (JSON values)
    from slung.learn.warmstart import evaluate as ev
    from slung.learn.warmstart.library import library_guess

    p = argparse.ArgumentParser(prog="benchmarks/warmstart_options.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="warmstart-forest-3uav")
    p.add_argument("--suite", default="forest-3uav")
    p.add_argument("--split", default="val", choices=["train", "val", "test"])
    p.add_argument("--count", type=int, default=20)
    p.add_argument("--start", type=int, default=0, help="first scenario index of the split")
    p.add_argument("--mu-init", default="1e-4,1e-3,1e-2,1e-1", help="comma-separated mu_init values")
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--method", default="learned-primal-dual", choices=["learned-primal-dual", "library-primal-dual"])
    p.add_argument("--push", default="", help="comma-separated values for all warm_start_*_push/frac options")
    p.add_argument("--slack-push", default="",
                   help="comma-separated values for warm_start_slack_bound_push alone (each at every mu_init)")
    p.add_argument("--ipopt", action="append", default=[], metavar="KEY=V1,V2",
                   help="also each value of one IPOPT option, on top of the first mu_init and slack push "
                        "(repeatable)")
    p.add_argument("--monotone", action="store_true", help="also each mu_init with mu_strategy monotone")
    p.add_argument("--consistent-accelerations", action="store_true",
                   help="also try the model's accelerations at the predicted states instead of the "
                        "network's (at the middle mu_init)")
    p.add_argument("--verify", action="store_true", help="also run slung.verify on every plan (slower)")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)

    torch.set_num_threads(1)
    model = policies.load(args.model)
    suite = Suite.load(args.suite)
    mus = [float(m) for m in args.mu_init.split(",")]
    sets: dict[str, tuple[str, dict, bool]] = {"cold": ("cold", {}, False)}
    pushes = [float(v) for v in args.push.split(",")] if args.push else [None]
    slacks = [float(v) for v in args.slack_push.split(",")] if args.slack_push else []
    for m in mus:
        for push in pushes:
            opts = {"mu_init": m} if push is None else {"mu_init": m, **{k: push for k in PUSH_OPTIONS}}
            sets[f"mu_init={m:g}" + ("" if push is None else f", pushes {push:g}")] = (args.method, opts, False)
        for slack in slacks:
            sets[f"mu_init={m:g}, slack push {slack:g}"] = (
                args.method, {"mu_init": m, "warm_start_slack_bound_push": slack}, False)
        if args.monotone:
            sets[f"mu_init={m:g}, monotone"] = (args.method, {"mu_init": m, "mu_strategy": "monotone"}, False)
    base = {"mu_init": mus[0]}
    if slacks:
        base["warm_start_slack_bound_push"] = slacks[0]
    for spec in args.ipopt:
        key, _, values = spec.partition("=")
        for v in values.split(","):
            _, value = key_value(f"{key}={v}")
            sets[", ".join(f"{k}={x:g}" if isinstance(x, float) else f"{k}={x}"
                           for k, x in {**base, key: value}.items())] = (args.method, {**base, key: value}, False)
    if args.consistent_accelerations and args.method == "learned-primal-dual":
        m = mus[len(mus) // 2]
        sets[f"mu_init={m:g}, model-consistent accelerations"] = (args.method, {"mu_init": m}, True)
    scenarios = [suite.scenario(args.split, i) for i in range(args.start, args.start + args.count)]
    ev.prewarm(model, scenarios[0], ["cold", args.method], args.time_limit)
    kw = model.planner_kwargs()
    rows: dict[str, list[tuple[str, int, float, float, bool | None]]] = {k: [] for k in sets}
    for sc in tqdm(scenarios, desc="scenarios"):
        for name, (method, ipopt, consistent) in sets.items():
            t0 = time.perf_counter()
            if method == "cold":
                guess = None
            elif method == "library-primal-dual":
                guess = library_guess(model, sc)
            else:
                guess = model.guess(sc, consistent_accelerations=consistent)
            plan = slung.plan(sc, initial_guess=guess, time_limit=args.time_limit,
                              **{**kw, "options": {**kw["options"], "ipopt": ipopt}})
            wall = time.perf_counter() - t0
            verified = bool(slung.verify(plan).ok) if args.verify else None
            rows[name].append((plan.status.value, int(plan.stats.get("iterations", -1)), wall,
                               float(plan.t_final), verified))
    cold_t = np.array([r[3] for r in rows["cold"]])
    print(f"| options ({args.split}, {args.count} scenarios) | success | iterations med / p90 | wall s med | "
          f"abs t_N diff to cold med | signed t_N diff med | verify ok |\n|---|---|---|---|---|---|---|")
    summary = {}
    for name, rs in rows.items():
        ok = np.array([r[0] == "solved" for r in rs])
        it = np.array([r[1] for r in rs])
        wall = np.array([r[2] for r in rs])
        signed = (np.array([r[3] for r in rs]) - cold_t) / cold_t
        dt = np.abs(signed)
        verified = [r[4] for r in rs if r[4] is not None]
        summary[name] = {"success_rate": float(ok.mean()), "iterations_median": float(np.median(it)),
                         "iterations_p90": float(np.percentile(it, 90)), "wall_median_s": float(np.median(wall)),
                         "t_final_abs_rel_diff_median": float(np.median(dt[ok])) if ok.any() else float("nan"),
                         "t_final_rel_diff_median": float(np.median(signed[ok])) if ok.any() else float("nan"),
                         "verify_ok": f"{sum(verified)}/{len(verified)}" if verified else "-"}
        s = summary[name]
        print(f"| {name} | {s['success_rate']:.0%} | {s['iterations_median']:.0f} / {s['iterations_p90']:.0f} | "
              f"{s['wall_median_s']:.2f} | {s['t_final_abs_rel_diff_median']:.2%} | "
              f"{s['t_final_rel_diff_median']:+.3%} | {s['verify_ok']} |")
    if args.json:
        from slung.scenario import atomic_write_text

        atomic_write_text(args.json, json.dumps({"args": vars(args) | {"json": str(args.json)},
                                                 "summary": summary, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
