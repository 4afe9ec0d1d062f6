"""Problem (26) of the paper transcribed once per problem shape, solved many times.

:class:`Planner` builds the NLP for one :class:`ProblemShape` (n, number of obstacles in the NLP,
nodes, collision model, transcription) with everything scenario-specific as an NLP parameter
(masses, lengths, g, obstacle polytopes/cylinders, d_s, d_u, T_min, tilt, cuboid size) or as a
variable bound passed at solve time (start, goal, angle ranges, velocity and thrust limits,
t_N bounds). So planning many scenarios of one shape builds (differentiates) it once.

Decision vector ``w = [t_N, x_0..x_N, u_0..u_{N-1} (scaled by each UAV's weight m_i g),
multipliers]``; the multipliers (dual model) are ``lam (m), mu (6)`` per (node 1..N-1, obstacle,
cuboid). Nodes 0 and N are fixed at rest at the start and goal, whose clearances are checked
before solving (:func:`slung.planner.solve.precheck`).

Every interval's rows of ``g`` are one function of that interval's own variables, and every
interior node's rows another (:meth:`Planner.interval_block`, :meth:`Planner.node_block`);
IPOPT's derivatives are assembled from those two (:mod:`slung.planner.kernels`), compiled to C
where a compiler is available, else evaluated on CasADi's virtual machine.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

from slung.compiled import wanted
from slung.dynamics import symbolic_model
from slung.planner import collision as col
from slung.planner import kernels
from slung.planner.layout import SCALARS, NlpLayout
from slung.planner.transcription import stages_per_interval, step_implicit

# Degenerate minimum-time problem: stop at an acceptable level once t_N has settled; QAMD
# ordering, mu-based bound multipliers (see docs/design-notes/ipopt-defaults.md).
DEFAULT_IPOPT: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-6,
    "acceptable_tol": 1e-2,
    "acceptable_iter": 2,
    "acceptable_constr_viol_tol": 1e-2,
    "acceptable_obj_change_tol": 1e-4,
    "max_iter": 3000,
    "mu_strategy": "adaptive",
    "linear_solver": "mumps",
    "mumps_pivot_order": 6,
    "bound_mult_init_method": "mu-based",
}


#: rows of ``g`` per (node, obstacle, cuboid) of the dual model: clearance, equality (3), norm
OBCA_ROWS = 5


@dataclass(frozen=True)
class ProblemShape:
    """What fixes the NLP's structure; everything else is a parameter or a bound."""

    n: int
    n_obstacles: int
    rows: int  # half-spaces per obstacle polytope (dual model)
    nodes: int
    collision: str
    integrator: str
    steps: int = 1
    cable_samples: int = 1  # distance model: body cylinders inside each cable
    interior_points: int = 3  # Hermite points per interval where path constraints are also imposed
    # Rows for the never-limited angle rates between nodes; True rebuilds the NLP the shipped
    # warm-start models use (see docs/design-notes/angle-rate-rows.md).
    angle_rate_rows: bool = False
    # Obstacles moving at constant velocity: node k's clearance rows see them at t_k = k t_N / N
    moving: bool = False


def interior_taus(points: int, steps: int) -> list[float]:
    """Fractions of an interval (0, 1) where the Hermite interior points lie, avoiding the
    sub-step boundaries (which are constrained exactly)."""
    grid = [(j + 1) / (points + 1) for j in range(points)]
    return [t for t in grid if abs(t * steps - round(t * steps)) > 1e-9]


def hermite_state(x0, x1, a0, a1, h, tau: float):
    """Cubic Hermite estimate of the state at ``t_k + tau h``: positions from (q, qd) at both
    ends, velocities from (qd, qdd) at both ends (``a0``: qdd at (x_k, u_k), ``a1``: at
    (x_{k+1}, u_k)). Linear in its arguments; its error is O(h^4), far below the limits' margins
    at the planner's step sizes, and verify measures the exact trajectory anyway."""
    nq = x0.numel() // 2
    h00, h10 = 2 * tau**3 - 3 * tau**2 + 1, tau**3 - 2 * tau**2 + tau
    h01, h11 = -2 * tau**3 + 3 * tau**2, tau**3 - tau**2
    q0, v0, q1, v1 = x0[:nq], x0[nq:], x1[:nq], x1[nq:]
    q = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
    v = h00 * v0 + h10 * h * a0 + h01 * v1 + h11 * h * a1
    return ca.vertcat(q, v)


def _row_collector() -> tuple[list[ca.SX], Any]:
    """``(groups, add)``: an ``add(expr, lo, hi)`` for the row builders that keeps only the
    expressions, for the blocks whose bounds are the whole NLP's (:meth:`Planner.interval_block`)."""
    groups: list[ca.SX] = []

    def add(expr, lo=0.0, hi=np.inf):
        groups.append(ca.vertcat(expr))

    return groups, add


#: the clock every time limit is kept on (:class:`Deadline`, :class:`slung.planner.rounds.TimeBudget`):
#: the wall clock; :func:`limit_clock` swaps in another (the re-planner's ``clock="cpu"``: the
#: calling thread's CPU time, what the solve costs whatever else the machine runs)
_CLOCK: list = [time.perf_counter]


def limit_clock():
    """The clock (a function of no argument, s) the time limits are kept on."""
    return _CLOCK[0]()


class use_clock:  # noqa: N801 - a context manager used as a function
    """``with use_clock(time.thread_time): ...``: the time limits inside kept on that clock."""

    def __init__(self, clock) -> None:
        self.clock = clock

    def __enter__(self):
        self.saved = _CLOCK[0]
        _CLOCK[0] = self.clock
        return self

    def __exit__(self, *exc) -> None:
        _CLOCK[0] = self.saved


class Deadline(ca.Callback):
    """IPOPT's iteration callback (CasADi ``iteration_callback``): asks IPOPT to stop once
    ``time.perf_counter()`` has passed :attr:`at` (s; ``inf`` for no limit). Sized for the
    padded NLP (``nx`` variables, ``ng`` rows, ``np`` parameters); keep a reference as long as
    the solvers that use it."""

    def __init__(self, nx: int, ng: int, np_: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_, "f": 1}
        self.at = math.inf
        self.construct("slung_deadline", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg):  # CasADi's Callback types arg as Sequence[DM]
        return [1 if limit_clock() > self.at else 0]


class Planner:
    """The transcribed problem for one :class:`ProblemShape` (build once, solve many)."""

    def __init__(self, shape: ProblemShape) -> None:
        t0 = time.perf_counter()
        self.shape = shape
        self._layout()
        self._build()
        self._solvers: dict[str, Any] = {}
        self._derivatives: dict[str, ca.Function] | None = None
        self._g_function: ca.Function | None = None
        self.compiled = wanted()  # compiled kernels, or on CasADi's VM (slung.planner.kernels)
        self.built_now = True  # until the first solve of this build reports it (Plan.stats["built_now"])
        self._deadline: Deadline | None = None
        self.get_solver({})  # differentiate now, so build time is paid here
        self.build_time_s = time.perf_counter() - t0

    # ---- layout ---------------------------------------------------------------------------
    def _layout(self) -> None:
        """Sizes and offsets, all read off the one declaration (:class:`NlpLayout`)."""
        s = self.shape
        self.nq, self.nu = 3 + 2 * s.n, 3 * s.n
        self.nx = 2 * self.nq
        self.stages = stages_per_interval(s.integrator, s.steps)
        self.layout = NlpLayout.of(s.n, s.nodes, s.n_obstacles, s.rows, s.collision, self.stages, s.moving)
        w, p = self.layout.w, self.layout.p
        self.ix, self.iu, self.ia = w.states.start, w.controls.start, w.stage_accelerations.start
        self.ie, self.iz = w.end_accelerations.start, w.multipliers.start  # ie: accelerations at (x_{k+1}, u_k)
        self.nw, self.per_triple = w.size, self.layout.per_triple
        self.ntheta, self.n_scalar, self.per_obstacle = p.theta.size, p.scalars.size, self.layout.per_obstacle
        self.np_core, self.np = p.x_lo.start, p.size

    def _build(self) -> None:
        """The NLP ``{x: w, p, f, g}`` and the bounds ``lbg``/``ubg`` of ``g``, written the way
        problem (26) reads: per interval the dynamics and path constraints, per interior node
        the separation and obstacle clearance, and the minimum-time objective."""
        sy = self._symbols()
        groups: list[tuple[ca.SX, float, float]] = []  # (expr, lower, upper)

        def add(expr, lo=0.0, hi=np.inf):
            groups.append((ca.vertcat(expr) if not isinstance(expr, ca.SX) else expr, lo, hi))

        for k in range(self.shape.nodes):
            self._interval(add, sy, k)
        interval_rows = sum(e.numel() for e, _, _ in groups)
        for k in range(1, self.shape.nodes):
            q = sy.X[k][: self.nq]
            self._separation(add, sy.model, q, sy.theta, sy.d_u, self.shape.n)
            t_k = sy.t_final * (k / self.shape.nodes)
            self._collision(add, k, q, sy.lengths, sy.half_width, sy.end_margin, sy.obs, sy.w, sy.d_s, t_k)
        self.g = ca.vertcat(*[e for e, _, _ in groups])
        # every interval, and every interior node, adds the same rows (Planner.triple_rows)
        self.rows_per_interval, rest = divmod(interval_rows, self.shape.nodes)
        self.rows_per_node, rest_nodes = divmod(self.g.numel() - interval_rows, max(self.shape.nodes - 1, 1))
        assert rest == rest_nodes == 0, "intervals or nodes with different rows"
        self.lbg = np.concatenate([np.full(e.numel(), lo) for e, lo, _ in groups])
        self.ubg = np.concatenate([np.full(e.numel(), hi) for e, _, hi in groups])
        self.nlp = {"x": sy.w, "p": sy.p, "f": self._objective(sy), "g": self.g}

    def _symbols(self) -> SimpleNamespace:
        """The decision vector ``w`` and parameter vector ``p`` and their named slices."""
        N = self.shape.nodes
        w = ca.SX.sym("w", self.nw)
        Us = [w[self.iu + k * self.nu: self.iu + (k + 1) * self.nu] for k in range(N)]
        return self._with_variables(
            self._parameter_symbols(ca.SX.sym("p", self.np)), w=w, t_final=w[0], Us=Us,
            X=[w[self.ix + k * self.nx: self.ix + (k + 1) * self.nx] for k in range(N + 1)],
            acc=[[w[self.ia + (k * self.stages + j) * self.nq: self.ia + (k * self.stages + j + 1) * self.nq]
                  for j in range(self.stages)] for k in range(N)],
            acc_end=[w[self.ie + k * self.nq: self.ie + (k + 1) * self.nq] for k in range(N)])

    def _parameter_symbols(self, p: ca.SX) -> SimpleNamespace:
        """Named slices of the parameter vector ``p`` (np,) and the symbolic model."""
        blocks = self.layout.p
        theta, scalars = blocks.theta.view(p), blocks.scalars.view(p)
        named = {name: scalars[j] for j, name in enumerate(SCALARS)}
        return SimpleNamespace(
            model=symbolic_model(self.shape.n), p=p, theta=theta, lengths=theta[1 + self.shape.n: 1 + 2 * self.shape.n],
            d_s=named["d_s"], d_u=named["d_u"], t_min=named["t_min"], tan2=named["tan2_tilt"],
            half_width=named["half_width"], end_margin=named["end_margin"], reg=named["regularization"],
            obs=blocks.obstacles.view(p), x_lo=blocks.x_lo.view(p), x_hi=blocks.x_hi.view(p))

    def _with_variables(self, sy: SimpleNamespace, **variables) -> SimpleNamespace:
        """``sy`` with the variable slices added, the controls in newtons and ``dt = t_N / N``."""
        n = self.shape.n
        weight = ca.vertcat(*[ca.repmat(sy.theta[1 + i] * sy.theta[1 + 2 * n], 3, 1) for i in range(n)])
        sy = SimpleNamespace(**vars(sy), **variables)
        sy.dt, sy.U = sy.t_final / self.shape.nodes, [weight * u for u in sy.Us]
        return sy

    # ---- one interval / one node on their own (the compiled derivative kernels) ---------------
    def interval_block(self) -> tuple[ca.Function, np.ndarray]:
        """Interval k's rows of ``g`` as a function of its own variables, and where they lie.

        Returns ``(rows, columns)``: ``rows(y (ny,), p (np,)) -> (ni,)`` are exactly the rows
        ``k ni .. (k+1) ni - 1`` of ``g`` when ``y = w[columns[:, k]]``; ``columns`` (ny, N)
        holds the indices in ``w`` of ``[t_N, x_k, x_{k+1}, u_k, stage accelerations, end
        acceleration]`` for each interval k."""
        N, nx, nu, nq, st = self.shape.nodes, self.nx, self.nu, self.nq, self.stages
        t_final, x0, x1 = ca.SX.sym("t_final"), ca.SX.sym("x0", nx), ca.SX.sym("x1", nx)
        u, acc, acc_end = ca.SX.sym("u", nu), ca.SX.sym("acc", st * nq), ca.SX.sym("acc_end", nq)
        sy = self._with_variables(self._parameter_symbols(ca.SX.sym("p", self.np)), t_final=t_final, X=[x0, x1],
                                  Us=[u], acc=[[acc[j * nq: (j + 1) * nq] for j in range(st)]], acc_end=[acc_end])
        groups, add = _row_collector()
        self._interval(add, sy, 0)
        y = ca.vertcat(t_final, x0, x1, u, acc, acc_end)
        columns = np.stack([np.concatenate([[0], np.arange(self.ix + k * nx, self.ix + (k + 2) * nx),
                                            np.arange(self.iu + k * nu, self.iu + (k + 1) * nu),
                                            np.arange(self.ia + k * st * nq, self.ia + (k + 1) * st * nq),
                                            np.arange(self.ie + k * nq, self.ie + (k + 1) * nq)])
                            for k in range(N)], axis=1)
        return ca.Function("slung_interval", [y, sy.p], [ca.vertcat(*groups)]), columns

    def node_block(self) -> tuple[ca.Function, np.ndarray]:
        """Node k's rows of ``g`` (separation and clearance, k = 1..N-1) as a function of its own
        variables ``y = [q_k, multipliers of node k]`` (with moving obstacles ``[t_N, q_k,
        multipliers]``, and ``p`` extended by the node's share of t_N, :meth:`node_fractions`):
        ``(rows, columns (ny, N-1))`` as in :meth:`interval_block`; they follow the ``N ni``
        interval rows in ``g``."""
        s, nq = self.shape, self.nq
        nz = s.n_obstacles * s.n * self.per_triple if s.collision == "dual" else 0
        q, z, t_final = ca.SX.sym("q", nq), ca.SX.sym("z", nz), ca.SX.sym("t_final")
        p = ca.SX.sym("p", self.np + (1 if s.moving else 0))
        sy = self._parameter_symbols(p[: self.np])
        w_local = ca.vertcat(ca.SX.zeros(self.triple_index(1, 0, 0)), z)  # node 1's multipliers at their offset
        groups, add = _row_collector()
        self._separation(add, sy.model, q, sy.theta, sy.d_u, s.n)
        t_k = t_final * p[self.np] if s.moving else None
        self._collision(add, 1, q, sy.lengths, sy.half_width, sy.end_margin, sy.obs, w_local, sy.d_s, t_k)
        y = ca.vertcat(t_final, q, z) if s.moving else ca.vertcat(q, z)
        columns = np.array([np.concatenate([[0] if s.moving else [],
                                            np.arange(self.ix + k * self.nx, self.ix + k * self.nx + nq),
                                            np.arange(self.triple_index(k, 0, 0), self.triple_index(k, 0, 0) + nz)])
                            for k in range(1, s.nodes)], dtype=int).reshape(s.nodes - 1, y.numel()).T
        return ca.Function("slung_node", [y, p], [ca.vertcat(*groups)]), columns

    def node_fractions(self) -> np.ndarray | None:
        """With moving obstacles, each interior node's time as a share of t_N, ``k / N`` (N-1,):
        the entry :meth:`node_block`'s parameter vector carries after ``p``; else None."""
        if not self.shape.moving:
            return None
        return np.arange(1, self.shape.nodes) / self.shape.nodes

    def _interval(self, add, sy: SimpleNamespace, k: int) -> None:
        """Interval k: the transcribed dynamics, taut cables up to its end, the ranges and
        separation between the nodes, and the thrust tilt bound."""
        s, n, sm = self.shape, self.shape.n, sy.model
        X, U, theta = sy.X, sy.U, sy.theta
        x_next, residual, substeps = step_implicit(sm.implicit, X[k], U[k], theta, sy.dt, sy.acc[k],
                                                   s.integrator, s.steps)
        add(residual, 0.0, 0.0)
        add(x_next - X[k + 1], 0.0, 0.0)
        # the end of the interval under the same thrust: the cable must stay taut up to the switch
        q1, qd1 = X[k + 1][: self.nq], X[k + 1][self.nq:]
        end_residual, end_tension = sm.implicit(q1, qd1, sy.acc_end[k], U[k], theta)
        add(end_residual, 0.0, 0.0)
        add(end_tension - sy.t_min)
        for j, (xs, _, tension_s) in enumerate(substeps):
            add(tension_s - sy.t_min)
            if j > 0:  # between the nodes, where no variable bound applies
                self._interior(add, sm, xs, theta, sy.x_lo, sy.x_hi, sy.d_u, n)
        if s.interior_points:
            a0 = substeps[0][1]
            for tau in interior_taus(s.interior_points, s.steps):
                xs = hermite_state(X[k], X[k + 1], a0, sy.acc_end[k], sy.dt, tau)
                self._interior(add, sm, xs, theta, sy.x_lo, sy.x_hi, sy.d_u, n)
        for i in range(n):
            ux, uy, uz = sy.Us[k][3 * i], sy.Us[k][3 * i + 1], sy.Us[k][3 * i + 2]
            add(sy.tan2 * uz * uz - ux * ux - uy * uy)  # |u_xy| <= tan(tilt) u_z (u_z >= 0 by bounds)

    def _objective(self, sy: SimpleNamespace):
        """t_N plus the thrust-smoothing term ``reg sum_k |u_{k+1} - u_k|^2 / N``."""
        N = self.shape.nodes
        if N < 2:
            return sy.t_final
        return sy.t_final + sy.reg * sum(ca.sumsqr(sy.Us[k + 1] - sy.Us[k]) for k in range(N - 1)) / N

    def _interior(self, add, sm, xs, theta, x_lo, x_hi, d_u, n) -> None:
        """Swing-angle and velocity ranges and UAV separation at a point between the nodes."""
        bounded = self.nx - 3 if self.shape.angle_rate_rows else self.nq  # angles and payload velocity
        add(xs[3: 3 + bounded] - x_lo[:bounded], 0.0, np.inf)
        add(x_hi[:bounded] - xs[3: 3 + bounded], 0.0, np.inf)
        self._separation(add, sm, xs[: self.nq], theta, d_u, n)

    @staticmethod
    def _separation(add, sm, q, theta, d_u, n) -> None:
        xi = sm.uav_pos(q, theta)
        for i in range(n):
            for j in range(i + 1, n):
                diff = xi[:, i] - xi[:, j]
                add(ca.dot(diff, diff) - d_u * d_u)

    def _collision(self, add, k, q, lengths, half_width, end_margin, obs, w, d_s, t_k=None) -> None:
        """Clearance rows of node k (configuration ``q``) for every obstacle in the NLP; with
        moving obstacles each is where its velocity has taken it at ``t_k`` (s)."""
        s, n = self.shape, self.shape.n
        p = q[0:3]
        etas = [col.cable_unit_symbolic(q[3 + 2 * i], q[4 + 2 * i]) for i in range(n)]
        for o in range(s.n_obstacles):
            par = obs[o * self.per_obstacle: (o + 1) * self.per_obstacle]
            if s.collision == "distance":
                points = col.distance_body_points(p, etas, [lengths[i] for i in range(n)], s.cable_samples)
                if s.moving:
                    par = ca.vertcat(par[0] + par[3] * t_k, par[1] + par[4] * t_k, par[2])
                add(ca.vertcat(*col.distance_constraints(points, par, half_width, d_s)))
                continue
            A = ca.reshape(par[: 3 * s.rows], 3, s.rows).T
            b = par[3 * s.rows: 4 * s.rows]
            if s.moving:  # {y : A (y - v t) <= b}
                b = b + A @ (par[4 * s.rows: 4 * s.rows + 3] * t_k)
            for i in range(n):
                z0 = self.triple_index(k, o, i)
                lam, mu = w[z0: z0 + s.rows], w[z0 + s.rows: z0 + self.per_triple]
                dist, eq, norm = col.obca_constraints(p, etas[i], lengths[i], half_width, end_margin,
                                                      A, b, lam, mu, d_s)
                add(dist)
                add(eq, 0.0, 0.0)
                add(norm)

    @property
    def continuity_rows(self) -> slice:
        """Rows of ``x_{k+1}`` = the step from ``x_k`` within each interval's block of ``g``
        (:meth:`_interval` adds the stage residuals, then these)."""
        first = self.stages * self.nq
        return slice(first, first + self.nx)

    def triple_index(self, k: int, o: int, i: int) -> int:
        """Offset in ``w`` of the multipliers of (node k in 1..N-1, obstacle o, cuboid i)."""
        return self.layout.triple_index(k, o, i)

    def triple_rows(self, k: int, o: int, i: int) -> slice:
        """Rows of ``g`` of (node k in 1..N-1, obstacle o, cuboid i): clearance, the three
        rows of the certificate's equality and the multiplier norm (:meth:`_collision`)."""
        s = self.shape
        separation = s.n * (s.n - 1) // 2
        r0 = (s.nodes * self.rows_per_interval + (k - 1) * self.rows_per_node + separation
              + (o * s.n + i) * OBCA_ROWS)
        return slice(r0, r0 + OBCA_ROWS)

    # ---- solvers ------------------------------------------------------------------------------
    # One free variable appearing nowhere makes IPOPT skip the unperturbed KKT factorisation
    # that fails at nearly every iteration; stripped in solve() (see docs/design-notes/free-variable.md).

    def get_solver(self, ipopt: dict[str, Any], *, cache: bool = True) -> ca.Function:
        """An IPOPT instance with these options for the padded NLP (``nw + 1`` variables, see
        above); the derivatives are built once (:meth:`derivatives`) and shared. Instances are
        kept per set of options unless ``cache`` is False. A time limit is not an option of the
        instance but a deadline checked at every iteration (:class:`Deadline`, set by
        :meth:`solve`), so one instance serves every limit. Call it through :meth:`solve`."""
        opts = {**DEFAULT_IPOPT, **ipopt}
        key = repr(sorted(opts.items()))
        if key in self._solvers:
            return self._solvers[key]
        derivatives = dict(self.derivatives())
        constraints = derivatives.pop("g")
        if opts.get("hessian_approximation") == "limited-memory":
            derivatives.pop("hess_lag")
        # calc_lam_p: the multipliers of p would need derivatives the kernels do not provide
        solver = ca.nlpsol("slung_plan", "ipopt", self._kernel_nlp(constraints),
                           {"ipopt": opts, "print_time": False, "error_on_fail": False, "calc_lam_p": False,
                            "iteration_callback": self.deadline, **derivatives})
        if cache:
            self._solvers[key] = solver
        return solver

    @property
    def deadline(self) -> Deadline:
        """The iteration callback that stops this planner's solves at their deadline."""
        if self._deadline is None:
            self._deadline = Deadline(self.nw + 1, self.lbg.size, self.np)
        return self._deadline

    def derivatives(self) -> dict[str, ca.Function]:
        """``grad_f``, ``jac_g``, ``hess_lag`` and ``g`` of the padded NLP, assembled from the interval and
        node kernels (:mod:`slung.planner.kernels`): compiled when :attr:`compiled`, else on
        CasADi's virtual machine; the same values either way, so plans do not depend on
        whether a C compiler is installed. A failed compile under ``SLUNG_COMPILE=auto`` is a
        warning and the virtual machine."""
        if self._derivatives is None:  # a warning points at the code that built the Planner
            self._derivatives, self.compiled = kernels.assembled_derivatives(self, compile_kernels=self.compiled,
                                                                             stacklevel=4)
        return self._derivatives

    def constraint_function(self) -> ca.Function:
        """``g(w (nw,), p (np,)) -> (ng,)``: the constraints, without solving."""
        if self._g_function is None:
            self._g_function = ca.Function("slung_g", [self.nlp["x"], self.nlp["p"]], [self.nlp["g"]])
        return self._g_function

    def _padded_nlp(self) -> dict[str, ca.SX]:
        """The padded NLP as one SX graph (the reference the kernels are tested against)."""
        free = ca.SX.sym("free")
        return {**self.nlp, "x": ca.vertcat(self.nlp["x"], free)}

    def _kernel_nlp(self, constraints: ca.Function) -> dict[str, ca.MX]:
        """The padded NLP that IPOPT evaluates: ``g`` from the (compiled) kernels,
        ``constraints(x (nw + 1,), p)``, instead of the whole SX graph on CasADi's VM."""
        x, p = ca.MX.sym("x", self.nw + 1), ca.MX.sym("p", self.np)
        objective = ca.Function("slung_objective", [self.nlp["x"], self.nlp["p"]], [self.nlp["f"]])
        return {"x": x, "p": p, "f": objective(x[: self.nw], p), "g": constraints(x, p)}

    def solve(self, solver: ca.Function, args: dict[str, Any], deadline: float | None = None) -> dict[str, np.ndarray]:
        """Run ``solver`` (from :meth:`get_solver`) on ``args`` in terms of ``w`` (nw,): pads
        ``x0``/``lbx``/``ubx``/``lam_x0`` with the free variable and strips it from ``x`` and
        ``lam_x``; IPOPT stops at the first iteration past ``deadline`` (``time.perf_counter()``
        seconds; return status ``User_Requested_Stop``). Returns numpy arrays ``x`` (nw,), ``f``,
        ``g``, ``lam_g``, ``lam_x`` (nw,)."""
        self.deadline.at = math.inf if deadline is None else float(deadline)
        padded = dict(args)
        for name, value in (("x0", 0.0), ("lbx", -np.inf), ("ubx", np.inf), ("lam_x0", 0.0)):
            if name in padded:
                padded[name] = np.append(np.asarray(padded[name], float).reshape(-1), value)
        out = {k: np.asarray(v).reshape(-1) for k, v in solver(**padded).items()}
        out["x"], out["lam_x"] = out["x"][: self.nw], out["lam_x"][: self.nw]
        return out
