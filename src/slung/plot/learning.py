"""The DAgger learning curve: delivered share against iteration (iteration 0: the expert's roll-outs, BC)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from matplotlib.figure import Figure

from slung.plot.common import _finish


def plot_dagger_curve(curve: Sequence[dict[str, Any]], path: str | os.PathLike | None = None, *,
                      held_out: dict[str, Sequence[float]] | None = None,
                      references: dict[str, float] | None = None) -> Figure:
    """Delivered share (%) vs DAgger iteration, and the aggregated expert labels.

    ``curve``: :attr:`slung.learn.tracking.dagger.DaggerReport.curve` rows; row k's roll-outs
    are flown by the student of iteration k - 1 (row 0: the re-planner), so the student trained
    at iteration k is drawn at k from row k + 1. ``held_out``: {label: delivered share per
    student (0..1), iteration 0 = BC} on held-out scenarios; ``references``: {label: share}
    drawn as horizontal lines (e.g. the re-planner on the test episodes)."""
    fig = Figure(figsize=(7.2, 2.9), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    rows = list(curve)
    students = [(c["iteration"] - 1, 100 * c["delivered_rate"]) for c in rows if c["iteration"] > 0]
    if students:
        ax.plot(*zip(*students), marker="o", label="student, training roll-outs")
    for label, values in (held_out or {}).items():
        ax.plot(range(len(values)), [100 * v for v in values], marker="s", label=label)
    expert = [100 * c["delivered_rate"] for c in rows if c["iteration"] == 0]
    if expert:
        ax.axhline(expert[0], color="0.4", linestyle="--", linewidth=1.0, label="re-planner, training roll-outs")
    for k, (label, value) in enumerate((references or {}).items()):
        ax.axhline(100 * value, color=f"C{k + 3}", linestyle=":", linewidth=1.2, label=label)
    ax.set_xlabel("DAgger iteration (0 = BC of the re-planner)")
    ax.set_ylabel("delivered %")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax2.plot([c["iteration"] for c in rows], [c["aggregated_labels"] for c in rows], marker=".")
    ax2.set_xlabel("labelling round")
    ax2.set_ylabel("expert labels (aggregated)")
    ax2.grid(alpha=0.3)
    return _finish(fig, path)


__all__ = ["plot_dagger_curve"]
