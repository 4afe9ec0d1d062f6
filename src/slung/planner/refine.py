"""Success means verified: the dense check at a solution, and re-solves that tighten where it fails.

The NLP holds obstacle clearance and the floor at the nodes, and the other path limits at a few
points between them; :func:`slung.verify` re-simulates the plan densely and measures every
limit on the true geometry. A solved plan that fails it is planned again, warm-started from
itself, with the margin of each failed check raised by what it missed plus a step
(:data:`STEPS`): an obstacle left out of the NLP that the plan hits is put back, obstacle
clearance raises ``clearance_margin``, the floor puts the payload's floor bound into the NLP
(planner option ``floor="auto"``) and then raises ``floor_margin``, UAV separation
``separation_margin``, tension ``tension_margin``, payload speed ``velocity_margin`` and the
swing ranges ``angle_margin``; these margins are global parameters and bounds (the NLP's
structure and the built planner stay the same), so such a refinement costs one warm solve. A
plan whose open-loop re-simulation drifts from its nodes (the transcription's error, amplified
by the swinging system over a long plan) gets one more RK4 sub-step per interval (``steps``:
a new NLP shape, built once). A plan that still fails after :data:`MAX_REFINEMENTS` rounds, or fails a
check nothing covers (thrust and tilt, which are exact at the nodes), or runs out of
time, is returned with status ``unverified`` and a message naming the failed checks.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from slung.planner.result import Plan, PlanStatus
from slung.verification import Check, Report, verify

MAX_REFINEMENTS = 3

#: check name -> (planner option it raises, extra step beyond the shortfall, in the option's unit)
STEPS: dict[str, tuple[str, float]] = {
    "obstacle_clearance_min": ("clearance_margin", 0.01),
    "floor_clearance_min": ("floor_margin", 0.01),
    "uav_separation_min": ("separation_margin", 0.01),
    "tension_min": ("tension_margin", 0.05),
    "payload_speed_max": ("velocity_margin", 0.01),
    "swing_range_excess": ("angle_margin", 0.005),
}

#: checks of the transcription's accuracy: refined with one more RK4 sub-step per interval
ACCURACY = ("payload_node_error", "payload_goal_error", "interval_defect_max")

# solve(kept, guess, opts) -> Plan: one warm re-solve of the caller's problem
Solve = Callable[[list[int], dict[str, Any], dict[str, Any]], Plan]


def verified(result: Plan, kept: list[int], opts: dict[str, Any], solve: Solve, spent: Callable[[], bool],
             warm_start: Callable[[Plan], dict[str, Any]], first_guess: dict[str, Any]) -> Plan:
    """``result`` if it is not a success or passes :func:`slung.verify`; else the plan refined
    until it does (``solve`` re-plans with new obstacles/options; ``spent`` says the time limit
    ran out), or an ``unverified`` plan. Each re-plan starts from the plan it refines, except
    when the floor enters the NLP: a plan below the floor lies in the wrong basin (under an
    obstacle that stands on the floor), so that one starts from ``first_guess`` again. Adds
    ``verified``, ``refinements`` and ``verify_time_s`` to the stats; iterations and times add
    up every solve."""
    rounds: list[dict[str, Any]] = []
    checked = 0.0
    while result.success:
        t0 = time.perf_counter()
        report = verify(result, substeps=int(opts["verify_substeps"]))
        checked += time.perf_counter() - t0
        if report.ok:
            return _with_stats(result, True, rounds, checked)
        change = tightened(report, kept, opts)
        why = _names(report.failed)
        if change is None:
            return _unverified(result, f"no margin covers the failed check(s) {why}", rounds, checked)
        if len(rounds) >= MAX_REFINEMENTS:
            return _unverified(result, f"still failing {why} after {len(rounds)} refinement(s)", rounds, checked)
        if spent():
            return _unverified(result, f"time limit reached while refining {why}", rounds, checked)
        kept, opts, what = change
        rounds.append({"failed": [c.name for c in report.failed], **what})
        again = solve(kept, first_guess if "floor" in what else warm_start(result), opts)
        result = added_up(again, result)
    return _with_stats(result, False, rounds, checked)


def tightened(report: Report, kept: list[int], opts: dict[str, Any]
              ) -> tuple[list[int], dict[str, Any], dict[str, Any]] | None:
    """``(kept, opts, what changed)`` for the next solve, or None when no failed check has a
    margin to raise (those without one are left to the next solve's plan)."""
    kept, opts = list(kept), dict(opts)
    what: dict[str, Any] = {}
    for check in report.failed:
        if check.name == "obstacle_clearance_min":
            hit = _obstacles_hit(report, check.limit - check.tolerance)
            missing = [k for k in hit if k not in kept]
            if missing:
                kept = sorted(kept + missing)
                what["obstacles_added"] = missing
                continue
        if check.name == "floor_clearance_min" and opts["floor"] != "on":
            opts["floor"] = what["floor"] = "on"  # the floor enters the NLP (planner.floor)
            continue
        if check.name in ACCURACY and "steps" not in what:
            # the transcription's error, amplified open loop: finer RK4 sub-steps (a new NLP shape)
            opts["steps"] = what["steps"] = int(opts["steps"]) + 1
            continue
        if check.name not in STEPS:
            continue
        option, step = STEPS[check.name]
        opts[option] = float(opts[option]) + max(-check.margin, 0.0) + step
        what[option] = opts[option]
    return (kept, opts, what) if what else None


def _obstacles_hit(report: Report, limit: float) -> list[int]:
    """Obstacles some cable body comes closer to than ``limit`` (m) on the dense trajectory."""
    if not report.clearance.size:
        return []
    return [int(k) for k in np.flatnonzero(report.clearance.min(axis=(0, 1)) < limit)]


def _names(checks: list[Check]) -> str:
    return ", ".join(f"{c.name} ({c.value:.4g} {c.unit} against {c.sense} {c.limit:.4g}, {c.where})" for c in checks)


def added_up(again: Plan, before: Plan) -> Plan:
    """``again`` with the iterations and times of the solves that came ``before`` it in one call
    added to its own."""
    for key in ("iterations", "ipopt_time_s", "solve_time_s", "prepare_time_s", "build_time_s"):
        again.stats[key] = again.stats.get(key, 0) + before.stats.get(key, 0)
    again.stats["built_now"] = bool(again.stats.get("built_now")) or bool(before.stats.get("built_now"))
    return again


def _with_stats(result: Plan, ok: bool, rounds: list[dict[str, Any]], checked: float) -> Plan:
    result.stats.update({"verified": ok, "refinements": len(rounds), "verify_time_s": checked})
    if rounds:
        result.stats["refined"] = rounds
    return result


def _unverified(result: Plan, why: str, rounds: list[dict[str, Any]], checked: float) -> Plan:
    plan = dataclasses.replace(result, status=PlanStatus.UNVERIFIED,
                               message=f"the solved plan fails verify: {why} ({result.message})")
    return _with_stats(plan, False, rounds, checked)
