"""Planned against flown: figures of an expert flight (like the paper's Fig. 6-8 and 11-13).

* :func:`plot_flight_paths` — top and side views of the planned (dashed) and flown (solid)
  payload and UAV paths among the obstacles (Fig. 6 / 11);
* :func:`plot_flight_series` — payload position per axis against time, planned and flown, with
  t_N marked (Fig. 7 / 12);
* :func:`plot_flight_safety` — cable tensions, smallest UAV distance (d_u) and smallest
  cable-obstacle distance against time (Fig. 8 / 13);
* :func:`plot_backend_drift` — how far the MuJoCo and analytic flights of one plan drift apart.

Every function writes its file atomically and returns the figure. The GIF of a flight is
:func:`slung.envs.render.write_flight_gif`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from slung.plot.common import LIMIT_STYLE, save_figure
from slung.plot.plan import draw_obstacles_top, ghost_times
from slung.sim.flight import Flight, min_separation
from slung.sim.geometry_checks import cable_obstacle_clearance


def plot_flight_paths(flight: Flight, scenario, path=None) -> Figure:
    """Top (x-y) and side (y-z) views of planned and flown paths."""
    fig = Figure(figsize=(11, 5))
    top, side = fig.subplots(1, 2)
    draw_obstacles_top(top, scenario.obstacles, ghost_times(flight.times))
    for ax, (i, j) in ((top, (0, 1)), (side, (1, 2))):
        ax.plot(flight.payload_ref[:, i], flight.payload_ref[:, j], "k--", lw=1, label="payload planned")
        ax.plot(flight.payload[:, i], flight.payload[:, j], "k-", lw=1.5, label="payload flown")
        for u in range(flight.uav.shape[1]):
            ax.plot(flight.uav_ref[:, u, i], flight.uav_ref[:, u, j], "--", color=f"C{u}", lw=1)
            ax.plot(flight.uav[:, u, i], flight.uav[:, u, j], "-", color=f"C{u}", lw=1.5, label=f"UAV {u} flown")
        ax.plot(*flight.goal[[i, j]], "r*", ms=12, label="goal")
        ax.set_xlabel("xyz"[i] + " (m)")
        ax.set_ylabel("xyz"[j] + " (m)")
        ax.grid(alpha=0.3)
    top.set_aspect("equal")
    top.set_title(f"{scenario.name}: top view ({flight.backend}; dashed = plan)")
    side.set_title("side view")
    side.legend(fontsize=7, loc="best")
    _save(fig, path)
    return fig


def plot_flight_series(flight: Flight, path=None) -> Figure:
    """Payload x, y, z against time, planned (dashed) and flown (solid), and the payload error."""
    fig = Figure(figsize=(10, 7))
    axes = fig.subplots(4, 1, sharex=True)
    for k, ax in enumerate(axes[:3]):
        ax.plot(flight.times, flight.payload_ref[:, k], "k--", lw=1, label="planned")
        ax.plot(flight.times, flight.payload[:, k], "C0-", lw=1.5, label="flown")
        ax.set_ylabel(f"payload {'xyz'[k]} (m)")
        ax.grid(alpha=0.3)
    error = np.linalg.norm(flight.payload - flight.payload_ref, axis=-1)
    axes[3].plot(flight.times, error, "C3-", label="|flown - planned|")
    axes[3].plot(flight.times, np.linalg.norm(flight.payload - flight.goal, axis=-1), "C2-", label="|flown - goal|")
    axes[3].axhline(0.05, **LIMIT_STYLE, label="5 cm")
    axes[3].set_yscale("log")
    axes[3].set_ylabel("error (m)")
    axes[3].set_xlabel("t (s)")
    for ax in axes:
        ax.axvline(flight.t_final, color="0.5", lw=0.8)
    axes[0].legend(fontsize=8)
    axes[3].legend(fontsize=8)
    axes[0].set_title(f"payload, planned vs flown ({flight.backend}); grey line: t_N = {flight.t_final:.2f} s")
    _save(fig, path)
    return fig


def plot_flight_safety(flight: Flight, scenario, path=None) -> Figure:
    """Cable tensions, smallest UAV distance and smallest cable-obstacle distance against time."""
    fig = Figure(figsize=(10, 7))
    ten, sep, clear = fig.subplots(3, 1, sharex=True)
    for i in range(flight.tension.shape[1]):
        ten.plot(flight.times, flight.tension[:, i], color=f"C{i}", lw=1, label=f"cable {i}")
    ten.axhline(scenario.limits.tension_min, **LIMIT_STYLE, label="T_min (plan)")
    ten.set_ylabel("tension (N)")
    ten.legend(fontsize=8, ncol=4)
    sep.plot(flight.times, min_separation(flight.uav), "C0-", label="flown")
    sep.plot(flight.times, min_separation(flight.uav_ref), "k--", lw=1, label="planned")
    sep.axhline(scenario.limits.uav_separation_min, **LIMIT_STYLE, label="d_u")
    sep.set_ylabel("min UAV distance (m)")
    sep.legend(fontsize=8)
    if scenario.obstacles:
        flown = cable_obstacle_clearance(flight.payload, flight.uav, scenario.obstacles, refine=12,
                                         times=flight.times).min(axis=(1, 2))
        plan = cable_obstacle_clearance(flight.payload_ref, flight.uav_ref, scenario.obstacles,
                                        refine=12, times=flight.times).min(axis=(1, 2))
        clear.plot(flight.times, flown, "C0-", label="flown")
        clear.plot(flight.times, plan, "k--", lw=1, label="planned")
        clear.axhline(0.0, **LIMIT_STYLE, label="contact")
        clear.legend(fontsize=8)
    clear.set_ylabel("cable-obstacle (m)")
    clear.set_xlabel("t (s)")
    for ax in (ten, sep, clear):
        ax.axvline(flight.t_final, color="0.5", lw=0.8)
        ax.grid(alpha=0.3)
    ten.set_title(f"safety margins ({flight.backend})")
    _save(fig, path)
    return fig


def plot_backend_drift(mujoco_flight: Flight, analytic_flight: Flight, path=None) -> Figure:
    """Distance between the two backends' payloads (and each one's from the plan) over time."""
    fig = Figure(figsize=(9, 4))
    ax = fig.subplots()
    t = mujoco_flight.times
    ax.plot(t, np.linalg.norm(mujoco_flight.payload - analytic_flight.payload, axis=-1), "C3-", label="MuJoCo - analytic")
    ax.plot(t, np.linalg.norm(mujoco_flight.payload - mujoco_flight.payload_ref, axis=-1), "C0-", lw=1, label="MuJoCo - plan")
    ax.plot(t, np.linalg.norm(analytic_flight.payload - analytic_flight.payload_ref, axis=-1), "C1-", lw=1,
            label="analytic - plan")
    ax.axvline(mujoco_flight.t_final, color="0.5", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("payload distance (m)")
    ax.set_title("backend drift under the expert's full trajectory")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)
    return fig


def backend_drift(mujoco_flight: Flight, analytic_flight: Flight) -> dict:
    """Max and final payload distance (m) between the two backends' flights of one plan."""
    gap = np.linalg.norm(mujoco_flight.payload - analytic_flight.payload, axis=-1)
    at_tn = int(np.searchsorted(mujoco_flight.times, mujoco_flight.t_final))
    return {"max_m": float(gap.max()), "at_tN_m": float(gap[min(at_tn, len(gap) - 1)]), "final_m": float(gap[-1]),
            "t_max_s": float(mujoco_flight.times[int(gap.argmax())])}


def _save(fig: Figure, path) -> None:
    if path is not None:
        save_figure(fig, path)
