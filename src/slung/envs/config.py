"""Options of the transport environments (one frozen dataclass, validated)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from slung.choices import ACTIONS, BACKENDS, TASKS  # noqa: F401 - re-exported: the env modules read them here
from slung.control.integral import INTEGRAL_GAIN, INTEGRAL_LIMIT
from slung.errors import ValidationError
from slung.infra.untrusted import check_number
from slung.scenario import MAX_OBSTACLES

REWARDS = ("progress", "legacy")
OBSTACLE_SLOTS = ("sticky", "nearest")
PUSH_BODIES = ("payload", "uav")
EXPERT_INTEGRALS = ("own", "base")
_CHOICES = {"reward": REWARDS, "obstacle_slots": OBSTACLE_SLOTS, "push_body": PUSH_BODIES,
            "expert_integral": EXPERT_INTEGRALS}


@dataclass(frozen=True)
class EnvConfig:
    """Rates, observation sizes, termination bounds and reward weights (SI units).

    Attributes:
        control_dt: length of one env step (s); 50 Hz by default, the paper's setpoint rate.
        hold: track task: hover time over the goal after the plan's t_N (s).
        time_limit: episode length (s) before truncation; None = t_N + hold (track), 20 s (reach).
        lookahead: track task: control steps ahead at which the planned payload is observed.
        obstacles_observed: nearest obstacles in each observation (padded with zeros).
        setpoint_pos_range, setpoint_vel_range: setpoint actions: position offset from the UAV
            (m) and velocity setpoint (m/s) that an action of 1 means.
        start_noise_pos, start_noise_angle_deg: uniform noise on the start payload position (m)
            and cable angles (deg) at reset.
        tension_lost_time: a cable slack for longer than this ends the episode (s).
        swing_max_deg: a cable angle further than this from its start value ends it (deg).
        separation_min_factor: UAVs closer than this times d_u end it.
        divergence_distance, divergence_speed: payload further than this from start and goal
            (m) or faster than this (m/s) ends it.
        cable_elevation_max_deg: a cable steeper than this elevation (deg above the horizontal)
            ends the episode ("cable_vertical"): the analytic model's cable coordinates are
            singular at 90 deg.
        goal_tolerance, goal_speed: reach task: success when the payload is this close (m)
            and this slow (m/s). Both tasks: an episode that runs to its time limit with the
            payload's mean distance to the goal over its last ``delivery_settle`` seconds
            within ``goal_tolerance`` is delivered (``info["is_success"]``).
        delivery_settle: the averaging window of that delivery test (s).
        obstacle_slots: "sticky" (default: an obstacle keeps its slot while it stays among the
            nearest ``obstacles_observed``, so a slot's values do not jump when two obstacles
            swap places in distance) or "nearest" (slots sorted nearest first, every step; what
            the shipped tracking policies were trained with).
        reward: "progress" (default; per-step terms >= 0 that pay for tracking and for progress,
            a success bonus and a failure penalty: flying on always beats failing) or "legacy"
            (the earlier per-step penalties; see :mod:`slung.envs.task`).
        w_track, w_uav, w_goal, w_action: reward weights per second. "progress": of the tracking
            kernel exp(-|e| / track_scale) of the payload (track), of the UAVs (track), of the
            goal distance (reach), and of the mean squared action (a penalty). "legacy": of the
            tracking error (1/m), UAV tracking error (1/m), goal distance (1/m) and mean
            squared action.
        w_progress: "progress" reward: paid over an episode that goes from the start to the goal
            (per step: the payload's approach to the goal over the start-goal distance).
        track_scale: "progress" reward: length scale of the tracking and goal kernels (m).
        w_swing: track task: reward weight per second of the swing (1/rad): the largest angle
            between a flown cable and its planned direction.
        w_swing_sq: track task: reward weight per second of the squared swing (1/rad^2), which
            makes a swing peak cost more than its share of the integral.
        success_bonus, failure_penalty: one-off rewards at success and at a failure ending.
        residual_scale: residual actions: the share of the setpoint range ("residual") or of
            the thrust range ("residual-force", "residual-tracker") that an action of 1 adds
            to the base action in that space (zero action = the expert, or the plan tracker).
        integral_gain, integral_limit: the integral term on the payload's tracking error
            (:class:`~slung.control.PayloadIntegral`, N per (m s) and N) that action
            ``"residual-tracker-integral"`` adds to the plan tracker's thrusts and
            ``observe_integral`` observes; the re-planner's defaults
            (:attr:`slung.ReplanOptions.integral_gain`).
        observe_integral: track task: observations end with that integral term / (m_p g) (3),
            kept along the flight whatever flies it (off by default: the observation layouts
            of policies trained without it stay as they were).
        expert_integral: ``expert="replan"`` in action ``"residual-tracker-integral"``: the
            integral term in the re-planner's thrusts that :meth:`~slung.envs.episodes.Episodes.expert_action`
            labels with: ``"own"`` (the re-planner's, integrated against its newest plan) or
            ``"base"`` (the env's, the base's own, integrated against the first plan: the label
            is then what the re-plans add to "tracker + integral", and the integral is no memory
            the student cannot see).
        residual_in_hold: residual modes: False ignores the action from the plan's t_N on (the
            hold over the goal is flown by the base alone). With ``expert="replan"`` in
            ``"residual-tracker-integral"`` mode and ``expert_integral="base"`` the label is zero
            there once the re-planner's own newest plan has ended (it then flies the base).

    Disturbances (all 0 = none; :data:`DISTURBANCES` is the preset used for evaluation). What
    the simulator flies differs from what the plan, the expert and the PID assume:

        wind_gust: standard deviation (N) of the horizontal gust force on each UAV and on the
            payload, an Ornstein-Uhlenbeck process per body and axis.
        wind_tau: correlation time (s) of the gusts.
        payload_mass_error: the flown payload mass is the scenario's times a factor drawn
            uniformly from [1 - e, 1 + e] at every reset.
        cable_length_error: each flown cable length likewise (fraction).
        sensor_noise_pos, sensor_noise_vel: standard deviation of white Gaussian noise (m, m/s)
            on every UAV and payload position / velocity that the policy observes and the
            controllers use (rewards, costs and terminations see the true state).
        push_impulse: a push: an impulse (N s) on ``push_body`` in one control period, in a
            horizontal direction drawn at random, at a time drawn uniformly from
            [``push_time_min``, ``push_time_max``] s of the episode (0: no push).
        push_body: ``"payload"`` or ``"uav"`` (one UAV of the team, drawn at random).
    """

    control_dt: float = 0.02
    hold: float = 5.0
    time_limit: float | None = None
    lookahead: tuple[int, ...] = (5, 10, 25, 50)
    obstacles_observed: int = 4
    setpoint_pos_range: float = 1.0
    setpoint_vel_range: float = 2.0
    start_noise_pos: float = 0.02
    start_noise_angle_deg: float = 1.0
    tension_lost_time: float = 1.0
    swing_max_deg: float = 45.0
    separation_min_factor: float = 0.5
    divergence_distance: float = 10.0
    divergence_speed: float = 10.0
    cable_elevation_max_deg: float = 80.0
    goal_tolerance: float = 0.05
    goal_speed: float = 0.1
    delivery_settle: float = 1.0
    obstacle_slots: str = "sticky"
    reward: str = "progress"
    w_track: float = 1.0
    w_uav: float = 0.5
    w_goal: float = 1.0
    w_action: float = 0.1
    w_swing: float = 0.0
    w_swing_sq: float = 0.0
    w_progress: float = 5.0
    track_scale: float = 0.25
    success_bonus: float = 10.0
    failure_penalty: float = 10.0
    residual_scale: float = 0.25
    integral_gain: float = INTEGRAL_GAIN
    integral_limit: float = INTEGRAL_LIMIT
    observe_integral: bool = False
    expert_integral: str = "own"
    residual_in_hold: bool = True
    wind_gust: float = 0.0
    wind_tau: float = 1.0
    payload_mass_error: float = 0.0
    cable_length_error: float = 0.0
    sensor_noise_pos: float = 0.0
    sensor_noise_vel: float = 0.0
    push_impulse: float = 0.0
    push_body: str = "payload"
    push_time_min: float = 2.0
    push_time_max: float = 5.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "lookahead":
                if (isinstance(value, (str, bytes)) or not hasattr(value, "__iter__") or not value
                        or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in value)):
                    raise ValidationError("lookahead", f"needs a non-empty list of integers >= 0, got {value!r}")
                object.__setattr__(self, "lookahead", tuple(value))
            elif f.name == "obstacles_observed":  # capped before any observation is allocated
                check_number(f.name, value, low=0, high=MAX_OBSTACLES, integer=True)
            elif f.name in _CHOICES:
                check_choice(f.name, value, _CHOICES[f.name])
            elif f.name in ("observe_integral", "residual_in_hold"):
                if not isinstance(value, bool):
                    raise ValidationError(f.name, f"must be True or False, got {value!r}")
            elif value is None and f.name == "time_limit":
                continue
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValidationError(f.name, f"must be a finite number >= 0, got {value!r}")
        for name in ("control_dt", "setpoint_pos_range", "setpoint_vel_range", "divergence_distance",
                     "divergence_speed", "swing_max_deg", "residual_scale", "wind_tau",
                     "cable_elevation_max_deg", "track_scale", "delivery_settle"):
            if not getattr(self, name) > 0:
                raise ValidationError(name, f"must be > 0, got {getattr(self, name)!r}")
        if self.push_time_min > self.push_time_max:
            raise ValidationError("push_time_min", f"must be <= push_time_max ({self.push_time_max}), "
                                  f"got {self.push_time_min!r}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValidationError("time_limit", f"must be > 0 or None, got {self.time_limit!r}")
        for name in ("payload_mass_error", "cable_length_error"):
            if not getattr(self, name) < 1:
                raise ValidationError(name, f"must be a fraction in [0, 1), got {getattr(self, name)!r}")

    @property
    def disturbed(self) -> bool:
        """Whether any disturbance is on."""
        return any(getattr(self, name) > 0 for name in (*DISTURBANCES, "push_impulse"))


# the disturbances of the tracking evaluation (``slung evaluate tracking --disturbances default``)
DISTURBANCES: dict[str, float] = {
    "wind_gust": 0.15,  # N: ~0.05 g sideways on a 0.3 kg payload
    "payload_mass_error": 0.2,
    "cable_length_error": 0.02,  # 3 cm on a 1.5 m cable
    "sensor_noise_pos": 0.01,  # m: motion-capture-grade position
    "sensor_noise_vel": 0.05,  # m/s
}


# a push on top of the evaluation's disturbances (``slung evaluate tracking --disturbances push``):
# 1 N s on one UAV at 2-5 s: ~0.8 m/s of that UAV's velocity at once (1.0-1.4 kg); the same on a
# 0.1-0.5 kg payload swings it past 45 deg under the PID expert
PUSH: dict[str, float | str] = {**DISTURBANCES, "push_impulse": 1.0, "push_body": "uav",
                                "push_time_min": 2.0, "push_time_max": 5.0}


def check_choice(field: str, value: str, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else a ValidationError naming ``field``."""
    if not isinstance(value, str) or value not in allowed:
        raise ValidationError(field, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
    return value
