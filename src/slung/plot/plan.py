"""The paper's figures for a plan: paths (Fig. 3, 4, 15), time series against their limits
(Fig. 10, 16) and the multi-panel :func:`plot_plan`; what each draws and how files are written is
in the package docstring (:mod:`slung.plot`)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from slung.errors import ValidationError
from slung.model.dynamics import Model
from slung.model.geometry import Box, Cylinder
from slung.plot.common import LIMIT_STYLE, OBSTACLE_COLOR, PAYLOAD_COLOR, _finish

DEFAULT_SAMPLES = 200
GHOSTS_MAX = 12  # swept positions drawn per moving obstacle (at node times, thinned to this many)
GHOST_STYLE = {"fill": False, "edgecolor": "0.35", "linestyle": ":", "linewidth": 0.8}


# ---- sampled curves ----------------------------------------------------------------------------
@dataclass(frozen=True)
class PlanCurves:
    """A plan sampled on a dense time grid (T samples, n UAVs).

    Attributes:
        times: (T,) s, the node times included.
        payload, payload_velocity: (T, 3) m, m/s.
        uav: (T, n, 3) UAV positions (m); eta: (T, n, 3) unit cable vectors payload -> UAV.
        alpha, beta: (T, n) cable azimuth and elevation (rad).
    """

    times: np.ndarray
    payload: np.ndarray
    payload_velocity: np.ndarray
    uav: np.ndarray
    eta: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray


def curves_from_states(system, times: np.ndarray, states: np.ndarray) -> PlanCurves:
    """Curves from states (T, nx) at times (T,) s of a :class:`~slung.System`."""
    q, qd = system.split_x(states)
    model = Model(system)
    _, alpha, beta = system.unpack_q(q)
    return PlanCurves(times=np.asarray(times, float), payload=q[:, :3], payload_velocity=qd[:, :3],
                      uav=model.uav_positions(q), eta=model.cable_directions(q), alpha=alpha, beta=beta)


def sample_curves(plan, samples: int = DEFAULT_SAMPLES) -> PlanCurves:
    """Sample ``plan`` at ``samples`` equally spaced times plus its node times."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise ValidationError("samples", f"must be an integer >= 2, got {samples!r}")
    times = np.union1d(np.linspace(0.0, plan.t_final, samples), np.asarray(plan.times, float))
    return curves_from_states(plan.scenario.system, times, plan.sample(times))


def replay_curves(plan, replay: Any) -> PlanCurves | None:
    """Curves of a trajectory flown or simulated from ``plan``: ``replay`` is ``(times (T,),
    states (T, nx))`` or anything with ``.times`` and ``.states`` (e.g. :func:`slung.verify`'s
    report: the RK4 re-simulation of the plan's controls); None gives None."""
    if replay is None:
        return None
    times, states = (replay.times, replay.states) if hasattr(replay, "states") else replay
    times, states = np.asarray(times, float), np.asarray(states, float)
    nx = plan.scenario.system.nx
    if times.ndim != 1 or states.shape != (len(times), nx) or len(times) < 2:
        raise ValidationError("replay", f"needs times (T,) and states (T, {nx}) with T >= 2, "
                              f"got {times.shape} and {states.shape}")
    return curves_from_states(plan.scenario.system, times, states)


def uav_distances(curves: PlanCurves) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Pairwise UAV distances (T, n(n-1)/2) in m and the pairs (i, j), i < j."""
    n = curves.uav.shape[1]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    dist = np.stack([np.linalg.norm(curves.uav[:, i] - curves.uav[:, j], axis=-1) for i, j in pairs], axis=1)
    return dist, pairs


def clearances(plan, curves: PlanCurves) -> np.ndarray:
    """Exact signed distances (T, n, n_obs) in m from each cable cuboid to each obstacle (each
    moving obstacle where it is at each sample's time)."""
    return plan.scenario.distance_engine().distances(curves.payload, curves.eta, times=curves.times)


# ---- helpers --------------------------------------------------------------------------------------
def _colors(count: int) -> list[str]:
    return [f"C{i % 10}" for i in range(count)]


def _limit_lines(ax, values: Sequence[float] | np.ndarray, label: str) -> None:
    """Horizontal limit lines, one per distinct value, labelled once."""
    for k, value in enumerate(sorted(set(np.round(np.asarray(values, float), 12)))):
        ax.axhline(value, **LIMIT_STYLE, label=label if k == 0 else None)


def _instants(plan, count: int) -> np.ndarray:
    """``count`` equally spaced times from 0 to t_N (s) at which cables are drawn (none if 0)."""
    return np.linspace(0.0, plan.t_final, max(int(count), 0))


def _title(plan) -> str:
    opts = plan.options
    return (f"{plan.scenario.name}: {plan.status.value}, t_N = {plan.t_final:.2f} s "
            f"({opts.get('collision', '?')}, {opts.get('integrator', '?')}, N = {plan.nodes})")


def _stairs(ax, times: np.ndarray, values: np.ndarray, **style: Any) -> None:
    """Piecewise-constant node values (N,) on the intervals of ``times`` (N+1,)."""
    ax.step(times, np.append(values, values[-1]), where="post", **style)


# ---- obstacles ---------------------------------------------------------------------------------------
def ghost_times(times: np.ndarray, count: int = GHOSTS_MAX) -> np.ndarray:
    """At most ``count`` of ``times`` (s), evenly spread, the first and the last included: where
    a moving obstacle's swept positions are drawn."""
    times = np.asarray(times, float)
    if len(times) <= count:
        return times
    return times[np.unique(np.linspace(0, len(times) - 1, count).round().astype(int))]


def _draw_obstacles_3d(ax, obstacles, times: np.ndarray | Sequence[float] = ()) -> None:
    """Obstacles at t = 0; a moving one also as rings at ``times`` (s) and its centre's track."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for obs in obstacles:
        if isinstance(obs, Cylinder):
            theta, z = np.meshgrid(np.linspace(0, 2 * np.pi, 32), [obs.base, obs.top])
            x = obs.center[0] + obs.radius * np.cos(theta)
            y = obs.center[1] + obs.radius * np.sin(theta)
            ax.plot_surface(x, y, z, color=OBSTACLE_COLOR, alpha=0.35, linewidth=0, shade=True)
        elif isinstance(obs, Box):
            ax.add_collection3d(Poly3DCollection(_box_faces(obs), facecolor=OBSTACLE_COLOR,
                                                 alpha=0.3, edgecolor="0.3", linewidth=0.5))
        if obs.moving and len(times):
            _draw_sweep_3d(ax, obs, np.asarray(times, float))


def _draw_sweep_3d(ax, obs, times: np.ndarray) -> None:
    """A moving obstacle's outline (its top edge) at ``times`` and an arrow along its track."""
    theta = np.linspace(0, 2 * np.pi, 32)
    for t in times[1:]:
        moved = obs.at(t)
        if isinstance(moved, Cylinder):
            ring = np.stack([moved.center[0] + moved.radius * np.cos(theta),
                             moved.center[1] + moved.radius * np.sin(theta), np.full_like(theta, moved.top)])
        else:
            c, h = np.asarray(moved.center), np.asarray(moved.half_size)
            corners = [(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)]
            ring = np.array([[c[0] + sx * h[0], c[1] + sy * h[1], c[2] + h[2]] for sx, sy in corners]).T
        ax.plot(*ring, color="0.35", linestyle=":", linewidth=0.8)
    start, end = np.asarray(obs.geom_center), np.asarray(obs.at(times[-1]).geom_center)
    ax.quiver(*start, *(end - start), color="0.25", linewidth=1.0, arrow_length_ratio=0.15)


def _box_faces(box: Box) -> list[np.ndarray]:
    c, h = np.asarray(box.center), np.asarray(box.half_size)
    corners = c + h * np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]]
    return [corners[f] for f in faces]


def _footprint_patch(obs, **style: Any):
    """The obstacle's x-y outline as a patch: a disc or a rectangle."""
    if isinstance(obs, Cylinder):
        return Circle(obs.center, obs.radius, **style)
    corner = (obs.center[0] - obs.half_size[0], obs.center[1] - obs.half_size[1])
    return Rectangle(corner, 2 * obs.half_size[0], 2 * obs.half_size[1], **style)


def draw_obstacles_top(ax, obstacles, times: np.ndarray | Sequence[float] = ()) -> None:
    """Obstacles seen from above at t = 0 (discs and rectangles); a moving one also as dotted
    outlines at ``times`` (s) and an arrow from its t = 0 pose to its pose at the last time."""
    for obs in obstacles:
        if not isinstance(obs, (Cylinder, Box)):  # pragma: no cover - validation admits only the two kinds
            continue
        ax.add_patch(_footprint_patch(obs, facecolor=OBSTACLE_COLOR, edgecolor="0.3", alpha=0.6))
        if obs.moving and len(times):
            for t in np.asarray(times, float)[1:]:
                ax.add_patch(_footprint_patch(obs.at(t), **GHOST_STYLE))
            end = obs.at(float(times[-1])).geom_center
            ax.annotate("", xy=end[:2], xytext=obs.geom_center[:2],
                        arrowprops={"arrowstyle": "->", "color": "0.25", "linewidth": 1.0})


# ---- path views ----------------------------------------------------------------------------------------
def _draw_paths(ax, plan, curves: PlanCurves, instants: int, linestyle: str, label: str | None, dims: int) -> None:
    """Payload and UAV paths and cables at ``instants`` times; ``dims`` 3 (x, y, z) or 2 (x, y).
    ``label``: legend suffix (None: no legend entries)."""
    colors = _colors(curves.uav.shape[1])
    ax.plot(*curves.payload.T[:dims], color=PAYLOAD_COLOR, linestyle=linestyle, linewidth=1.8,
            label=None if label is None else f"payload{label}")
    for i, color in enumerate(colors):
        ax.plot(*curves.uav[:, i].T[:dims], color=color, linestyle=linestyle, linewidth=1.2,
                label=None if label is None else f"UAV {i + 1}{label}")
    picks = np.searchsorted(curves.times, _instants(plan, instants)).clip(0, len(curves.times) - 1)
    for k in picks:
        for i, color in enumerate(colors):
            seg = np.stack([curves.payload[k], curves.uav[k, i]])
            ax.plot(*seg.T[:dims], color="0.35", linestyle=linestyle, linewidth=0.7)
            ax.scatter(*curves.uav[k, i, :dims], color=color, s=14)
        ax.scatter(*curves.payload[k, :dims], color=PAYLOAD_COLOR, s=14)


def _draw_others(ax, plan, compare, replay: PlanCurves | None, samples: int, dims: int) -> list[PlanCurves]:
    """The comparison plan (dashed) and the replay (dotted); the curves drawn."""
    drawn = []
    if compare is not None:
        drawn.append(sample_curves(compare, samples))
        _draw_paths(ax, compare, drawn[-1], 0, "--", None, dims)
        ax.plot([], [], color="0.3", linestyle="--", label="compared plan")
    if replay is not None:
        drawn.append(replay)
        _draw_paths(ax, plan, replay, 0, ":", None, dims)
        ax.plot([], [], color="0.3", linestyle=":", label="replay")
    return drawn


def _draw_ends(ax, plan, dims: int) -> None:
    sc = plan.scenario
    for cfg, marker, label in ((sc.start, "o", "start"), (sc.goal, "*", "goal")):
        ax.scatter(*np.asarray(cfg.payload)[:dims], marker=marker, s=70, facecolor="white",
                   edgecolor=PAYLOAD_COLOR, zorder=5, label=label)


def _set_equal_3d(ax, points: np.ndarray, obstacles) -> None:
    """Equal axes around ``points`` (P, 3) and ``obstacles`` (moving ones: pass their swept poses too)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    for obs in obstacles:
        if isinstance(obs, Cylinder):
            lo = np.minimum(lo, [obs.center[0] - obs.radius, obs.center[1] - obs.radius, obs.base])
            hi = np.maximum(hi, [obs.center[0] + obs.radius, obs.center[1] + obs.radius, obs.top])
        else:
            c, h = np.asarray(obs.center), np.asarray(obs.half_size)
            lo, hi = np.minimum(lo, c - h), np.maximum(hi, c + h)
    span = np.maximum(hi - lo, 1e-3)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(span)


def _sweep_times(plan, instants: int) -> np.ndarray:
    """Where the 3-D view draws moving obstacles: at the cables' ``instants`` (the node times
    if none are drawn), and t_N."""
    times = _instants(plan, instants) if instants >= 2 else ghost_times(plan.times)
    return np.union1d(times, [0.0, plan.t_final])


def draw_paths_3d(ax, plan, *, compare=None, replay=None, instants: int = 4, samples: int = DEFAULT_SAMPLES) -> None:
    """Draw the 3-D view on a 3-D axes ``ax`` (see :func:`plot_paths_3d`)."""
    curves = sample_curves(plan, samples)
    sc = plan.scenario
    _draw_obstacles_3d(ax, sc.obstacles, _sweep_times(plan, instants))
    _draw_paths(ax, plan, curves, instants, "-", "", 3)
    others = _draw_others(ax, plan, compare, replay_curves(plan, replay), samples, 3)
    _draw_ends(ax, plan, 3)
    points = [np.concatenate([c.payload, c.uav.reshape(-1, 3)]) for c in (curves, *others)]
    _set_equal_3d(ax, np.concatenate(points), (*sc.obstacles, *sc.obstacles_at(plan.t_final)))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize="small")


def draw_top_view(ax, plan, *, compare=None, replay=None, instants: int = 4, samples: int = DEFAULT_SAMPLES) -> None:
    """Draw the top view (x-y) on ``ax`` (see :func:`plot_top_view`)."""
    curves = sample_curves(plan, samples)
    draw_obstacles_top(ax, plan.scenario.obstacles, ghost_times(plan.times))
    _draw_paths(ax, plan, curves, instants, "-", "", 2)
    _draw_others(ax, plan, compare, replay_curves(plan, replay), samples, 2)
    _draw_ends(ax, plan, 2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)


def plot_paths_3d(plan, path: str | os.PathLike | None = None, *, compare=None, replay=None,
                  instants: int = 4, samples: int = DEFAULT_SAMPLES) -> Figure:
    """3-D view: obstacles, payload (black) and UAV paths, cables at ``instants`` times
    (the paper's Fig. 3, 4). ``compare``: another plan of the same scenario, drawn dashed;
    ``replay``: a trajectory flown from this plan (see :func:`replay_curves`), dotted."""
    fig = Figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    draw_paths_3d(ax, plan, compare=compare, replay=replay, instants=instants, samples=samples)
    ax.set_title(_title(plan), fontsize="medium")
    return _finish(fig, path)


def plot_top_view(plan, path: str | os.PathLike | None = None, *, compare=None, replay=None,
                  instants: int = 4, samples: int = DEFAULT_SAMPLES) -> Figure:
    """Top view (x-y): obstacles as discs/rectangles, paths, cables at ``instants`` times
    (the paper's Fig. 15). ``compare``: another plan, dashed; ``replay``: dotted."""
    fig = Figure(figsize=(6.5, 6.0))
    ax = fig.add_subplot()
    draw_top_view(ax, plan, compare=compare, replay=replay, instants=instants, samples=samples)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(_title(plan), fontsize="medium")
    return _finish(fig, path)


# ---- time series of the sampled trajectory -------------------------------------------------------------
# each returns the curves of one panel: [(label, values (T,))], from curves of the plan or a replay
def _uav_distance_series(plan, curves: PlanCurves) -> list[tuple[str, np.ndarray]]:
    dist, pairs = uav_distances(curves)
    return [(f"UAV {i + 1}-{j + 1}", dist[:, k]) for k, (i, j) in enumerate(pairs)]


def _clearance_series(plan, curves: PlanCurves) -> list[tuple[str, np.ndarray]]:
    nearest = clearances(plan, curves).min(axis=2)
    return [(f"cable {i + 1}", nearest[:, i]) for i in range(nearest.shape[1])]


def _goal_series(plan, curves: PlanCurves) -> list[tuple[str, np.ndarray]]:
    return [("payload", np.linalg.norm(curves.payload - np.asarray(plan.scenario.goal.payload), axis=-1))]


def _velocity_series(plan, curves: PlanCurves) -> list[tuple[str, np.ndarray]]:
    return [(f"v_{axis}", curves.payload_velocity[:, k]) for k, axis in enumerate("xyz")]


def _swing_series(which: str):
    def series(plan, curves: PlanCurves) -> list[tuple[str, np.ndarray]]:
        angles = curves.alpha if which == "alpha" else curves.beta
        start = np.asarray(getattr(plan.scenario.start, which))
        return [(f"{which}_{i + 1}", np.degrees(angles[:, i] - start[i])) for i in range(angles.shape[1])]
    return series


def _draw_series(ax, plan, curves: PlanCurves, replay, series) -> None:
    """The plan's curves (solid) and, if given, the replay's (dotted, same colours)."""
    lines = series(plan, curves)
    colors = [PAYLOAD_COLOR] if len(lines) == 1 else _colors(len(lines))
    for (label, values), color in zip(lines, colors):
        ax.plot(curves.times, values, color=color, label=label)
    other = replay_curves(plan, replay)
    if other is not None:
        for (_, values), color in zip(series(plan, other), colors):
            ax.plot(other.times, values, color=color, linestyle=":")
        ax.plot([], [], color="0.3", linestyle=":", label="replay")


def draw_uav_distances(ax, plan, curves: PlanCurves, replay=None) -> None:
    """Pairwise UAV distances (m) against d_u."""
    _draw_series(ax, plan, curves, replay, _uav_distance_series)
    _limit_lines(ax, [plan.scenario.limits.uav_separation_min], "d_u")
    ax.set_ylabel("UAV distance (m)")
    ax.legend(fontsize="small")


def draw_clearance(ax, plan, curves: PlanCurves, replay=None) -> None:
    """Each cable cuboid's distance (m) to its nearest obstacle (exact geometry) against d_s."""
    ax.set_ylabel("clearance to obstacles (m)")
    if not plan.scenario.obstacles:
        ax.text(0.5, 0.5, "no obstacles", ha="center", va="center", transform=ax.transAxes)
        return
    _draw_series(ax, plan, curves, replay, _clearance_series)
    _limit_lines(ax, [plan.scenario.limits.obstacle_clearance_min], "d_s")
    ax.legend(fontsize="small")


def draw_goal_distance(ax, plan, curves: PlanCurves, replay=None) -> None:
    """Payload distance to the goal (m)."""
    _draw_series(ax, plan, curves, replay, _goal_series)
    ax.set_ylabel("payload to goal (m)")
    if replay is not None:
        ax.legend(fontsize="small")


def draw_payload_velocity(ax, plan, curves: PlanCurves, replay=None) -> None:
    """Payload velocity components (m/s) against their per-axis limits."""
    _draw_series(ax, plan, curves, replay, _velocity_series)
    vmax = np.asarray(plan.scenario.limits.payload_velocity_max)
    _limit_lines(ax, np.concatenate([vmax, -vmax]), "limit")
    ax.set_ylabel("payload velocity (m/s)")
    ax.legend(fontsize="small", ncol=2)


def draw_swing(ax, plan, curves: PlanCurves, which: str, replay=None) -> None:
    """Deviation (deg) of alpha_i or beta_i (``which``) from its start value against the range."""
    sc = plan.scenario
    _draw_series(ax, plan, curves, replay, _swing_series(which))
    ranges = np.degrees(np.asarray(sc.alpha_range if which == "alpha" else sc.beta_range))
    _limit_lines(ax, np.concatenate([ranges, -ranges]), "range")
    ax.set_ylabel(f"{which} - {which}(0) (deg)")
    ax.legend(fontsize="small", ncol=2)


# ---- time series of the controls --------------------------------------------------------------------
def _thrust_parts(plan) -> tuple[np.ndarray, np.ndarray]:
    """Vertical thrust (N, n) and the larger horizontal component max(|u_x|, |u_y|) (N, n), in N."""
    u = np.asarray(plan.controls, float).reshape(plan.nodes, -1, 3)
    return u[..., 2], np.max(np.abs(u[..., :2]), axis=-1)


def draw_thrusts(ax, plan) -> None:
    """Thrusts (N): u_z (solid) and max(|u_x|, |u_y|) (dotted) per UAV, with their bounds."""
    sc = plan.scenario
    uz, uxy = _thrust_parts(plan)
    for i, color in enumerate(_colors(uz.shape[1])):
        _stairs(ax, plan.times, uz[:, i], color=color, label=f"u_z,{i + 1}")
        _stairs(ax, plan.times, uxy[:, i], color=color, linestyle=":", label=f"|u_xy|,{i + 1}")
    lo, hi = sc.thrust_bounds()
    _limit_lines(ax, np.concatenate([hi[2::3], lo[2::3], hi[0::3]]), "bounds")
    ax.set_ylabel("thrust (N)")
    ax.legend(fontsize="x-small", ncol=2)


def draw_tilt(ax, plan) -> None:
    """Thrust tilt from vertical (deg, the paper's attitude bound) against tilt_max."""
    u = np.asarray(plan.controls, float).reshape(plan.nodes, -1, 3)
    tilt = np.degrees(np.arctan2(np.linalg.norm(u[..., :2], axis=-1), u[..., 2]))
    for i, color in enumerate(_colors(tilt.shape[1])):
        _stairs(ax, plan.times, tilt[:, i], color=color, label=f"UAV {i + 1}")
    _limit_lines(ax, [math.degrees(plan.scenario.limits.tilt_max)], "tilt max")
    ax.set_ylabel("thrust tilt (deg)")
    ax.legend(fontsize="small")


def draw_tensions(ax, plan) -> None:
    """Cable tensions (N) at the nodes, held over each interval, against T_min."""
    tensions = np.asarray(plan.tensions, float)
    for i, color in enumerate(_colors(tensions.shape[1])):
        _stairs(ax, plan.times, tensions[:, i], color=color, label=f"T_{i + 1}")
    _limit_lines(ax, [plan.scenario.limits.tension_min], "T_min")
    ax.set_ylabel("cable tension (N)")
    ax.legend(fontsize="small")


# ---- figures of time series ------------------------------------------------------------------------------
def _series_figure(plan, panels, path, samples: int, replay=None) -> Figure:
    """One column of panels sharing t; each panel is ``draw(ax, plan, curves, replay)`` or, for
    the controls, ``draw(ax, plan)`` (``curves`` None)."""
    fig = Figure(figsize=(6.5, 2.8 * len(panels) + 0.6))
    axes = fig.subplots(len(panels), 1, squeeze=False, sharex=True).reshape(-1)
    curves = sample_curves(plan, samples)
    for ax, (draw, uses_curves) in zip(axes, panels):
        draw(ax, plan, curves, replay) if uses_curves else draw(ax, plan)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(_title(plan), fontsize="medium")
    fig.tight_layout()
    return _finish(fig, path)


def plot_uav_distances(plan, path: str | os.PathLike | None = None, *, replay=None,
                       samples: int = DEFAULT_SAMPLES) -> Figure:
    """Inter-UAV distances over time with d_u (the paper's Fig. 10a, 16a)."""
    return _series_figure(plan, [(draw_uav_distances, True)], path, samples, replay)


def plot_clearance(plan, path: str | os.PathLike | None = None, *, replay=None,
                   samples: int = DEFAULT_SAMPLES) -> Figure:
    """Cable cuboid to nearest obstacle (exact cylinders/boxes) over time with d_s."""
    return _series_figure(plan, [(draw_clearance, True)], path, samples, replay)


def plot_goal_distance(plan, path: str | os.PathLike | None = None, *, replay=None,
                       samples: int = DEFAULT_SAMPLES) -> Figure:
    """Payload distance to the goal over time (the paper's Fig. 10b)."""
    return _series_figure(plan, [(draw_goal_distance, True)], path, samples, replay)


def plot_payload_velocity(plan, path: str | os.PathLike | None = None, *, replay=None,
                          samples: int = DEFAULT_SAMPLES) -> Figure:
    """Payload velocity over time with its per-axis limits (the paper's Fig. 10c, 16c)."""
    return _series_figure(plan, [(draw_payload_velocity, True)], path, samples, replay)


def plot_swing_angles(plan, path: str | os.PathLike | None = None, *, replay=None,
                      samples: int = DEFAULT_SAMPLES) -> Figure:
    """alpha_i and beta_i (deviation from the start) over time with their ranges (Fig. 10d, 16d)."""
    panels = [(lambda ax, p, c, r: draw_swing(ax, p, c, "alpha", r), True),
              (lambda ax, p, c, r: draw_swing(ax, p, c, "beta", r), True)]
    return _series_figure(plan, panels, path, samples, replay)


def plot_thrusts_tensions(plan, path: str | os.PathLike | None = None) -> Figure:
    """Thrusts with their bounds, thrust tilt with tilt_max, cable tensions with T_min."""
    return _series_figure(plan, [(draw_thrusts, False), (draw_tilt, False), (draw_tensions, False)],
                          path, DEFAULT_SAMPLES)


# ---- summary --------------------------------------------------------------------------------------------
def _draw_info(ax, plan, curves: PlanCurves, replay: PlanCurves | None) -> None:
    """A text panel: solver figures and the smallest distances (of the replay too, if given)."""
    s = plan.stats
    lines = [f"status: {plan.status.value}", f"t_N = {plan.t_final:.3f} s",
             f"iterations: {s.get('iterations', '?')}",
             f"build {float(s.get('build_time_s', 0.0)):.2f} s, solve {float(s.get('solve_time_s', 0.0)):.2f} s",
             f"d_u {plan.scenario.limits.uav_separation_min} m, d_s {plan.scenario.limits.obstacle_clearance_min} m"]
    for name, c in (("plan", curves), ("replay", replay)):
        if c is None:
            continue
        text = f"{name}: min UAV distance {uav_distances(c)[0].min():.3f} m"
        if plan.scenario.obstacles:
            text += f",\n  min clearance {clearances(plan, c).min():.3f} m"
        goal = np.linalg.norm(c.payload[-1] - np.asarray(plan.scenario.goal.payload))
        lines.append(text + f",\n  payload ends {goal:.3f} m from the goal")
    ax.text(0.02, 0.98, "\n".join(lines), ha="left", va="top", family="monospace",
            fontsize="small", transform=ax.transAxes)
    ax.set_axis_off()


def plot_plan(plan, path: str | os.PathLike | None = None, *, compare=None, replay=None, instants: int = 4,
              samples: int = DEFAULT_SAMPLES) -> Figure:
    """One summary figure: 3-D and top views, then every time series and a text panel.

    ``compare``: another plan drawn dashed in the path views; ``replay``: a trajectory flown or
    simulated from this plan (``(times, states)`` or an object with both, e.g. the
    :func:`slung.verify` report), drawn dotted in the path views and the state panels."""
    fig = Figure(figsize=(24.0, 14.0))
    grid = fig.add_gridspec(3, 5, height_ratios=[1.6, 1.0, 1.0])
    other = replay_curves(plan, replay)
    draw_paths_3d(fig.add_subplot(grid[0, 0:3], projection="3d"), plan, compare=compare, replay=replay,
                  instants=instants, samples=samples)
    draw_top_view(fig.add_subplot(grid[0, 3:5]), plan, compare=compare, replay=replay,
                  instants=instants, samples=samples)
    curves = sample_curves(plan, samples)
    panels = [
        (grid[1, 0], lambda ax: draw_uav_distances(ax, plan, curves, replay)),
        (grid[1, 1], lambda ax: draw_clearance(ax, plan, curves, replay)),
        (grid[1, 2], lambda ax: draw_goal_distance(ax, plan, curves, replay)),
        (grid[1, 3], lambda ax: draw_payload_velocity(ax, plan, curves, replay)),
        (grid[2, 0], lambda ax: draw_swing(ax, plan, curves, "alpha", replay)),
        (grid[2, 1], lambda ax: draw_swing(ax, plan, curves, "beta", replay)),
        (grid[2, 2], lambda ax: draw_thrusts(ax, plan)),
        (grid[2, 3], lambda ax: draw_tilt(ax, plan)),
        (grid[2, 4], lambda ax: draw_tensions(ax, plan)),
    ]
    for cell, draw in panels:
        ax = fig.add_subplot(cell)
        draw(ax)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("t (s)")
    _draw_info(fig.add_subplot(grid[1, 4]), plan, curves, other)
    fig.suptitle(_title(plan) + ("  (dotted: replay)" if other is not None else ""), fontsize="large")
    fig.tight_layout()
    return _finish(fig, path)
