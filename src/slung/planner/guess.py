"""Initial guesses and warm starts.

The default (cold) guess: the payload moves on the straight line from start to goal with the
smooth time law ``s(tau) = 3 tau^2 - 2 tau^3`` (zero velocity at both ends, so the guess is at
rest where the boundary conditions say so), the cable angles are interpolated linearly, the
thrusts are the hover thrusts of each node's angles, and ``t_N`` is the time this law needs to
respect the per-axis payload velocity limit (peak speed 1.5 x the mean speed).

A warm start is a previous :class:`~slung.planner.Plan` or a dict with any of ``t_final``,
``states`` (N+1, nx), ``controls`` (N, nu) and, for a primal-dual warm start, the solver vectors
``x`` / ``lam_g`` / ``lam_x`` (see :func:`warm_start`).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def start_state(scenario, start: np.ndarray | None = None) -> np.ndarray:
    """The state (nx,) a plan starts from: ``start`` (a team in flight, see :func:`slung.plan`'s
    ``initial_state``), else the scenario's start configuration at rest."""
    if start is not None:
        return np.asarray(start, dtype=float)
    return np.concatenate([scenario.start.q(), np.zeros(scenario.system.nq)])


def time_lower_bound(scenario, start: np.ndarray | None = None) -> float:
    """``max_axis |goal - start| / v_max`` (s): no feasible plan is faster (``start`` (nx,):
    the state planned from, else the scenario's start)."""
    delta = np.abs(np.subtract(scenario.goal.payload, start_state(scenario, start)[:3]))
    return float(np.max(delta / np.asarray(scenario.limits.payload_velocity_max)))


def straight_line_guess(scenario, nodes: int, start: np.ndarray | None = None) -> dict[str, np.ndarray | float]:
    """The default guess: ``t_final`` (s), ``states`` (N+1, nx), ``controls`` (N, nu); from
    ``start`` (nx,) when given (its first node is that state, rates included)."""
    sys = scenario.system
    t_final = max(1.5 * time_lower_bound(scenario, start), 0.5)
    tau = np.linspace(0.0, 1.0, nodes + 1)
    s, s_dot = 3 * tau**2 - 2 * tau**3, (6 * tau - 6 * tau**2) / t_final
    x0 = start_state(scenario, start)
    q0, q1 = x0[: sys.nq], scenario.goal.q()
    q = q0 + s[:, None] * (q1 - q0)
    qd = s_dot[:, None] * (q1 - q0)
    qd[0] = x0[sys.nq:]
    _, alpha, beta = sys.unpack_q(q)
    controls = np.stack([sys.hover_control(alpha[k], beta[k]) for k in range(nodes)])
    return {"t_final": t_final, "states": np.concatenate([q, qd], axis=1), "controls": controls}


def warm_start(plan, *, duals: bool = True) -> dict[str, Any]:
    """A guess dict from a previous plan: its trajectory and, with ``duals``, the full primal
    vector and IPOPT's multipliers (used only when the problem shape matches; pair with
    :data:`WARM_START_OPTIONS`)."""
    guess: dict[str, Any] = {"t_final": plan.t_final, "states": plan.states, "controls": plan.controls}
    if duals and plan.multipliers.get("x") is not None:
        guess.update({k: plan.multipliers[k] for k in ("x", "lam_g", "lam_x", "kept_obstacles")
                      if k in plan.multipliers})
    return guess


# IPOPT options that let a primal-dual guess act as one (see docs/design-notes/mu-target.md)
WARM_START_OPTIONS: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_slack_bound_frac": 1e-6,
    "mu_init": 1e-4,
}


def resample(guess: dict[str, Any], nodes: int) -> dict[str, Any]:
    """Interpolate a guess's states/controls onto ``nodes`` intervals (drops solver vectors)."""
    states, controls = np.asarray(guess["states"]), np.asarray(guess["controls"])
    if len(controls) == nodes:
        return guess
    old = np.linspace(0.0, 1.0, len(states))
    new = np.linspace(0.0, 1.0, nodes + 1)
    st = np.stack([np.interp(new, old, states[:, j]) for j in range(states.shape[1])], axis=1)
    old_u, new_u = np.linspace(0, 1, len(controls)), np.linspace(0, 1, nodes)
    uu = np.stack([np.interp(new_u, old_u, controls[:, j]) for j in range(controls.shape[1])], axis=1)
    return {"t_final": guess["t_final"], "states": st, "controls": uu}
