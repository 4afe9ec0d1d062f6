"""``slung evaluate tracking``: the expert and learned tracking policies on held-out scenarios.

    slung evaluate tracking --policy track-bc-forest-3uav --policy track-ppo-forest-3uav \
        --suite forest-3uav --split test --count 20 --seeds 2 --disturbances default \
        --json benchmarks/results/tracking.json --plots benchmarks/results

Scenarios and plans come from a solutions folder of the split (``--solutions``, default
``out/datasets/<suite>-<split>``, made by ``slung dataset solve SUITE --split test``); without
one the planner plans the first ``--count`` scenarios and leaves out those it cannot solve.

A suite whose first plans are made in a world other than the one flown (``Suite.surprising``:
the ambush suites, ``family.believed_speed`` < 1) is planned in :meth:`Suite.believed` and
flown in :meth:`Suite.scenario`; its re-planner then estimates the obstacles' motion from their
measured poses (``obstacles="constant-velocity"``, unless ``--replan-option obstacles=...``
says otherwise), for it is not told their true velocities.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from slung.errors import SlungError, ValidationError
from slung.infra.console import key_value  # the --option KEY=VALUE parser (JSON values)
from slung.infra.provenance import machine


def add_evaluate_commands(subparsers: Any) -> None:
    """Register ``slung evaluate tracking``."""
    p = subparsers.add_parser("tracking", help="tracking policies versus the expert on held-out scenarios",
                              description="Fly the expert and every --policy on the same scenarios, seeds and "
                                          "disturbances; print the table, write JSON and box plots.")
    p.add_argument("--policy", action="append", default=[], help="policy name or .pt path (repeatable)")
    p.add_argument("--suite", default="forest-3uav",
                   help="suite name or TOML path; or a shipped scenario's name (e.g. paper-sim1): that one "
                        "scenario, whatever --split, and --count 1")
    p.add_argument("--split", default="test", choices=["train", "val", "test"])
    p.add_argument("--solutions", type=Path, default=None, help="solutions folder of the split (scenarios + plans)")
    p.add_argument("--count", type=int, default=20, help="scenarios")
    p.add_argument("--seeds", type=int, default=2, help="disturbance/start-noise seeds per scenario")
    p.add_argument("--backend", choices=["analytic", "mujoco"], default="mujoco")
    p.add_argument("--disturbances", choices=["default", "push", "none"], default="default",
                   help="default: slung.envs.DISTURBANCES (wind, mass and cable mismatch, sensor noise); push: "
                        "slung.envs.PUSH (those and a 1 N s push on one UAV at a seeded time in 2-5 s)")
    p.add_argument("--hold", type=float, default=None, help="hover time after the plan's t_N (s)")
    p.add_argument("--option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="env option over the disturbance preset, for every controller (repeatable; "
                        "e.g. --option sensor_noise_pos=0 for an ablation)")
    p.add_argument("--no-expert", action="store_true", help="leave the expert out")
    p.add_argument("--tracker", action="store_true",
                   help="also fly the plan tracker (thrust feed-forward, payload and cable PDs) alone")
    p.add_argument("--controller", action="append", default=[], choices=["tracker", "replan", "tracker-integral",
                                                                           "tracker-integral-base"],
                   help="also fly a built-in controller (repeatable): tracker (as --tracker), replan "
                        "(slung.Replanner: the planner re-run from the measured state at up to 10 Hz, its compute "
                        "delay simulated) or tracker-integral (its ablation: the first plan, the re-planner's "
                        "tracker and integral term, no re-plan) or tracker-integral-base (the same control law "
                        "kept by the env on its plan: the base of residual-tracker-integral students, zero residual)")
    p.add_argument("--replan-option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="a slung.ReplanOptions field for --controller replan (repeatable; e.g. trigger=0.1 "
                        "for event-triggered re-plans, delay=0.05 for a fixed compute delay)")
    p.add_argument("--inject-solver-faults", type=float, default=0.0, metavar="RATE",
                   help="a share of the re-plans (0..1) that raise inside their solve, as a solver crash "
                        "would (slung.closedloop.faults.inject_solver_faults): the re-planner must fly on")
    p.add_argument("--compute-slowdown", type=float, default=None, metavar="FACTOR",
                   help="ReplanOptions.compute_slowdown for --controller replan: every re-plan's measured delay x "
                        "FACTOR and its time limit / FACTOR (a machine FACTOR times slower)")
    p.add_argument("--json", type=Path, default=None, help="write rows + summary here")
    p.add_argument("--plots", type=Path, default=None, help="folder for tracking_boxes.png and tracking_curves.png")
    p.add_argument("--report", type=Path, default=None, help="no flying: table and plots of an earlier JSON")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(handler=_evaluate)


def _options(args: argparse.Namespace) -> dict[str, Any]:
    from slung.envs import DISTURBANCES, PUSH

    presets: dict[str, dict[str, Any]] = {"default": dict(DISTURBANCES), "push": dict(PUSH)}
    options: dict[str, Any] = presets.get(args.disturbances, {})
    if args.hold is not None:
        options["hold"] = args.hold
    options.update(dict(args.option))
    return options


def cases_from_solutions(directory: Path, suite: str, split: str, count: int) -> list[tuple[int, Any, Any]]:
    """The first ``count`` solved records of a solutions folder as (index, scenario, plan)."""
    import numpy as np

    from slung.data import load_solutions

    sols = load_solutions(directory)
    job = sols.manifest.get("job", {})
    if job.get("split") not in (None, split) or Path(str(job.get("suite", suite))).stem != Path(suite).stem:
        raise ValidationError("solutions", f"{directory} holds {job.get('suite')}/{job.get('split')}, not {suite}/{split}")
    rows = np.flatnonzero(sols.success)[:count]
    return [(int(sols.index[r]), sols.scenario(r), sols.plan(r)) for r in rows]


def cases_from_planner(suite: str, split: str, count: int, progress: bool) -> tuple[list, dict[str, int]]:
    """Plan the first ``count`` scenarios of the split; failures are left out and counted."""
    from collections import Counter

    from tqdm import tqdm

    from slung.families import Suite, shipped_suites
    from slung.planner import plan as make_plan
    from slung.scenario import Scenario, shipped_scenarios

    if suite not in shipped_suites() and suite in shipped_scenarios():  # one scenario, e.g. paper-sim1
        if count != 1:
            raise ValidationError("count", f"{suite} is one scenario: use --count 1 (and --seeds for more episodes)")
        scenario = Scenario.load(suite)
        result = make_plan(scenario)
        return ([(0, scenario, result)], {}) if result.success else ([], {str(result.status.value): 1})
    s = Suite.load(suite)
    cases: list[Any] = []
    failed: Counter[str] = Counter()
    for i in tqdm(range(count), desc="planning", unit="scenario", disable=not progress):
        scenario = s.scenario(split, i)  # the world flown
        result = make_plan(s.believed(split, i))  # the world as believed (the same unless s.surprising)
        if result.success:
            cases.append((i, scenario, result))
        else:
            failed[str(result.status.value)] += 1
    return cases, dict(failed)


def _surprising(suite: str) -> bool:
    """Whether ``suite``'s first plans are made in a world other than the one flown."""
    from slung.families import Suite

    try:
        return Suite.load(suite).surprising
    except SlungError:
        return False


def _controllers(args: argparse.Namespace) -> tuple[list, dict[str, dict]]:
    from slung.learn import policy_files as policies
    from slung.learn.tracking.evaluate import (
        expert_controller,
        policy_controller,
        tracker_controller,
    )

    controllers = [] if args.no_expert else [expert_controller(args.backend)]
    if args.tracker or "tracker" in args.controller:
        controllers.append(tracker_controller(args.backend))
    if "replan" in args.controller:
        from slung.closedloop.replan_options import check_replan_options
        from slung.learn.tracking.evaluate import replan_controller

        replan_options = dict(args.replan_option)
        if args.compute_slowdown is not None:
            replan_options["compute_slowdown"] = args.compute_slowdown
        if _surprising(args.suite) and "obstacles" not in replan_options:
            replan_options["obstacles"] = "constant-velocity"  # not told the true velocities
        controllers.append(replan_controller(args.backend, check_replan_options(replan_options)))
    if "tracker-integral" in args.controller:
        from slung.learn.tracking.evaluate import integral_tracker_controller

        controllers.append(integral_tracker_controller(args.backend))
    if "tracker-integral-base" in args.controller:
        from slung.learn.tracking.evaluate import integral_base_controller

        controllers.append(integral_base_controller(args.backend))
    curves = {}
    for name in args.policy:
        policy = policies.load(name)
        if not hasattr(policy, "predict") or not hasattr(policy, "env_kwargs"):
            raise ValidationError("policy", f"{name} is not a tracking policy")
        label = Path(name).stem
        controllers.append(policy_controller(label, policy, args.backend))
        curves[label] = policy.card.get("curves") or {}
    if not controllers:
        raise ValidationError("policy", "nothing to evaluate: give --policy or drop --no-expert")
    return controllers, curves


def _evaluate(args: argparse.Namespace) -> int:
    import torch

    from slung.learn.tracking import evaluate as te

    torch.set_num_threads(1)
    try:
        if args.report is not None:
            results, meta = te.read_json(args.report)
            curves = meta.get("curves", {})
        else:
            results, meta, curves = _run(args, te)
    except SlungError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = te.summarise(results)
    print(te.table(summary))
    learned = [name for name in summary if name != te.EXPERT]
    if te.EXPERT in summary:
        for name in learned:
            print(f"bars for {name}: " + json.dumps(te.bars(summary, name)))
    if args.json is not None and args.report is None:
        meta["curves"] = curves
        print(f"wrote {te.write_json(args.json, results, summary, meta)}")
    if args.plots is not None:
        from slung.plot.tracking import plot_tracking_boxes, plot_training_curves

        plot_tracking_boxes(results, args.plots / "tracking_boxes.png")
        figure = plot_training_curves(curves, args.plots / "tracking_curves.png")
        print(f"wrote {args.plots / 'tracking_boxes.png'}" + (f" and {args.plots / 'tracking_curves.png'}" if figure else ""))
    return 0


def _run(args: argparse.Namespace, te) -> tuple[list, dict[str, Any], dict[str, dict]]:
    if args.count < 1 or args.seeds < 1:
        raise ValidationError("count" if args.count < 1 else "seeds", "must be >= 1")
    started = machine()  # the code as it was when the run began (a commit made meanwhile is not its)
    controllers, curves = _controllers(args)
    folder = args.solutions or Path("out/datasets") / f"{Path(args.suite).stem}-{args.split}"
    failed: dict[str, int] = {}
    if folder.exists():
        if _surprising(args.suite):
            raise ValidationError("solutions", f"{args.suite} plans in its believed world (Suite.believed); a solutions "
                                  "folder holds plans of the true one: move it away or give another --solutions")
        cases = cases_from_solutions(folder, args.suite, args.split, args.count)
    elif args.solutions is not None:
        raise ValidationError("solutions", f"{folder} does not exist")
    else:
        cases, failed = cases_from_planner(args.suite, args.split, args.count, not args.no_progress)
    if not cases:
        raise SlungError("no solved scenario to fly")
    options = _options(args)
    from slung.closedloop.faults import inject_solver_faults

    t0 = time.perf_counter()
    with inject_solver_faults(args.inject_solver_faults, seed=0) as injected:
        results = te.evaluate(controllers, cases, range(args.seeds), options, progress=not args.no_progress)
    meta = {"machine": started, "command": "slung " + " ".join(sys.argv[1:]), "suite": args.suite, "split": args.split,
            "scenarios": [int(i) for i, _, _ in cases], "seeds": args.seeds, "backend": args.backend,
            "options": options, "plans_from": str(folder) if folder.exists() else "slung.plan",
            "planner_failures": failed, "wall_s": time.perf_counter() - t0,
            "controllers": {c.name: {k: v for k, v in c.meta.items() if k != "replans"} for c in controllers},
            "injected_solver_faults": {"rate": args.inject_solver_faults, **injected}}
    if args.inject_solver_faults:
        print(f"injected solver faults: {injected['injected']} of {injected['replans']} re-plans")
    for c in controllers:
        if c.name == te.REPLAN:
            from slung.closedloop.replanning import replan_statistics

            meta["replans"] = te.replan_log(c)
            meta["replan_statistics"] = replan_statistics(meta["replans"])
            print("re-plans: " + json.dumps(meta["replan_statistics"]))
        if c.name in (te.REPLAN, te.INTEGRAL_TRACKER):
            meta.setdefault("safety", {})[c.name] = te.safety_totals(c)
            print(f"safety ({c.name}): " + json.dumps(meta["safety"][c.name]))
    return results, meta, curves
