"""Ship a DAgger student into ``policies/`` with a model card whose metrics are its held-out
evaluation beside the controllers it is compared with.

The student is the file ``slung train dagger --out`` wrote (its card holds the run), or, with
``--card-from`` that file, the student of an earlier iteration of the same run
(``RUN/iter-KK/policy.pt``, e.g. the one a validation split chose): the run's card with that
student's iteration, seed and training rows.

    .venv/bin/python benchmarks/ship_student.py out/students/track-dagger-forest-3uav.pt \\
        --name track-dagger-forest-3uav --eval benchmarks/results/dagger-forest-3uav-test.json \\
        --compare tracker+integral-base --compare tracker+integral

The card is written by :func:`slung.learn.tracking.card.write_tracking_card`; its metrics table
by :func:`slung.learn.tracking.card.evaluation_markdown` from the ``slung evaluate tracking --json``
files (the student's row is named after the file it was evaluated from, ``--row``).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("policy", type=Path, help="the student's policy file")
    parser.add_argument("--name", required=True, help="the shipped name (policies/NAME.pt)")
    parser.add_argument("--eval", type=Path, action="append", required=True, help="slung evaluate tracking JSON")
    parser.add_argument("--row", default=None, help="the student's row in the JSON (default: --name)")
    parser.add_argument("--compare", action="append", default=[], help="another controller's row (repeatable)")
    parser.add_argument("--note", default="", help="a sentence after the table")
    parser.add_argument("--card-from", type=Path, default=None,
                        help="the run's --out policy file: its card (the run) for an iteration's student")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=JSON",
                        help="an env option the shipped student acts with instead of its training value (e.g. "
                             "residual_scale=0.125: half the learned correction), repeatable; recorded in the card")
    parser.add_argument("--card-key", action="append", default=[], metavar="KEY=JSON",
                        help="a card entry to set (e.g. the DAgger run's data), repeatable")
    args = parser.parse_args()

    import json

    from slung.learn.tracking.card import evaluation_markdown, write_tracking_card
    from slung.learn.tracking.policy import TrackingPolicy

    tp = TrackingPolicy.load(args.policy)
    if args.card_from is not None:
        own = tp.card
        tp.card = {**TrackingPolicy.load(args.card_from).card, "dagger_iteration": own.get("dagger_iteration"),
                   "seed": own.get("seed"), "student_training_rows": own.get("data"),
                   "speed": own.get("speed"), "shipped_from": str(args.policy)}
        tp.card["data"] = {**tp.card.get("data", {}), "labels": (own.get("data") or {}).get("rows")}
    text = evaluation_markdown(args.eval, [args.row or args.name, *args.compare])
    tp.card["metrics_markdown"] = text + (f"\n\n{args.note}" if args.note else "")
    for item in args.card_key:
        key, value = item.split("=", 1)
        tp.card[key] = json.loads(value)
    for item in args.env:
        key, text = item.split("=", 1)
        value = json.loads(text)
        tp.card.setdefault("deployed_with", {})[key] = {"trained": tp.env_kwargs.get(key), "flown": value}
        tp.env_kwargs[key] = value
    out = Path("policies") / f"{args.name}.pt"
    path = tp.save(out)
    print(f"wrote {path} and {write_tracking_card(tp, path)}")


if __name__ == "__main__":
    main()
