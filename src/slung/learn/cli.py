"""``slung train warmstart`` and ``slung evaluate warmstart``: argparse wiring and reporting.

    slung train warmstart --data DIR --out policies/warmstart-forest-3uav.pt
    slung evaluate warmstart --model warmstart-forest-3uav --suite forest-3uav --split test \
        --count 200 --json results/warmstart.json --plots results/
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from slung.errors import SlungError
from slung.infra.provenance import machine


def add_learn_commands(subparsers: Any) -> None:
    """Register ``train`` and ``evaluate`` (each with a ``warmstart`` subcommand)."""
    train = subparsers.add_parser("train", help="train learned components (warm starts, BC and PPO tracking policies)")
    tsub = train.add_subparsers(dest="train_command", required=True)
    ws = tsub.add_parser("warmstart", help="train a warm-start model on a solutions dataset",
                         description="Fit the trajectory and dual networks on `slung dataset solve` output; "
                                     "writes the model (.pt) and its model card (.md) beside it.")
    ws.add_argument("--data", required=True, type=Path, action="append",
                    help="solutions folder (repeatable: several folders are joined)")
    ws.add_argument("--out", required=True, type=Path, help="model file, e.g. policies/warmstart-forest-3uav.pt")
    ws.add_argument("--seed", type=int, default=0)
    ws.add_argument("--val-fraction", type=float, default=0.1)
    ws.add_argument("--max-epochs", type=int, default=400, help="trajectory net epoch limit (early stopping)")
    ws.add_argument("--patience", type=int, default=40, help="epochs without validation gain before stopping")
    ws.add_argument("--augment", action="store_true",
                    help="also train the trajectory net on every solution's mirror image and UAV "
                         "relabellings (slung.learn.warmstart.symmetry): 2n x the rows; lowers the validation "
                         "error but did not lower IPOPT iterations (README)")
    ws.add_argument("--no-progress", action="store_true")
    ws.set_defaults(handler=_train)
    from slung.learn.tracking.train_cli import add_train_commands

    add_train_commands(tsub)  # train bc, train ppo (tracking policies)

    ev = subparsers.add_parser("evaluate", help="evaluate learned components against the planner")
    esub = ev.add_subparsers(dest="evaluate_command", required=True)
    we = esub.add_parser("warmstart", help="warm starts versus IPOPT cold solves on a suite split",
                         description="Solve every scenario with every method; print the table, write JSON and CDF plots.")
    we.add_argument("--model", help="policy name (warmstart-forest-3uav) or .pt path")
    we.add_argument("--suite", help="suite name or TOML path")
    we.add_argument("--report", type=Path, default=None,
                    help="no solving: print the table and draw the plots of an earlier (maybe partial) JSON")
    we.add_argument("--split", default="test", choices=["train", "val", "test"])
    we.add_argument("--count", type=int, default=200)
    we.add_argument("--start", type=int, default=0)
    we.add_argument("--methods", default=",".join(_methods()), help="comma-separated subset")
    we.add_argument("--time-limit", type=float, default=60.0, help="IPOPT wall-time limit per solve (s)")
    we.add_argument("--json", type=Path, default=None, help="write rows + summary here")
    we.add_argument("--plots", type=Path, default=None, help="folder for the CDF plot (warmstart_cdf.png)")
    we.add_argument("--workers", type=int, default=1,
                    help="processes, one scenario at a time each (all methods of a scenario in one process)")
    we.add_argument("--no-verify", action="store_true", help="skip slung.verify on each plan")
    we.add_argument("--resume", action="store_true",
                    help="keep the scenarios an interrupted run already wrote to --json; solve only the rest")
    we.add_argument("--card", action="store_true",
                    help="write the table and bars into the model's card (policies/NAME.md)")
    we.add_argument("--no-progress", action="store_true")
    we.set_defaults(handler=_evaluate)
    from slung.learn.tracking.evaluate_cli import add_evaluate_commands

    add_evaluate_commands(esub)  # evaluate tracking


def _methods() -> tuple[str, ...]:
    from slung.learn.warmstart.evaluate import METHODS

    return METHODS


def _train(args: argparse.Namespace) -> int:
    import torch

    from slung.data import load_solutions
    from slung.learn.warmstart.card import write_card
    from slung.learn.warmstart.model import train_warmstart
    from slung.learn.warmstart.targets import build_targets, planner_setup
    from slung.learn.warmstart.training import FitConfig

    torch.set_num_threads(1)
    try:
        sols = [load_solutions(d) for d in args.data]
        targets, layout, setup = _join(sols, build_targets, planner_setup, not args.no_progress, args.augment)
        t0 = time.perf_counter()
        model, report = train_warmstart(targets, layout, setup, seed=args.seed, val_fraction=args.val_fraction,
                                        trajectory_fit=FitConfig(max_epochs=args.max_epochs, patience=args.patience),
                                        progress=not args.no_progress)
        model.card.update({"data": [str(d) for d in args.data], "train_seconds": time.perf_counter() - t0,
                           "command": "slung " + " ".join(sys.argv[1:]) if sys.argv else ""})
        path = model.save(args.out)
        card = write_card(model, path)
    except SlungError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"trained on {report.n_train} scenarios ({report.n_val} validation, {report.n_triples} dual triples)")
    print(f"trajectory net: {report.trajectory.epochs} epochs, best val MSE {report.trajectory.val_loss:.4f} "
          f"(epoch {report.trajectory.best_epoch})")
    print(f"triple net:     {report.triple.epochs} epochs, best val MSE {report.triple.val_loss:.4f} "
          f"(epoch {report.triple.best_epoch})")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) and {card}")
    return 0


def _join(sols, build_targets, planner_setup, progress: bool, augment: bool = False):
    """Targets of several solutions folders stacked (they must share one planner setup)."""
    import numpy as np

    from slung.learn.warmstart.targets import Targets

    setup = planner_setup(sols[0])
    parts = []
    for s in sols:
        if planner_setup(s) != setup:
            raise SlungError(f"{s.directory}: planned with other options than {sols[0].directory}")
        parts.append(build_targets(s, setup, progress, augment))
    layout = parts[0][1]
    if any(lay != layout for _, lay in parts):
        raise SlungError("the solutions folders have different problem layouts")
    ts = [t for t, _ in parts]
    offsets = np.cumsum([0] + [len(t.global_x) for t in ts[:-1]])
    gx, ox, fy, tx, ty = (np.concatenate([getattr(t, f) for t in ts]) for f in
                          ("global_x", "obstacle_x", "fixed_y", "triple_x", "triple_y"))
    joined = Targets(gx, ox, fy, tx, ty,
                     np.concatenate([t.triple_row + o for t, o in zip(ts, offsets, strict=True)]),
                     np.concatenate([t.scenario_ids for t in ts]),
                     None if ts[0].image is None else np.concatenate([t.image for t in ts]),
                     None if ts[0].source is None else np.concatenate(
                         [t.source + o for t, o in zip(ts, offsets, strict=True)]))
    return joined, layout, setup


def _evaluate(args: argparse.Namespace) -> int:
    import torch

    from slung.families import Suite
    from slung.learn.policy_files import load
    from slung.learn.warmstart import evaluate as ev

    torch.set_num_threads(1)
    if args.report is not None:
        rows, meta = ev.read_rows(args.report)
        code = _report(args, rows, meta, f"{args.report} ({'partial' if meta.get('partial') else 'complete'})")
        if args.card:
            if not args.model:
                print("error: --card needs --model", file=sys.stderr)
                return 2
            print(f"wrote {_metrics_to_card(args, rows, meta)}")
        return code
    if not args.model or not args.suite:
        print("error: --model and --suite are needed (or --report JSON)", file=sys.stderr)
        return 2
    try:
        model = load(args.model)
        suite = Suite.load(args.suite)
        methods = [m.strip() for m in args.methods.split(",") if m.strip()]
        count = min(args.count, len(suite.indices(args.split)) - args.start)
        indices: list[int] = list(range(args.start, args.start + count))
        t0 = time.perf_counter()
        meta = {"machine": machine(), "command": f"slung {' '.join(sys.argv[1:])}",
                "model": str(args.model), "suite": args.suite, "split": args.split, "start": args.start,
                "count": count, "methods": methods, "time_limit_s": args.time_limit, "workers": args.workers,
                "planner": model.planner_kwargs()}

        kept = _resumed_rows(args, meta, indices)
        indices = [i for i in indices if i not in {r.scenario for r in kept}]

        def checkpoint(rows_so_far) -> None:
            # a partial result survives an interrupted run: the JSON always holds what is done
            if args.json:
                both = sorted(kept + rows_so_far, key=lambda r: r.scenario)
                ev.write_json(args.json, both, ev.summarise(both), {**meta, "partial": True})

        if args.workers > 1:
            from slung.learn.policy_files import resolve

            rows = ev.evaluate_parallel(resolve(args.model), args.suite, args.split, indices, methods,
                                        workers=args.workers, time_limit=args.time_limit,
                                        verify=not args.no_verify, progress=not args.no_progress,
                                        on_scenario=checkpoint)
        else:
            scenarios = [(i, suite.scenario(args.split, i)) for i in indices]
            rows = ev.evaluate(model, scenarios, methods, time_limit=args.time_limit,
                               progress=not args.no_progress, verify=not args.no_verify, on_scenario=checkpoint)
    except SlungError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    meta["seconds"] = time.perf_counter() - t0
    rows = sorted(kept + rows, key=lambda r: r.scenario)  # stable: method order kept within a scenario
    solved_now = f"{len(indices)} solved now, the rest kept (--resume), " if kept else ""
    code = _report(args, rows, meta, f"{args.suite} / {args.split} scenarios {args.start}..{args.start + count - 1}: "
                                     f"{count} scenarios x {len(methods)} methods ({solved_now}"
                                     f"{meta['seconds']:.0f} s)")
    if args.card:
        print(f"wrote {_metrics_to_card(args, rows, meta)}")
    return code


def _resumed_rows(args: argparse.Namespace, meta: dict[str, Any], indices) -> list:
    """With ``--resume``: the finished scenarios of the earlier ``--json``, announced; else []."""
    from slung.learn.warmstart import evaluate as ev

    if not args.resume:
        return []
    if not args.json or not args.json.exists():
        print(f"--resume: no earlier {args.json}, solving everything", file=sys.stderr)
        return []
    kept = ev.resumable_rows(args.json, meta, indices)
    meta["resumed_scenarios"] = len({r.scenario for r in kept})
    print(f"--resume: keeping {meta['resumed_scenarios']} finished scenarios of {args.json}", file=sys.stderr)
    return kept


def _metrics_to_card(args: argparse.Namespace, rows, meta: dict[str, Any]) -> Path:
    """Put this evaluation's table and bars into the model's card (model file rewritten atomically)."""
    from slung.learn.policy_files import resolve
    from slung.learn.warmstart import evaluate as ev
    from slung.learn.warmstart.card import write_card
    from slung.learn.warmstart.model import WarmStartModel

    path = Path(resolve(args.model))
    model = WarmStartModel.load(path)
    summary = ev.summarise(rows)
    bars = [f"- bar {m} {name}: {'PASS' if b['ok'] else 'FAIL'} (`{json.dumps(b, default=float)}`)"
            for m, method_bars in ev.all_bars(summary).items() for name, b in method_bars.items()]
    done = len({r.scenario for r in rows})
    partial = f", partial: {done} of {meta.get('count', '?')} scenarios done" if meta.get("partial") else ""
    seconds = f", {meta['seconds']:.0f} s" if "seconds" in meta else ""
    if meta.get("resumed_scenarios"):
        seconds += f" for the scenarios after the {meta['resumed_scenarios']} kept from an interrupted run (--resume)"
    command = meta.get("command", "?")  # the solving run's command line, also when read back
    model.card["metrics_markdown"] = "\n".join([
        f"Measured with `{command}` ({meta.get('split', '?')} scenarios of {meta.get('suite', '?')}{partial}, "
        f"{meta.get('workers', '?')} worker processes on the 2-core machine{seconds}; wall = inference + "
        "`slung.plan` wall time, NLP build excluded):", "", ev.table(summary), "", *bars])
    model.save(path)
    return write_card(model, path)


def _report(args: argparse.Namespace, rows, meta: dict[str, Any], title: str) -> int:
    """Print the table and the bars; write JSON (when solving) and the CDF plot."""
    from slung.learn.warmstart import evaluate as ev

    summary = ev.summarise(rows)
    print(title)
    print(ev.table(summary))
    for method, method_bars in ev.all_bars(summary).items():
        for name, bar in method_bars.items():
            print(f"  bar {method} {name}: {'PASS' if bar['ok'] else 'FAIL'} ({json.dumps(bar, default=float)})")
    if args.json and args.report is None:
        print(f"wrote {ev.write_json(args.json, rows, summary, meta)}")
    if args.plots:
        print(f"wrote {ev.plot_cdfs(Path(args.plots) / 'warmstart_cdf.png', rows)}")
    return 0
