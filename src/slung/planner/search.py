"""Global quality: plan from several topologically distinct guesses and keep the fastest verified plan.

IPOPT finds a local optimum near its guess. The straight-line guess runs through the obstacles
between start and goal, and which side of each the solver then pushes the system decides the
plan's homotopy class: sometimes a slow detour, sometimes a local infeasibility (an obstacle
that stands on the floor can only be passed over it or around it, never under it). So
:func:`slung.plan` also starts from detours of the straight line, each a smooth bump that passes
the obstacles in the corridor over them, to their left or to their right: with ``search="auto"``
(the default) only when the straight line fails, with ``"best"`` (:func:`slung.plan_best`)
always, keeping the fastest plan that succeeds (every success is verified,
:mod:`slung.planner.refine`). ``"random"`` guesses are bumps of random direction and size, the
restarts a user would try.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from slung.choices import SEARCHES
from slung.errors import ValidationError
from slung.planner.collision import obstacle_cylinder
from slung.planner.floor import deepest_reach
from slung.planner.guess import straight_line_guess, time_lower_bound
from slung.planner.result import Plan

#: the detours tried after the straight line, in order
DETOURS = ("over", "left", "right")


def check_search(search: str, restarts: int) -> None:
    """A :class:`ValidationError` naming ``search`` or ``restarts`` for a bad value."""
    if search not in SEARCHES:
        raise ValidationError("search", f"must be one of {', '.join(SEARCHES)}, got {search!r}")
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 0:
        raise ValidationError("restarts", f"must be an integer >= 0, got {restarts!r}")


def search_plans(scenario, nodes: int, search: str, attempt: Callable[[dict[str, Any]], Plan],
                 spent: Callable[[], bool], obstacles_for: Callable[[dict[str, Any]], list[int]],
                 restarts: int = 0, seed: int = 0, start: np.ndarray | None = None) -> Plan:
    """The straight line, then (``search="auto"``: only if it fails) the detours and ``restarts``
    random ones, each planned by ``attempt``; with ``"auto"`` the first success, with ``"best"``
    the fastest. Without a success, the straight line's plan. ``obstacles_for(guess)`` gives the
    obstacles a guess would keep: the detours share their union (one problem shape, one build).
    Stops when ``spent()``. ``stats["search"]`` lists each attempt when there was more than one.
    ``start`` (nx,): the state planned from (default the scenario's start at rest)."""
    started = time.perf_counter()
    first = attempt(straight_line_guess(scenario, nodes, start))
    if search == "auto" and (first.success or spent()):
        return first
    rng = np.random.default_rng(seed)
    names = list(DETOURS) + ["random"] * int(restarts)
    guesses: list[tuple[str, dict[str, Any]]] = []
    for name in names:
        guess = detour_guess(scenario, nodes, name, rng, start)
        if guess is not None:  # else no obstacle to pass that way
            guesses.append((name, guess))
    union = sorted({k for _, g in guesses for k in obstacles_for(g)})
    attempts = [_summary("straight", first, time.perf_counter() - started)]
    best = first if first.success else None
    for name, guess in guesses:
        if spent():
            break
        guess["kept_obstacles"] = np.asarray(union, int)
        t0 = time.perf_counter()
        result = attempt(guess)
        attempts.append(_summary(name, result, time.perf_counter() - t0))
        if result.success and (best is None or result.t_final < best.t_final):
            best = result
            if search == "auto":
                break
    chosen = best or first
    chosen.stats["search"] = attempts
    chosen.stats["search_time_s"] = time.perf_counter() - started
    return chosen


def _summary(guess: str, result: Plan, wall: float) -> dict[str, Any]:
    return {"guess": guess, "status": result.status.value, "t_final": float(result.t_final),
            "iterations": int(result.stats.get("iterations", 0)), "wall_s": wall}


def detour_guess(scenario, nodes: int, kind: str, rng: np.random.Generator | None = None,
                 start: np.ndarray | None = None) -> dict[str, Any] | None:
    """The straight-line guess bent by ``offset (3,) sin(pi s)`` (m) at path parameter s, with
    the time law stretched for its length: ``"over"`` lifts it above the tallest obstacle near
    the line, ``"left"`` / ``"right"`` push it past the corridor's obstacles sideways,
    ``"random"`` picks a direction and size at random. None when ``kind`` has no obstacle to
    pass (its guess would be the straight line); ``"straight"`` is the straight line. From
    ``start`` (nx,) when given, else the scenario's start at rest."""
    base = straight_line_guess(scenario, nodes, start)
    if kind == "straight":
        return base
    p0 = np.asarray(base["states"], float)[0, :3]
    offset = _offset(scenario, kind, rng or np.random.default_rng(0), p0)
    if offset is None:
        return None
    return _bent(scenario, base, offset, nodes, p0, start)


def _corridor(scenario, p0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, list[int]]:
    """``(start (3,), horizontal unit side vector (3,), reach (m), obstacles near the line)``:
    the obstacles whose footprint comes within the formation's horizontal reach of the segment
    from the payload's start ``p0`` (3,) to the goal."""
    p1 = np.asarray(scenario.goal.payload, float)
    d = p1 - p0
    horizontal = np.array([d[0], d[1], 0.0])
    side = np.array([-horizontal[1], horizontal[0], 0.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
    reach = _formation_reach(scenario)
    near = [k for k, o in enumerate(scenario.obstacles) if _footprint_gap(o, p0, p1) < reach]
    return p0, side, reach, near


def _formation_reach(scenario) -> float:
    """How far (m) the system reaches horizontally from the payload: the longest cable's
    horizontal span plus the cable body's half width and the clearance."""
    sys, lim = scenario.system, scenario.limits
    beta_lo = np.asarray(scenario.start.beta) - np.asarray(scenario.beta_range)
    span = np.max(np.asarray(sys.cable_length) * np.cos(np.clip(beta_lo, 0.0, np.pi / 2)))
    return float(span + scenario.body.half_width + scenario.body.end_margin + lim.obstacle_clearance_min)


def _footprint_gap(obstacle, p0: np.ndarray, p1: np.ndarray) -> float:
    """Horizontal distance (m) from the segment p0-p1 to the obstacle's footprint (its centre
    distance less its horizontal radius)."""
    centre, radius = _footprint(obstacle)
    a, b = p0[:2], p1[:2]
    ab = b - a
    t = float(np.clip(np.dot(centre - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(centre - (a + t * ab)) - radius)


def _footprint(obstacle) -> tuple[np.ndarray, float]:
    """Centre (2,) and radius (m) of the vertical cylinder standing for the obstacle."""
    cx, cy, radius, _, _ = obstacle_cylinder(obstacle)
    return np.array([cx, cy]), float(radius)


def _offset(scenario, kind: str, rng: np.random.Generator, p0: np.ndarray) -> np.ndarray | None:
    p0, side, reach, near = _corridor(scenario, p0)
    if not near:
        return None
    if kind == "over":
        # the whole system above the tallest obstacle: the payload's cable bodies clear its top
        low = min(p0[2], scenario.goal.payload[2])
        lift = max(obstacle_cylinder(scenario.obstacles[k])[4] for k in near) + deepest_reach(scenario) \
            + scenario.limits.obstacle_clearance_min + 0.2 - low
        return np.array([0.0, 0.0, lift]) if lift > 0 else None
    if kind in ("left", "right"):
        sign = 1.0 if kind == "left" else -1.0
        # the farthest extent of a near obstacle on that side, plus the formation's reach
        extent = max(sign * float(np.dot(_footprint(scenario.obstacles[k])[0] - p0[:2], side[:2]))
                     + _footprint(scenario.obstacles[k])[1] for k in near)
        return sign * side * (max(extent, 0.0) + reach + 0.1)
    direction = rng.normal(size=3)
    direction[2] = abs(direction[2])  # never towards the floor
    return direction / np.linalg.norm(direction) * rng.uniform(0.3, 1.5) * reach


def _bent(scenario, base: dict[str, Any], offset: np.ndarray, nodes: int, p0: np.ndarray,
          start: np.ndarray | None) -> dict[str, Any]:
    """``base`` with its payload path bent by ``offset sin(pi s)`` and its time law stretched so
    the bent path keeps within the per-axis velocity limit (peak 1.5 x the mean, as the base);
    its first node stays ``base``'s (the state planned from)."""
    sys = scenario.system
    tau = np.linspace(0.0, 1.0, nodes + 1)
    s, ds = 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2  # ds / dtau
    p1 = np.asarray(scenario.goal.payload, float)
    dpath = (p1 - p0)[None] + np.pi * np.cos(np.pi * s)[:, None] * offset[None]  # d payload / ds
    v_max = np.asarray(scenario.limits.payload_velocity_max)
    peak = float(np.max(np.abs(dpath) / v_max[None]) * 1.5)  # s along the path, per unit tau
    t_final = max(peak, 1.5 * time_lower_bound(scenario, start), 0.5)
    states = np.array(base["states"], float)
    nq = sys.nq
    states[:, :3] = p0 + s[:, None] * (p1 - p0) + np.sin(np.pi * s)[:, None] * offset
    states[:, nq: nq + 3] = dpath * (ds / t_final)[:, None]
    states[:, nq + 3:] *= float(base["t_final"]) / t_final  # the angles' rates on the new time law
    states[0] = base["states"][0]
    return {"t_final": t_final, "states": states, "controls": np.asarray(base["controls"], float)}
