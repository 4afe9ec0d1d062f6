"""Model cards: a Markdown file beside each trained model (data, command, training, metrics)."""

from __future__ import annotations

import json
from pathlib import Path

from slung.infra.atomic import atomic_write_text


def write_card(model, path: str | Path) -> Path:
    """Write ``<model>.md`` next to the model file at ``path`` from ``model.card``."""
    path = Path(path)
    c = model.card
    traj, tri = c.get("trajectory", {}), c.get("triple", {})
    lines = [
        f"# {path.stem}",
        "",
        "Learned primal-dual warm start for `slung.plan` (dual/OBCA model): predicts t_N, the state and "
        "control trajectories, the stage accelerations, IPOPT's constraint and bound multipliers and the "
        "OBCA multipliers of every kept (node, obstacle, cable cuboid). See `slung.learn.warmstart`.",
        "",
        "The file also holds the training solutions as a library (`slung.learn.warmstart.library`): their primal "
        "residuals from the cold guess (float16) and their obstacle-free multipliers (a rank-"
        f"{c.get('dual_rank', '?')} basis), for the nearest-neighbour baseline and the library warm start.",
        "",
        "## Data",
        f"- solutions folders: {', '.join(c.get('data', []))}",
        f"- {c.get('n_train', '?')} training + {c.get('n_val', '?')} validation scenarios (split by scenario, "
        f"seed {c.get('seed', '?')}); {c.get('n_triples', '?')} dual triples",
        *([f"- the trajectory net trained on {c['trajectory_rows']} rows: the training solutions and their "
           "symmetric images (mirror x -> -x, UAV relabellings; `slung.learn.warmstart.symmetry`)"]
          if c.get("trajectory_rows", c.get("n_train")) != c.get("n_train") else []),
        f"- planner setup: `{json.dumps(model.setup.to_dict(), sort_keys=True)}`",
        "",
        "## Command",
        f"`{c.get('command', '')}`",
        "",
        "## Training (2-core machine, CPU torch, 1 thread)",
        f"- trajectory net: {traj.get('epochs', '?')} epochs (best {traj.get('best_epoch', '?')}), "
        f"val MSE (normalised) {traj.get('val_loss', float('nan')):.4f}, {traj.get('seconds', float('nan')):.0f} s",
        f"- triple net: {tri.get('epochs', '?')} epochs (best {tri.get('best_epoch', '?')}), "
        f"val MSE (normalised) {tri.get('val_loss', float('nan')):.4f}, {tri.get('seconds', float('nan')):.0f} s",
        f"- file size: {path.stat().st_size / 1e6:.2f} MB (weights float16)",
        "",
        "## Metrics",
        c.get("metrics_markdown", "Not evaluated yet: run `slung evaluate warmstart --model "
                                  f"{path.stem} --suite SUITE --split test`."),
        "",
    ]
    out = path.with_suffix(".md")
    atomic_write_text(out, "\n".join(lines))
    return out
