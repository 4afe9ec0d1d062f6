"""A safety layer for the re-planner: a fast dense check of what is flown against the estimated
obstacle motion, and a contingency (brake, hold, evade) flown when no safe plan is at hand.

The re-planner (:class:`slung.Replanner`) plans in the world as it measures it: the obstacles
where they are now, moving as estimated (``ReplanOptions.obstacles``). A plan made before an
obstacle was seen to move, or a re-plan that does not come in time, can lead the team into it.
:class:`SafetyGuard` watches every control step:

* **the check** (:meth:`SafetyGuard.clearance`): the cable bodies of a reference (the plan in
  force, a cut re-plan's last iterate, a contingency) over the next ``horizon`` seconds, every
  ``check_dt``, against every obstacle moved at its estimated velocity (vectorised, no solver:
  ~0.1 ms). A cylinder is exact up to the cuboid's corners (its axis against the cable's axis
  segment within the cylinder's heights, minus the radius and the cuboid's half width); a box
  counts as the cylinder around it. It "meets" the estimated world where the clearance is
  below ``margin`` (m);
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

from slung.control.reference import Reference
from slung.infra.untrusted import check_number
from slung.model.fast_model import FastModel
from slung.model.system import cable_directions

if TYPE_CHECKING:
    from slung.scenario import Scenario

FAR = 10.0  # m: the clearance reported beyond an obstacle's heights


@dataclass(frozen=True)
class GuardOptions:
    """How :class:`SafetyGuard` checks and falls back (m, s, m/s^2).

    Attributes:
        horizon: seconds ahead of the reference flown that must stay clear (2 s: with 1 s a
            crosser coming up from behind at the team's own pace was seen only when no
            evasion could clear it any more; ambush-3uav test 14 and 18).
        margin: clearance (m) below which a reference meets an obstacle.
        check_dt: time between the check's samples.
        contingency_horizon: seconds over which the contingencies are compared (6 s: over
            3 s an evasion along a crosser's own heading looked clear and was then caught
            up with where it held, pinned against a standing cylinder).
        decel: the contingency's payload acceleration bound.
        evade_distance: how far an evading contingency goes.
        headings: evasion directions (evenly spread in the horizontal plane; 0: brake only).
    """

    horizon: float = 2.0
    margin: float = 0.0
    check_dt: float = 0.1
    contingency_horizon: float = 6.0
    decel: float = 1.5
    evade_distance: float = 1.5
    headings: int = 8

    def __post_init__(self) -> None:
        for name in ("horizon", "check_dt", "contingency_horizon", "decel", "evade_distance"):
            check_number(f"guard.{name}", getattr(self, name), low=0.0, low_open=True)
        check_number("guard.margin", self.margin, what="a finite distance in m")
        check_number("guard.headings", self.headings, low=0, integer=True)


class ObstacleTrack:
    """Where the obstacles are (their reference points, :func:`slung.closedloop.replanning.obstacle_centre`)
    and how fast they move: ``known`` velocities, or estimated from two measurements at least
    ``spacing`` s apart (the first plan's belief until then)."""

    def __init__(self, obstacles, prior_velocities: np.ndarray, known: bool, spacing: float = 0.1) -> None:
        self.shapes = tuple(obstacles)
        self.known, self.spacing = bool(known), float(spacing)
        self._prior = np.asarray(prior_velocities, float).reshape(len(self.shapes), 3)
        self.reset()

    def reset(self) -> None:
        self.t = 0.0
        self.centres = np.array([_centre(o) for o in self.shapes]).reshape(len(self.shapes), 3)
        self.velocities = self._prior.copy()
        self._previous: tuple[float, np.ndarray] | None = None

    def observe(self, t: float, obstacles) -> None:
        """The obstacles as measured at ``t`` (s): None keeps them moving as estimated."""
        if obstacles is None:
            return
        centres = np.array([_centre(o) for o in obstacles]).reshape(len(self.shapes), 3)
        if self.known:
            self.velocities = np.array([o.velocity for o in obstacles], float).reshape(-1, 3)
        elif self._previous is not None and t - self._previous[0] >= self.spacing - 1e-9:
            self.velocities = (centres - self._previous[1]) / (t - self._previous[0])
        if self._previous is None or t - self._previous[0] >= self.spacing - 1e-9:
            self._previous = (t, centres)
        self.t, self.centres = float(t), centres

    def at(self, times: np.ndarray) -> np.ndarray:
        """Reference points (T, m, 3) at episode ``times`` (T,) s, moved as estimated."""
        return self.centres[None] + (np.asarray(times, float) - self.t)[:, None, None] * self.velocities[None]


def _centre(obstacle) -> np.ndarray:
    if hasattr(obstacle, "half_size"):
        return np.asarray(obstacle.center, float)
    return np.array([*obstacle.center, obstacle.base], float)


def body_clearance(system, body, track: ObstacleTrack, times: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Clearance (T,) m of the cable bodies in coordinates ``q`` (T, nq) at episode ``times``
    (T,) s from every obstacle of ``track`` where it is estimated then (the module docstring:
    exact for cylinders up to the cuboid's corners)."""
    times = np.asarray(times, float)
    if not track.shapes:
        return np.full(len(times), FAR)
    payload, alpha, beta = system.unpack_q(np.asarray(q, float))
    eta = cable_directions(alpha, beta)  # (T, n, 3)
    lengths = np.asarray(system.cable_length, float)
    w, e = float(body.half_width), float(body.end_margin)
    centres = track.at(times)  # (T, m, 3)
    radius, low, high = [], [], []
    for o in track.shapes:
        if hasattr(o, "half_size"):
            radius.append(math.hypot(o.half_size[0], o.half_size[1]))
            low.append(-o.half_size[2])
            high.append(o.half_size[2])
        else:
            radius.append(o.radius)
            low.append(0.0)
            high.append(o.height)
    radius_, low_, high_ = np.array(radius), np.array(low), np.array(high)
    z_lo = centres[..., 2] + low_[None] - w  # (T, m)
    z_hi = centres[..., 2] + high_[None] + w
    p = payload[:, None, None, :]  # (T, 1, 1, 3)
    d = eta[:, :, None, :]  # (T, n, 1, 3)
    s0, s1 = -e, lengths[None, :, None] + e  # along the cable (m)
    dz = d[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (z_lo[:, None, :] - p[..., 2]) / dz
        b = (z_hi[:, None, :] - p[..., 2]) / dz
    flat = np.abs(dz) < 1e-9
    inside = (p[..., 2] >= z_lo[:, None, :]) & (p[..., 2] <= z_hi[:, None, :])
    lo = np.where(flat, np.where(inside, s0, np.inf), np.maximum(s0, np.minimum(a, b)))
    hi = np.where(flat, np.where(inside, s1, -np.inf), np.minimum(s1, np.maximum(a, b)))
    rel = centres[:, None, :, :2] - p[..., :2]  # (T, 1, m, 2)
    dxy = d[..., :2]
    norm2 = np.maximum(np.sum(dxy * dxy, axis=-1), 1e-12)
    s = np.clip(np.sum(rel * dxy, axis=-1) / norm2, lo, np.maximum(lo, hi))
    gap = np.linalg.norm(rel - s[..., None] * dxy, axis=-1) - radius_[None, None] - w
    gap = np.where(hi >= lo, gap, FAR)
    return gap.min(axis=(1, 2))


def reference_clearance(system, body, track: ObstacleTrack, reference: Reference, origin: float, t: float,
                        horizon: float, check_dt: float) -> float:
    """The least clearance (m) of ``reference`` (its clock started at episode time ``origin``)
    over episode times [t, t + horizon] every ``check_dt`` (the plan's end held after t_N)."""
    times = t + np.arange(0.0, horizon + 1e-9, check_dt)
    k = reference.index(np.round((times - origin) / reference.dt).astype(int))
    return float(body_clearance(system, body, track, times, reference.states[k, : system.nq]).min())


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
        return reference_clearance(self.scenario.system, self.scenario.body, self.track, reference, origin, t,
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
        if clear >= self.options.margin:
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
                kept_ok = self.clearance(ref, origin, t) >= self.options.margin
            if not kept_ok:
                self.contingency = self.best_contingency(t, state)
                self.engagements[-1].kind = self.contingency[2]
            self._checked_at = t
            assert self.contingency is not None, "set just above"
            ref, origin, _ = self.contingency
        self.counts["fallback_steps"] += 1
        if self.clearance(ref, origin, t) < self.options.margin:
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


def wait_then_go_guess(scenario: Scenario, nodes: int, start: np.ndarray, clearance: float, step: float = 0.25,
                       longest: float = 8.0, check_dt: float = 0.1) -> tuple[dict, float]:
    """A re-plan's guess from ``start`` (nx,) in ``scenario`` (its obstacles where they are now,
    moving at their velocities): hold where the team is for a wait ``w``, then the straight
    line to the goal (:func:`slung.planner.guess.straight_line_guess`), ``w`` the first multiple
    of ``step`` s up to ``longest`` whose path keeps ``clearance`` (m) from every obstacle as
    it moves (checked every ``check_dt`` s). A guess behind a crosser rather than through it:
    the shifted plan a held team would otherwise be warm-started from runs through it.
    Returns (the guess dict, w)."""
    from slung.planner.guess import straight_line_guess

    system = scenario.system
    nq = system.nq
    x0 = np.asarray(start, float).copy()
    go = straight_line_guess(scenario, nodes, x0)
    t_go = float(go["t_final"])
    velocities = np.array([o.velocity for o in scenario.obstacles], float).reshape(-1, 3)
    track = ObstacleTrack(scenario.obstacles, velocities, known=True)
    fine = np.linspace(0.0, 1.0, max(int(math.ceil(t_go / check_dt)), 2) + 1)
    law = 3 * fine**2 - 2 * fine**3
    q_go = x0[None, :nq] + law[:, None] * (scenario.goal.q() - x0[:nq])[None]
    wait = 0.0
    for wait in np.arange(0.0, longest + 1e-9, step):
        q = np.concatenate([x0[None, :nq], q_go])
        times = np.concatenate([[0.0], wait + fine * t_go])
        if float(body_clearance(system, scenario.body, track, times, q).min()) >= clearance:
            break
    wait = float(wait)
    total = wait + t_go
    tau = np.linspace(0.0, total, nodes + 1)
    phase = np.clip((tau - wait) / t_go, 0.0, 1.0)
    s, s_dot = 3 * phase**2 - 2 * phase**3, (6 * phase - 6 * phase**2) / t_go
    q0, q1 = x0[:nq], scenario.goal.q()
    q = q0 + s[:, None] * (q1 - q0)
    qd = s_dot[:, None] * (q1 - q0)
    qd[0] = x0[nq:]
    _, alpha, beta = system.unpack_q(q)
    controls = np.stack([system.hover_control(alpha[k], beta[k]) for k in range(nodes)])
    return {"t_final": total, "states": np.concatenate([q, qd], axis=1), "controls": controls}, wait
