"""Fly a plan with the expert controller in one backend and record what happened.

:func:`fly_plan` is the expert flight of ``make demo`` and of the tests: the plan tabulated at
the control rate (:class:`slung.control.Reference`), the cascade PID with swing damper
(:class:`slung.control.ExpertController`) closing the loop on the simulated UAVs, a hover of
``hold`` seconds over the goal after t_N, and a :class:`Flight` with the trajectory and metrics.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from slung.choices import Backend
from slung.control import ExpertController, PIDGains, Reference, SwingGains
from slung.errors import ValidationError
from slung.infra._reduce import min_last
from slung.sim.analytic import AnalyticSim
from slung.sim.geometry_checks import cable_obstacle_clearance, point_obstacle_distance

# s: the analytic backend's RK4 step; at 20 ms RK4 is within 1e-8 m of a 1 ms step over 2 s of
# hover plus input on the paper's scenarios (tests/test_sim_analytic.py)
ANALYTIC_STEP = 0.02
SLACK_TENSION = 1e-6  # N: an analytic cable whose tension is below this would have to push
SLACK_LENGTH = 1e-3  # m: a MuJoCo cable this much shorter than its length is slack


@dataclass(frozen=True)
class Flight:
    """One flown plan. Arrays over the T+1 recorded control steps (t = 0 first).

    Attributes:
        backend: "mujoco" or "analytic".
        times: (T+1,) s.
        payload, payload_ref: (T+1, 3) flown and planned payload positions (m).
        uav, uav_ref: (T+1, n, 3) flown and planned UAV positions (m).
        tension: (T+1, n) cable tensions (N).
        slack: (T+1, n) whether each cable was slack (see :func:`slack_cables`).
        force: (T, n, 3) commanded thrust vectors (N).
        collided: whether any contact/cable collision happened; ``collision_reason`` what first.
        metrics: see :func:`flight_metrics`.
    """

    backend: str
    times: np.ndarray
    payload: np.ndarray
    payload_ref: np.ndarray
    uav: np.ndarray
    uav_ref: np.ndarray
    tension: np.ndarray
    slack: np.ndarray
    force: np.ndarray
    goal: np.ndarray
    t_final: float
    collided: bool
    collision_reason: str
    metrics: dict = field(default_factory=dict)


def make_sim(scenario, backend: Backend, control_dt: float):
    """A simulator of ``scenario`` in ``backend`` stepping ``control_dt`` s per call."""
    if backend == "mujoco":
        from slung.sim.mujoco_backend import MujocoSim

        return MujocoSim(scenario, control_dt=control_dt)
    if backend == "analytic":
        substeps = max(1, math.ceil(control_dt / ANALYTIC_STEP - 1e-9))
        return AnalyticSim(scenario.system, 1, dt=control_dt / substeps, substeps=substeps)
    raise ValidationError("backend", f"must be 'analytic' or 'mujoco', got {backend!r}")


def fly_plan(plan, backend: Backend = "mujoco", *, control_dt: float = 0.02, hold: float = 5.0,
             gains: PIDGains | None = None, swing: SwingGains | None = None) -> Flight:
    """Fly ``plan`` (a :class:`slung.Plan`) with the expert from its first state for
    ``t_N + hold`` seconds; returns the :class:`Flight`."""
    scenario = plan.scenario
    ref = Reference.from_plan(plan, control_dt, hold)
    sim = make_sim(scenario, backend, control_dt)
    sim.set_state(ref.states[:1])
    expert = ExpertController(ref, scenario, gains, swing)
    steps = ref.steps
    n = scenario.system.n
    payload = np.empty((steps + 1, 3))
    uav = np.empty((steps + 1, n, 3))
    tension = np.zeros((steps + 1, n))
    slack = np.zeros((steps + 1, n), dtype=bool)
    force = np.empty((steps, n, 3))
    payload[0], uav[0] = sim.payload_position()[0], sim.uav_positions()[0]
    collided = False
    for k in range(steps):
        f = expert(np.array([k]), sim.uav_positions(), sim.uav_velocities(), sim.payload_position(),
                   sim.payload_velocity())
        force[k] = f[0]
        sim.step(f if backend == "mujoco" else f.reshape(1, -1))
        payload[k + 1], uav[k + 1], tension[k + 1] = sim.payload_position()[0], sim.uav_positions()[0], sim.tension[0]
        slack[k + 1] = slack_cables(sim)[0]
        if not np.all(np.isfinite(payload[k + 1])):
            raise ValidationError("plan", f"the {backend} flight diverged at t = {(k + 1) * control_dt:.2f} s")
    tension[0] = tension[1]
    collided = bool(getattr(sim, "collided", np.zeros(1, bool))[0])
    reason = getattr(sim, "collision_reason", "")
    times = np.arange(steps + 1) * control_dt
    flight = Flight(backend, times, payload, ref.states[:, :3], uav, ref.uav_pos, tension, slack, force,
                    np.asarray(scenario.goal.payload, float), ref.t_final, collided, reason)
    if backend == "analytic":  # no contact engine: collisions from the geometry alone
        collided, reason = geometric_collision(scenario, payload, uav, times)
        flight = Flight(**{**flight.__dict__, "collided": collided, "collision_reason": reason})
    return Flight(**{**flight.__dict__, "metrics": flight_metrics(flight, scenario, control_dt)})


def slack_cables(sim) -> np.ndarray:
    """Slack flags (B, n) of a simulator's cables now: a MuJoCo tendon shorter than its length
    by :data:`SLACK_LENGTH`; an analytic cable whose rigid-model tension is below
    :data:`SLACK_TENSION` (the model keeps it straight, a real cable would go slack)."""
    if sim.backend == "mujoco":
        return sim.cable_lengths() < sim.lengths - SLACK_LENGTH
    return sim.tension < SLACK_TENSION


def geometric_collision(scenario, payload: np.ndarray, uav: np.ndarray,
                        times: np.ndarray | None = None) -> tuple[bool, str]:
    """Whether a recorded trajectory (payload (T, 3), UAVs (T, n, 3) at ``times`` (T,) s, which
    place moving obstacles) hits an obstacle or another UAV, by the bodies' sizes in
    :mod:`slung.sim.mujoco_backend`; and what first."""
    from slung.sim.mujoco_backend import CABLE_RADIUS, PAYLOAD_RADIUS, UAV_RADIUS

    obstacles = scenario.obstacles
    if obstacles:
        if cable_obstacle_clearance(payload, uav, obstacles, times=times).min() < CABLE_RADIUS:
            return True, "cable-obstacle"
        uav_times = None if times is None else np.asarray(times)[:, None]
        if point_obstacle_distance(uav, obstacles, uav_times).min() < UAV_RADIUS:
            return True, "uav-obstacle"
        if point_obstacle_distance(payload, obstacles, times).min() < PAYLOAD_RADIUS:
            return True, "payload-obstacle"
    if min_separation(uav).min() < 2 * UAV_RADIUS:
        return True, "uav-uav"
    return False, ""


def min_separation(uav: np.ndarray) -> np.ndarray:
    """Smallest pairwise UAV distance (...,) in m from positions (..., n, 3)."""
    i, j = _pairs(uav.shape[-2])
    diff = uav[..., i, :] - uav[..., j, :]  # (..., pairs, 3)
    return np.sqrt(min_last(np.einsum("...i,...i->...", diff, diff)))


@functools.cache
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def swing_deg(payload: np.ndarray, uav: np.ndarray, payload_ref: np.ndarray, uav_ref: np.ndarray) -> np.ndarray:
    """Angle (..., n) in degrees between each flown cable (payload -> UAV) and its planned one."""
    a = uav - payload[..., None, :]
    b = uav_ref - payload_ref[..., None, :]
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def flight_metrics(flight: Flight, scenario, control_dt: float) -> dict:
    """The demo's flight figures: final payload error (m), payload error at t_N (m), largest
    deviation from the planned payload path (m), min cable-obstacle clearance (m), min UAV
    distance (m), max swing against the planned cables (deg), time with a slack cable (s)."""
    clearance = cable_obstacle_clearance(flight.payload, flight.uav, scenario.obstacles, refine=12, times=flight.times)
    at_tn = int(round(flight.t_final / control_dt))
    slack = np.any(flight.slack[1:], axis=-1)
    return {
        "payload_error_final_m": float(np.linalg.norm(flight.payload[-1] - flight.goal)),
        "payload_error_at_tN_m": float(np.linalg.norm(flight.payload[at_tn] - flight.goal)),
        "tracking_error_max_m": float(np.linalg.norm(flight.payload - flight.payload_ref, axis=-1).max()),
        "min_clearance_m": float(clearance.min()) if clearance.size else float("inf"),
        "min_uav_distance_m": float(min_separation(flight.uav).min()),
        "max_swing_deg": float(swing_deg(flight.payload, flight.uav, flight.payload_ref, flight.uav_ref).max()),
        "tension_lost_s": float(slack.sum() * control_dt),
        "collided": flight.collided,
        "collision": flight.collision_reason or "none",
    }
