"""The numbers one NLP is solved with: its parameter vector, the variable bounds and the initial
point, packed block by block as :class:`slung.planner.layout.NlpLayout` declares them.

Start and goal are bounds (nodes 0 and N fixed at rest), the swing ranges, payload velocity
and the floor bounds of the interior nodes, the thrusts bounds scaled by each UAV's weight; the
scenario's masses, limits and obstacles are parameters, so one built NLP serves every scenario
of its shape.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slung.model.dynamics import Model
from slung.model.system import cable_directions
from slung.planner import collision as col
from slung.planner.floor import payload_floor
from slung.planner.guess import WARM_START_OPTIONS, start_state, time_lower_bound
from slung.planner.layout import scalar_values, velocity_size
from slung.planner.problem import RANGE_SLACK_ROOM, Planner
from slung.planner.transcription import stage_accelerations


# ---- parameters, bounds, initial point ---------------------------------------------------------
def parameters(planner: Planner, scenario, kept: list[int], opts: dict[str, Any]) -> np.ndarray:
    """The parameter vector (np,) for ``scenario`` with the obstacles ``kept`` in the NLP."""
    s = planner.shape
    obstacles = []
    for k in kept:
        obstacle = scenario.obstacles[k]
        if s.collision == "dual":
            row = col.polytope_parameters(obstacle, opts["sides"], s.rows)
        else:
            row = np.asarray(col.obstacle_cylinder(obstacle)[:3])
        if s.moving:
            row = np.concatenate([row, np.asarray(obstacle.velocity, float)[: velocity_size(s.collision)]])
        obstacles.append(row)
    # the same ranges bound x[3:] between the nodes, as parameters (+-1e3 standing for none)
    x_lo, x_hi = (np.clip(b[3:], -1e3, 1e3) for b in state_bounds(scenario, opts))
    return planner.layout.p.pack(theta=scenario.system.parameters(), scalars=scalar_values(scenario, opts),
                                 obstacles=np.array(obstacles, float), x_lo=x_lo, x_hi=x_hi)


def state_bounds(scenario, opts: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (nx,) of a state away from the ends: the payload's height above the floor
    (:func:`slung.planner.floor.payload_floor`, with ``floor="on"``), swing ranges and payload
    velocity."""
    nq = scenario.system.nq
    a_lo, a_hi = scenario.angle_bounds()
    centre, half = 0.5 * (a_lo + a_hi), np.maximum(0.5 * (a_hi - a_lo) - opts["angle_margin"], 0.0)
    a_lo, a_hi = centre - half, centre + half
    v = np.maximum(np.asarray(scenario.limits.payload_velocity_max) - opts["velocity_margin"], 1e-3)
    free = np.full(nq - 3, np.inf)
    z_lo = payload_floor(scenario, opts["floor_margin"]) if opts["floor"] == "on" else -np.inf
    payload_lo = np.array([-np.inf, -np.inf, z_lo])
    return (np.concatenate([payload_lo, a_lo, -v, -free]),
            np.concatenate([np.full(3, np.inf), a_hi, v, free]))


def bounds(planner: Planner, scenario, opts: dict[str, Any],
           start: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Variable bounds ``(lbw, ubw)`` (nw,): t_N between the straight-line lower bound and
    ``t_final_max_factor`` times it, node 0 fixed at ``start`` (nx,; default the scenario's
    start at rest), the goal at rest, the state ranges between, thrusts in weights, OBCA
    multipliers >= 0; with soft ranges the interior nodes' angles and payload velocity are left
    to the end-range rows within the ranges widened by the start's excess plus
    :data:`RANGE_SLACK_ROOM`, and the slacks lie between 0 and that (the goal's 0: it lies
    within the ranges)."""
    sys, N, nq, w = scenario.system, planner.shape.nodes, planner.nq, planner.layout.w
    lbw, ubw = np.full(planner.nw, -np.inf), np.full(planner.nw, np.inf)
    t_lb = time_lower_bound(scenario, start)
    w.t_final.view(lbw)[0] = max(t_lb, 1e-2)
    w.t_final.view(ubw)[0] = max(opts["t_final_max_factor"] * t_lb, 2.0)
    x_lo, x_hi = state_bounds(scenario, opts)
    X_lo, X_hi = np.tile(x_lo, (N + 1, 1)), np.tile(x_hi, (N + 1, 1))
    X_lo[0] = X_hi[0] = start_state(scenario, start)
    X_lo[N] = X_hi[N] = np.concatenate([scenario.goal.q(), np.zeros(nq)])
    if planner.shape.soft_ranges:  # the end-range rows hold the nodes; the bounds only keep them sane
        cap = range_excess(scenario, X_lo[:1], opts)[0] + RANGE_SLACK_ROOM  # (2,): rad, m/s
        widen = np.concatenate([np.full(nq - 3, cap[0]), np.full(3, cap[1])])
        X_lo[1:N, 3: 3 + nq] -= widen
        X_hi[1:N, 3: 3 + nq] += widen
        w.range_slack.view(lbw)[:] = 0.0
        w.range_slack.view(ubw)[:] = cap
        w.range_slack.view(ubw)[-1] = 0.0
    w.states.view(lbw)[:], w.states.view(ubw)[:] = X_lo, X_hi
    weight = control_weight(sys)
    u_lo, u_hi = (b / weight for b in scenario.thrust_bounds())
    u_lo[2::3] = np.maximum(u_lo[2::3], 0.0)  # the tilt constraint needs u_z >= 0
    w.controls.view(lbw)[:], w.controls.view(ubw)[:] = u_lo, u_hi
    w.multipliers.view(lbw)[...] = 0.0
    return lbw, ubw


def initial_point(planner: Planner, scenario, kept: list[int], guess: dict[str, Any],
                  opts: dict[str, Any]) -> np.ndarray:
    """The primal start (nw,) from ``guess``: its trajectory, the accelerations consistent with
    it and (``multiplier_guess="face"``) the face certificate's OBCA multipliers."""
    sys, s, w = scenario.system, planner.shape, planner.layout.w
    w0 = np.zeros(planner.nw)
    w.t_final.view(w0)[0] = float(guess["t_final"])
    states = np.asarray(guess["states"], float)
    w.states.view(w0)[:] = states
    weight = control_weight(sys)
    w.controls.view(w0)[:] = np.asarray(guess["controls"], float) / weight
    w.stage_accelerations.view(w0)[:] = guess_accelerations(planner, scenario, guess)
    w.end_accelerations.view(w0)[:] = end_accelerations(scenario, guess)
    if s.soft_ranges:
        w.range_slack.view(w0)[:] = range_excess(scenario, states, opts)
    if s.collision == "dual" and s.n_obstacles and opts["multiplier_guess"] == "face":
        w.multipliers.view(w0)[:] = face_multipliers(planner, scenario, kept, states, opts, float(guess["t_final"]))
    return w0


def range_excess(scenario, states: np.ndarray, opts: dict[str, Any]) -> np.ndarray:
    """How far each state (M, nx) lies past its ranges (M, 2): its farthest swing angle (rad)
    and payload velocity component (m/s), 0 within them: the slacks that make ``states`` meet
    the soft ranges."""
    nq = scenario.system.nq
    lo, hi = state_bounds(scenario, opts)
    x = np.asarray(states, float)
    out = np.maximum(lo[3: 3 + nq] - x[:, 3: 3 + nq], x[:, 3: 3 + nq] - hi[3: 3 + nq])
    return np.maximum(np.stack([out[:, : nq - 3].max(axis=1), out[:, nq - 3:].max(axis=1)], axis=1), 0.0)


def face_multipliers(planner: Planner, scenario, kept: list[int], states: np.ndarray,
                     opts: dict[str, Any], t_final: float = 0.0) -> np.ndarray:
    """OBCA multipliers ``[lam, mu]`` (N-1, K, n, rows + 6) of the closed-form face certificate
    (:func:`slung.planner.collision.obca_multiplier_guess`) at the interior nodes of ``states``
    (moving obstacles: where they are at each node's time, for a plan of ``t_final`` s)."""
    sys, s = scenario.system, planner.shape
    payload, alpha, beta = sys.unpack_q(np.asarray(states, float)[1:-1, : sys.nq])
    eta, lengths = cable_directions(alpha, beta), np.asarray(sys.cable_length)
    body = (scenario.body.half_width, scenario.body.end_margin)
    if not s.moving:
        A, b = _polytopes(scenario.obstacles, kept, opts["sides"], s.rows)
        lam, mu, _ = col.obca_multiplier_guess(payload, eta, lengths, *body, A, b)
        return np.concatenate([lam, mu], axis=-1)
    # each node against the obstacles where they are at its time (the guess's t_N)
    times = np.arange(1, s.nodes) * t_final / s.nodes
    parts = []
    for j, t in enumerate(times):
        A, b = _polytopes(scenario.obstacles_at(float(t)), kept, opts["sides"], s.rows)
        lam, mu, _ = col.obca_multiplier_guess(payload[j: j + 1], eta[j: j + 1], lengths, *body, A, b)
        parts.append(np.concatenate([lam, mu], axis=-1))
    return np.concatenate(parts, axis=0)


def _polytopes(obstacles, kept: list[int], sides: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (K, rows, 3) and ``b`` (K, rows) of the obstacles ``kept``, padded to ``rows``."""
    par = [col.polytope_parameters(obstacles[k], sides, rows) for k in kept]
    return (np.stack([p[: 3 * rows].reshape(rows, 3) for p in par]), np.stack([p[3 * rows:] for p in par]))


def guess_accelerations(planner: Planner, scenario, guess: dict[str, Any]) -> np.ndarray:
    """Stage accelerations (N, stages, nq) consistent with the guess's nodes and controls."""

    s = planner.shape
    states = np.asarray(guess["states"], float)[:-1]
    return stage_accelerations(Model(scenario.system), states, np.asarray(guess["controls"], float),
                               float(guess["t_final"]) / s.nodes, s.integrator, s.steps)


def end_accelerations(scenario, guess: dict[str, Any]) -> np.ndarray:
    """Accelerations (N, nq) at each interval's end state under its control."""
    sys = scenario.system
    states = np.asarray(guess["states"], float)[1:]
    q, qd = sys.split_x(states)
    return Model(sys).qdd(q, qd, np.asarray(guess["controls"], float))


def solve_inputs(planner: Planner, scenario, kept: list[int], guess: dict[str, Any],
                 opts: dict[str, Any], start: np.ndarray | None = None) -> tuple[dict[str, Any], dict[str, Any], bool]:
    """``(args, ipopt, warm)``: the solver's arguments for ``guess`` (a primal-dual start when
    it fits this NLP: a plan of another layout still gives its states and controls), planning
    from ``start`` (nx,) when given."""
    ipopt = dict(opts["ipopt"])
    args: dict[str, Any] = {"p": parameters(planner, scenario, kept, opts)}
    args["lbx"], args["ubx"] = bounds(planner, scenario, opts, start)
    warm = (guess.get("x") is not None and np.size(guess["x"]) == planner.nw
            and np.size(guess.get("lam_g", [])) == planner.lbg.size)
    if warm:
        args["x0"] = np.asarray(guess["x"], float)
        args["lam_g0"], args["lam_x0"] = np.asarray(guess["lam_g"]), np.asarray(guess["lam_x"])
        ipopt = {**WARM_START_OPTIONS, **ipopt}
    else:
        args["x0"] = initial_point(planner, scenario, kept, guess, opts)
    return args, ipopt, warm


def resume_inputs(planner: Planner, scenario, kept: list[int], args: dict[str, Any], out: dict[str, np.ndarray],
                  opts: dict[str, Any], switched_on: np.ndarray) -> tuple[dict[str, Any], dict[str, Any]]:
    """``args`` (same parameters and bounds) resuming from a solution ``out`` with the pairs
    ``switched_on`` (N-1, K, n) back: its primal-dual point, their multipliers the face
    certificate at its nodes (zero with ``multiplier_guess="zero"``)."""
    w = np.array(out["x"], float)
    z = triples_of(planner, w)
    z[switched_on] = 0.0
    if opts["multiplier_guess"] == "face":
        t_final = float(planner.layout.w.t_final.view(w)[0])
        z[switched_on] = face_multipliers(planner, scenario, kept, states_of(planner, w), opts, t_final)[switched_on]
    resumed = {"p": args["p"], "lbx": args["lbx"], "ubx": args["ubx"], "x0": w,
               "lam_g0": np.asarray(out["lam_g"]), "lam_x0": np.asarray(out["lam_x"])}
    return resumed, {**WARM_START_OPTIONS, **opts["ipopt"]}


def control_weight(system) -> np.ndarray:
    """Scale (nu,) of the controls in ``w``: each UAV's weight ``m_i g`` (N), once per axis."""
    return np.repeat(np.asarray(system.uav_mass, float) * system.g, 3)


def states_of(planner: Planner, w: np.ndarray) -> np.ndarray:
    """The node states (N+1, nx) in a primal vector ``w``."""
    return planner.layout.w.states.view(np.asarray(w))


def triples_of(planner: Planner, w: np.ndarray) -> np.ndarray:
    """The dual model's multipliers (N-1, K, n, rows + 6) in ``w``: a view (``Planner.triple_index``)."""
    return planner.layout.w.multipliers.view(w)
