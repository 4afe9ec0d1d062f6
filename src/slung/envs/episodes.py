"""Episodes of the track and reach tasks over a :class:`~slung.envs.core.TransportCore`.

:class:`Episodes` is what the Gymnasium env (B = 1), the native vector env (B copies) and the
PettingZoo env share: reset with seeded start noise, step with action checks, rewards, costs,
terminations and the expert's action.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from slung.choices import EXPERTS
from slung.control import ExpertController, PayloadIntegral, PlanTracker, Reference
from slung.envs import observe, task
from slung.envs.config import ACTIONS, BACKENDS, TASKS, EnvConfig, check_choice
from slung.envs.core import TransportCore
from slung.envs.observe_affine import FEW_COPIES, AffineObservation, moderate
from slung.envs.scenarios import plan_for
from slung.envs.task import DeliveryWindow, reward_bound
from slung.envs.tracker_affine import AffineTrackerBase
from slung.errors import ValidationError
from slung.infra._reduce import clip

if TYPE_CHECKING:  # loaded with the planner, for expert "replan" only
    from slung.closedloop.replan_options import ReplanOptions
    from slung.envs.replan_expert import ReplanExpert

REACH_TIME_LIMIT = 20.0  # s: default episode length of the reach task
RESIDUAL = {"residual": "setpoint", "residual-force": "force", "residual-tracker": "force",
            "residual-tracker-integral": "force"}  # mode -> space it corrects
# residual modes whose observations also hold the plan's thrusts now
THRUST_OBSERVED = ("residual-force", "residual-tracker", "residual-tracker-integral")
# residual modes whose base is the plan tracker (+ the integral term: TRACKER_INTEGRAL)
TRACKER_BASED = ("residual-tracker", "residual-tracker-integral")
TRACKER_INTEGRAL = "residual-tracker-integral"
#: the most steps a table of the steps' observed rows covers (beyond: put together every step)
STEP_TABLE_MAX = 20_000


class Episodes:
    """B episodes of one scenario.

    Args:
        scenario: the :class:`~slung.Scenario`.
        task: "track" (follow the plan, observe its look-ahead) or "reach" (deliver to the goal).
        backend: "analytic" | "mujoco".
        action: "force" | "setpoint" | "residual" (a correction to the expert's setpoint action,
            times ``config.residual_scale``; zero is the expert; needs a plan) |
            "residual-force" (the same on the expert's thrust action; its observations also
            hold the plan's thrusts now, the feed-forward the expert's PID lacks) |
            "residual-tracker" (the same on the thrust of :class:`~slung.control.PlanTracker`,
            the plan's thrusts fed forward with PDs on the payload and the cables) |
            "residual-tracker-integral" (the same on the plan tracker's thrusts plus the
            re-planner's integral term on the payload error, :class:`~slung.control.PayloadIntegral`
            with ``config.integral_gain`` and ``integral_limit``, kept along the flight: a zero
            action flies "tracker + integral", the re-planner without re-plans).
        num: B.
        config: :class:`EnvConfig`.
        plan: track task: the Plan (or a path to one) to follow; planned (and cached) if None.
            Reach task: optional, gives the expert a plan to fly.
        expert: what :meth:`expert_action` flies: "plan" (the plan by the cascade PID with a
            swing damper) or "replan" (a :class:`~slung.Replanner` per copy, thrusts: force
            and the residual thrust modes only).
        replan_options: expert "replan": a dict of :class:`~slung.ReplanOptions` fields (or a
            ReplanOptions).
    """

    def __init__(self, scenario, task: str = "track", backend: str = "analytic", action: str = "force",
                 num: int = 1, config: EnvConfig | None = None, plan=None, expert: str = "plan",
                 replan_options=None) -> None:
        self.task = check_choice("task", task, TASKS)
        check_choice("backend", backend, BACKENDS)
        check_choice("action", action, ACTIONS)
        self.expert_kind = check_choice("expert", expert, EXPERTS)
        if expert == "replan" and RESIDUAL.get(action, action) != "force":
            raise ValidationError("expert", f"'replan' commands thrusts: use action 'force', 'residual-force' or "
                                  f"'residual-tracker' (not {action!r}), or expert 'plan'")
        if expert != "replan" and replan_options is not None:
            raise ValidationError("replan_options", "is read by expert='replan' only")
        self.replan_options: ReplanOptions | None = None
        if expert == "replan":  # the planner (CasADi) is loaded for this expert only
            from slung.closedloop.replan_options import check_replan_options

            self.replan_options = check_replan_options(replan_options)
        self.replanners: ReplanExpert | None = None  # expert "replan": made with the expert
        self.config = config = config or EnvConfig()
        self.scenario = scenario
        self.core = TransportCore(scenario, backend, RESIDUAL.get(action, action), num, config,
                                  hover_zero=action == "force")
        self.num, self.n = num, scenario.system.n
        self.action = action
        if action in RESIDUAL and task != "track" and plan is None:
            raise ValidationError("action", f"{action!r} corrects the expert, which needs a plan: use the track "
                                  "task or pass plan= to the reach task")
        self.plan = plan_for(scenario, plan) if (task == "track" or plan is not None) else None
        self.reference = Reference.from_plan(self.plan, config.control_dt, config.hold) if self.plan else None
        self.expert = ExpertController(self.reference, scenario) if self.reference else None
        self._check_integral(task)
        self._make_replanners()
        self._base: tuple[int, np.ndarray] | None = None  # (state version, residual base) of this step
        # counts steps and resets: what is computed from a state (the input rows, the integral's
        # update, the residual base) is cached per version, so only step and reset may change it
        self._version = 0
        self.tracker: PlanTracker | None = None
        if action in TRACKER_BASED:
            assert self.reference is not None  # a residual action has a plan (checked above)
            self.tracker = PlanTracker(self.reference)
        # the integral term (action residual-tracker-integral, option observe_integral): updated
        # once per state of each copy (the step it was last updated at, -1 after a reset)
        self.integral: PayloadIntegral | None = None
        self._integral_step = np.full(num, -1, dtype=np.int64)
        self._integral_version = -1  # the state version (_version) integral_now last saw
        if action == TRACKER_INTEGRAL or config.observe_integral:
            self.integral = PayloadIntegral(num, config.control_dt, config.integral_gain, config.integral_limit)
        # the plan's t_N in control steps (residual_in_hold=False: no residual from then on)
        self._plan_steps = int(round(self.plan.t_final / config.control_dt)) if self.plan is not None else 0
        if config.time_limit is not None:
            self.limit_steps = int(math.ceil(config.time_limit / config.control_dt - 1e-9))
        elif task == "track":
            assert self.reference is not None  # track: planned above
            self.limit_steps = self.reference.steps
        else:
            self.limit_steps = int(math.ceil(REACH_TIME_LIMIT / config.control_dt - 1e-9))
        self.goal = np.asarray(scenario.goal.payload, dtype=float)
        self.weight = scenario.system.payload_mass * scenario.system.g
        self._uav_weight = (np.asarray(scenario.system.uav_mass) * scenario.system.g)[:, None]  # (n, 1) N
        self._lookahead = np.asarray(config.lookahead, dtype=int)[None]  # (1, L) steps
        self._track_cache: tuple[Reference, np.ndarray] | None = None  # (reference, _track_table)
        self._step_cache: tuple[Reference | None, np.ndarray | None] | None = None  # (reference, _step_rows' table)
        self.obstacles = scenario.obstacles
        self.ended = np.zeros(num, dtype=np.int64)  # termination code of each copy's last step
        # the delivery test's goal: the plan's end point (where the planner puts the goal) in track
        self.delivery_goal = self.goal
        if self.track:
            assert self.plan is not None  # track: planned above
            self.delivery_goal = np.asarray(self.plan.states[-1, :3], dtype=float)
        self.window = DeliveryWindow(num, round(config.delivery_settle / config.control_dt))
        self._distance = np.zeros(num)  # payload to goal after the last step (m), for progress
        K = config.obstacles_observed
        self._affine: dict[bool, AffineObservation] = {}  # per agent or not: the observation's affine map
        self._inputs: tuple[int, np.ndarray | None] | None = None  # (state version, the affine maps' input rows)
        self._base_map: AffineTrackerBase | None = None  # the tracker's thrusts as an affine map (plain gains)
        self.slots = observe.ObstacleSlots(num, self.obstacles, K, config.obstacle_slots)
        self.agent_slots = observe.ObstacleSlots(num * self.n, self.obstacles, K, config.obstacle_slots)
        self.reward_bound = reward_bound(scenario, config, self.track, self.limit_steps)

    def _check_integral(self, task_name: str) -> None:
        """The integral term needs a plan; beside the re-planner it must be the re-planner's."""
        c = self.config
        if not (self.action == TRACKER_INTEGRAL or c.observe_integral):
            if c.expert_integral == "base":
                raise ValidationError("expert_integral", f"'base' needs action {TRACKER_INTEGRAL!r}")
            return
        if task_name != "track":
            raise ValidationError("observe_integral" if c.observe_integral else "action",
                                  "the integral term integrates the payload's error from the plan: track task only")
        o = self.replan_options
        if c.expert_integral == "base" and (o is None or self.action != TRACKER_INTEGRAL):
            raise ValidationError("expert_integral", f"'base' swaps the re-planner's integral for the base's: expert "
                                  f"'replan' and action {TRACKER_INTEGRAL!r} only")
        if o is not None and (o.integral_gain, o.integral_limit) != (c.integral_gain, c.integral_limit):
            raise ValidationError("integral_gain", f"the env's integral term ({c.integral_gain}, {c.integral_limit}) "
                                  f"differs from the re-planner's ({o.integral_gain}, {o.integral_limit})")

    @property
    def track(self) -> bool:
        return self.task == "track"

    @property
    def action_size(self) -> int:
        """Action length per UAV."""
        return self.core.per_uav

    def obs_size(self) -> int:
        c = self.config
        return observe.centralised_size(self.n, c.obstacles_observed, len(c.lookahead), self.track, self.thrust_observed,
                                        c.observe_integral)

    def agent_obs_size(self) -> int:
        c = self.config
        return observe.agent_size(self.n, c.obstacles_observed, len(c.lookahead), self.track, self.thrust_observed,
                                  c.observe_integral)

    @property
    def thrust_observed(self) -> bool:
        """Whether observations hold the plan's thrusts (residual-force and -tracker modes)."""
        return self.action in THRUST_OBSERVED

    # ---- reset --------------------------------------------------------------------------------
    def start_states(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Start states (count, nx): the scenario's start at rest with uniform noise."""
        sc, c = self.scenario, self.config
        q0 = sc.start.q() if self.plan is None else self.plan.states[0, : sc.system.nq]
        q = np.tile(q0, (count, 1))
        q[:, :3] += rng.uniform(-c.start_noise_pos, c.start_noise_pos, (count, 3))
        q[:, 3:] += rng.uniform(-1, 1, (count, 2 * self.n)) * math.radians(c.start_noise_angle_deg)
        return np.concatenate([q, np.zeros_like(q)], axis=-1)

    def reset(self, rng: np.random.Generator, index=None) -> None:
        """Restart copies ``index`` (all if None) from noisy start states drawn from ``rng``."""
        index = np.arange(self.num) if index is None else np.asarray(index, dtype=int)
        self.core.reset(self.start_states(rng, len(index)), index, rng)
        self.window.reset(index)
        self._distance[index] = np.linalg.norm(self.core.snapshot.payload[index] - self.goal, axis=-1)
        self.slots.reset(index)
        self.agent_slots.reset((index[:, None] * self.n + np.arange(self.n)).ravel())
        if self.expert is not None:
            if len(index) == self.num:
                self.expert.reset(self.num)
            else:
                self.expert.reset(self.num, index=index)
        if self.replanners is not None:
            self.replanners.reset(index)
        if self.integral is not None:
            self.integral.reset(index)
            self._integral_step[index] = -1
        self.ended[index] = 0
        self._version += 1

    # ---- step ---------------------------------------------------------------------------------
    def step(self, action: np.ndarray, active: np.ndarray | None = None):
        """One control period. Returns reward (B,), terminated (B,), truncated (B,) and the
        batched info (:meth:`info_of` gives one copy's dict).

        Raises ValidationError (state untouched) for a NaN/inf or mis-shaped action."""
        a = self.core.check_action(action)
        if self.integral is not None:
            self.integral_now()  # every state flown from updates the integral once
        if self.action in RESIDUAL:
            base = self._residual_base()
            if not self.config.residual_in_hold:
                a = np.where((self.core.step_index >= self._plan_steps)[:, None, None], 0.0, a)
            flown = clip(base + self.config.residual_scale * a, -1.0, 1.0)
        else:
            flown = a
        snap = self.core.step(flown, active)
        self._version += 1
        cfg = self.config
        ended = task.terminations(snap, self.scenario, cfg, self.core.slack_time, reach=not self.track)
        truncated = (ended == 0) & (self.core.step_index >= self.limit_steps)
        self.window.add(np.linalg.norm(snap.payload - self.delivery_goal, axis=-1))
        success = (ended == task.SUCCESS) | task.delivered(self.window.mean(), truncated, cfg.goal_tolerance)
        distance = np.linalg.norm(snap.payload - self.goal, axis=-1)
        progress, self._distance = self._distance - distance, distance
        ref = None
        if self.track:
            ref = self._plan_now(snap, self.core.step_index)
        terms = task.rewards(snap, self.scenario, cfg, a, ended, ref, success, progress,
                             self.limit_steps - self.core.step_index)
        costs = task.costs(snap, self.scenario)
        reward = clip(sum(terms.values()), -self.reward_bound, self.reward_bound)
        self.ended = ended
        info = {"reward_terms": terms, "costs": costs, "cost": sum(costs.values()), "termination_code": ended,
                "is_success": success, "t": self.core.step_index * cfg.control_dt,
                "payload_error": np.minimum(distance, observe.OBS_BOUND)}
        if ref is not None:
            info["tracking_error"] = np.minimum(np.linalg.norm(snap.payload - ref["payload"], axis=-1), observe.OBS_BOUND)
            info["swing_deg"] = np.degrees(ref["swing"])
        return reward, ended > 0, truncated, info

    def info_of(self, info: dict, b: int) -> dict:
        """Copy b's info dict from the batched info of :meth:`step`: ``reward_terms`` and
        ``costs`` (dicts of floats), ``cost`` (their sum), ``termination`` (a name of
        :data:`slung.envs.task.REASONS`, "" while going on), ``is_success`` (the episode
        succeeded at this step: delivery, or reach's arrival), ``collision`` (what touched what),
        ``t`` (s), ``payload_error`` (m); track task: ``tracking_error`` (m, payload to its planned
        place now) and ``swing_deg`` (the largest angle between a cable and its planned direction)."""
        snap = self.core.snapshot
        code = int(info["termination_code"][b])
        out = {
            "reward_terms": {k: float(v[b]) for k, v in info["reward_terms"].items()},
            "costs": {k: float(v[b]) for k, v in info["costs"].items()},
            "cost": float(info["cost"][b]),
            "termination": task.REASONS[code],
            "is_success": bool(info["is_success"][b]),
            "collision": snap.reason[b] if snap.collided[b] else "",
            "t": float(info["t"][b]),
            "payload_error": float(info["payload_error"][b]),
        }
        for key in ("tracking_error", "swing_deg"):
            if key in info:
                out[key] = float(info[key][b])
        return out

    def reset_info(self, b: int) -> dict:
        """Copy b's info dict after reset: the step infos' keys, for the reset state (zero
        reward terms, the costs of the start state and their sum)."""
        snap = self.core.snapshot
        names: tuple[str, ...] = ("tracking", "uav_tracking", "swing") if self.track else ("goal",)
        names += (() if self.config.reward == "legacy" else ("progress",)) + ("action", "success", "failure")
        costs = {k: float(v[b]) for k, v in task.costs(_row(snap, b), self.scenario).items()}
        info = {"reward_terms": {k: 0.0 for k in names}, "costs": costs, "cost": float(sum(costs.values())),
                "termination": "", "is_success": False, "collision": "", "t": 0.0,
                "payload_error": min(float(np.linalg.norm(snap.payload[b] - self.goal)), float(observe.OBS_BOUND))}
        if self.track:
            one = _row(snap, b)
            ref = self._plan_now(one, self.core.step_index[b:b + 1])
            info["tracking_error"] = float(np.linalg.norm(one.payload[0] - ref["payload"][0]))
            info["swing_deg"] = float(np.degrees(ref["swing"][0]))
        return info

    def _plan_now(self, snap, k: np.ndarray) -> dict:
        """The plan at steps k (B,) against ``snap``: planned ``payload`` (B, 3), ``uav``
        (B, n, 3) and the ``swing`` (B,) rad of the flown cables from the planned ones."""
        assert self.reference is not None  # tracking: there is a plan
        ref = {"payload": self.reference.payload_pos(k), "uav": self.reference.uav(k)[0]}
        ref["swing"] = task.swing_from_plan(snap, ref)
        return ref

    # ---- observations -------------------------------------------------------------------------
    def _track_pieces(self) -> dict | None:
        """The plan's part of the observation at each copy's step (arrays of :func:`observe.centralised`'s ``track``)."""
        if not self.track:
            return None
        pieces = observe.track_pieces(self._track_rows(), self.n, self._lookahead.shape[1], self.thrust_observed)
        if self.config.observe_integral:
            pieces["payload_integral"] = self.integral_now() / self.weight
        return pieces

    def _track_rows(self, k: np.ndarray | None = None) -> np.ndarray:
        """The plan's rows (R, width) of :meth:`_track_table` at steps k (R,) (default each copy's)."""
        assert self.reference is not None  # track: planned at construction
        return self._track_table()[self.reference.index(self.core.step_index if k is None else k)]

    def _track_table(self) -> np.ndarray:
        """(K+1, 3L + 6n [+ 3n]) the plan's observed part at each step k, made once per reference:
        the planned payload at k + each look-ahead, the UAVs' positions and velocities at k + 1
        and, if observed, the thrusts at k / (m_i g)."""
        ref = self.reference
        assert ref is not None  # track: planned at construction
        if self._track_cache is None or self._track_cache[0] is not ref:
            k = np.arange(ref.steps + 1)
            targets = ref.targets(k)
            parts = [ref.payload_pos(k[:, None] + self._lookahead).reshape(len(k), -1),
                     targets.uav_pos.reshape(len(k), -1), targets.uav_vel.reshape(len(k), -1)]
            if self.thrust_observed:  # (a plan without controls: uav_thrust says so)
                parts.append((ref.uav_thrust(k) / self._uav_weight).reshape(len(k), -1))
            self._track_cache = (ref, np.concatenate(parts, axis=-1))
        return self._track_cache[1]

    def _step_rows(self) -> np.ndarray:
        """Each copy's elapsed fraction and, in track, the plan's row of its step (B, 1 [+ W]):
        one lookup in a table of :meth:`_rows_of_steps` made once per reference for steps 0..S
        (S the time limit or the plan's last step, whichever is later; beyond S both parts are
        S's), or for a time limit of more than :data:`STEP_TABLE_MAX` steps made now."""
        ref = self.reference if self.track else None
        if self._step_cache is None or self._step_cache[0] is not ref:
            steps = max(self.limit_steps, ref.steps if ref is not None else 0)
            table = self._rows_of_steps(np.arange(steps + 1), ref) if steps <= STEP_TABLE_MAX else None
            self._step_cache = (ref, table)
        table = self._step_cache[1]
        if table is None:
            return self._rows_of_steps(self.core.step_index, ref)
        return table[clip(self.core.step_index, 0, len(table) - 1)]

    def _rows_of_steps(self, k: np.ndarray, ref: Reference | None) -> np.ndarray:
        """The elapsed fraction and (with ``ref``) the plan's row of steps k (R,): (R, 1 [+ W])."""
        rows = self._elapsed(k)[:, None]
        return rows if ref is None else np.concatenate([rows, self._track_rows(k)], axis=1)

    def drop_state_caches(self) -> None:
        """Forget what was computed for the current state (input rows, residual base), so that
        the next call computes it again (``benchmarks/dagger_compute.py`` times a step's work
        from scratch); the integral term, updated once per state, is kept."""
        self._inputs = self._base = None

    def integral_now(self) -> np.ndarray:
        """The integral term (B, 3) N in the state now: updated with the sensed payload's error
        from the plan one step ahead (:class:`~slung.control.PayloadIntegral`) once per state,
        as the re-planner updates its own before it commands a step (a copy that did not step
        keeps its term)."""
        assert self.integral is not None and self.reference is not None  # made for the track task
        if self._integral_version == self._version:  # asked again in the same state (observation, base, step)
            return self.integral.value
        k = self.core.step_index  # (B,) int
        due = self._integral_step != k
        if due.any():
            every = bool(due.all())  # the usual case: no mask to apply
            self.integral.update(self.reference.payload_next(k) - self.core.observed.payload,
                                 where=None if every else due)
            self._integral_step[:] = k if every else np.where(due, k, self._integral_step)
        self._integral_version = self._version
        return self.integral.value

    def _elapsed(self, k: np.ndarray | None = None) -> np.ndarray:
        """The elapsed fraction of the time limit (R,) at steps k (R,) (default each copy's)."""
        return np.minimum((self.core.step_index if k is None else k) / self.limit_steps, 1.0)

    def observation(self) -> np.ndarray:
        """Centralised observations (B, obs_size) float32, within +-:data:`~slung.envs.observe.OBS_BOUND`."""
        return self._observe(agents=False)

    def agent_observations(self) -> np.ndarray:
        """Per-agent observations (B, n, agent_obs_size) float32, finite."""
        return self._observe(agents=True)

    def _observe(self, agents: bool) -> np.ndarray:
        """The observations of one layout: a few copies through its affine map, else its assembly."""
        snap, K, times = self.core.observed, self.config.obstacles_observed, self.core.obstacle_times()
        slots = self.agent_slots if agents else self.slots
        z = self._affine_inputs(agents)
        if z is not None:
            slot_values = observe.uav_slot_values if agents else observe.payload_slot_values
            return self._affine_layout(agents)(z, slot_values(snap, self.obstacles, K, slots, times))
        assemble = observe.per_agent if agents else observe.centralised
        return assemble(snap, self.goal, self.weight, self.obstacles, K, self._elapsed(), self._track_pieces(), slots,
                        times)

    def _affine_inputs(self, agents: bool) -> np.ndarray | None:
        """A few copies: the input rows of the observation's affine map (:mod:`~slung.envs.observe_affine`,
        made on first use), or None where the state is not finite (or absurdly large: see
        :func:`~slung.envs.observe_affine.moderate`) or the copies are many (the assembly's slices
        then cost less)."""
        if self.num > FEW_COPIES:
            return None
        if self._inputs is not None and self._inputs[0] == self._version:  # both layouts read the same row
            return self._inputs[1]
        rows = self._affine_layout(agents).inputs(
            self.core.observed, self.weight, self._step_rows(),
            self.integral_now() / self.weight if self.config.observe_integral else None)
        z = rows if moderate(rows) else None
        self._inputs = (self._version, z)
        return z

    def _affine_layout(self, agents: bool) -> AffineObservation:
        """The affine map of one observation layout, made on first use."""
        layout = self._affine.get(agents)
        if layout is None:
            c = self.config
            layout = self._affine[agents] = AffineObservation(agents, self.n, self.goal, c.obstacles_observed,
                                                              len(c.lookahead), self.track, self.thrust_observed,
                                                              c.observe_integral)
        return layout

    def _tracker_force(self) -> np.ndarray:
        """The plan tracker's thrusts (B, n, 3) N for the sensed states, plus the integral term in
        action residual-tracker-integral: for a few copies and the tracker's plain gains the
        affine map of the observation's input rows (:class:`~slung.envs.tracker_affine.AffineTrackerBase`)."""
        s, k = self.core.observed, self.core.step_index
        assert self.tracker is not None  # made for the tracker-based actions
        integral = self.action == TRACKER_INTEGRAL
        if self.tracker.plain and (self.config.observe_integral or not integral):
            z = self._affine_inputs(agents=False)
            if z is not None:
                if self._base_map is None or self._base_map.tracker is not self.tracker:  # (made for this tracker)
                    self._base_map = AffineTrackerBase(self.tracker, self._affine_layout(False), self.weight, integral)
                return self._base_map(k, z)
        force = self.tracker(k, s.uav, s.uav_vel, s.payload, s.payload_vel)
        return force + self.integral_now()[:, None] if integral else force

    # ---- expert -------------------------------------------------------------------------------
    def expert_action(self) -> np.ndarray:
        """The action (B, n * per_uav) in [-1, 1] that flies what the expert flies, for the
        sensed states. Expert "plan": force mode, its thrusts; setpoint mode, its setpoints;
        "residual" and "residual-force", zero (the base action these modes correct *is* the
        expert's); "residual-tracker", the correction from the plan tracker's thrusts to the
        expert's (clipped). Expert "replan": force mode, the re-planners' thrusts (each copy
        at its own time); the residual modes, the correction from the mode's base thrusts to
        them (clipped). Reach without ``plan=`` plans the scenario on the first call (cached).
        Call it once per step, before :meth:`step` (it advances the expert's PID and the
        re-planners' clocks)."""
        self._ensure_expert()
        if self.replanners is not None:
            a = self._replan_force_action()
            if self.action in RESIDUAL:
                a = clip((a - self._residual_base()) / self.config.residual_scale, -1.0, 1.0)
        elif self.action in ("residual", "residual-force"):
            a = np.zeros((self.num, self.n, self.action_size))
        elif self.action in TRACKER_BASED:
            a = clip((self._expert_force_action() - self._residual_base()) / self.config.residual_scale, -1.0, 1.0)
        elif self.core.action == "force":
            a = self._expert_force_action()
        else:
            a = self._expert_setpoint_action()
        return a.reshape(self.num, -1).astype(np.float32)

    def _ensure_expert(self) -> None:
        """Reach without a plan: plan the scenario now and start the expert on it."""
        if self.expert is not None:
            return
        self.plan = plan_for(self.scenario)
        self.reference = Reference.from_plan(self.plan, self.config.control_dt, self.config.hold)
        self.expert = ExpertController(self.reference, self.scenario)
        self.expert.reset(self.num)
        self._make_replanners()

    def _make_replanners(self) -> None:
        """Expert "replan" with a plan: one re-planner per copy, from that plan."""
        if self.expert_kind == "replan" and self.plan is not None:
            from slung.envs.replan_expert import ReplanExpert

            assert self.replan_options is not None  # checked for expert "replan"
            self.replanners = ReplanExpert(self.scenario, self.plan, self.num, self.config.control_dt,
                                           self.config.hold, self.replan_options)

    def _replan_force_action(self) -> np.ndarray:
        """The re-planners' thrust action (B, n, 3) for the sensed states at each copy's time."""
        assert self.replanners is not None  # expert "replan" with a plan
        integral = self.integral_now() if self.config.expert_integral == "base" else None
        force = self.replanners.thrust(self.core.observed, self.core.step_index, self.core.hover, integral)
        return self.core.force_to_action(force)

    def _residual_base(self) -> np.ndarray:
        """The action a residual corrects (B, n, per_uav): the expert's setpoints or thrusts, or
        the plan tracker's thrusts; computed once per state (the expert's PID advances once)."""
        if self._base is not None and self._base[0] == self._version:
            return self._base[1]
        if self.action == "residual":
            base = self._expert_setpoint_action()
        elif self.action in TRACKER_BASED:
            base = self.core.force_to_action(self._tracker_force())
        else:
            base = self._expert_force_action()
        self._base = (self._version, base)
        return base

    def _expert_force_action(self) -> np.ndarray:
        """The expert's thrust action (B, n, 3) for the sensed states; advances its PID."""
        assert self.expert is not None  # made with the plan (_ensure_expert without one)
        s, k = self.core.observed, self.core.step_index
        return self.core.force_to_action(self.expert(k, s.uav, s.uav_vel, s.payload, s.payload_vel))

    def _expert_setpoint_action(self) -> np.ndarray:
        """The expert's setpoint action (B, n, 6) for the sensed states."""
        assert self.expert is not None  # made with the plan (_ensure_expert without one)
        s, k = self.core.observed, self.core.step_index
        pos_sp, vel_sp = self.expert.setpoints(k, s.uav, s.uav_vel, s.payload, s.payload_vel)
        return self.core.setpoint_to_action(pos_sp, vel_sp)


def _row(snap, b: int):
    """Copy b of a snapshot as a batch of one (the arrays the task functions read)."""
    return dataclasses.replace(snap, payload=snap.payload[b:b + 1], payload_vel=snap.payload_vel[b:b + 1],
                               uav=snap.uav[b:b + 1], uav_vel=snap.uav_vel[b:b + 1])

