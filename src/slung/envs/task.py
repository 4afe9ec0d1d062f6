"""Rewards, constraint costs, terminations and the delivery test of the track and reach tasks (batched).

Reward (``config.reward``; per step, the terms in ``info["reward_terms"]``, their sum is the
reward). With ``e`` the payload's distance to its planned place now, ``e_u`` the UAVs' mean
distance to theirs, ``d`` the payload's distance to the goal, ``D = max(|goal - start|, 0.5 m)``,
``dt`` the control period and ``L = track_scale``:

* ``"progress"`` (default): every dense term but the action penalty is >= 0, so that each step
  flown is worth more than a failure, and the sum over an episode is on the scale of the
  one-off terms (a 10 s paper-sim2 episode tracked well pays ~15, a delivery 10, a failure -10):

  - track: ``tracking = w_track dt exp(-e / L)``, ``uav_tracking = w_uav dt exp(-e_u / L)``;
  - reach: ``goal = w_goal dt exp(-d / L)``;
  - both: ``progress = w_progress (d_prev - d) / D`` (the approach to the goal this step; it
    sums to ``w_progress (1 - d_end / D)`` over an episode from the start), clipped to
    ``+-w_progress divergence_speed dt / D``;
  - both: ``success = success_bonus`` when the episode succeeds (``info["is_success"]``), in
    reach, which ends at arrival, plus the most the dense terms could still have paid until the
    time limit (arriving early never costs);
* ``"legacy"`` (the earlier default, penalties only): track ``tracking = -w_track e dt``,
  ``uav_tracking = -w_uav e_u dt``; reach ``goal = -w_goal d dt`` and ``success = success_bonus``
  on arrival; each dense error counted up to 10 m;
* both rewards: ``swing = -(w_swing s + w_swing_sq s^2) dt`` (track; ``s = max_i angle(eta_i,
  eta_ref_i)``, the cable directions against the plan's, default weights 0), ``action =
  -w_action mean(a^2) dt`` and ``failure = -failure_penalty`` when a failure (any termination but
  success) ends the episode.

Each term is clipped to its bound, and ``|reward| <= reward_bound(...)`` at every step
(:func:`reward_bound`; ~31 for paper-sim2 track with the defaults).

Constraint costs (>= 0, in ``info["costs"]``, their sum in ``info["cost"]``), the planner's
constraints measured on the flown state: ``clearance = max(0, d_s - (c - half_width))`` with c
the smallest cable-obstacle distance (the cable body's half width as in the planner),
``tension = sum_i max(0, T_min - T_i)`` (N), ``separation = max(0, d_u - min UAV distance)`` (m),
``swing = sum_i excess of |alpha_i - alpha_i0|, |beta_i - beta_i0| over the scenario's ranges``
(rad).

Terminations (``info["termination"]``): "divergence" (non-finite state, payload beyond
``divergence_distance`` or faster than ``divergence_speed``), "collision", "tension_lost" (a
cable slack for longer than ``tension_lost_time``), "swing" (a cable angle beyond
``swing_max_deg`` from its start), "separation" (UAVs closer than ``separation_min_factor d_u``),
"cable_vertical" (a cable's elevation above ``cable_elevation_max_deg``, before the singular
vertical of the analytic model's cable angles), and for reach "success". Truncation at the time
limit; the track task does not end at delivery (the hold after t_N is part of the task).

Delivery (:func:`delivered`, also the criterion of :mod:`slung.learn.tracking.evaluate`): the
episode ran to its time limit and the payload's mean distance to the goal (the plan's end point
in the track task) over its last ``delivery_settle`` seconds is within ``goal_tolerance``.
``info["is_success"]`` is delivery, or in reach the "success" termination.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from slung.infra._reduce import clip, max_last, min_last

# termination codes: REASONS[code]; 0 = the episode goes on
REASONS = ("", "divergence", "collision", "tension_lost", "swing", "separation", "cable_vertical", "success")
SUCCESS = REASONS.index("success")
DELIVERY_TOLERANCE = 0.05  # m: EnvConfig.goal_tolerance's default
DELIVERY_SETTLE = 1.0  # s: EnvConfig.delivery_settle's default
ERROR_CAP = 10.0  # m: the largest error a legacy dense term counts
MIN_PATH = 0.5  # m: the start-goal distance the progress term divides by, at least


def delivered(final_distance, ran_to_limit, tolerance: float = DELIVERY_TOLERANCE):
    """The delivery test: the episode ran to its time limit (``ran_to_limit``, no termination)
    and ``final_distance`` (m), the payload's mean distance to the goal over the episode's last
    ``delivery_settle`` seconds, is within ``tolerance``. Works on scalars and arrays (B,)."""
    return np.logical_and(ran_to_limit, np.asarray(final_distance) <= tolerance)


class DeliveryWindow:
    """The payload's last distances to the goal of B episodes, for :func:`delivered`.

    Args:
        num: B.
        steps: the window (control steps; ``round(delivery_settle / control_dt)``, >= 1).
    """

    def __init__(self, num: int, steps: int) -> None:
        self.steps = max(1, int(steps))
        self.values = np.zeros((num, self.steps))
        self.count = np.zeros(num, dtype=np.int64)

    def reset(self, index: np.ndarray) -> None:
        self.values[index] = 0.0
        self.count[index] = 0

    def add(self, distance: np.ndarray) -> None:
        """Append one distance (B,) m per episode."""
        self.values[np.arange(len(self.count)), self.count % self.steps] = distance
        self.count += 1

    def mean(self) -> np.ndarray:
        """Mean (B,) of each episode's last min(count, steps) distances (inf before any)."""
        filled = np.minimum(self.count, self.steps)
        total = self.values.sum(axis=-1)  # unfilled slots hold 0
        return np.where(filled > 0, total / np.maximum(filled, 1), np.inf)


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
    return np.arccos(clip(min_last(cos), -1.0, 1.0))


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
        ~(np.abs(snap.beta) <= math.radians(config.cable_elevation_max_deg)).all(axis=-1),
    ]
    if reach:
        checks.append((dist_goal <= config.goal_tolerance) & (speed <= config.goal_speed))
    code = np.zeros(len(snap.payload), dtype=np.int64)
    for value in range(len(checks), 0, -1):  # the lowest code wins
        flags = checks[value - 1]
        if flags.any():
            code[flags] = value
    return code


def rewards(snap, scenario, config, action: np.ndarray, ended: np.ndarray, ref: dict | None,
            success: np.ndarray, progress: np.ndarray, steps_left: np.ndarray) -> dict[str, np.ndarray]:
    """Reward terms (B,) per name (see the module docstring). ``ended``: the termination codes
    (B,) of :func:`terminations`; ``ref``: the plan now, ``payload`` (B, 3), ``uav`` (B, n, 3)
    and optionally their ``swing`` (B,) rad (track task), or None (reach); ``success`` (B,)
    bool: the episode succeeds at this step; ``progress`` (B,) m: the payload's approach to the
    goal this step; ``steps_left`` (B,): control steps to the time limit."""
    dt = config.control_dt
    B = len(snap.payload)
    legacy = config.reward == "legacy"
    terms: dict[str, np.ndarray] = {}
    goal = np.asarray(scenario.goal.payload)
    if ref is not None:
        error = np.minimum(_norm(snap.payload - ref["payload"]), ERROR_CAP)
        uav_error = np.minimum(_norm(snap.uav - ref["uav"]).mean(axis=-1), ERROR_CAP)
        if legacy:
            terms["tracking"] = -config.w_track * dt * error
            terms["uav_tracking"] = -config.w_uav * dt * uav_error
        else:
            terms["tracking"] = config.w_track * dt * np.exp(-error / config.track_scale)
            terms["uav_tracking"] = config.w_uav * dt * np.exp(-uav_error / config.track_scale)
        swing = ref["swing"] if "swing" in ref else swing_from_plan(snap, ref)
        swing = np.minimum(np.nan_to_num(swing, nan=math.pi), math.pi)
        terms["swing"] = -dt * (config.w_swing + config.w_swing_sq * swing) * swing
    else:
        distance = np.minimum(_norm(snap.payload - goal), ERROR_CAP)
        if legacy:
            terms["goal"] = -config.w_goal * dt * distance
        else:
            terms["goal"] = config.w_goal * dt * np.exp(-distance / config.track_scale)
    if not legacy:
        path = path_length(scenario)
        cap = config.w_progress * config.divergence_speed * dt / path
        terms["progress"] = clip(np.nan_to_num(config.w_progress * progress / path), -cap, cap)
    flat = action.reshape(B, -1)
    terms["action"] = -config.w_action * dt / flat.shape[1] * np.einsum("bi,bi->b", flat, flat)
    bonus = config.success_bonus
    if not legacy and ref is None:  # reach ends at arrival: pay what the rest could have paid
        bonus = bonus + dense_max(config, track=False) * np.maximum(steps_left, 0)
    if legacy:  # the legacy reward paid reach's arrival only
        success = (ended == SUCCESS) if ref is None else np.zeros(B, dtype=bool)
    terms["success"] = np.where(success, bonus, 0.0)
    terms["failure"] = np.where((ended > 0) & (ended != SUCCESS), -config.failure_penalty, 0.0)
    for key, value in terms.items():  # a diverged state must not poison the learner
        if not np.isfinite(value).all():
            terms[key] = np.nan_to_num(value, nan=0.0, posinf=0.0, neginf=0.0)
    return terms


def path_length(scenario) -> float:
    """``D``: the start-goal distance of the payload, at least :data:`MIN_PATH` (m)."""
    start, goal = np.asarray(scenario.start.payload), np.asarray(scenario.goal.payload)
    return max(float(np.linalg.norm(goal - start)), MIN_PATH)


def dense_max(config, track: bool) -> float:
    """The most the "progress" reward's tracking or goal terms pay in one step."""
    return config.control_dt * ((config.w_track + config.w_uav) if track else config.w_goal)


def reward_bound(scenario, config, track: bool, limit_steps: int) -> float:
    """A bound on ``|reward|`` of one step (the sum of its terms' bounds)."""
    dt = config.control_dt
    swing = dt * (config.w_swing + config.w_swing_sq * math.pi) * math.pi if track else 0.0
    action = config.w_action * dt
    if config.reward == "legacy":
        dense = ERROR_CAP * dt * ((config.w_track + config.w_uav) if track else config.w_goal)
        return dense + swing + action + config.success_bonus + config.failure_penalty
    progress = config.w_progress * config.divergence_speed * dt / path_length(scenario)
    bonus = config.success_bonus + (0.0 if track else dense_max(config, track) * limit_steps)
    return dense_max(config, track) + progress + swing + action + bonus + config.failure_penalty
