"""A safety layer for the re-planner: a fast dense check of what is flown against the estimated
obstacle motion, and a contingency (brake, hold, evade) flown when no safe plan is at hand.

The re-planner (:class:`slung.Replanner`) plans in the world as it measures it: the obstacles
where they are now, moving as estimated (``ReplanOptions.obstacles``). A plan made before an
obstacle was seen to move, or a re-plan that does not come in time, can lead the team into it.
:class:`SafetyGuard` watches every control step:

* **the check** (:meth:`SafetyGuard.clearance`): the cable bodies of a reference (the plan in
  force, a cut re-plan's last iterate, a contingency) over the next ``horizon`` seconds, every
  ``check_dt``, against every obstacle moved at its estimated velocity, measured as the planner
  and :func:`slung.verify` measure it: the cable cuboids against the obstacles' true shapes,
  exact where it matters (:class:`slung.closedloop.clearance.BodyCheck`: a vectorised lower
  bound, then MuJoCo's exact distance for the pairs within 0.3 m). It "meets" the estimated
  world where the clearance is below ``margin`` (m; by default what :func:`slung.verify` asks
  of a plan: ``obstacle_clearance_min`` less its 5 mm tolerance);
* **the fallback**: when the reference flown meets the estimated world within ``horizon``
  seconds, the team flies a contingency instead, from where it is: to brake to a stop and hold
  (``brake``), or to evade to a point ``evade_distance`` away in one of ``headings``
  directions and hold there, each a payload path of bounded acceleration with the cable angles
  held (:func:`contingency_reference`); the one of largest clearance over ``contingency_horizon``
  seconds is flown (the brake on a tie). A contingency is kept up to date every period while
  it is flown (a fresh one from the current state when the kept one meets the estimated world),
  and the first plan that takes effect and passes the check takes over again.

Counts (:attr:`SafetyGuard.counts`): ``unsafe_plan_steps``, control steps flown on a plan whose
next ``horizon`` seconds meet the estimated world (0 with the fallback on; the open loop's count
without it), ``fallback_engagements``, ``fallback_steps`` and ``unsafe_fallback_steps`` (steps
on a contingency that itself meets the estimated world: the obstacle was too close to avoid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from slung.closedloop.clearance import BodyCheck, ObstacleTrack, reference_clearance
from slung.control.reference import Reference
from slung.infra.untrusted import check_number
from slung.model.fast_model import FastModel
from slung.planner.shift import nearest_time
from slung.verification import TOLERANCES

if TYPE_CHECKING:
    from slung.scenario import Scenario


@dataclass(frozen=True)
class GuardOptions:
    """How :class:`SafetyGuard` checks and falls back (m, s, m/s^2).

    Attributes:
        horizon: seconds ahead of the reference flown that must stay clear (2 s: with 1 s a
            crosser coming up from behind at the team's own pace was seen only when no
            evasion could clear it any more; ambush-3uav test 14 and 18).
        margin: clearance (m) below which a reference meets an obstacle; None (the default):
            what :func:`slung.verify` asks of a plan, the scenario's ``obstacle_clearance_min``
            less verify's distance tolerance (0.045 m for the defaults), so that a plan verify
            passes, flown as planned in the world as estimated, never trips it.
        check_dt: time between the check's samples.
        contingency_horizon: seconds over which the contingencies are compared (6 s: over
            3 s an evasion along a crosser's own heading looked clear and was then caught
            up with where it held, pinned against a standing cylinder).
        decel: the contingency's payload acceleration bound.
        evade_distance: how far an evading contingency goes.
        headings: evasion directions (evenly spread in the horizontal plane; 0: brake only).
        brake_clearance: the brake is flown whenever it keeps ``margin`` plus this (m) from
            the estimated world over ``contingency_horizon``, however much clearer an evasion
            would be: an evasion costs the seconds to go, stop and come back (ambush-3uav on a
            slow machine: 28 of 40 delivered against 15; docs/design-notes/replanning-safety.md).
            None: the clearest contingency.
    """

    horizon: float = 2.0
    margin: float | None = None
    check_dt: float = 0.1
    contingency_horizon: float = 6.0
    decel: float = 1.5
    evade_distance: float = 1.5
    headings: int = 8
    brake_clearance: float | None = 0.1

    def __post_init__(self) -> None:
        for name in ("horizon", "check_dt", "contingency_horizon", "decel", "evade_distance"):
            check_number(f"guard.{name}", getattr(self, name), low=0.0, low_open=True)
        check_number("guard.margin", self.margin, allow_none=True, what="a finite distance in m or None")
        check_number("guard.headings", self.headings, low=0, integer=True)
        check_number("guard.brake_clearance", self.brake_clearance, low=0.0, allow_none=True,
                     what="None or a distance >= 0 in m")


#: m: how near its target an evasion stops there outright (the bang-bang law would otherwise
#: chatter about it at ~0.02 m/s to the end of the contingency: never at rest)
ARRIVED = 0.005


def contingency_reference(system, state: np.ndarray, dt: float, decel: float, target: np.ndarray | None,
                          duration: float) -> Reference:
    """A contingency from ``state`` (nx,): the payload decelerates at ``decel`` m/s^2 to a stop
    (``target`` None: braking) or goes to ``target`` (3,) and stops there (an evasion: bang-bang
    at ``decel``, its velocity first taken to zero across the new direction), the cable angles
    held at the state's, for ``duration`` s (then held). Thrusts: hover plus the payload's
    acceleration times the team's mass shared out."""
    nq = system.nq
    x0 = np.asarray(state, float)
    p0, v0 = x0[:3].copy(), x0[nq: nq + 3].copy()
    steps = int(math.ceil(duration / dt))
    pos, vel, acc = np.empty((steps + 1, 3)), np.empty((steps + 1, 3)), np.zeros((steps + 1, 3))
    p, v = p0, v0
    for k in range(steps + 1):
        pos[k], vel[k] = p, v
        if target is None:
            want = -v
        else:
            to = target - p
            dist = float(np.linalg.norm(to))
            if dist < ARRIVED and float(np.linalg.norm(v)) < 2 * decel * dt:  # there: stop, not chatter about it
                p, v = target.copy(), np.zeros(3)
                pos[k], vel[k] = p, v
                continue
            speed = math.sqrt(2.0 * decel * dist) if dist > 1e-6 else 0.0
            want = (to / max(dist, 1e-9)) * min(speed, 0.8) - v
        step = decel * dt
        norm = float(np.linalg.norm(want))
        a = want / dt if norm <= step else want / norm * decel
        acc[k] = a
        v = v + a * dt
        p = p + v * dt - 0.5 * a * dt * dt
    _, alpha, beta = system.unpack_q(x0[:nq])
    states = np.zeros((steps + 1, 2 * nq))
    states[:, :3], states[:, nq: nq + 3] = pos, vel
    states[:, 3:nq] = x0[3:nq]
    model = FastModel(system)
    hover = np.asarray(system.hover_control(alpha, beta)).reshape(system.n, 3)
    share = (np.asarray(system.uav_mass, float) + system.payload_mass / system.n)[None, :, None]
    thrust = hover[None] + share * acc[:, None, :]
    thrust[-1] = hover
    return Reference(float(dt), float(steps * dt), states, model.uav_positions(states), model.uav_velocities(states),
                     thrust)


def verified_clearance(scenario: Scenario) -> float:
    """The clearance (m) from the obstacles that :func:`slung.verify` asks of a plan of
    ``scenario``: ``limits.obstacle_clearance_min`` less verify's distance tolerance."""
    return float(scenario.limits.obstacle_clearance_min) - TOLERANCES["distance_m"]


@dataclass
class Engagement:
    """One fallback: when it engaged (s), why (the plan's clearance, m), the contingency flown."""

    t: float
    clearance: float
    kind: str
    until: float = math.nan


@dataclass
class SafetyGuard:
    """Checks what the re-planner flies and falls back to a contingency (the module docstring).

    Args:
        scenario: the task flown (its obstacles' shapes; their poses come with each step).
        dt: control period (s).
        options: :class:`GuardOptions`.
        known: the obstacles' velocities are known (else estimated from their poses).
        prior_velocities: (m, 3) m/s believed before the first estimate (the first plan's).
        fallback: False only checks and counts (the open loop's ablation).
    """

    scenario: Scenario
    dt: float
    options: GuardOptions = field(default_factory=GuardOptions)
    known: bool = False
    prior_velocities: np.ndarray | None = None
    fallback: bool = True

    def __post_init__(self) -> None:
        sc = self.scenario
        prior = self.prior_velocities if self.prior_velocities is not None else \
            np.array([o.velocity for o in sc.obstacles], dtype=np.float64).reshape(-1, 3)
        self.track = ObstacleTrack(sc.obstacles, prior, self.known)
        self.margin = verified_clearance(sc) if self.options.margin is None else float(self.options.margin)
        self.check = BodyCheck(sc.system, sc.body, sc.obstacles, threshold=self.margin)
        self.reset()

    def reset(self) -> None:
        self.track.reset()
        self.counts = {"unsafe_plan_steps": 0, "fallback_engagements": 0, "fallback_steps": 0,
                       "unsafe_fallback_steps": 0, "iterates_flown": 0}
        self.engagements: list[Engagement] = []
        self.contingency: tuple[Reference, float, str] | None = None  # (reference, origin, kind) while engaged
        self._checked_at = -math.inf

    @property
    def engaged(self) -> bool:
        return self.contingency is not None

    def clearance(self, reference: Reference, origin: float, t: float, horizon: float | None = None) -> float:
        """:func:`reference_clearance` of ``reference`` from ``t`` against the estimated world."""
        o = self.options
        return reference_clearance(self.check, self.track, reference, origin, t,
                                   o.horizon if horizon is None else horizon, o.check_dt)

    def step(self, t: float, obstacles, reference: Reference, origin: float, state: np.ndarray,
             new_plan: bool) -> tuple[Reference, float]:
        """What to fly at ``t``: (reference, its origin): the plan in force (``reference`` from
        ``origin``) when its next ``horizon`` s are clear, else a contingency from ``state``
        (nx,). ``new_plan``: a plan took effect since the last step (it may end a fallback)."""
        self.track.observe(t, obstacles)
        if self.engaged and not new_plan:
            return self._keep(t, state)
        clear = self.clearance(reference, origin, t)
        if clear >= self.margin:
            if self.engaged:
                self.engagements[-1].until = t
                self.contingency = None
            return reference, origin
        if not self.fallback:
            self.counts["unsafe_plan_steps"] += 1
            return reference, origin
        if not self.engaged:
            self.counts["fallback_engagements"] += 1
            self.engagements.append(Engagement(t, clear, ""))
        return self._keep(t, state, fresh=not self.engaged)

    def _keep(self, t: float, state: np.ndarray, fresh: bool = False) -> tuple[Reference, float]:
        """The contingency flown at ``t``: the kept one while it is clear (checked every
        ``check_dt``), else the best new one from ``state``."""
        if not fresh and self.contingency is not None and t - self._checked_at < self.options.check_dt - 1e-9:
            ref, origin, _ = self.contingency
        else:
            kept_ok = False
            if not fresh and self.contingency is not None:
                ref, origin, _ = self.contingency
                kept_ok = self.clearance(ref, origin, t) >= self.margin
            if not kept_ok:
                self.contingency = self.best_contingency(t, state)
                self.engagements[-1].kind = self.contingency[2]
            self._checked_at = t
            assert self.contingency is not None, "set just above"
            ref, origin, _ = self.contingency
        self.counts["fallback_steps"] += 1
        if self.clearance(ref, origin, t) < self.margin:
            self.counts["unsafe_fallback_steps"] += 1
        return ref, origin

    def best_contingency(self, t: float, state: np.ndarray) -> tuple[Reference, float, str]:
        """The brake and every evasion from ``state`` at ``t``: the brake when its clearance
        over ``contingency_horizon`` s is at least ``margin + brake_clearance``, else the one of
        largest clearance (the brake unless an evasion is clearer by 5 cm)."""
        o, system = self.options, self.scenario.system
        duration = o.contingency_horizon
        brake = contingency_reference(system, state, self.dt, o.decel, None, duration)
        braked = self.clearance(brake, t, t, duration)
        if o.brake_clearance is not None and braked >= self.margin + o.brake_clearance:
            return brake, t, "brake"
        candidates = [(brake, "brake")]
        p = np.asarray(state[:3], float)
        for h in range(o.headings):
            angle = 2.0 * math.pi * h / o.headings
            target = p + o.evade_distance * np.array([math.cos(angle), math.sin(angle), 0.0])
            candidates.append((contingency_reference(system, state, self.dt, o.decel, target, duration),
                               f"evade {math.degrees(angle):.0f} deg"))
        scores = [braked] + [self.clearance(ref, t, t, duration) for ref, _ in candidates[1:]]
        best = int(np.argmax(scores))
        if scores[best] < scores[0] + 0.05:
            best = 0
        return candidates[best][0], t, candidates[best][1]


def wait_then_go_guess(scenario: Scenario, nodes: int, start: np.ndarray, clearance: float, step: float = 0.25,
                       longest: float = 8.0, check_dt: float = 0.1, along=None) -> tuple[dict, float]:
    """A re-plan's guess from ``start`` (nx,) in ``scenario`` (its obstacles where they are now,
    moving at their velocities): hold where the team is for a wait ``w``, then go to the goal,
    ``w`` the first multiple of ``step`` s up to ``longest`` whose path keeps ``clearance`` (m)
    from every obstacle as it moves (checked every ``check_dt`` s). A guess behind a crosser
    rather than through it: the shifted plan a held team would otherwise be warm-started from
    runs through it. The way to the goal: the straight line
    (:func:`slung.planner.guess.straight_line_guess`), or with ``along`` (a plan that avoids the
    standing obstacles, e.g. the first plan) the rest of that plan from its point nearest the
    team, the team's offset from it blended out over the first :data:`JOIN_SHARE` of the way
    (a held re-plan from it took 22-28 IPOPT iterations where the straight line through the
    standing obstacles took 49-116: docs/design-notes/replanning-safety.md).
    Returns (the guess dict on ``nodes`` intervals, w)."""
    system = scenario.system
    nq = system.nq
    x0 = np.asarray(start, float).copy()
    go = _way_to_goal(scenario, nodes, x0, along)
    fine = np.linspace(0.0, 1.0, max(int(math.ceil(go.duration / check_dt)), 2) + 1)
    wait = _first_clear_wait(scenario, x0[:nq], go.positions(fine), go.duration * fine, clearance, step, longest)
    total = wait + go.duration
    tau = np.linspace(0.0, total, nodes + 1)
    q, qd = go.states(np.clip((tau - wait) / go.duration, 0.0, 1.0))
    q[0] = x0[:nq]
    qd[tau < wait] = 0.0
    qd[0] = x0[nq:]
    _, alpha, beta = system.unpack_q(q)
    controls = np.stack([system.hover_control(alpha[k], beta[k]) for k in range(nodes)])
    return {"t_final": total, "states": np.concatenate([q, qd], axis=1), "controls": controls}, wait


#: the share of a followed plan's way over which a held team's offset from it is blended out
JOIN_SHARE = 0.3


@dataclass(frozen=True)
class _Way:
    """A way from the team to the goal in ``duration`` s: the straight line (smoothstep in time)
    or the rest of a plan from ``t0`` with the team's ``offset`` (nq,) blended out."""

    duration: float
    q0: np.ndarray
    q1: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plan: Any = None
    t0: float = 0.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def positions(self, phase: np.ndarray) -> np.ndarray:
        """Generalised positions (len(phase), nq) at the fractions ``phase`` of the way."""
        return self.states(phase)[0]

    def states(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd): positions and rates (len(phase), nq) at the fractions ``phase`` of the way."""
        if self.plan is None:
            s, s_dot = 3 * phase**2 - 2 * phase**3, (6 * phase - 6 * phase**2) / self.duration
            return self.q0 + s[:, None] * (self.q1 - self.q0), s_dot[:, None] * (self.q1 - self.q0)
        nq = len(self.q0)
        sampled = np.asarray(self.plan.sample(self.t0 + phase * self.duration), float)
        b = np.clip(phase / JOIN_SHARE, 0.0, 1.0)
        fade, fade_dot = 1 - (3 * b**2 - 2 * b**3), -(6 * b - 6 * b**2) / (JOIN_SHARE * self.duration)
        q = sampled[:, :nq] + fade[:, None] * self.offset[None]
        qd = sampled[:, nq:] + np.where(phase < JOIN_SHARE, fade_dot, 0.0)[:, None] * self.offset[None]
        return q, qd


def _way_to_goal(scenario: Scenario, nodes: int, x0: np.ndarray, along) -> _Way:
    """The way a held team's guess goes once its wait is over (see :func:`wait_then_go_guess`)."""
    nq = scenario.system.nq
    if along is None:
        from slung.planner.guess import straight_line_guess

        go = straight_line_guess(scenario, nodes, x0)
        return _Way(float(go["t_final"]), x0[:nq], scenario.goal.q())
    t0 = nearest_time(along, x0[:3])
    rest = max(float(along.t_final) - t0, 1e-3)
    joined = np.asarray(along.sample(np.array([t0])), float)[0, :nq]
    return _Way(rest, x0[:nq], plan=along, t0=t0, offset=x0[:nq] - joined)


def _first_clear_wait(scenario: Scenario, q_start: np.ndarray, q_go: np.ndarray, times_go: np.ndarray,
                      clearance: float, step: float, longest: float) -> float:
    """The first multiple of ``step`` (s) up to ``longest`` that a team holding at ``q_start``
    (nq,) may wait before it flies ``q_go`` (k, nq) at ``times_go`` (k,) s after the wait,
    keeping ``clearance`` (m) from every obstacle as it moves; ``longest`` if none does."""
    velocities = np.array([o.velocity for o in scenario.obstacles], float).reshape(-1, 3)
    track = ObstacleTrack(scenario.obstacles, velocities, known=True)
    check = BodyCheck(scenario.system, scenario.body, scenario.obstacles, threshold=clearance)
    q = np.concatenate([q_start[None], q_go])
    wait = 0.0
    for wait in np.arange(0.0, longest + 1e-9, step):
        if float(check(track, np.concatenate([[0.0], wait + times_go]), q).min()) >= clearance:
            break
    return float(wait)
