"""Re-planning in closed loop: the time-optimal planner as a receding-horizon controller.

A layer above :mod:`slung.planner` and :mod:`slung.control` (which the simulators import, so it
cannot import the planner itself): ``slung.Replanner``.

Every ``period`` seconds :class:`Replanner` takes the team's state (the estimate of a
:class:`~slung.closedloop.estimation.StateObserver` fed with the noisy measurements at every control
step), plans from it to the goal (:func:`slung.plan` with ``initial_state``), warm-started with
its newest plan shifted to now (primal and dual, :func:`slung.planner.shift.shifted_guess`),
under ``time_limit``; a
:class:`~slung.control.PlanTracker` flies the newest plan, with an integral term on the payload's
error that takes out what no plan knows about (a heavier payload, a longer cable, a steady
wind). With moving obstacles every re-plan sees them where they are now and as they are
predicted to move (``obstacles``: ``"known"`` velocities, or ``"constant-velocity"`` estimated
from the last two measurements).

Honest timing: the new plan takes effect only ``delay`` after its state was measured, by
default the wall time its solve took (``delay="measured"``; a number of seconds makes runs
reproducible), and the simulated world moves on meanwhile: the plan's clock starts at the
measurement, so the tracker picks it up that far along, and the next re-plan starts only then
(one solver). A re-plan that fails or runs over its time limit leaves the plan in force; the
next one then starts from the cut one's last iterate (``resume``). Below ``min_remaining``
seconds to go no more re-plans are made: the newest plan is flown to its end and the goal held.

Every re-plan is logged (:attr:`Replanner.log`, :class:`Replan`): when, its status, IPOPT
iterations, wall time, t_N and the problem it solved (:class:`ReplanProblem`, which
:func:`solve_replan` solves again).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slung.closedloop.contingency import wait_then_go_guess
from slung.closedloop.estimation import MeasurementGuard, ObserverNoise, StateObserver
from slung.closedloop.replan_options import ReplanOptions, check_replanner
from slung.control.integral import PayloadIntegral
from slung.control.reference import Reference
from slung.control.tracker import PlanTracker, TrackerGains
from slung.model.geometry import reference_point
from slung.model.kinematics import state_from_positions
from slung.planner.collision import cuboid_distances
from slung.planner.inputs import range_excess, state_bounds
from slung.planner.options import check_options
from slung.planner.problem import use_clock
from slung.planner.result import PlanStatus
from slung.planner.shift import departure_time, nearest_time, shifted_guess
from slung.planner.solve import plan as plan_task

_LOG = logging.getLogger(__name__)


#: a re-plan starts next to its optimum: a small barrier parameter held (monotone) rather than
#: adapted, and a stop at the first acceptable iterate, whatever the objective's last change
#: (which otherwise sent 1 in 10 re-plans on to a smaller barrier for 5-7 more iterations);
#: MUMPS without its max-weight matching and scaling (its analysis cost a third of a
#: 4-iteration re-plan) and with 100 % spare workspace instead of IPOPT's 1000 % (page faults:
#: a tenth of the solve). Measured in docs/design-notes/replanning-warm-start.md.
REPLAN_IPOPT: dict[str, Any] = {"acceptable_iter": 1, "acceptable_obj_change_tol": 1e20, "mu_strategy": "monotone",
                                "mu_init": 1e-5, "mumps_permuting_scaling": 0, "mumps_scaling": 0,
                                "mumps_mem_percent": 100}

#: planner options of a re-plan, under ReplanOptions.planner_options: its verify on 5 RK4 steps
#: per interval instead of 20 (124 re-plans of forest-3uav test 0-2: the same verdict as the full
#: verify on every one, and the re-plan's wall median 131 ms instead of 172 ms), and 0.3 N of
#: tension kept in hand, so that a plan made from a disturbed state does not brake on slack
#: cables (forest-3uav closed loop: 100 % delivered, no contact, against 92 % and 2 contacts);
#: and no NLP built past the time limit for a refinement (a new shape, one more RK4 sub-step, takes
#: 1-1.5 s to build: a stall in flight; the re-plan ends ``time_limit`` and the next goes on)
REPLAN_PLANNER_OPTIONS: dict[str, Any] = {"verify_substeps": 5, "tension_margin": 0.3, "refine_past_limit": False}

#: what a re-plan from a fresh guess (a held team's wait-then-go: primal only, far from its
#: optimum) changes in :data:`REPLAN_IPOPT`: its barrier starts at 1e-3, not 1e-5 (13 held
#: re-plans of ambush-3uav test 0-15, ``benchmarks/held_barrier.py``: 56 IPOPT iterations median
#: against 140; see docs/design-notes/replanning-safety.md); the re-plan that goes on from its iterate, if it was
#: cut, starts from the barrier it stopped at. ``ReplanOptions.ipopt`` overrides both.
FRESH_GUESS_IPOPT: dict[str, Any] = {"mu_init": 1e-3}


#: m: the clearance from the obstacles (as predicted to move) that the path of a held team's
#: fresh guess keeps (:func:`slung.closedloop.contingency.wait_then_go_guess`)
WAIT_CLEARANCE = 0.3


#: N: what the re-plans' tension margin keeps below the least hover tension at the start and
#: the goal (:func:`feasible_tension_margin`)
TENSION_SLACK = 0.02


#: m: an obstacle this near the first plan's cable cuboids is in every re-plan's NLP in a world
#: with moving obstacles (the planner's prune margin, 1 m, and an evasion's 1.5 m aside) ...
REPLAN_REACH = 2.5
#: ... the nearest this many beyond those the first plan holds (each costs its OBCA multipliers
#: at every node: a dense forest would make every re-plan several times larger)
REPLAN_REACH_MAX = 4

#: the largest constraint violation (IPOPT's, scaled: m, N, rad) of a re-plan's last iterate
#: that ``fly_iterates`` flies
ITERATE_VIOLATION = 0.005


@dataclass(frozen=True)
class ReplanProblem:
    """What one re-plan solves: a plan from ``start`` (nx,) to the goal in ``world`` (the
    scenario as the re-plan sees it), warm-started with the plan ``warm_from`` (the plan in
    force, or the last iterate of a re-plan its time limit cut) shifted by ``shift`` s along
    it (:func:`solve_replan`); or, when ``guess`` is given (a guess dict, e.g.
    :func:`slung.closedloop.contingency.wait_then_go_guess`), from that guess on ``warm_from``'s N and
    obstacles."""

    world: Any
    warm_from: Any
    shift: float
    start: np.ndarray
    guess: dict[str, Any] | None = None


def solve_replan(problem: ReplanProblem, planner_options: dict[str, Any], ipopt: dict[str, Any],
                 time_limit: float | None = None):
    """The plan of ``problem`` (a :class:`slung.Plan`): :func:`slung.plan` from its start on the
    N of the plan in force, warm-started with that plan shifted
    (:func:`~slung.planner.shift.shifted_guess`), under ``planner_options``, IPOPT options
    ``ipopt`` and ``time_limit`` (s)."""
    warm = problem.warm_from
    if problem.guess is not None:
        guess = dict(problem.guess)
        kept = warm.multipliers.get("kept_obstacles")
        if kept is not None:  # the warm start's obstacles: the same NLP shape, nothing built
            guess.setdefault("kept_obstacles", kept)
    else:
        # a plan whose clock has not started yet (made for a held team) is shifted by nothing
        guess = shifted_guess(warm, min(max(problem.shift, 0.0), warm.t_final * (1 - 1e-9)), problem.start)
    return plan_task(problem.world, nodes=warm.nodes, initial_state=problem.start, initial_guess=guess,
                     search="straight", time_limit=time_limit, options={**planner_options, "ipopt": ipopt})


@dataclass
class Replan:
    """One re-plan: measured at ``t`` (s, the episode's clock), its plan's status, IPOPT
    iterations, wall time (s), t_N (s), when it took effect (NaN: it did not), its plan and
    the problem it solved (which ``benchmarks/replan_replay.py`` solves again)."""

    t: float
    status: str
    iterations: int
    wall_s: float
    t_final: float
    effective_at: float
    plan: Any = field(default=None, repr=False)
    problem: ReplanProblem | None = field(default=None, repr=False)


class Replanner:
    """A receding-horizon controller: thrusts (n, 3) N for one team, re-planning as it flies.

    Args:
        scenario: the task (its obstacles at t = 0 of the episode).
        plan: the first plan (from the scenario's start, e.g. ``slung.plan(scenario)``).
        dt: control period (s).
        options: :class:`ReplanOptions`.
        gains: the plan tracker's :class:`TrackerGains`.
        hold: how long (s) the goal is held after a plan's t_N (the reference's tail).
    """

    def __init__(self, scenario, plan, dt: float, options: ReplanOptions | dict[str, Any] | None = None,
                 gains: TrackerGains | None = None, hold: float = 5.0) -> None:
        dt, options, hold = check_replanner(scenario, plan, dt, options, gains, hold)
        self.scenario, self.dt, self.hold = scenario, dt, hold
        self.options = options
        self.gains = gains
        self._planner_options = {**REPLAN_PLANNER_OPTIONS, **self.options.planner_options,
                                 "soft_ranges": self.options.soft_ranges == "always"}
        if "tension_margin" not in self.options.planner_options:
            self._planner_options["tension_margin"] = feasible_tension_margin(scenario, REPLAN_PLANNER_OPTIONS["tension_margin"])
        self._ipopt = {**REPLAN_IPOPT, **self.options.ipopt}
        self._fresh_ipopt = {**REPLAN_IPOPT, **FRESH_GUESS_IPOPT, **self.options.ipopt}
        self._checked_options = check_options(self._planner_options)  # as the planner reads them (state bounds)
        self._nq = scenario.system.nq
        self._observer = (StateObserver(scenario.system, self.dt, ObserverNoise(**self.options.observer_noise))
                          if self.options.observer and self.options.replan else None)
        self._first = self._preflight(plan)
        self._measurements = MeasurementGuard(scenario.system.n, _measurement_of(plan))
        self._warm_moving_shape()
        self._guard = self._make_guard()
        self.reset()

    def _preflight(self, plan):
        """The first plan, solved again from itself (primal-dual) as a re-plan is: under the
        re-plans' margins (so that every plan flown holds the same ones:
        :data:`REPLAN_PLANNER_OPTIONS` and ``planner_options``) and their IPOPT options, so that
        the first re-plan starts from a point on the re-plans' barrier path and finds their IPOPT
        instance built. The given plan if it was made so already, or if that fails."""
        margins = {k: v for k, v in self._planner_options.items() if k.endswith("_margin")}
        kept = plan.multipliers.get("kept_obstacles")
        wanted = self._replan_obstacles(plan)  # the plan's own among them
        if kept is not None and not wanted <= {int(k) for k in np.atleast_1d(kept)}:
            # a first plan that left out an obstacle the re-plans may meet (a mover believed
            # standing far away, one beside the path that a detour reaches): again from its
            # trajectory alone with them in, so that the re-plans, which keep their warm start's
            # obstacles, keep them (and their problem shape is built before flight, not in it)
            guess = {"t_final": plan.t_final, "states": plan.states, "controls": plan.controls,
                     "kept_obstacles": np.array(sorted(wanted), int)}
            again = plan_task(plan.scenario, nodes=plan.nodes, initial_guess=guess, search="straight",
                              options={**self._planner_options, "ipopt": self._ipopt})
            return again if again.success else plan
        if plan.options.get("ipopt") == self._ipopt and all(plan.options.get(k) == v for k, v in margins.items()):
            return plan
        # in the plan's own world: what was believed before flight, not what the re-plans measure
        again = plan_task(plan.scenario, nodes=plan.nodes, initial_guess=plan, search="straight",
                          options={**self._planner_options, "ipopt": self._ipopt})
        return again if again.success else plan

    def _replan_obstacles(self, plan) -> set[int]:
        """The obstacles every re-plan's NLP holds in a world with moving obstacles: the movers,
        the plan's own, and the nearest :data:`REPLAN_REACH_MAX` others within
        :data:`REPLAN_REACH` of its cable cuboids (where a detour or an evasion may take the
        team), so that no re-plan in flight adds one and waits for a new problem shape to be
        built. In a static world, none beyond the plan's."""
        if not self.scenario.moving:
            return set()
        kept = plan.multipliers.get("kept_obstacles")
        held = set(range(len(self.scenario.obstacles))) if kept is None else {int(k) for k in np.atleast_1d(kept)}
        held |= {k for k, o in enumerate(self.scenario.obstacles) if o.moving}
        payload, alpha, beta = self.scenario.system.unpack_q(np.asarray(plan.states)[:, :self._nq])
        distance = cuboid_distances(plan.scenario, payload, alpha, beta, distmax=REPLAN_REACH + 1.0).min(axis=(0, 1))
        near = [k for k in np.argsort(distance, kind="stable") if distance[k] < REPLAN_REACH and k not in held]
        return held | {int(k) for k in near[:REPLAN_REACH_MAX]}

    def _warm_moving_shape(self) -> None:
        """With moving obstacles that the first plan believed standing (an ambush), one solve
        before flight in its world with them moving (1 um/s): the re-plans' problem shape (with
        obstacle velocities) and its IPOPT instance built, not on the first re-plan that sees
        them move."""
        if not (self.scenario.moving and self.options.replan) or self._first.scenario.moving:
            return
        believed = self._first.scenario
        obstacles = tuple(dataclasses.replace(o, velocity=(1e-6, 0.0, 0.0)) if truth.moving else o
                          for o, truth in zip(believed.obstacles, self.scenario.obstacles, strict=True))
        plan_task(believed.replace(obstacles=obstacles), nodes=self._first.nodes, initial_guess=self._first,
                  search="straight", options={**self._planner_options, "ipopt": self._ipopt})

    def _make_guard(self):
        """The :class:`~slung.closedloop.contingency.SafetyGuard` of a scenario with obstacles: with the
        fallback when re-planning, else only counting (the open loop)."""
        from slung.closedloop.contingency import GuardOptions, SafetyGuard

        if not self.scenario.obstacles:
            return None
        known = self.options.obstacles == "known"
        believed = self.scenario if known else self._first.scenario  # the truth, or the first plan's belief
        prior = np.array([o.velocity for o in believed.obstacles], float).reshape(-1, 3)
        return SafetyGuard(self.scenario, self.dt, GuardOptions(**self.options.guard), known=known,
                           prior_velocities=prior, fallback=self.options.fallback and self.options.replan)

    @property
    def safety(self) -> dict[str, int]:
        """The guard's counts (:attr:`slung.closedloop.contingency.SafetyGuard.counts`): control steps on
        a plan whose next ``guard["horizon"]`` s meet the estimated world, fallback engagements and steps,
        cut re-plans' iterates flown."""
        if self._guard is None:
            return {}
        return dict(self._guard.counts)

    @property
    def engagements(self) -> list:
        """Every fallback of the episode (:class:`slung.closedloop.contingency.Engagement`)."""
        return [] if self._guard is None else list(self._guard.engagements)

    # ---- state ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the first plan, the clock at 0, no integral, an empty log."""
        self.log: list[Replan] = []
        self._use(self._first, 0.0)
        self._pending: tuple[Any, float, float] | None = None  # (plan, origin, effective at)
        self._unfinished: tuple[Any, float] | None = None  # (iterate of a cut re-plan, its measurement time)
        self._held_cut: tuple[Any, float] | None = None  # (iterate of a cut held re-plan, the time its t = 0 stands for)
        self._next_replan = self.options.period
        self._held_wall = self.options.time_limit  # s: the last held re-plan's compute (the next one's lead)
        self._integral = PayloadIntegral(1, self.dt, self.options.integral_gain, self.options.integral_limit)
        self._last_obstacles: tuple[float, np.ndarray] | None = None
        self._last_thrust: np.ndarray | None = None  # (nu,) N commanded at the last step
        self._new_plan = False
        self._trackers: dict[int, PlanTracker] = {}
        if self._observer is not None:
            self._observer.reset()
        self._measurements.reset()
        if getattr(self, "_guard", None) is not None:
            self._guard.reset()

    def _use(self, plan, origin: float) -> None:
        self.plan, self.origin = plan, float(origin)
        self.reference = Reference.from_plan(plan, self.dt, self.hold)
        self.tracker = PlanTracker(self.reference, self.gains)

    # ---- control ----------------------------------------------------------------------------
    def thrust(self, t: float, payload: np.ndarray, payload_vel: np.ndarray, uav: np.ndarray,
               uav_vel: np.ndarray, obstacles: tuple | None = None) -> np.ndarray:
        """Thrusts (n, 3) N at episode time ``t`` (s) for the measured payload position and
        velocity (3,) and UAV positions and velocities (n, 3); re-plans first when one is due.
        ``obstacles``: the obstacles as measured now (``obstacles="constant-velocity"``).

        The arguments are checked (:class:`~slung.closedloop.estimation.MeasurementGuard`): a wrong shape,
        a time not finite, negative or earlier than the last is a ValidationError naming it; a
        measurement holding NaN, or one far from where the last one puts the team, is a sensor
        fault, replaced by that prediction (the observer predicts instead of correcting)."""
        t, payload, payload_vel, uav, uav_vel = self._measurements(t, payload, payload_vel, uav, uav_vel)
        if self._observer is not None and not self._measurements.fresh:
            self._observer.predict_next()
        obstacles = self._measurements.obstacles(t, obstacles, self.scenario.obstacles)
        self._take_pending(t)
        state = self._state(t, payload, payload_vel, uav, uav_vel) if self.options.replan else None
        if state is not None and t + 1e-9 >= self._next_replan:
            self._next_replan = t + self.options.period
            # while the fallback flies, the plan in force is not flown: its clock running out
            # says nothing of the way left (a held team stopped re-planning for good)
            held = self._held()
            if held or (self.plan.t_final - (t - self.origin) > self.options.min_remaining
                        and self._off_plan(t, payload)):
                self._replan(t, state, obstacles)
                self._take_pending(t)
        reference, tracker, origin = self.reference, self.tracker, self.origin
        if self._guard is not None:
            if state is None and self._guard.fallback:
                state = state_from_positions(payload, payload_vel, uav, uav_vel, near_alpha=self._alpha_now(t))
            reference, origin = self._guard.step(t, obstacles, self.reference, self.origin, state, self._new_plan)
            self._new_plan = False
            if reference is not self.reference:
                if id(reference) not in self._trackers:
                    self._trackers = {id(reference): PlanTracker(reference, self.gains)}
                tracker = self._trackers[id(reference)]
        k = np.array([int(round((t - origin) / self.dt))])
        force = tracker(k, uav[None], uav_vel[None], payload[None], payload_vel[None])[0]
        integral = self._integral.update((reference.payload_pos(k[0] + 1) - payload)[None])[0]
        thrust = force + integral[None]
        self._last_thrust = thrust.reshape(-1)
        return thrust

    @property
    def integral(self) -> np.ndarray:
        """The integral term (3,) N on every UAV's thrust after the last :meth:`thrust` call
        (:class:`~slung.control.PayloadIntegral`; zero before the first)."""
        return self._integral.value[0].copy()

    @property
    def last_thrust(self) -> np.ndarray | None:
        """The thrusts (nu,) N the last :meth:`thrust` call returned (None before the first)."""
        return None if self._last_thrust is None else self._last_thrust.copy()

    def _state(self, t: float, payload, payload_vel, uav, uav_vel) -> np.ndarray:
        """The state (nx,) a re-plan at ``t`` starts from: the measured one, or the observer's
        estimate after this measurement."""
        measured = state_from_positions(payload, payload_vel, uav, uav_vel, near_alpha=self._alpha_now(t))
        if self._observer is None:
            return measured
        return self._observer.update(measured, self._last_thrust)

    def _off_plan(self, t: float, payload: np.ndarray) -> bool:
        """Whether a re-plan is due: always without a ``trigger``, else when the measured
        payload is farther than it from the plan in force at ``t``."""
        if self.options.trigger is None:
            return True
        return float(np.linalg.norm(self.reference.payload_pos(self._step(t)) - payload)) > self.options.trigger

    def _step(self, t: float) -> int:
        """The control step of the plan in force at episode time ``t`` (its clock starts at its
        measurement)."""
        return int(round((t - self.origin) / self.dt))

    def _alpha_now(self, t: float) -> np.ndarray:
        return self.reference.states[self.reference.index(self._step(t)), 3: self._nq: 2]

    def _take_pending(self, t: float) -> None:
        if self._pending is not None and t + 1e-9 >= self._pending[2]:
            plan, origin, _ = self._pending
            self._pending = None
            self._use(plan, origin)
            self._new_plan = True

    def _held(self) -> bool:
        """Whether the fallback flies (and no plan that took effect since may end it: the team
        then flies that plan, not the contingency)."""
        return self._guard is not None and self._guard.engaged and not self._new_plan

    def _replan(self, t: float, measured: np.ndarray, obstacles: tuple | None) -> None:
        """Plan from ``measured`` (nx,) at ``t``; queue the plan to take effect after its delay."""
        clock = time.thread_time if self.options.clock == "cpu" else time.perf_counter
        t0 = clock()  # the delay counts all the re-plan's work, its warm start included
        warm_from, origin = self.plan, self.origin
        if self._unfinished is not None and t - self._unfinished[1] < self._unfinished[0].t_final:
            warm_from, origin = self._unfinished
        slowdown = float(self.options.compute_slowdown)
        limit = self.options.time_limit
        held = self._held()
        if held and self.options.fallback_time_limit is not None:
            limit = self.options.fallback_time_limit
        world = self._world_at(t, obstacles)
        lead, still = 0.0, False
        if held and self.options.fresh_guess and self.scenario.moving and self._guard.contingency is not None:
            # a held team: the plan in force (and the iterates resumed from it) runs through the
            # crosser it was braked for; start again from where the team is, behind the crosser,
            # and from where the contingency puts it once this re-plan can take effect, not from
            # where it was measured (a plan that leaves before it takes effect starts with a jump)
            measured, lead, still = self._held_start(t, limit)
            world = world.at_time(lead)
        options = self._options_from(measured)
        start = admissible_start(self.scenario, measured, options)
        if held:
            problem = self._held_problem(t, lead, still, world, start, warm_from, origin)
        else:
            problem = ReplanProblem(world, warm_from, t - origin, start)
        try:
            with use_clock(clock):
                new = solve_replan(problem, options, self._ipopt_for(problem), limit / slowdown)
        except Exception as exc:  # noqa: BLE001 - a solver that crashes leaves the plan in force, logged
            wall = (clock() - t0) * slowdown
            _LOG.warning("re-plan at t = %.3f s raised %s: %s; the plan in force is kept", t, type(exc).__name__, exc)
            self._unfinished = None
            self._next_replan = max(self._next_replan, t + wall)
            self.log.append(Replan(t, "error", 0, wall, math.nan, math.nan, None, problem))
            return
        cut = new.status == PlanStatus.TIME_LIMIT and new.multipliers.get("x") is not None
        flown = new.success or self._iterate_ok(new, t)
        wall = (clock() - t0) * slowdown
        self._unfinished = (new, t) if cut and self.options.resume else None
        self._held_cut = (new, t + lead) if cut and still and self.options.resume else None
        delay = wall if self.options.delay == "measured" else float(self.options.delay)
        # a held team's plan starts where the contingency puts it at t + lead: not before; when
        # the team holds still there, a re-plan that took longer starts as it is done
        effective = t + max(delay, lead)
        if lead:
            self._held_wall = wall
        origin_new = effective if still else t + lead
        # one solver: the next re-plan starts once this one is done (or its plan takes effect)
        self._next_replan = max(self._next_replan, effective if flown else t + delay)
        self.log.append(Replan(t, new.status.value, int(new.stats.get("iterations", 0)), wall,
                               float(new.t_final), effective if flown else math.nan, new, problem))
        if flown:
            self._pending = (new, origin_new, effective)

    def _ipopt_for(self, problem: ReplanProblem) -> dict[str, Any]:
        """The IPOPT options of ``problem``: :data:`FRESH_GUESS_IPOPT`'s barrier for a fresh
        guess; going on from a cut re-plan's iterate, the barrier where that one stopped (never
        below the re-plans' own start), so that its work is continued, not started again."""
        if problem.guess is not None:
            return self._fresh_ipopt
        warm = problem.warm_from
        barrier = warm.stats.get("barrier", math.nan) if warm.status == PlanStatus.TIME_LIMIT else math.nan
        if not math.isfinite(barrier) or "mu_init" in self.options.ipopt:
            return self._ipopt
        return {**self._ipopt, "mu_init": max(float(barrier), float(self._ipopt["mu_init"]))}

    def _held_start(self, t: float, limit: float) -> tuple[np.ndarray, float, bool]:
        """Where a held team's re-plan at ``t`` (time limit ``limit``, s) starts: (the
        contingency's state (nx,) at ``t + lead``, lead (s), whether the team holds still then).
        A team held still by the time the re-plan is done is planned one re-plan's compute
        ahead (the last held one's); one still moving then, from where it comes to rest."""
        ref, c_origin, _ = self._guard.contingency
        rest = resting_from(ref, c_origin)
        if self.options.delay != "measured":
            lead = float(self.options.delay)
        elif rest - t <= limit:
            lead = min(limit, max(rest - t, self._held_wall))
        else:
            lead = rest - t
        state = ref.states[int(ref.index(int(round((t + lead - c_origin) / self.dt))))]
        return state, lead, rest <= t + lead + 1e-9

    def _held_problem(self, t: float, lead: float, still: bool, world, start: np.ndarray, warm_from,
                      origin: float) -> ReplanProblem:
        """A held team's re-plan from ``start`` at ``t`` in ``world``: on from the last held
        re-plan's iterate when that one was cut and the team holds still (its wait spent); else
        from the wait-then-follow guess when its start lies ``lead`` s ahead on the contingency;
        else ``warm_from`` (clock started at ``origin``) shifted to where along it the team is
        held, not by its clock."""
        if still and self._held_cut is not None:
            iterate, began = self._held_cut
            shift = min(max(t + lead - began, 0.0), departure_time(iterate, start[:3]))
            return ReplanProblem(world, iterate, shift, start)
        if lead:
            guess, _ = wait_then_go_guess(world, warm_from.nodes, start, WAIT_CLEARANCE, along=self._first)
            return ReplanProblem(world, warm_from, t - origin, start, guess)
        return ReplanProblem(world, warm_from, nearest_time(warm_from, start[:3]), start)

    def _options_from(self, measured: np.ndarray) -> dict[str, Any]:
        """The planner options of a re-plan from ``measured`` (nx,): with ``soft_ranges =
        "outside"`` soft ranges when it lies past the swing ranges or the velocity limit."""
        if self.options.soft_ranges != "outside":
            return self._planner_options
        outside = range_excess(self.scenario, np.asarray(measured, float)[None], self._checked_options)
        return {**self._planner_options, "soft_ranges": bool(np.any(outside > 0.0))}

    def _iterate_ok(self, new, t: float) -> bool:
        """Whether the last iterate ``new`` of a re-plan measured at ``t`` that did not succeed
        may be flown (``fly_iterates``): nearly feasible, and its first ``accept_horizon``
        seconds clear of the world as estimated now (:mod:`slung.closedloop.contingency`)."""
        if not self.options.fly_iterates or self._guard is None or new.states is None:
            return False
        violation = new.stats.get("constraint_violation")
        _LOG.debug("iterate candidate t=%.2f %s violation=%s", t, new.status.value, violation)
        if violation is None or not violation <= ITERATE_VIOLATION or not np.all(np.isfinite(new.states)) \
                or not np.all(np.isfinite(new.controls)) or not new.t_final > 0:
            return False
        try:
            reference = Reference.from_plan(new, self.dt, self.hold)
        except Exception:  # noqa: BLE001 - an iterate that cannot be tabulated is not flown
            return False
        clear = self._guard.clearance(reference, t, t, self.options.accept_horizon)
        ok = clear >= self._guard.margin
        _LOG.debug("iterate t=%.2f %s violation=%.3g clearance=%.3f", t, new.status.value, violation, clear)
        if ok:
            self._guard.counts["iterates_flown"] += 1
        return ok

    def _world_at(self, t: float, obstacles: tuple | None):
        """The scenario a re-plan at ``t`` plans in: its obstacles where they are now, moving
        as known or as estimated from the last two measurements."""
        if not self.scenario.moving:
            return self.scenario
        if self.options.obstacles == "known" or obstacles is None:
            return self.scenario.at_time(t)
        return self._estimated_world(t, obstacles)

    def _estimated_world(self, t: float, obstacles: tuple):
        """The scenario with ``obstacles`` (measured now), each moving at the velocity of its
        centre between the previous measurement and this one (at the first, the velocities the
        first plan was made with: the prior prediction)."""
        centres = np.array([reference_point(o) for o in obstacles])
        velocities = np.array([o.velocity for o in self._first.scenario.obstacles], float)
        if self._last_obstacles is not None and t > self._last_obstacles[0]:
            velocities = (centres - self._last_obstacles[1]) / (t - self._last_obstacles[0])
        self._last_obstacles = (t, centres)
        moved = tuple(dataclasses.replace(o, velocity=tuple(v)) for o, v in zip(obstacles, velocities, strict=True))
        return self.scenario.replace(obstacles=moved)

    # ---- figures ----------------------------------------------------------------------------
    def statistics(self) -> dict[str, float]:
        """:func:`replan_statistics` of this re-planner's log."""
        return replan_statistics([replan_record(self.log)])


def replan_record(replans: Sequence[Replan]) -> dict[str, list]:
    """A re-plan log (:attr:`Replanner.log`) as JSON-ready columns: per re-plan its time (s),
    status, IPOPT iterations, wall time (s), t_N (s) and whether it took effect."""
    return {"t": [r.t for r in replans], "status": [r.status for r in replans],
            "iterations": [r.iterations for r in replans], "wall_s": [r.wall_s for r in replans],
            "t_final": [r.t_final for r in replans], "used": [math.isfinite(r.effective_at) for r in replans]}


def replan_statistics(records: Sequence[dict[str, Any]]) -> dict[str, float]:
    """Over every re-plan of ``records`` (:func:`replan_record` columns, e.g. one per episode):
    their count, the median and p95 of IPOPT iterations and wall time (s), the share that took
    effect and the share that their time limit cut (status "time_limit")."""
    its = np.array([i for r in records for i in r["iterations"]], float)
    wall = np.array([w for r in records for w in r["wall_s"]], float)
    used = np.array([u for r in records for u in r["used"]], float)
    cut = np.array([s == PlanStatus.TIME_LIMIT.value for r in records for s in r["status"]], float)
    if not its.size:
        return {"replans": 0}
    return {"replans": int(its.size), "iterations_median": float(np.median(its)),
            "iterations_p95": float(np.percentile(its, 95)), "wall_median_s": float(np.median(wall)),
            "wall_p95_s": float(np.percentile(wall, 95)), "used_rate": float(used.mean()),
            "cut_rate": float(cut.mean())}


def endpoint_tensions(scenario) -> np.ndarray:
    """The cable tensions (2, n) N of the team hovering at rest in the scenario's start and goal
    configurations (where every plan begins or ends)."""
    from slung.model.fast_model import FastModel

    system = scenario.system
    model = FastModel(system)
    out = []
    for config in (scenario.start, scenario.goal):
        q = np.asarray(config.q(), float)
        _, alpha, beta = system.unpack_q(q)
        u = np.asarray(system.hover_control(alpha, beta), float).reshape(-1)
        _, tension = model.accelerations_and_tensions(np.concatenate([q, np.zeros(system.nq)]), u)
        out.append(np.asarray(tension, float).reshape(-1))
    return np.array(out)


def feasible_tension_margin(scenario, margin: float, slack: float = TENSION_SLACK) -> float:
    """``margin`` (N over T_min), or less where the team hovering at its start or goal holds
    less: a plan ends at rest at the goal, with the hover tensions, so a margin above them makes
    every plan infeasible (on some ambush-3uav tasks a cable carries 0.36-0.44 N there, under
    T_min + 0.3 N); ``slack`` N is kept below them."""
    low = float(endpoint_tensions(scenario).min()) - float(scenario.limits.tension_min) - slack
    return float(min(margin, max(low, 0.0)))


def resting_from(reference: Reference, origin: float) -> float:
    """Episode time (s) from which ``reference`` (its clock started at ``origin``) holds still:
    every later state at zero velocity (a contingency ends held); ``origin`` if it never moves."""
    nq = reference.states.shape[1] // 2
    moving = np.flatnonzero(np.abs(reference.states[:, nq:]).max(axis=1) > 1e-9)
    return float(origin) if not len(moving) else float(origin + (moving[-1] + 1) * reference.dt)


def admissible_start(scenario, measured: np.ndarray, planner_options: dict[str, Any] | None = None) -> np.ndarray:
    """A measured state (nx,) brought 1 mm (or mrad, mm/s) inside the bounds every later state
    of a plan must keep (swing ranges, payload velocity limit; :func:`slung.planner.inputs.state_bounds`):
    the time-optimal plan rides its velocity limit, and sensor noise on top of it would make
    the re-plan infeasible. The payload's position is kept as measured; with the planner option
    ``soft_ranges`` the whole state is (the plan regains the ranges itself)."""
    opts = check_options(planner_options)
    measured = np.asarray(measured, float)
    if opts["soft_ranges"]:
        return measured.copy()
    lo, hi = state_bounds(scenario, opts)
    lo, hi = lo.copy(), hi.copy()
    lo[3:] += 1e-3 * np.isfinite(lo[3:])
    hi[3:] -= 1e-3 * np.isfinite(hi[3:])
    start = np.clip(measured, lo, hi)
    start[:3] = measured[:3]
    return start


def _measurement_of(plan) -> tuple[np.ndarray, ...]:
    """The measurement (payload, its velocity, UAVs, their velocities) of a plan's first state."""
    from slung.model.kinematics import uav_positions, uav_velocities

    sys = plan.scenario.system
    lengths = np.asarray(sys.cable_length, float)
    p, a, b = sys.unpack_q(plan.states[0][: sys.nq])
    v, ad, bd = sys.unpack_q(plan.states[0][sys.nq:])
    return p, v, uav_positions(p, a, b, lengths), uav_velocities(v, a, b, ad, bd, lengths)
