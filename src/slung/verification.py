"""``verify(plan) -> Report``: an independent check of a plan that does not trust the solver.

The plan's controls (zero-order hold, as the planner assumed) are re-simulated from the start
state with classical RK4 at a fine step (``substeps`` per interval, 20 by default: ~0.01 s at
the paper's step sizes), and every limit of the scenario is measured on that simulated
trajectory at every fine step, not only at the nodes:

* accuracy: payload distance to the planned node states, and to the goal at t_N, of the
  open-loop rollout from the start; and the transcription's own defect, the largest payload
  error at the end of one interval re-simulated from its planned node (this separates the
  integration error of the transcription from its amplification by the swinging system: with
  the thrusts held open loop, an error of 1e-4 m after the first interval grows to ~1 m by t_N
  in paper-sim1, see docs/design-notes/transcription.md);
The safety figures below are measured on the dense re-simulation of each interval from its
planned node (what a tracking controller realises; the open-loop rollout would measure the
instability instead of the plan):

* obstacles: exact distance between each cable cuboid and each obstacle's *true* geometry (a
  cylinder, not the planner's prism; MuJoCo's ``mj_geomDistance``) against d_s, each moving
  obstacle where it is at each sample's time;
* floor: the lowest point of every cable cuboid (it holds the payload and UAV ends) against the
  scenario's ``floor`` plus ``limits.floor_clearance_min``;
* inter-UAV distances against d_u, cable tensions against T_min, swing angles against their
  ranges, payload velocity against its per-axis limit;
* thrusts (piecewise constant, so exact at the nodes): bounds and tilt from vertical.

Limits are checked with small documented tolerances (``TOLERANCES``): between nodes a
multiple-shooting plan is only constrained through its dynamics, and a figure 1 mm inside its
margin is not a failure of the plan; what the tolerance hides is printed in the table.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slung.errors import ValidationError
from slung.model.dynamics import Model
from slung.model.system import cable_directions

# what a figure may miss its limit by and still pass (units of the figure)
TOLERANCES: dict[str, float] = {
    "distance_m": 0.005,    # clearance and separation: 5 mm
    "tension_n": 0.05,      # tension below T_min (still >= T_min - 0.05 N > 0 for the defaults)
    "angle_rad": 5e-3,      # 0.3 deg past a swing range (the planner bounds the angles at nodes
                            # and at Hermite points between them, whose error is about 2e-3 rad)
    "velocity_mps": 0.01,
    "thrust_n": 1e-6,
}
ACCURACY_M = 0.05  # the planner's accuracy bar: 5 cm at every node and at the goal


@dataclass(frozen=True)
class Check:
    """One verified figure: ``value`` against ``limit`` (``sense`` ">=" or "<=")."""

    name: str
    value: float
    limit: float
    sense: str
    unit: str
    tolerance: float = 0.0
    where: str = ""

    @property
    def ok(self) -> bool:
        if not math.isfinite(self.value):
            return False
        if self.sense == ">=":
            return self.value >= self.limit - self.tolerance
        return self.value <= self.limit + self.tolerance

    @property
    def margin(self) -> float:
        """How far inside the limit (positive) or outside it (negative)."""
        return self.value - self.limit if self.sense == ">=" else self.limit - self.value


@dataclass(frozen=True)
class Report:
    """What :func:`verify` measured. ``ok`` is True when every check passes.

    Attributes:
        checks: the figures, each against its limit.
        times: (T,) dense sample times (s); ``states``: (T, nx) the dense re-simulation, each
            interval from its planned node (the safety figures are measured on it).
        planned: (T, nx) the plan's own states at the same times (:meth:`Plan.sample`; computed
            on first use: the checks do not need it).
        open_loop: (T, nx) one open-loop rollout from the start (the accuracy figures).
        clearance: (T, n, n_obs) cuboid-to-obstacle distances (m) along the simulation.
        separation: (T, n(n-1)/2) inter-UAV distances (m); ``tensions``: (T, n) in N.
    """

    checks: tuple[Check, ...]
    times: np.ndarray
    states: np.ndarray
    open_loop: np.ndarray
    clearance: np.ndarray
    separation: np.ndarray
    tensions: np.ndarray
    plan_status: str = ""
    extras: dict[str, Any] = field(default_factory=dict)
    plan: Any = field(default=None, repr=False, compare=False)

    @functools.cached_property
    def planned(self) -> np.ndarray:
        return np.asarray(self.plan.sample(self.times))

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        return [c for c in self.checks if not c.ok]

    def __getitem__(self, name: str) -> Check:
        for check in self.checks:
            if check.name == name:
                return check
        raise KeyError(f"no check named {name!r}; have {', '.join(c.name for c in self.checks)}")

    def figures(self) -> dict[str, float]:
        """``{check name: value}``: the measured figures, for datasets and JSON."""
        return {c.name: float(c.value) for c in self.checks}

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "plan_status": self.plan_status,
                "checks": [{"name": c.name, "value": float(c.value), "limit": float(c.limit),
                            "sense": c.sense, "unit": c.unit, "tolerance": c.tolerance,
                            "ok": c.ok, "where": c.where} for c in self.checks]}

    def table(self) -> str:
        """A fixed-width table: one row per check, its value, limit, margin and verdict."""
        head = f"{'check':<28} {'value':>10} {'':2} {'limit':>9} {'unit':<5} {'ok':<4} where"
        lines = [head, "-" * len(head)]
        for c in self.checks:
            lines.append(f"{c.name:<28} {c.value:>10.4f} {c.sense:2} {c.limit:>9.4f} {c.unit:<5} "
                         f"{'yes' if c.ok else 'NO':<4} {c.where}")
        lines.append(f"verify: {'OK' if self.ok else 'FAILED (' + ', '.join(c.name for c in self.failed) + ')'}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


def simulate_controls(plan, substeps: int = 20, *, from_nodes: bool = False
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Re-simulate the plan's zero-order-hold controls with RK4, ``substeps`` steps per interval.

    Args:
        from_nodes: restart every interval from its planned node (the dense trajectory the
            transcription stands for) instead of one open-loop rollout from the start.
    Returns:
        times (N * substeps + 1,) in s and states (N * substeps + 1, nx); an open-loop rollout
        that diverges is NaN from there on.
    """
    model = Model(plan.scenario.system)
    h = plan.t_final / plan.nodes / substeps
    controls = np.asarray(plan.controls, dtype=float)
    if from_nodes:
        states = _dense_from_nodes(plan, model.interval_rollouts(plan.states[:-1], controls, h, substeps))
    else:
        states = model.rollout(np.asarray(plan.states[0], dtype=float), controls, h, substeps)
    return np.linspace(0.0, plan.t_final, len(states)), states


def _dense_from_nodes(plan, pieces: np.ndarray) -> np.ndarray:
    """(N substeps + 1, nx): each planned node followed by its interval's re-simulated substeps
    ``pieces`` (N, substeps, nx), and the last interval's end."""
    nodes = np.asarray(plan.states[:-1], dtype=float)[:, None]
    dense = np.concatenate([nodes, pieces[:, :-1]], axis=1).reshape(-1, pieces.shape[-1])
    return np.concatenate([dense, pieces[-1, -1:]], axis=0)


#: what :func:`verify` reads of a :class:`slung.Plan`
_PLAN_FIELDS = ("scenario", "status", "states", "controls", "t_final", "nodes")


def verify(plan, *, substeps: int = 20, tolerances: dict[str, float] | None = None,
           accuracy: float = ACCURACY_M) -> Report:
    """Check ``plan`` against every limit of its scenario on a fine RK4 re-simulation.

    Args:
        plan: a :class:`slung.Plan` (any status: a failed plan gets its figures too).
        substeps: RK4 steps per plan interval.
        tolerances: overrides of :data:`TOLERANCES`.
        accuracy: allowed payload error (m) at the nodes and at the goal.
    """
    from slung.infra.untrusted import check_number

    if not all(hasattr(plan, name) for name in _PLAN_FIELDS):  # a Plan (not imported: the planner imports this)
        raise ValidationError("plan", f"must be a slung.Plan (slung.Plan.load(path) reads a file), "
                              f"got {type(plan).__name__}")
    substeps = check_number("substeps", substeps, low=1, high=10_000, integer=True)
    accuracy = check_number("accuracy", accuracy, low=0.0, low_open=True)
    if tolerances is not None and not isinstance(tolerances, dict):
        raise ValidationError("tolerances", f"must be a dict of check names to numbers, got {type(tolerances).__name__}")
    for key, value in (tolerances or {}).items():
        check_number(f"tolerances.{key}", value)
    tol = {**TOLERANCES, **(tolerances or {})}
    sc, sys = plan.scenario, plan.scenario.system
    model = Model(sys)
    h = plan.t_final / plan.nodes / substeps
    plan_controls = np.asarray(plan.controls, dtype=float)
    open_loop = model.rollout(np.asarray(plan.states[0], dtype=float), plan_controls, h, substeps)
    pieces = model.interval_rollouts(plan.states[:-1], plan_controls, h, substeps)
    states = _dense_from_nodes(plan, pieces)
    times = np.linspace(0.0, plan.t_final, len(states))
    controls = np.repeat(plan_controls, substeps, axis=0)
    controls = np.concatenate([controls, controls[-1:]], axis=0)  # the last sample keeps u_{N-1}
    q, qd = sys.split_x(states)
    defect = _defects(plan, pieces[:, -1])
    checks: list[Check] = []
    checks += _accuracy_checks(plan, times, open_loop, substeps, accuracy, defect)
    clearance = _clearance(sc, q, times)
    separation, pairs = _separation(model, q)
    tensions = model.tension(q, qd, controls)
    checks += _safety_checks(sc, times, clearance, separation, pairs, tensions, tol)
    checks.append(_floor_check(sc, times, q, tol))
    checks += _state_checks(sc, times, q, qd, tol, _range_slack(plan, times))
    checks += _control_checks(sc, plan_controls, tol)
    return Report(checks=tuple(checks), times=times, states=states, plan=plan,
                  open_loop=open_loop, clearance=clearance, separation=separation, tensions=tensions,
                  plan_status=getattr(plan.status, "value", str(plan.status)))


def _accuracy_checks(plan, times, states, substeps, accuracy, defect) -> list[Check]:
    node_states = states[::substeps]
    node_err = _nan_to_inf(np.linalg.norm(node_states[:, :3] - plan.states[:, :3], axis=1))
    k = int(np.argmax(node_err))
    goal_err = float(_nan_to_inf(np.linalg.norm(states[-1, :3] - np.asarray(plan.scenario.goal.payload))))
    j = int(np.argmax(defect))
    return [
        Check("payload_node_error", float(node_err[k]), accuracy, "<=", "m", 0.0,
              f"node {k}, t={times[k * substeps]:.2f} s (open loop)"),
        Check("payload_goal_error", goal_err, accuracy, "<=", "m", 0.0, f"t={times[-1]:.2f} s (open loop)"),
        Check("interval_defect_max", float(defect[j]), accuracy, "<=", "m", 0.0,
              f"interval {j} (from its node)"),
    ]


def interval_defects(plan, substeps: int = 20) -> np.ndarray:
    """(N,) payload error (m) at the end of each interval re-simulated from its planned node."""
    model = Model(plan.scenario.system)
    h = plan.t_final / plan.nodes / substeps
    return _defects(plan, model.interval_rollouts(plan.states[:-1], plan.controls, h, substeps)[:, -1])


def _defects(plan, ends: np.ndarray) -> np.ndarray:
    """(N,) payload distance (m) from each re-simulated interval's end ``ends`` (N, nx) to the
    plan's next node."""
    return _nan_to_inf(np.linalg.norm(ends[:, :3] - np.asarray(plan.states[1:, :3]), axis=1))


def _nan_to_inf(values: np.ndarray | np.floating) -> np.ndarray:
    """A diverged rollout (NaN) counts as an infinite error, not as a missing one."""
    return np.where(np.isnan(values), np.inf, values)


def _clearance(scenario, q: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """Cuboid-to-obstacle distances (T, n, n_obs) in m for coordinates q (T, nq) at ``times``
    (T,) s (each moving obstacle where it is then; at t = 0 without ``times``)."""
    sys = scenario.system
    payload, alpha, beta = sys.unpack_q(q)
    if not scenario.obstacles:
        return np.zeros((len(q), sys.n, 0))
    return scenario.distance_engine().distances(payload, cable_directions(alpha, beta), times=times)


def _separation(model: Model, q: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    xi = model.uav_positions(q)  # (T, n, 3)
    n = xi.shape[1]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    d = np.stack([np.linalg.norm(xi[:, i] - xi[:, j], axis=-1) for i, j in pairs], axis=1)
    return d, pairs


def _safety_checks(sc, times, clearance, separation, pairs, tensions, tol) -> list[Check]:
    lim = sc.limits
    out = []
    if clearance.shape[-1]:
        t, i, o = np.unravel_index(np.argmin(clearance), clearance.shape)
        out.append(Check("obstacle_clearance_min", float(clearance[t, i, o]), lim.obstacle_clearance_min,
                         ">=", "m", tol["distance_m"], f"cable {i}, obstacle {o}, t={times[t]:.2f} s"))
    t, p = np.unravel_index(np.argmin(separation), separation.shape)
    out.append(Check("uav_separation_min", float(separation[t, p]), lim.uav_separation_min, ">=", "m",
                     tol["distance_m"], f"UAVs {pairs[p][0]}-{pairs[p][1]}, t={times[t]:.2f} s"))
    t, i = np.unravel_index(np.argmin(tensions), tensions.shape)
    out.append(Check("tension_min", float(tensions[t, i]), lim.tension_min, ">=", "N", tol["tension_n"],
                     f"cable {i}, t={times[t]:.2f} s"))
    return out


def _floor_check(sc, times, q, tol) -> Check:
    """The lowest point of every cable body (which holds the payload and UAV ends) against the
    floor: its height above ``floor`` must be >= ``floor_clearance_min``."""
    height = sc.cable_body_bottom(q) - sc.floor  # (T, n)
    t, i = np.unravel_index(np.argmin(height), height.shape)
    return Check("floor_clearance_min", float(height[t, i]), sc.limits.floor_clearance_min, ">=", "m",
                 tol["distance_m"], f"cable body {i}, t={times[t]:.2f} s")


def _range_slack(plan, times: np.ndarray) -> np.ndarray:
    """How far past its swing ranges (rad, column 0) and payload velocity limit (m/s, column 1)
    a plan made with soft ranges may be at ``times`` (M, 2): its nodes' slacks, linear between
    the nodes (zeros for a plan of hard ranges)."""
    slack = getattr(plan, "multipliers", {}).get("range_slack")
    if slack is None:
        return np.zeros((len(times), 2))
    slack = np.asarray(slack, float).reshape(len(plan.times), 2)
    node_times = np.asarray(plan.times, float)
    return np.stack([np.interp(times, node_times, slack[:, c]) for c in range(2)], axis=1)


def _state_checks(sc, times, q, qd, tol, allowance: np.ndarray) -> list[Check]:
    """The swing ranges and the payload velocity limit, each widened by the plan's soft-range
    ``allowance`` (M, 2: rad, m/s)."""
    lim = sc.limits
    lo, hi = sc.angle_bounds()
    angles = q[:, 3:]
    outside = np.maximum(lo - angles, angles - hi) - allowance[:, :1]  # > 0 outside the range (and its slack)
    t, j = np.unravel_index(np.argmax(outside), outside.shape)
    name = f"{'alpha' if j % 2 == 0 else 'beta'}_{j // 2}"
    soft = ", past the plan's soft-range slack" if np.any(allowance > 0) else ""
    out = [Check("swing_range_excess", float(outside[t, j]), 0.0, "<=", "rad", tol["angle_rad"],
                 f"{name}, t={times[t]:.2f} s{soft}")]
    speed = np.abs(qd[:, :3]) - allowance[:, 1:]  # the velocity slack taken off
    ratio = speed / np.asarray(lim.payload_velocity_max)
    t, a = np.unravel_index(np.argmax(ratio), ratio.shape)
    out.append(Check("payload_speed_max", float(speed[t, a]), float(lim.payload_velocity_max[a]), "<=",
                     "m/s", tol["velocity_mps"], f"axis {'xyz'[a]}, t={times[t]:.2f} s{soft}"))
    return out


def _control_checks(sc, controls: np.ndarray, tol) -> list[Check]:
    lo, hi = sc.thrust_bounds()
    excess = np.maximum(lo - controls, controls - hi)
    k, j = np.unravel_index(np.argmax(excess), excess.shape)
    u = controls.reshape(len(controls), -1, 3)
    tilt = np.arctan2(np.linalg.norm(u[..., :2], axis=-1), u[..., 2])
    kt, i = np.unravel_index(np.argmax(tilt), tilt.shape)
    return [
        Check("thrust_bound_excess", float(excess[k, j]), 0.0, "<=", "N", tol["thrust_n"],
              f"UAV {j // 3} axis {'xyz'[j % 3]}, interval {k}"),
        Check("tilt_max", float(tilt[kt, i]), sc.limits.tilt_max, "<=", "rad", tol["angle_rad"],
              f"UAV {i}, interval {kt}"),
    ]
