"""Discretisation of the dynamics between nodes (multiple shooting).

Two transcriptions of ``x_{k+1} = F(x_k, u_k, dt)`` with the control held constant over the
interval (zero-order hold, as the paper's Euler scheme (13)):

* ``euler``: ``F = x + dt f(x, u)`` — the paper's choice; cheap but, at the paper's step sizes,
  not dynamically consistent (a re-simulation drifts tens of cm, see
  docs/design-notes/transcription.md);
* ``rk4``: ``steps`` classical Runge-Kutta sub-steps of ``dt / steps``.

The same rule is written twice, symbolically (CasADi, for the NLP) and numerically (numpy, for
:meth:`slung.planner.Plan.sample`), so that sampling a plan between nodes reproduces exactly what
the solver integrated.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from slung.choices import INTEGRATORS
from slung.errors import ValidationError
from slung.model.integrators import euler_step, rk4_step


def check_integrator(name: str) -> str:
    """Return ``name`` if it is a known transcription, else raise a ValidationError."""
    if name not in INTEGRATORS:
        raise ValidationError("integrator", f"must be one of {', '.join(INTEGRATORS)}, got {name!r}")
    return name


def step_symbolic(f: ca.Function, x, u, theta, dt, integrator: str, steps: int = 1):
    """One interval of length ``dt`` (s) of ``xdot = f(x, u, theta)`` as a CasADi expression."""
    h, step = dt / steps, _rule(integrator)

    def rate(xs):
        return f(xs, u, theta)

    for _ in range(steps):
        x = step(rate, x, h)
    return x


def step_numeric(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    u: np.ndarray,
    dt: np.ndarray,
    integrator: str,
    steps: int = 1,
) -> np.ndarray:
    """Numpy twin of :func:`step_symbolic`: x (B, nx), u (B, nu), dt (B,) s -> (B, nx)."""
    h, step = np.asarray(dt, dtype=float)[..., None] / steps, _rule(integrator)

    def rate(xs):
        return f(xs, u)

    for _ in range(steps):
        x = step(rate, x, h)
    return x


def stages_per_interval(integrator: str, steps: int) -> int:
    """Number of acceleration evaluations per interval (1 per Euler step, 4 per RK4 step)."""
    return steps * (1 if integrator == "euler" else 4)


def step_implicit(implicit: ca.Function, x, u, theta, dt, accelerations: list, integrator: str,
                  steps: int = 1):
    """The same rule as :func:`step_symbolic` with each stage's generalised acceleration a
    decision variable ``a_s`` and the equation of motion ``M(q_s) a_s = h(q_s, qd_s, u)`` a
    constraint, instead of the symbolic ``M^{-1} h`` (whose inverse makes the expression, and
    above all its Hessian, an order of magnitude larger: ~10x faster IPOPT iterations measured).

    Args:
        implicit: ``(q, qd, a, u, theta) -> (M a - h, T)`` (``SymbolicModel.implicit``).
        accelerations: ``stages_per_interval`` symbols (nq,) each.
    Returns:
        ``(x_next, residuals, substeps)``; ``residuals`` (stages * nq) must vanish;
        ``substeps`` lists ``(x_s, a_s, T_s)`` for each sub-step s: its start state, the
        acceleration there (the first stage's) and the tensions (n) it implies, for path
        constraints between the nodes.
    """
    nq = x.numel() // 2
    h = dt / steps
    residuals = []
    stage = iter(accelerations)

    def rate(xs):
        a = next(stage)
        residual, tension = implicit(xs[:nq], xs[nq:], a, u, theta)
        residuals.append(residual)
        return ca.vertcat(xs[nq:], a), tension

    def derivative(xs):
        return rate(xs)[0]

    starts, step = [], _rule(integrator)
    for _ in range(steps):
        k1, tension = rate(x)
        starts.append((x, k1[nq:], tension))
        x = step(derivative, x, h, k1)
    return x, ca.vertcat(*residuals), starts


def stage_accelerations(model, x: np.ndarray, u: np.ndarray, dt: float, integrator: str,
                        steps: int = 1) -> np.ndarray:
    """Numeric stage accelerations (N, stages, nq) of the explicit rule at nodes x (N, nx) under
    u (N, nu): a consistent initial guess for the implicit transcription's extra variables."""
    nq = x.shape[1] // 2
    h = dt / steps
    out = []

    def rate(xs):
        a = model.qdd(xs[:, :nq], xs[:, nq:], u)
        out.append(a)
        return np.concatenate([xs[:, nq:], a], axis=1)

    step = _rule(integrator)
    for _ in range(steps):
        x = step(rate, x, h)
    return np.stack(out, axis=1)


def _rule(integrator: str):
    """The step function of a transcription name (:data:`INTEGRATORS`)."""
    return euler_step if integrator == "euler" else rk4_step
