"""The Euler-Lagrange model of n UAVs carrying a point-mass payload (paper Section 2).

The model is written once, symbolically with CasADi SX, from the Lagrangian

    T = 1/2 m_p |pdot|^2 + 1/2 sum_i m_i |xi_i dot|^2,   U = g (m_p p_z + sum_i m_i xi_i,z),
    d/dt dL/dqdot - dL/dq = Q = sum_i J_i^T u_i,         J_i = d xi_i / d q,

with ``xi_i = p + l_i eta_i`` the position of UAV i. Everything else (the planner's dynamics
constraints, the analytic simulator, the environments, the tests) uses the functions built
here. Masses, lengths and g enter as a parameter vector ``theta`` (see
:meth:`slung.System.parameters`), so that one symbolic graph serves every system with the same
number of UAVs.

The coordinates are singular where a cable is vertical (``b_i = +-90 deg``: the azimuth is then
undefined); transport configurations keep ``b`` well away from it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from slung.errors import ValidationError
from slung.model import kinematics
from slung.model._sx_numpy import numpy_function
from slung.model.compiled import compiled_or_vm, wanted
from slung.model.integrators import rk4_step
from slung.model.system import System, control_size, coordinate_size, parameter_blocks, state_size

# numpy evaluation runs in chunks: large enough to amortise Python's per-instruction overhead,
# small enough that the work registers stay in cache (measured: 4096 is fastest for n = 3)
_CHUNK = 4096
# batches up to this many states go to the compiled functions, larger ones to the numpy batch,
# which is faster there (n = 3: 0.46 against 1.66 ms for 130 states, 25 against 18 ms for 8192)
COMPILED_BATCH_MAX = 1024


def cable_direction_symbolic(alpha, beta) -> ca.SX:
    """Deprecated alias of :func:`slung.model.kinematics.cable_directions` (which takes CasADi
    scalars too); kept for one release."""
    warnings.warn("slung.model.dynamics.cable_direction_symbolic is deprecated: use slung.model.kinematics.cable_directions, "
                  "which takes CasADi angles too", DeprecationWarning, stacklevel=2)
    return kinematics.cable_directions(alpha, beta)


class SymbolicModel:
    """Symbolic expressions of the model for ``n`` UAVs (CasADi SX).

    Attributes (all ``casadi.Function``; column vectors, sizes with nq = 3 + 2n, nu = 3n,
    ntheta = 2n + 2):
        qdd:        (q, qd, u, theta) -> qdd (nq)                    generalised accelerations
        f:          (x, u, theta) -> xdot (2 nq)                     first-order form
        tension:    (q, qd, u, theta) -> T (n)                       cable tensions (N)
        uav_pos:    (q, theta) -> xi (3, n)                          UAV positions (m)
        uav_vel:    (q, qd, theta) -> xidot (3, n)                   UAV velocities (m/s)
        energy:     (q, qd, theta) -> E (1)                          T + U (J)
        mass_matrix, bias: (q, qd, u, theta) -> M (nq, nq), h (nq), with M qdd = h
        implicit:   (q, qd, qdd, u, theta) -> (M qdd - h (nq), T (n))     for any trial qdd
    """

    def __init__(self, n: int) -> None:
        self.n = n
        nq, nu, blocks = coordinate_size(n), control_size(n), parameter_blocks(n)
        q, qd = ca.SX.sym("q", nq), ca.SX.sym("qd", nq)
        u, theta = ca.SX.sym("u", nu), ca.SX.sym("theta", blocks.size)
        m_p, m, l, g = (blocks.payload_mass.item(theta), blocks.uav_mass.view(theta),
                        blocks.cable_length.view(theta), blocks.g.item(theta))

        p = q[0:3]
        eta = [kinematics.cable_directions(q[System.alpha_index(i)], q[System.beta_index(i)]) for i in range(n)]
        xi = [p + l[i] * eta[i] for i in range(n)]
        jac = [ca.jacobian(xi[i], q) for i in range(n)]
        xid = [jac[i] @ qd for i in range(n)]

        kinetic = 0.5 * m_p * ca.dot(qd[0:3], qd[0:3])
        potential = g * m_p * p[2]
        for i in range(n):
            kinetic += 0.5 * m[i] * ca.dot(xid[i], xid[i])
            potential += g * m[i] * xi[i][2]

        mass = ca.jacobian(ca.gradient(kinetic, qd), qd)  # T is quadratic in qd
        momentum = mass @ qd
        generalised_force = sum((jac[i].T @ u[3 * i : 3 * i + 3] for i in range(n)), ca.SX.zeros(nq))
        bias = (
            generalised_force
            - ca.jacobian(momentum, q) @ qd
            + ca.gradient(kinetic, q)
            - ca.gradient(potential, q)
        )
        qdd = ca.solve(mass, bias)

        self.implicit = _implicit_function(q, qd, u, theta, eta, jac, xid, m_p, m, g)
        tension = self.implicit(q, qd, qdd, u, theta)[1]  # UAV i's Newton law at the model's qdd

        x = ca.vertcat(q, qd)
        self.qdd = ca.Function("qdd", [q, qd, u, theta], [qdd], ["q", "qd", "u", "theta"], ["qdd"])
        self.f = ca.Function(
            "f", [x, u, theta], [ca.vertcat(qd, qdd)], ["x", "u", "theta"], ["xdot"]
        )
        self.tension = ca.Function("tension", [q, qd, u, theta], [tension])
        self.uav_pos = ca.Function("uav_pos", [q, theta], [ca.horzcat(*xi)])
        self.uav_vel = ca.Function("uav_vel", [q, qd, theta], [ca.horzcat(*xid)])
        self.energy = ca.Function("energy", [q, qd, theta], [kinetic + potential])
        self.mass_matrix = ca.Function("mass_matrix", [q, theta], [mass])
        self.bias = ca.Function("bias", [q, qd, u, theta], [bias])
        # numpy batch path: qdd, then tensions, in one call per chunk
        self._batch = ca.Function("batch", [q, qd, u, theta], [qdd, tension])
        self._batch_numpy = None

    def batch_numpy(self):
        """``(q, qd, u, theta)`` columns ``(size, B)`` -> ``[qdd (nq, B), tension (n, B)]``."""
        if self._batch_numpy is None:
            self._batch_numpy = numpy_function(self._batch)
        return self._batch_numpy


def _implicit_function(q, qd, u, theta, eta, jac, xid, m_p, m, g) -> ca.Function:
    """``(q, qd, a, u, theta) -> (M(q) a - h(q, qd, u), T)``: the equation-of-motion residual
    at a trial acceleration ``a`` and the tensions that UAV Newton laws give for it.

    The same Euler-Lagrange equations in d'Alembert form, ``sum_i J_i^T (m_i xi_i'' - u_i +
    m_i g e3) + J_p^T m_p (p'' + g e3) = 0`` with ``xi_i'' = J_i a + (dJ_i/dt) qd``: each UAV's
    term involves only its own angles, so the expression and above all its Hessian are several
    times smaller than ``M a - h`` expanded (2.7k against 10.9k Hessian instructions for n = 3,
    with the tensions), which is what the planner differentiates. Equal to ``M a - h`` to
    rounding (``tests/test_dynamics.py``); :attr:`SymbolicModel.tension` is its tension at the
    model's own acceleration."""
    n = len(eta)
    a = ca.SX.sym("a", q.numel())
    e3 = ca.DM([0.0, 0.0, 1.0])
    residual = ca.vertcat(m_p * (a[0:3] + g * e3), ca.SX.zeros(2 * n))
    tension = []
    for i in range(n):
        xidd = jac[i] @ a + ca.jacobian(xid[i], q) @ qd
        r = m[i] * xidd - u[3 * i : 3 * i + 3] + m[i] * g * e3  # = -T_i eta_i by UAV i's Newton law
        residual = residual + jac[i].T @ r
        tension.append(-ca.dot(eta[i], r))
    return ca.Function("implicit", [q, qd, a, u, theta], [residual, ca.vertcat(*tension)],
                       ["q", "qd", "qdd", "u", "theta"], ["residual", "tension"])


@cache
def symbolic_model(n: int) -> SymbolicModel:
    """The (cached) symbolic model for ``n`` UAVs."""
    return SymbolicModel(n)


def rk4_step_function(n: int) -> ca.Function:
    """``(x (nx), u (nu), theta (2n+2), h) -> x``: one classical RK4 step of length ``h`` (s)
    with ``u`` held, for ``n`` UAVs."""
    model = symbolic_model(n)
    x, u = ca.SX.sym("x", state_size(n)), ca.SX.sym("u", control_size(n))
    theta, h = ca.SX.sym("theta", parameter_blocks(n).size), ca.SX.sym("h")
    return ca.Function("rk4_step", [x, u, theta, h], [rk4_step(lambda z: model.f(z, u, theta), x, h)])


@dataclass(frozen=True)
class NumericFunctions:
    """The model's CasADi functions that numeric code calls, compiled to C or on CasADi's VM
    (:mod:`slung.model.compiled`; the same values either way)."""

    batch: ca.Function  # (q, qd, u, theta) -> (qdd, tension); columns of a batch map
    rk4_step: ca.Function  # rk4_step_function
    compiled: bool


@cache
def numeric_functions(n: int, compiled: bool) -> NumericFunctions:
    """The (cached) :class:`NumericFunctions` for ``n`` UAVs, compiled when ``compiled`` (a
    failed compile under ``SLUNG_COMPILE=auto`` is a warning and the VM)."""
    functions = [symbolic_model(n)._batch, rk4_step_function(n)]
    if compiled:  # points at the code that made the Model
        functions, compiled = compiled_or_vm(functions, "model functions", stacklevel=3)
    return NumericFunctions(functions[0], functions[1], compiled)


@cache
def rk4_interval(n: int, substeps: int, compiled: bool) -> ca.Function:
    """``(x (nx), u (nu), theta (2n+2), h) -> (nx, substeps)``: the states after each of
    ``substeps`` classical RK4 steps of length ``h`` (s) with ``u`` held, for ``n`` UAVs. One call
    per interval (compiled when ``compiled``, else on CasADi's VM) instead of ``4 substeps``
    numpy evaluations; inputs of one column broadcast, and ``.map(K)`` runs K intervals at once."""
    return numeric_functions(n, compiled).rk4_step.mapaccum("rk4_interval", substeps)


class Model:
    """Numerical model of a :class:`~slung.System` (numpy, batched).

    Every method takes arrays with any leading batch shape ``...`` and float64 values in SI
    units and radians, and evaluates the one symbolic definition of :class:`SymbolicModel`.

    Example:
        >>> sys = System.uniform(3, 1.22, 0.41, 1.5)
        >>> model = Model(sys)
        >>> qdd = model.qdd(q, qd, u)      # (..., 9), (..., 9), (..., 9) -> (..., 9)
    """

    def __init__(self, system: System) -> None:
        self.system = system
        self.symbolic = symbolic_model(system.n)
        self.theta = system.parameters()[:, None]
        self.numeric = numeric_functions(system.n, wanted())

    # ---- core dynamics ---------------------------------------------------------------------
    def qdd(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Generalised accelerations (..., nq) from q (..., nq), qd (..., nq), u (..., nu)."""
        return self._evaluate(q, qd, u)[0]

    def accelerations_and_tensions(
        self, q: np.ndarray, qd: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(qdd (..., nq), tension (..., n))`` in one evaluation."""
        return self._evaluate(q, qd, u)

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State derivative (..., nx) of x (..., nx) under thrusts u (..., nu)."""
        q, qd = self.system.split_x(x)
        return np.concatenate([qd, self.qdd(q, qd, u)], axis=-1)

    def tension(self, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Cable tensions (..., n) in N; negative means the cable would have to push."""
        return self._evaluate(q, qd, u)[1]

    def rk4_step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One classical Runge-Kutta step of length ``dt`` (s) with u held constant."""
        def rate(xs: np.ndarray) -> np.ndarray:
            return self.f(xs, u)

        return rk4_step(rate, x, dt)

    def rollout(self, x0: np.ndarray, controls: np.ndarray, h: float, substeps: int) -> np.ndarray:
        """Open-loop RK4 rollout (K substeps + 1, nx) from ``x0`` (nx,) under zero-order-hold
        ``controls`` (K, nu), ``substeps`` steps of ``h`` (s) per control; NaN from where it
        diverges (non-finite or beyond 1e6)."""
        interval = rk4_interval(self.system.n, int(substeps), self.numeric.compiled)
        controls = np.asarray(controls, dtype=float)
        states = np.full((len(controls) * substeps + 1, self.system.nx), np.nan)
        states[0] = x = np.asarray(x0, dtype=float)
        with np.errstate(all="ignore"):
            for k, u in enumerate(controls):
                piece = np.asarray(interval(x, u, self.theta, h)).T
                bad = ~np.all(np.isfinite(piece), axis=1) | (np.abs(piece).max(axis=1, initial=0.0) > 1e6)
                if bad.any():
                    good = int(np.argmax(bad))
                    states[k * substeps + 1: k * substeps + 1 + good] = piece[:good]
                    return states
                states[k * substeps + 1: (k + 1) * substeps + 1] = piece
                x = piece[-1]
        return states

    def interval_rollouts(self, states: np.ndarray, controls: np.ndarray, h: float,
                          substeps: int) -> np.ndarray:
        """(K, substeps, nx): each of K intervals re-simulated from its own start state
        ``states`` (K, nx) under ``controls`` (K, nu), ``substeps`` RK4 steps of ``h`` (s)."""
        states, controls = np.asarray(states, dtype=float), np.asarray(controls, dtype=float)
        count = len(states)
        interval = rk4_interval(self.system.n, int(substeps), self.numeric.compiled).map(count)
        out = np.asarray(interval(states.T, np.repeat(controls.T, substeps, axis=1), self.theta, h))
        return out.T.reshape(count, substeps, self.system.nx)

    # ---- kinematics and energy ---------------------------------------------------------------
    def uav_positions(self, q: np.ndarray) -> np.ndarray:
        """UAV positions (..., n, 3) in m."""
        payload, alpha, beta = self.system.unpack_q(np.asarray(q, dtype=float))
        return kinematics.uav_positions(payload, alpha, beta, np.asarray(self.system.cable_length))

    def uav_velocities(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """UAV velocities (..., n, 3) in m/s."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        _, alpha, beta = self.system.unpack_q(q)
        _, alpha_d, beta_d = self.system.unpack_q(qd)
        return kinematics.uav_velocities(qd[..., :3], alpha, beta, alpha_d, beta_d,
                                         np.asarray(self.system.cable_length))

    def cable_directions(self, q: np.ndarray) -> np.ndarray:
        """Unit vectors payload -> UAV (..., n, 3)."""
        _, alpha, beta = self.system.unpack_q(np.asarray(q, dtype=float))
        return kinematics.cable_directions(alpha, beta)

    def energy(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Total mechanical energy T + U (...) in J."""
        sys = self.system
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        xi, xid = self.uav_positions(q), self.uav_velocities(q, qd)
        m = np.asarray(sys.uav_mass)
        kinetic = 0.5 * sys.payload_mass * np.sum(qd[..., :3] ** 2, axis=-1)
        kinetic += 0.5 * np.sum(m * np.sum(xid**2, axis=-1), axis=-1)
        potential = sys.g * (sys.payload_mass * q[..., 2] + np.sum(m * xi[..., 2], axis=-1))
        return kinetic + potential

    # ---- internals ---------------------------------------------------------------------------
    def _evaluate(self, q, qd, u) -> tuple[np.ndarray, np.ndarray]:
        sys = self.system
        q, qd, u = (np.asarray(a, dtype=float) for a in (q, qd, u))
        batch = np.broadcast_shapes(q.shape[:-1], qd.shape[:-1], u.shape[:-1])
        _check_last("q", q, sys.nq)
        _check_last("qd", qd, sys.nq)
        _check_last("u", u, sys.nu)
        count = int(np.prod(batch)) if batch else 1
        flat = [np.broadcast_to(a, (*batch, a.shape[-1])).reshape(count, -1).T for a in (q, qd, u)]
        if self.numeric.compiled and count <= COMPILED_BATCH_MAX:
            qdd, tension = (np.asarray(v) for v in self.numeric.batch(*flat, self.theta))
            return qdd.T.reshape(*batch, sys.nq), tension.T.reshape(*batch, sys.n)
        qdd_out = np.empty((sys.nq, count))
        tension_out = np.empty((sys.n, count))
        evaluate = self.symbolic.batch_numpy()
        for start in range(0, count, _CHUNK):
            stop = min(start + _CHUNK, count)
            qdd_out[:, start:stop], tension_out[:, start:stop] = evaluate(
                *(a[:, start:stop] for a in flat), self.theta
            )
        return qdd_out.T.reshape(*batch, sys.nq), tension_out.T.reshape(*batch, sys.n)


def _check_last(name: str, a: np.ndarray, size: int) -> None:
    if a.ndim == 0 or a.shape[-1] != size:
        raise ValidationError(name, f"last dimension must be {size}, got shape {a.shape}")
