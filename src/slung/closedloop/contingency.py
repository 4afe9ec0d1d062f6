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
from typing import TYPE_CHECKING

import numpy as np

from slung.closedloop.clearance import BodyCheck, ObstacleTrack, reference_clearance
from slung.control.reference import Reference
from slung.infra.untrusted import check_number
from slung.model.fast_model import FastModel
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
    """

    horizon: float = 2.0
    margin: float | None = None
    check_dt: float = 0.1
    contingency_horizon: float = 6.0
    decel: float = 1.5
    evade_distance: float = 1.5
    headings: int = 8

    def __post_init__(self) -> None:
        for name in ("horizon", "check_dt", "contingency_horizon", "decel", "evade_distance"):
            check_number(f"guard.{name}", getattr(self, name), low=0.0, low_open=True)
        check_number("guard.margin", self.margin, allow_none=True, what="a finite distance in m or None")
        check_number("guard.headings", self.headings, low=0, integer=True)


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
        """The brake and every evasion from ``state`` at ``t``; the one of largest clearance
        over ``contingency_horizon`` s (the brake unless an evasion is clearer by 5 cm)."""
        o, system = self.options, self.scenario.system
        duration = o.contingency_horizon
        candidates = [(contingency_reference(system, state, self.dt, o.decel, None, duration), "brake")]
        p = np.asarray(state[:3], float)
        for h in range(o.headings):
            angle = 2.0 * math.pi * h / o.headings
            target = p + o.evade_distance * np.array([math.cos(angle), math.sin(angle), 0.0])
            candidates.append((contingency_reference(system, state, self.dt, o.decel, target, duration),
                               f"evade {math.degrees(angle):.0f} deg"))
        scores = [self.clearance(ref, t, t, duration) for ref, _ in candidates]
        best = int(np.argmax(scores))
        if scores[best] < scores[0] + 0.05:
            best = 0
        return candidates[best][0], t, candidates[best][1]


#: m/s: the mean speed of a held team's way back onto the path it left (:func:`wait_then_go_guess`)
REJOIN_SPEED = 0.4
#: m: a team this near the path's nearest node is on it (no way back to fly)
ON_PATH = 0.05
#: m/s: an obstacle slower than this stands still for :func:`wait_then_go_guess` (an estimate's noise)
MOVING_SPEED = 0.05


def wait_then_go_guess(scenario: Scenario, nodes: int, start: np.ndarray, clearance: float, step: float = 0.25,
                       longest: float = 8.0, check_dt: float = 0.1,
                       along: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[dict, float]:
    """A re-plan's guess from ``start`` (nx,) in ``scenario`` (its obstacles where they are now,
    moving at their velocities): hold where the team is for a wait ``w``, then go to the goal.

    Ways to go: the straight line (:func:`slung.planner.guess.straight_line_guess`) and, given
    ``along`` (times (K,) s and states (K, nx) of a path clear of the standing obstacles, e.g.
    the plan in force), back onto that path at its node nearest the team and along it to its end
    (:func:`_rejoin_way`). A way is taken only if it keeps ``clearance`` (m) from the standing
    obstacles, or as much as ``along`` keeps itself (a time-optimal path runs close by them); its
    wait ``w`` is the first multiple of ``step`` s up to ``longest`` whose path keeps
    ``clearance`` from every moving obstacle as it moves (checked every ``check_dt`` s). Of the
    ways taken, the one that arrives first; none: the straight line after ``longest``. A guess
    behind a crosser rather than through it, and round the trees as the path went: the shifted
    plan a held team would otherwise be warm-started from runs through the crosser, and in a
    forest the straight line runs through a tree. Returns (the guess dict, w)."""
    system = scenario.system
    nq = system.nq
    x0 = np.asarray(start, float).copy()
    ways = [_straight_way(scenario, nodes, x0)] + ([_rejoin_way(x0, *along, nq)] if along is not None else [])
    velocities = np.array([o.velocity for o in scenario.obstacles], float).reshape(-1, 3)
    moves = np.linalg.norm(velocities, axis=1) > MOVING_SPEED
    checks: dict[bool, tuple[ObstacleTrack, BodyCheck] | None] = {}
    for kind in (False, True):
        kept = tuple(o for o, m in zip(scenario.obstacles, moves) if m == kind)
        checks[kind] = (ObstacleTrack(kept, velocities[moves == kind], known=True),
                        BodyCheck(system, scenario.body, kept, threshold=clearance)) if kept else None
    standing, moving = checks[False], checks[True]
    chosen = None
    for k, (t_go, at) in enumerate(ways):
        fine = np.linspace(0.0, t_go, max(int(math.ceil(t_go / check_dt)), 2) + 1)
        q_go = np.concatenate([x0[None, :nq], at(fine)[0]])
        if standing is not None:  # the standing obstacles: the same whenever the team goes
            floor = clearance
            if k > 0 and along is not None:
                floor = min(clearance, _path_clearance(standing, np.asarray(along[1])[:, :nq]) - 0.01)
            if _path_clearance(standing, q_go) < floor:
                continue
        for wait in np.arange(0.0, longest + 1e-9, step):
            if moving is None or float(moving[1](moving[0], np.concatenate([[0.0], wait + fine]), q_go).min()) >= clearance:
                if chosen is None or wait + t_go < chosen[0] + chosen[1]:
                    chosen = (float(wait), t_go, at)
                break
    if chosen is None:
        chosen = (float(longest), ways[0][0], ways[0][1])
    wait, t_go, at = chosen
    total = wait + t_go
    tau = np.linspace(0.0, total, nodes + 1)
    q, qd = at(np.clip(tau - wait, 0.0, t_go))
    qd = np.where((tau > wait)[:, None], qd, 0.0)
    q[0], qd[0] = x0[:nq], x0[nq:]
    _, alpha, beta = system.unpack_q(q)
    controls = np.stack([system.hover_control(alpha[k], beta[k]) for k in range(nodes)])
    return {"t_final": total, "states": np.concatenate([q, qd], axis=1), "controls": controls}, wait


def _path_clearance(standing: tuple[ObstacleTrack, BodyCheck], q: np.ndarray) -> float:
    """The least clearance (m) that coordinates ``q`` (K, nq) keep from standing obstacles."""
    track, check = standing
    return float(check(track, np.zeros(len(q)), q).min())


def _straight_way(scenario: Scenario, nodes: int, x0: np.ndarray):
    """(duration s, at): the straight line from ``x0`` to the goal at the pace of
    :func:`slung.planner.guess.straight_line_guess`; ``at(tau)`` gives its coordinates and rates
    (len(tau), nq) at times ``tau`` (s) into it (a smooth step, at rest at both ends)."""
    from slung.planner.guess import straight_line_guess

    nq = scenario.system.nq
    t_go = float(straight_line_guess(scenario, nodes, x0)["t_final"])
    q0, q1 = x0[:nq], scenario.goal.q()

    def at(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phase = np.clip(np.asarray(tau, float) / t_go, 0.0, 1.0)
        s, s_dot = 3 * phase**2 - 2 * phase**3, (6 * phase - 6 * phase**2) / t_go
        return q0 + s[:, None] * (q1 - q0), s_dot[:, None] * (q1 - q0)

    return t_go, at


def _rejoin_way(x0: np.ndarray, times: np.ndarray, states: np.ndarray, nq: int):
    """(duration s, at) of the way from ``x0`` back onto a path (``times`` (K,) s, ``states``
    (K, nx)): a smooth step at :data:`REJOIN_SPEED` on average (at least 1 s; none from within
    :data:`ON_PATH` of it) to the path's node whose payload is nearest the team's, then the path
    from that node to its end at its own pace; ``at`` as in :func:`_straight_way`."""
    times, states = np.asarray(times, float), np.asarray(states, float)
    distance = np.linalg.norm(states[:, :3] - x0[None, :3], axis=1)
    j = int(np.argmin(distance))
    q0, q1 = x0[:nq], states[j, :nq]
    t_join = 0.0 if distance[j] <= ON_PATH else max(1.0, float(distance[j]) / REJOIN_SPEED)
    rest_t, rest = times[j:] - times[j], states[j:]

    def at(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tau = np.asarray(tau, float)
        q, qd = np.repeat(q1[None], len(tau), axis=0), np.zeros((len(tau), nq))
        if t_join > 0:
            phase = np.clip(tau / t_join, 0.0, 1.0)
            s, s_dot = 3 * phase**2 - 2 * phase**3, (6 * phase - 6 * phase**2) / t_join
            q, qd = q0 + s[:, None] * (q1 - q0), s_dot[:, None] * (q1 - q0)
        later = tau > t_join if t_join > 0 else np.ones(len(tau), dtype=bool)
        if later.any() and len(rest_t) > 1:
            u = tau[later] - t_join
            q[later] = np.stack([np.interp(u, rest_t, rest[:, i]) for i in range(nq)], axis=1)
            qd[later] = np.stack([np.interp(u, rest_t, rest[:, nq + i]) for i in range(nq)], axis=1)
        return q, qd

    return t_join + float(rest_t[-1]), at
