"""Rewards, constraint costs and terminations of the track and reach tasks (batched).

Reward terms (per step, in ``info["reward_terms"]``; their sum is the reward):

* track: ``tracking = -w_track |p - p_ref| dt``, ``uav_tracking = -w_uav mean_i |xi_i - xi_ref_i| dt``,
  ``swing = -(w_swing s + w_swing_sq s^2) dt`` with ``s = max_i angle(eta_i, eta_ref_i)`` (the cable
  directions against the plan's);
* reach: ``goal = -w_goal |p - goal| dt`` and ``success = success_bonus`` on arrival;
* both: ``action = -w_action mean(a^2) dt`` and ``failure = -failure_penalty`` when a failure
  (any termination but success) ends the episode.

Constraint costs (>= 0, in ``info["costs"]``, their sum in ``info["cost"]``), the planner's
constraints measured on the flown state: ``clearance = max(0, d_s - (c - half_width))`` with c
the smallest cable-obstacle distance (the cable body's half width as in the planner),
``tension = sum_i max(0, T_min - T_i)`` (N), ``separation = max(0, d_u - min UAV distance)`` (m),
``swing = sum_i excess of |alpha_i - alpha_i0|, |beta_i - beta_i0| over the scenario's ranges``
(rad).

Terminations (``info["termination"]``): "collision", "tension_lost" (a cable slack for longer
than ``tension_lost_time``), "swing" (a cable angle beyond ``swing_max_deg`` from its start),
"separation" (UAVs closer than ``separation_min_factor d_u``), "divergence" (non-finite state,
payload beyond ``divergence_distance`` or faster than ``divergence_speed``), and for reach
"success". Truncation at the time limit.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from slung._reduce import max_last, min_last

# termination codes: REASONS[code]; 0 = the episode goes on
REASONS = ("", "divergence", "collision", "tension_lost", "swing", "separation", "success")
SUCCESS = REASONS.index("success")


def angle_excess(snap, scenario) -> tuple[np.ndarray, np.ndarray]:
    """Deviation (B, n) of the cable angles from the start angles beyond the scenario's ranges
    (rad, >= 0), and the largest deviation itself (B,) in rad. Computed once per snapshot."""
    cached = getattr(snap, "_angle_excess", None)
    if cached is not None:
        return cached
    a0, b0, ar, br = _angles(scenario)
    da = np.abs(np.remainder(snap.alpha - a0 + math.pi, 2 * math.pi) - math.pi)
    db = np.abs(snap.beta - b0)
    result = (np.maximum(da - ar, 0) + np.maximum(db - br, 0), max_last(np.maximum(da, db)))
    snap._angle_excess = result
    return result


@functools.lru_cache(maxsize=64)
def _angles(scenario) -> tuple[np.ndarray, ...]:
    return (np.asarray(scenario.start.alpha), np.asarray(scenario.start.beta),
            np.asarray(scenario.alpha_range), np.asarray(scenario.beta_range))


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def swing_from_plan(snap, ref: dict) -> np.ndarray:
    """The largest angle (B,) rad between a flown cable direction (payload -> UAV) and the
    planned one; ``ref`` holds the planned ``payload`` (B, 3) and ``uav`` (B, n, 3) now."""
    flown = snap.uav - snap.payload[:, None]
    planned = ref["uav"] - ref["payload"][:, None]
    cos = np.einsum("bni,bni->bn", flown, planned) / np.maximum(_norm(flown) * _norm(planned), 1e-12)
    # arccos falls monotonically: the largest angle is that of the smallest cosine
    return np.arccos(np.clip(min_last(cos), -1.0, 1.0))


def costs(snap, scenario) -> dict[str, np.ndarray]:
    """Constraint costs (B,) per term (see the module docstring)."""
    lim, body = scenario.limits, scenario.body
    excess, _ = angle_excess(snap, scenario)
    margin = snap.clearance - body.half_width
    return {
        "clearance": np.where(np.isfinite(margin), np.maximum(lim.obstacle_clearance_min - margin, 0.0), 0.0),
        "tension": np.maximum(lim.tension_min - snap.tension, 0.0).sum(axis=-1),
        "separation": np.maximum(lim.uav_separation_min - snap.separation, 0.0),
        "swing": excess.sum(axis=-1),
    }


def terminations(snap, scenario, config, slack_time: np.ndarray, reach: bool) -> np.ndarray:
    """Why each copy ends now: codes (B,) into :data:`REASONS` (0 = it goes on; the first
    reason in that order wins)."""
    start, goal = np.asarray(scenario.start.payload), np.asarray(scenario.goal.payload)
    finite = np.isfinite(snap.payload).all(axis=-1) & np.isfinite(snap.uav).all(axis=(-1, -2))
    dist_goal = _norm(snap.payload - goal)
    far = np.minimum(_norm(snap.payload - start), dist_goal)
    speed = _norm(snap.payload_vel)
    _, swing = angle_excess(snap, scenario)
    checks = [
        ~finite | ~(far <= config.divergence_distance) | ~(speed <= config.divergence_speed),
        snap.collided,
        (slack_time > config.tension_lost_time).any(axis=-1),
        swing > math.radians(config.swing_max_deg),
        snap.separation < config.separation_min_factor * scenario.limits.uav_separation_min,
    ]
    if reach:
        checks.append((dist_goal <= config.goal_tolerance) & (speed <= config.goal_speed))
    code = np.zeros(len(snap.payload), dtype=np.int64)
    for value in range(len(checks), 0, -1):  # the lowest code wins
        flags = checks[value - 1]
        if flags.any():
            code[flags] = value
    return code


def rewards(snap, scenario, config, action: np.ndarray, ended: np.ndarray, ref: dict | None) -> dict[str, np.ndarray]:
    """Reward terms (B,) per name (see the module docstring) given the termination codes
    ``ended`` (B,) of :func:`terminations`; ``ref`` holds ``payload`` (B, 3)
    and ``uav`` (B, n, 3) of the plan now (and optionally their ``swing`` (B,) rad) (track
    task) or is None (reach)."""
    dt = config.control_dt
    B = len(snap.payload)
    terms: dict[str, np.ndarray] = {}
    if ref is not None:
        terms["tracking"] = -config.w_track * dt * _norm(snap.payload - ref["payload"])
        terms["uav_tracking"] = -config.w_uav * dt * _norm(snap.uav - ref["uav"]).mean(axis=-1)
        swing = ref["swing"] if "swing" in ref else swing_from_plan(snap, ref)
        terms["swing"] = -dt * (config.w_swing + config.w_swing_sq * swing) * swing
    else:
        goal = np.asarray(scenario.goal.payload)
        terms["goal"] = -config.w_goal * dt * _norm(snap.payload - goal)
        terms["success"] = np.where(ended == SUCCESS, config.success_bonus, 0.0)
    flat = action.reshape(B, -1)
    terms["action"] = -config.w_action * dt / flat.shape[1] * np.einsum("bi,bi->b", flat, flat)
    terms["failure"] = np.where((ended > 0) & (ended != SUCCESS), -config.failure_penalty, 0.0)
    if not np.isfinite(sum(terms.values())).all():  # a diverged state must not poison the learner
        for key, value in terms.items():
            terms[key] = np.nan_to_num(value, nan=-config.failure_penalty, posinf=0.0, neginf=-config.failure_penalty)
    return terms
