"""``slung dataset solve`` and ``slung dataset demos``: argparse wiring only.

The main CLI registers these with ``add_dataset_commands(subparsers)``; ``python -m
slung.data`` runs them on their own.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from slung.choices import EXPERTS
from slung.data.generate import default_out
from slung.infra.console import key_value, run_handler
from slung.infra.untrusted import check_seconds


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("suite", help="suite name (forest-2uav, forest-3uav, forest-4uav) or TOML path")
    p.add_argument("--split", default="train", choices=["train", "val", "test"])
    p.add_argument("--count", type=int, default=None, help="number of scenarios (default: whole split)")
    p.add_argument("--start", type=int, default=0, help="first scenario index within the split")
    p.add_argument("--workers", type=int, default=2, help="parallel solves (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _planner_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--collision", choices=["dual", "distance"], default=None,
                   help="obstacle model of the planner (default: the planner's, 'dual')")
    p.add_argument("--integrator", choices=["euler", "rk4"], default=None)
    p.add_argument("--nodes", type=int, default=None, help="number of intervals N")
    p.add_argument("--option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="any other planner option (VALUE parsed as JSON); repeatable")
    p.add_argument("--time-limit", type=float, default=120.0,
                   help="per-problem solver time limit in s (default 120)")


def _options(args: argparse.Namespace) -> dict[str, Any]:
    options: dict[str, Any] = {}
    for key in ("collision", "integrator", "nodes"):
        if getattr(args, key) is not None:
            options[key] = getattr(args, key)
    options.update(dict(args.option))
    return options


def add_dataset_commands(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``dataset`` with its ``solve`` and ``demos`` subcommands on ``subparsers``."""
    dataset = subparsers.add_parser("dataset", help="expert datasets: planner solutions, Minari demos",
                                    description="Generate expert datasets from a scenario suite.")
    sub = dataset.add_subparsers(dest="dataset_command", required=True)

    solve = sub.add_parser("solve", help="solve a suite's split into an HDF5 solutions folder (resumable)",
                           description="Plan every scenario of a split, verify it, store it in HDF5 shards. "
                                       "Rerun the same command to resume after an interruption.")
    _common(solve)
    solve.add_argument("--out", type=Path, default=None,
                       help="dataset folder (default out/datasets/<suite>-<split>)")
    solve.add_argument("--backend", choices=["process", "ray"], default="process")
    solve.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    _planner_options(solve)
    solve.add_argument("--expert", default=None, help=argparse.SUPPRESS)  # dotted factory, for tests
    solve.add_argument("--guard", type=float, default=None,
                       help="kill a worker stuck this many s on one problem (default 2 x time limit + 60)")
    solve.add_argument("--shard-size", type=int, default=25, help="records per shard (default 25)")
    solve.add_argument("--json", type=Path, default=None, help="also write the summary as JSON here")
    solve.set_defaults(handler=_solve)

    demos = sub.add_parser("demos", help="fly expert plans in the environment into a Minari dataset",
                           description="Record the expert (plan + tracking controller) flying each "
                                       "scenario as a Minari dataset.")
    _common(demos)
    demos.add_argument("--task", choices=["track", "reach"], default="track")
    demos.add_argument("--backend", choices=["analytic", "mujoco"], default="mujoco",
                       help="simulation backend of the environment (default mujoco)")
    demos.add_argument("--action", choices=["force", "setpoint"], default="force",
                       help="action mode of the environment (default force)")
    demos.add_argument("--dataset-id", default=None,
                       help="Minari id (default slung/<suite>-<task>-<backend>-<split>-v0); "
                            "stored under $MINARI_DATASETS_PATH (default ~/.minari/datasets)")
    demos.add_argument("--solutions", type=Path, default=None,
                       help="take the plans from this solutions folder instead of solving")
    demos.add_argument("--expert", choices=list(EXPERTS), default="plan",
                       help="what is flown: the plan by the cascade PID ('plan', default) or the re-planner "
                            "('replan', force actions only); recorded in the dataset's metadata")
    demos.add_argument("--replan-option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                       help="--expert replan: a slung.ReplanOptions field (VALUE parsed as JSON), e.g. "
                            "delay=0.05 for runs that do not depend on the machine's speed; repeatable")
    _planner_options(demos)
    demos.add_argument("--solver-expert", default=None, help=argparse.SUPPRESS)  # dotted factory, for tests
    demos.add_argument("--overwrite", action="store_true", help="replace an existing Minari dataset")
    demos.set_defaults(handler=_demos)

    info = sub.add_parser("info", help="check a solutions folder and summarise it",
                          description="Verify every shard's checksum and print the job, the record "
                                      "counts by status and the runs that made the folder.")
    info.add_argument("folder", type=Path)
    info.set_defaults(handler=_info)
    return dataset


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """A scheduler's SIGTERM stops like Ctrl-C (finished records are flushed), then the old
    handler comes back. Only the main thread can set handlers; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _solve(args: argparse.Namespace) -> int:
    from slung.data.expert import DEFAULT_EXPERT
    from slung.data.generate import solve_dataset

    out = args.out if args.out is not None else default_out(args.suite, args.split)
    check_seconds("--time-limit", args.time_limit)
    check_seconds("--guard", args.guard)
    try:
        with _sigterm_as_interrupt():
            summary = solve_dataset(
                args.suite, out, split=args.split, count=args.count, start=args.start,
                workers=args.workers, backend=args.backend, address=args.address, options=_options(args),
                time_limit=args.time_limit, guard_s=args.guard, expert=args.expert or DEFAULT_EXPERT,
                shard_size=args.shard_size, progress=not args.no_progress)
    except KeyboardInterrupt:
        print("interrupted: finished records are stored; rerun the same command to resume",
              file=sys.stderr)
        return 130
    print(summary.format())
    print(f"dataset: {out}")
    if summary.produced == 0:
        print(f"nothing to solve: all {summary.requested} requested records are in {out}")
    if args.json:
        from slung.infra.atomic import atomic_write_text

        atomic_write_text(args.json, json.dumps(summary.to_dict(), indent=1) + "\n")
    if summary.produced > 0 and summary.solved == 0:
        print(f"every one of the {summary.produced} records solved now failed "
              f"({', '.join(f'{k} {v}' for k, v in sorted(summary.statuses.items()))}): check the options",
              file=sys.stderr)
        return 1
    return 0


def _demos(args: argparse.Namespace) -> int:
    from slung.data.demos import make_demos

    check_seconds("--time-limit", args.time_limit)
    summary = make_demos(
        args.suite, split=args.split, count=args.count, start=args.start, task=args.task,
        backend=args.backend, action=args.action, dataset_id=args.dataset_id, solutions=args.solutions,
        options=_options(args), time_limit=args.time_limit, workers=args.workers,
        overwrite=args.overwrite, progress=not args.no_progress, expert=args.expert,
        replan_options=dict(args.replan_option) if args.replan_option else None, solver_expert=args.solver_expert)
    print(summary.format())
    return 0


def _info(args: argparse.Namespace) -> int:
    from slung.data.loader import load_solutions

    sols = load_solutions(args.folder, only=["verify/ok", "plan/t_final"])  # checks every checksum
    manifest = sols.manifest
    job = manifest["job"]
    print(f"{args.folder}: {len(sols)} records of {job['suite']} / {job['split']} in "
          f"{len(manifest['shards'])} shards, checksums ok (slung {manifest['slung_version']})")
    print(f"  expert {job['expert']}, options {json.dumps(job['options'])}, time limit {job['time_limit_s']} s")
    for status, k in sorted(sols.status_counts().items()):
        print(f"  {status:<11} {k:6d}  {100.0 * k / len(sols):5.1f} %")
    verified = int(sols["verify/ok"].sum())
    print(f"  {'verify ok':<11} {verified:6d}  {100.0 * verified / len(sols):5.1f} %")
    for run in manifest["runs"]:
        summary = run.get("summary") if isinstance(run.get("summary"), dict) else {}
        code = f" [expert code {run['expert_code']}]" if run.get("expert_code") else ""
        rate = summary.get("rate_per_min")
        print(f"  run {run.get('started', '?')}{code}: {run.get('backend', '?')} x{run.get('workers', '?')}, produced "
              f"{summary.get('produced', run.get('produced', '?'))}"
              + (f", {rate:.2f} solves/min" if summary.get("produced") and isinstance(rate, (int, float)) else "")
              + ("" if "finished" in run else " (did not finish: interrupted or killed)"))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m slung.data``."""
    parser = argparse.ArgumentParser(prog="python -m slung.data")
    sub = parser.add_subparsers(dest="command", required=True)
    add_dataset_commands(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] != "dataset":
        argv = ["dataset", *argv]
    args = parser.parse_args(argv)
    return run_handler(args.handler, args)
