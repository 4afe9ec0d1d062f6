"""What the ``slung train`` commands share: the policy network's options, the command line
recorded in a model card, and saving a policy with its card."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from slung.errors import ValidationError


def add_net_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--net", default="128,128", help="hidden layer sizes of the policy and value MLPs")
    p.add_argument("--activation", default="tanh", choices=["tanh", "relu", "elu"])
    p.add_argument("--sde", action="store_true",
                   help="generalised state-dependent exploration (SB3 use_sde: noise smooth in time)")


def net_options(args: argparse.Namespace) -> dict[str, Any]:
    try:
        sizes = [int(s) for s in args.net.split(",") if s.strip()]
    except ValueError as exc:
        raise ValidationError("net", f"needs comma-separated layer sizes, got {args.net!r}") from exc
    return {"net_arch": sizes, "activation": args.activation, "use_sde": args.sde}


def command_line(args: argparse.Namespace, name: str) -> str:
    """The command line of ``args`` (every option spelled out, defaults included), for the card."""
    parts = ["slung", "train", name]
    for key, value in vars(args).items():
        if key in ("handler", "command", "train_command") or value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            parts.append(flag)
        elif isinstance(value, list):
            parts += [f"{flag} {k}={json.dumps(v)}" for k, v in value]
        else:
            parts.append(f"{flag} {value}")
    return " ".join(parts)


def save_with_card(tp, out: Path) -> str:
    from slung.learn.tracking.card import write_tracking_card

    path = tp.save(out)
    card = write_tracking_card(tp, path)
    return f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) and {card}"
