"""The ``slung`` command: one argparse front door, each command group registered by its module.

    slung plan paper-sim2 --plot plan.png       (slung.planner.cli)
    slung demo paper-sim2 --out out/demo        (slung.demo)
    slung dataset solve|demos ...               (slung.data.cli)
    slung train|evaluate warmstart ...          (slung.learn.cli)

A group whose module is missing or whose optional dependency is not installed is left out of
``--help`` with a note, so ``slung plan`` works without the ``learn`` extra.
"""

from __future__ import annotations

import argparse
from importlib import import_module

from slung.infra.console import run_handler

# (module, registration function): each adds its subparsers and sets ``handler`` on them
COMMAND_GROUPS = (
    ("slung.planner.cli", "add_plan_commands"),
    ("slung.demo", "add_demo_commands"),
    ("slung.data.cli", "add_dataset_commands"),
    ("slung.learn.cli", "add_learn_commands"),
)


def build_parser() -> argparse.ArgumentParser:
    """The full parser; groups that cannot be imported are listed in the epilog."""
    from slung import __version__

    parser = argparse.ArgumentParser(prog="slung", description="Cable-suspended payload transport "
                                     "by teams of quadrotors: planning, simulation, datasets, learning.")
    parser.add_argument("--version", action="version", version=f"slung {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    missing = []
    for module, function in COMMAND_GROUPS:
        try:
            register = getattr(import_module(module), function)
        except ImportError as exc:
            missing.append(f"{module} ({exc})")
            continue
        register(sub)
    if missing:
        parser.epilog = "unavailable command groups: " + "; ".join(missing)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``slung`` script; returns the exit status (2 for bad input, one line
    on stderr: :func:`slung.infra.console.run_handler`)."""
    args = build_parser().parse_args(argv)
    return run_handler(args.handler, args)


if __name__ == "__main__":
    raise SystemExit(main())
