"""``slung train bc`` and ``slung train ppo``: learned tracking policies (argparse wiring).

    slung train bc --demos slung/forest-3uav-track-mujoco-train-v0 [--multiagent] \
        --out policies/track-bc-forest-3uav.pt
    slung train ppo --solutions out/datasets/forest-3uav-train --backend mujoco --action residual \
        --steps 200000 [--multiagent] [--init FILE] --disturbances default \
        --out policies/track-ppo-forest-3uav.pt --seed 0

Each writes the policy (one ``.pt``, :class:`~slung.learn.tracking.policy.TrackingPolicy`) and
its model card (``.md`` and ``-curves.png``) beside it. Bad input: ``error: ...``, exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from slung.envs.config import ACTIONS
from slung.errors import SlungError, ValidationError
from slung.infra.console import key_value
from slung.learn.tracking.cli_common import (
    add_net_arguments,
    command_line,
    net_options,
    save_with_card,
)


def add_train_commands(subparsers: Any) -> None:
    """Register the tracking-policy training subcommands under ``slung train``."""
    bc = subparsers.add_parser("bc", help="behaviour cloning of the expert from Minari demonstrations",
                               description="Clone the expert's actions (centralised, or one shared per-UAV policy "
                                           "with --multiagent) from a `slung dataset demos` dataset.")
    bc.add_argument("--demos", required=True, help="Minari dataset id, e.g. slung/forest-3uav-track-mujoco-train-v0")
    bc.add_argument("--multiagent", action="store_true",
                    help="one policy shared by all UAVs (per-agent observations from a PettingZoo replay)")
    bc.add_argument("--out", required=True, type=Path, help="policy file, e.g. policies/track-bc-forest-3uav.pt")
    bc.add_argument("--loss", default="mse", choices=["mse", "nll"],
                    help="squared error of the mean action (default) or Gaussian negative log-likelihood")
    bc.add_argument("--max-epochs", type=int, default=200)
    bc.add_argument("--batch-size", type=int, default=256)
    bc.add_argument("--lr", type=float, default=1e-3)
    bc.add_argument("--weight-decay", type=float, default=0.0)
    bc.add_argument("--patience", type=int, default=20, help="epochs without validation gain before stopping")
    bc.add_argument("--val-fraction", type=float, default=0.2, help="share of episodes held out for validation")
    add_net_arguments(bc)
    bc.add_argument("--seed", type=int, default=0)
    bc.add_argument("--no-progress", action="store_true")
    bc.set_defaults(handler=_train_bc)

    ppo = subparsers.add_parser("ppo", help="PPO (stable-baselines3) on the tracking env",
                                description="Train PPO on slung/Track-v0 (or, with --multiagent, a parameter-shared "
                                            "policy on the PettingZoo env). The residual action mode starts from "
                                            "the expert.")
    where = ppo.add_mutually_exclusive_group(required=True)
    where.add_argument("--solutions", type=Path, help="`slung dataset solve` folder: each episode draws a solved record")
    where.add_argument("--suite", help="suite name: each episode draws a scenario of --split and plans it (slow)")
    where.add_argument("--scenario", help="one scenario (shipped name or TOML file); --plan to skip planning")
    ppo.add_argument("--plan", type=Path, default=None, help="with --scenario: the plan file to track")
    ppo.add_argument("--split", default="train", choices=["train", "val", "test"])
    ppo.add_argument("--backend", default="mujoco", choices=["analytic", "mujoco"])
    ppo.add_argument("--action", default="residual", choices=list(ACTIONS))
    ppo.add_argument("--steps", type=int, default=200_000, help="env steps (agent steps with --multiagent)")
    ppo.add_argument("--multiagent", action="store_true", help="parameter-shared per-UAV policy (PettingZoo + SuperSuit)")
    ppo.add_argument("--init", default=None, help="start from this policy (name or .pt, same action mode, e.g. a setpoint BC policy; its network wins over --net)")
    ppo.add_argument("--disturbances", default="none", choices=["default", "none"],
                     help="train with slung.envs.DISTURBANCES (wind, mass/length mismatch, sensor noise) or none")
    ppo.add_argument("--option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                     help="any EnvConfig field (VALUE parsed as JSON), e.g. w_swing=0.5; repeatable")
    ppo.add_argument("--out", required=True, type=Path, help="policy file, e.g. policies/track-ppo-forest-3uav.pt")
    ppo.add_argument("--seed", type=int, default=0)
    ppo.add_argument("--n-envs", type=int, default=4, help="env copies (one process); with --batched: scenarios")
    ppo.add_argument("--batched", type=int, default=0, metavar="COPIES",
                     help="analytic backend only: COPIES copies of each of --n-envs scenarios stepped as one "
                          "batch (slung.learn.tracking.batched_env), tens of times faster than one env per copy")
    ppo.add_argument("--n-steps", type=int, default=512, help="rollout steps per env copy (per agent slot)")
    ppo.add_argument("--batch-size", type=int, default=256)
    ppo.add_argument("--n-epochs", type=int, default=10)
    ppo.add_argument("--lr", type=float, default=1e-4)
    ppo.add_argument("--gamma", type=float, default=0.99)
    ppo.add_argument("--ent-coef", type=float, default=0.0)
    ppo.add_argument("--target-kl", type=float, default=0.05)
    ppo.add_argument("--residual-log-std", type=float, default=-1.5,
                     help="residual mode without --init: initial log std of the policy")
    ppo.add_argument("--sde-sample-freq", type=int, default=16, help="with --sde: steps between noise draws (-1: per rollout)")
    ppo.add_argument("--critic-warmup", type=int, default=10_000,
                     help="first steps in which only the value function learns (the policy is frozen)")
    ppo.add_argument("--eval-every", type=int, default=25_000,
                     help="steps between evaluations of the deterministic policy on fixed episodes (0: none)")
    ppo.add_argument("--eval-episodes", type=int, default=8)
    add_net_arguments(ppo)
    ppo.add_argument("--log-dir", type=Path, default=None, help="SB3 CSV log folder (default: none written)")
    ppo.add_argument("--no-progress", action="store_true")
    ppo.set_defaults(handler=_train_ppo)
    from slung.learn.tracking.dagger_cli import add_dagger_command

    add_dagger_command(subparsers)  # train dagger


def _train_bc(args: argparse.Namespace) -> int:
    from slung.learn.tracking.bc import load_demos, train_bc

    try:
        demos = load_demos(args.demos, multiagent=args.multiagent, progress=not args.no_progress)
        tp, report = train_bc(demos, net=net_options(args), loss=args.loss, max_epochs=args.max_epochs,
                              batch_size=args.batch_size, lr=args.lr, weight_decay=args.weight_decay,
                              patience=args.patience, val_fraction=args.val_fraction, seed=args.seed,
                              progress=not args.no_progress)
        tp.card["command"] = command_line(args, "bc")
        done = save_with_card(tp, args.out)
    except SlungError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"behaviour cloning on {demos.source['episodes']} episodes ({len(demos.obs)} rows"
          f"{', per UAV' if demos.multiagent else ''}): {report.epochs} epochs in {report.seconds:.0f} s")
    print(f"validation action MSE {report.val_mse:.3g} (epoch {report.best_epoch}; a linear fit: "
          f"{report.linear_val_mse:.3g}; action variance {report.action_var:.3g})")
    print(done)
    return 0


def _env_options(args: argparse.Namespace) -> dict[str, Any]:
    """gymnasium.make / parallel_env keywords of the ``ppo`` arguments."""
    options: dict[str, Any] = {"task": "track", "backend": args.backend, "action": args.action}
    if args.solutions is not None:
        options["solutions"] = str(args.solutions)
    elif args.suite is not None:
        options.update(scenario=args.suite, split=args.split)
    else:
        options["scenario"] = args.scenario
        if args.plan is not None:
            options["plan"] = str(args.plan)
    if args.plan is not None and args.scenario is None:
        raise ValidationError("plan", "goes with --scenario (--solutions and --suite bring their plans)")
    if args.disturbances == "default":
        options.update(_disturbances())
    options.update(dict(args.option))
    return options


def _disturbances() -> dict[str, float]:
    try:
        from slung.envs import DISTURBANCES
    except ImportError:
        from slung.envs.config import DISTURBANCES
    return dict(DISTURBANCES)


def _train_ppo(args: argparse.Namespace) -> int:
    from slung.learn.tracking.rl import PPOConfig, train_ppo

    try:
        from slung.learn.policy_files import load

        init = load(args.init) if args.init else None
        if init is not None and not hasattr(init, "predict"):
            raise ValidationError("init", f"{args.init} is not a tracking policy")
        config = PPOConfig(steps=args.steps, n_envs=args.n_envs, n_steps=args.n_steps, batch_size=args.batch_size,
                           n_epochs=args.n_epochs, lr=args.lr, gamma=args.gamma, ent_coef=args.ent_coef,
                           target_kl=args.target_kl, residual_log_std=args.residual_log_std,
                           sde_sample_freq=args.sde_sample_freq, critic_warmup=args.critic_warmup, eval_every=args.eval_every,
                           eval_episodes=args.eval_episodes, batched=args.batched)
        options = _env_options(args)
        t0 = time.perf_counter()
        tp = train_ppo(options, multiagent=args.multiagent, init=init, net=net_options(args), config=config,
                       seed=args.seed, progress=not args.no_progress, log_dir=args.log_dir)
        tp.card["command"] = command_line(args, "ppo")
        done = save_with_card(tp, args.out)
    except SlungError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    curves = tp.card["curves"]
    print(f"PPO {'multi-agent ' if args.multiagent else ''}{args.steps} steps in {time.perf_counter() - t0:.0f} s "
          f"({tp.card['speed']})")
    if curves["ep_rew_mean"]:
        print(f"episode reward mean: first rollout {curves['ep_rew_mean'][0]:.4g}, last {curves['ep_rew_mean'][-1]:.4g}")
    metrics = tp.card["metrics"]
    if "expert_eval" in metrics:
        ex, fin = metrics["expert_eval"], metrics["final_eval"]
        print(f"{args.eval_episodes} fixed episodes: return {fin['return']:.4g} (expert {ex['return']:.4g}), "
              f"tracking RMSE {fin['rmse']:.4g} m (expert {ex['rmse']:.4g}), peak swing "
              f"{fin['peak_swing_deg']:.3g} deg (expert {ex['peak_swing_deg']:.3g}), failures {fin['failed']:.2f} "
              f"(expert {ex['failed']:.2f})")
    print(done)
    return 0
