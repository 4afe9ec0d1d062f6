"""Re-plans over time: each re-plan's solve wall time and IPOPT iterations against the episode's
clock, from :func:`slung.closedloop.replanning.replan_record` columns (one per episode; ``slung evaluate
tracking --controller replan --json ...`` writes them under ``meta.replans``)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from slung.plot.common import _finish


def plot_replans(rows: Sequence[dict[str, Any]], path: str | os.PathLike | None = None, *,
                 period: float | None = None) -> Figure:
    """Two panels over the episode time (s): solve wall time (ms) and IPOPT iterations of every
    re-plan of every episode in ``rows`` (one faint line per episode, re-plans that did not take
    effect as crosses), with the medians; ``period`` (s) draws the re-planning period."""
    fig = Figure(figsize=(8, 5.5))
    wall_ax, its_ax = fig.subplots(2, 1, sharex=True)
    for row in rows:
        t, used = np.asarray(row["t"], float), np.asarray(row["used"], bool)
        wall, its = 1000.0 * np.asarray(row["wall_s"], float), np.asarray(row["iterations"], float)
        for ax, values in ((wall_ax, wall), (its_ax, its)):
            ax.plot(t, values, color="tab:blue", alpha=0.25, linewidth=0.8)
            ax.plot(t[~used], values[~used], "x", color="tab:red", markersize=4)
    wall_all = np.concatenate([np.asarray(r["wall_s"], float) for r in rows]) * 1000.0 if rows else np.zeros(0)
    its_all = np.concatenate([np.asarray(r["iterations"], float) for r in rows]) if rows else np.zeros(0)
    if wall_all.size:
        wall_ax.axhline(np.median(wall_all), color="black", linewidth=1.2,
                        label=f"median {np.median(wall_all):.0f} ms, p95 {np.percentile(wall_all, 95):.0f} ms")
        its_ax.axhline(np.median(its_all), color="black", linewidth=1.2, label=f"median {np.median(its_all):.0f}")
    if period is not None:
        wall_ax.axhline(1000.0 * period, color="tab:green", linestyle="--", linewidth=1.0, label="period")
    wall_ax.set_ylabel("solve wall time (ms)")
    its_ax.set_ylabel("IPOPT iterations")
    its_ax.set_xlabel("episode time (s)")
    wall_ax.set_title(f"{len(rows)} episodes, {wall_all.size} re-plans (x: did not take effect)")
    for ax in (wall_ax, its_ax):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
    return _finish(fig, path)


def plot_replanned_path(scenario, flown: np.ndarray, replans: Sequence[Any], path: str | os.PathLike | None = None,
                        *, first=None, duration: float | None = None, dt: float | None = None,
                        fallbacks: Sequence[tuple[float, float]] = ()) -> Figure:
    """Top view of a closed-loop flight: the obstacles (moving ones with their swept poses:
    a crosser's path), the first plan's payload path (dashed), every re-plan that took effect
    (thin, coloured by when it was made) and the flown payload path (thick), with the stretches
    flown on the safety fallback in red (``fallbacks``: (from, until) s, until NaN: to the end;
    ``Replanner.engagements``; ``dt``: the time between the samples of ``flown``). ``flown``
    (T, 3) m; ``replans``: :class:`slung.closedloop.replanning.Replan` entries (``Replanner.log``)."""
    from matplotlib import cm

    from slung.plot.plan import draw_obstacles_top

    fig = Figure(figsize=(7, 6))
    ax = fig.subplots()
    span = duration if duration is not None else (first.t_final if first is not None else 0.0)
    draw_obstacles_top(ax, scenario.obstacles, np.linspace(0.0, span, 6) if span else ())
    used = [r for r in replans if np.isfinite(r.effective_at) and r.plan is not None]
    colours = cm.viridis(np.linspace(0.0, 1.0, max(len(used), 1)))
    for r, colour in zip(used, colours, strict=False):
        ax.plot(r.plan.states[:, 0], r.plan.states[:, 1], color=colour, linewidth=0.7, alpha=0.8)
    if first is not None:
        ax.plot(first.states[:, 0], first.states[:, 1], "--", color="tab:red", linewidth=1.2, label="first plan")
    flown = np.asarray(flown, float)
    ax.plot(flown[:, 0], flown[:, 1], color="black", linewidth=2.0, label="flown payload")
    if dt is not None:
        times = np.arange(len(flown)) * dt
        for k, (start, until) in enumerate(fallbacks):
            on = (times >= start) & (times <= (until if np.isfinite(until) else np.inf))
            ax.plot(flown[on, 0], flown[on, 1], color="tab:red", linewidth=3.0,
                    label="fallback (brake / evade)" if k == 0 else None)
    ax.plot(*scenario.start.payload[:2], "o", color="tab:green", label="start")
    ax.plot(*scenario.goal.payload[:2], "*", color="tab:orange", markersize=12, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{scenario.name}: {len(used)} re-plans in force (thin, dark = early)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _finish(fig, path)
