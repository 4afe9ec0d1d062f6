"""``slung train dagger``: students of the re-planner (DAgger), resumable.

    slung train dagger --solutions out/datasets/forest-3uav-train --count 16 --iterations 4 \
        --run runs/dagger-forest-3uav --out policies/track-dagger-forest-3uav.pt [--multiagent] \
        [--backend process|ray|serial] [--workers 2] [--minari slung/dagger-forest-3uav]

Rerunning the same command resumes: finished iterations are kept, an interrupted labelling
labels only its missing episodes (:mod:`slung.learn.tracking.dagger`). Writes the last student
(``--out``) and its model card, with the DAgger curve (delivered share of every iteration's
roll-outs, iteration 0 the re-planner itself) and ``dagger-curve.png`` in the run folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from slung.errors import SlungError
from slung.infra.console import key_value


def add_dagger_command(subparsers: Any) -> None:
    """Register ``slung train dagger``."""
    from slung.learn.tracking.cli_common import add_net_arguments
    from slung.learn.tracking.dagger import BACKENDS, DAGGER_ACTIONS

    p = subparsers.add_parser("dagger", help="DAgger: tracking students labelled by the re-planner (resumable)",
                              description="Roll the student out with the disturbances, label every visited state "
                                          "with the re-planner's action, aggregate, retrain (iteration 0: BC of the "
                                          "re-planner's roll-outs). Rerun the command to resume.")
    p.add_argument("--solutions", required=True, type=Path, help="`slung dataset solve` folder of the training split")
    p.add_argument("--count", type=int, default=16, help="training scenarios (first solved records)")
    p.add_argument("--seeds", type=int, default=1, help="roll-outs per scenario and iteration")
    p.add_argument("--iterations", type=int, default=4, help="students trained (iteration 0: BC)")
    p.add_argument("--beta-decay", type=float, default=0.0,
                   help="iteration k >= 1: the expert flies a step with probability BETA_DECAY**k (default 0)")
    p.add_argument("--multiagent", action="store_true", help="one shared per-UAV policy on the per-agent observations")
    p.add_argument("--action", default="residual-tracker", choices=list(DAGGER_ACTIONS))
    p.add_argument("--sim", default="mujoco", choices=["analytic", "mujoco"], help="simulation backend")
    p.add_argument("--disturbances", default="default", choices=["default", "none"])
    p.add_argument("--option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="EnvConfig field of every roll-out (repeatable)")
    p.add_argument("--replan-option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="slung.ReplanOptions field of the expert (repeatable)")
    p.add_argument("--max-epochs", type=int, default=80)
    p.add_argument("--patience", type=int, default=15)
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    add_net_arguments(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-final-rollouts", action="store_true", help="do not fly the last student once more")
    p.add_argument("--run", required=True, type=Path, help="run folder (labels, per-iteration students; resumable)")
    p.add_argument("--out", type=Path, default=None, help="write the last student here (+ model card)")
    p.add_argument("--backend", default="process", choices=list(BACKENDS), help="where the roll-outs run")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--address", default=None, help="Ray cluster address (--backend ray)")
    p.add_argument("--minari", default=None, metavar="PREFIX",
                   help="also write each iteration as the Minari dataset PREFIX-iterKK-v0")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(handler=_train_dagger)


def _train_dagger(args: argparse.Namespace) -> int:
    import torch

    from slung.learn.tracking.cli_common import command_line, net_options, save_with_card
    from slung.learn.tracking.dagger import DaggerConfig, run_dagger

    torch.set_num_threads(1)
    try:
        config = DaggerConfig(str(args.solutions), count=args.count, seeds=args.seeds, iterations=args.iterations,
                              backend=args.sim, action=args.action, multiagent=args.multiagent,
                              disturbances=args.disturbances, beta_decay=args.beta_decay,
                              replan_options=dict(args.replan_option), net=net_options(args), max_epochs=args.max_epochs,
                              patience=args.patience, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                              env_options=dict(args.option), final_rollouts=not args.no_final_rollouts)
        report = run_dagger(config, args.run, workers=args.workers, backend=args.backend, address=args.address,
                            minari_prefix=args.minari, progress=not args.no_progress)
        print(report.table())
        from slung.plot.learning import plot_dagger_curve

        plot_dagger_curve(report.curve, args.run / "dagger-curve.png")
        print(f"wrote {args.run / 'dagger-curve.png'}")
        if args.out is not None:
            if report.policy is None:
                raise SlungError("no student trained")
            report.policy.card["command"] = command_line(args, "dagger")
            print(save_with_card(report.policy, args.out))
    except SlungError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
