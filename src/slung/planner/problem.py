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

from slung.model.compiled import wanted
from slung.model.dynamics import symbolic_model
from slung.model.kinematics import cable_directions
from slung.model.system import System, parameter_blocks
from slung.planner import collision as col
from slung.planner import kernels
from slung.planner.layout import SCALARS, NlpLayout, NlpRows, RowCollector, interior_taus
from slung.planner.transcription import step_implicit

# Degenerate minimum-time problem: stop at the first acceptable iterate once t_N has settled
# (one, not two in a row: the crawl's constraint violation oscillates, so two in a row came at
# a release-dependent iteration); QAMD ordering, mu-based bound multipliers (see
# docs/design-notes/ipopt-defaults.md).
DEFAULT_IPOPT: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-6,
    "acceptable_tol": 1e-2,
    "acceptable_iter": 1,
    "acceptable_constr_viol_tol": 1e-2,
    "acceptable_obj_change_tol": 1e-4,
    "max_iter": 3000,
    "mu_strategy": "adaptive",
    "linear_solver": "mumps",
    "mumps_pivot_order": 6,
    "bound_mult_init_method": "mu-based",
}




def __getattr__(name: str) -> Any:
    """Deprecated module attributes, kept for one release."""
    if name == "OBCA_ROWS":
        import warnings

        from slung.planner.layout import OBCA_PARTS

        warnings.warn("slung.planner.problem.OBCA_ROWS is deprecated: the rows are declared in "
                      "slung.planner.layout (NlpRows.triple_rows)", DeprecationWarning, stacklevel=2)
        return sum(size for _, size, _ in OBCA_PARTS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
    # Swing ranges and the payload velocity limit as soft constraints: two slacks per node (rad,
    # m/s) past them at RANGE_SLACK_WEIGHT in the objective (a re-plan from a disturbed state;
    # docs/design-notes/soft-ranges.md)
    soft_ranges: bool = False


#: seconds of t_N one radian (or m/s) of slack past a range costs, per node (an exact penalty:
#: far above what widening a range by that much could save, so a plan takes only what it needs)
RANGE_SLACK_WEIGHT = 10.0
#: rad (m/s) a node's slack may exceed the start's own excess past the ranges (room for a swing
#: that carries on outwards; unbounded slacks let IPOPT wander to angles where the model is NaN)
RANGE_SLACK_ROOM = 0.2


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
    """IPOPT's iteration callback (CasADi ``iteration_callback``): asks IPOPT to stop before the
    iteration that would end past :attr:`at` (``limit_clock()`` s; ``inf`` for no limit). Sized
    for the padded NLP (``nx`` variables, ``ng`` rows, ``np`` parameters); keep a reference as
    long as the solvers that use it.

    An iteration cannot be interrupted, so the deadline is kept by anticipation: each callback
    stops IPOPT when the next iteration and the return after it (their durations on this NLP's
    last solves: :attr:`step_s`, :attr:`tail_s`) would end past :attr:`at`;
    :meth:`Planner.solve` does not start IPOPT at all when even its start-up (:attr:`lead_s`,
    to the first callback) would.
    """

    def __init__(self, nx: int, ng: int, np_: int) -> None:
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_, "f": 1}
        self.at = math.inf
        #: s on the limits' clock, measured on this NLP's solves (0 until measured)
        self.lead_s = self.step_s = self.tail_s = 0.0
        self._last: float | None = None  # the previous callback's (or the solve's start's) time
        self._calls = 0
        self.construct("slung_deadline", {})

    def start(self, at: float) -> None:
        """A solve starts now with deadline ``at`` (``limit_clock()`` s)."""
        self.at, self._last, self._calls = at, limit_clock(), 0

    def finish(self) -> None:
        """The solve has returned: how long its return took after the last callback."""
        if self._last is not None and self._calls:
            self.tail_s = limit_clock() - self._last
        self._last = None

    def predicted_start(self) -> float:
        """``limit_clock()`` s at which a solve started now would reach its first callback."""
        return limit_clock() + self.lead_s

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
        now = limit_clock()
        if self._last is not None:
            took = now - self._last
            if self._calls == 0:
                self.lead_s = took
            else:  # smoothed: one long iteration (a restoration step) does not rule the next
                self.step_s = took if self.step_s == 0.0 else 0.5 * (self.step_s + took)
        self._last, self._calls = now, self._calls + 1
        return [1 if now + self.step_s + self.tail_s > self.at else 0]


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
        self._f_function: ca.Function | None = None
        self.compiled = wanted()  # compiled kernels, or on CasADi's VM (slung.planner.kernels)
        self.built_now = True  # until the first solve of this build reports it (Plan.stats["built_now"])
        self._deadline: Deadline | None = None
        self.get_solver({})  # differentiate now, so build time is paid here
        self.build_time_s = time.perf_counter() - t0

    # ---- layout ---------------------------------------------------------------------------
    def _layout(self) -> None:
        """The one declaration of ``w``, ``p`` and ``g`` (:class:`NlpLayout`, :class:`NlpRows`)."""
        self.layout = NlpLayout.for_shape(self.shape)
        assert self.layout.g is not None
        self.rows: NlpRows = self.layout.g
        self.stages = self.layout.stages
        self.nw, self.np = self.layout.w.size, self.layout.p.size  # sizes of w and p

    # sizes, read off the layout
    @property
    def nq(self) -> int:
        return self.layout.nq

    @property
    def nx(self) -> int:
        return self.layout.nx

    @property
    def nu(self) -> int:
        return self.layout.nu

    @property
    def per_triple(self) -> int:
        return self.layout.per_triple

    @property
    def rows_per_interval(self) -> int:
        return self.rows.interval.size

    @property
    def rows_per_node(self) -> int:
        return self.rows.node.size

    def _build(self) -> None:
        """The NLP ``{x: w, p, f, g}`` and the bounds ``lbg``/``ubg`` of ``g``, written the way
        problem (26) reads: per interval the dynamics and path constraints, per interior node
        the separation and obstacle clearance, and the minimum-time objective. Each instance's
        rows are checked against their declaration (:class:`NlpRows`), whose bounds they take."""
        sy = self._symbols()
        instances = []
        for k in range(self.shape.nodes):
            rows = RowCollector(self.rows.interval)
            self._interval(rows.add, sy, k)
            instances.append(rows.rows())
        for k in range(1, self.shape.nodes):
            rows = RowCollector(self.rows.node)
            self._node(rows.add, sy, k, sy.X[k][: self.nq], sy.w, sy.t_final * (k / self.shape.nodes))
            instances.append(rows.rows())
        self.g = ca.vertcat(*instances)
        assert self.g.numel() == self.rows.size, "g and its declaration differ in size"
        self.lbg, self.ubg = self.rows.lbg.copy(), self.rows.ubg.copy()
        self.nlp = {"x": sy.w, "p": sy.p, "f": self._objective(sy), "g": self.g}

    def _symbols(self) -> SimpleNamespace:
        """The decision vector ``w`` and parameter vector ``p`` and their named slices."""
        N, b = self.shape.nodes, self.layout.w
        w = ca.SX.sym("w", self.nw)
        return self._with_variables(
            self._parameter_symbols(ca.SX.sym("p", self.np)), w=w, t_final=b.t_final.item(w),
            Us=[b.controls.at(w, k) for k in range(N)], X=[b.states.at(w, k) for k in range(N + 1)],
            acc=[[b.stage_accelerations.at(w, k, j) for j in range(self.stages)] for k in range(N)],
            acc_end=[b.end_accelerations.at(w, k) for k in range(N)],
            slack=[b.range_slack.at(w, k) for k in range(N + 1)] if self.shape.soft_ranges else None)

    def _parameter_symbols(self, p: ca.SX) -> SimpleNamespace:
        """Named slices of the parameter vector ``p`` (np,), every scalar by its declared name
        (:data:`SCALARS`), and the symbolic model."""
        blocks = self.layout.p
        theta, scalars = blocks.theta.view(p), blocks.scalars.view(p)
        named = {name: scalars[j] for j, name in enumerate(SCALARS)}
        return SimpleNamespace(
            model=symbolic_model(self.shape.n), p=p, theta=theta,
            lengths=parameter_blocks(self.shape.n).cable_length.view(theta), **named,
            obs=blocks.obstacles.view(p), x_lo=blocks.x_lo.view(p), x_hi=blocks.x_hi.view(p))

    def _with_variables(self, sy: SimpleNamespace, **variables) -> SimpleNamespace:
        """``sy`` with the variable slices added, the controls in newtons and ``dt = t_N / N``."""
        theta, tb = sy.theta, parameter_blocks(self.shape.n)
        g = tb.g.item(theta)
        weight = ca.vertcat(*[ca.repmat(theta[tb.uav_mass.offset(i)] * g, 3, 1) for i in range(self.shape.n)])
        sy = SimpleNamespace(**vars(sy), **variables)
        sy.dt, sy.U = sy.t_final / self.shape.nodes, [weight * u for u in sy.Us]
        return sy

    # ---- one interval / one node on their own (the compiled derivative kernels) ---------------
    def interval_block(self) -> tuple[ca.Function, np.ndarray]:
        """Interval k's rows of ``g`` as a function of its own variables, and where they lie.

        Returns ``(rows, columns)``: ``rows(y (ny,), p (np,)) -> (ni,)`` are exactly the rows
        ``k ni .. (k+1) ni - 1`` of ``g`` when ``y = w[columns[:, k]]``; ``columns`` (ny, N)
        holds the indices in ``w`` of ``[t_N, x_k, x_{k+1}, u_k, stage accelerations, end
        acceleration]`` (with soft ranges also the slacks (2,) of nodes k and k+1) for each interval k."""
        N, nx, nu, nq, st, b = self.shape.nodes, self.nx, self.nu, self.nq, self.stages, self.layout.w
        t_final, x0, x1 = ca.SX.sym("t_final"), ca.SX.sym("x0", nx), ca.SX.sym("x1", nx)
        u, acc, acc_end = ca.SX.sym("u", nu), ca.SX.sym("acc", st * nq), ca.SX.sym("acc_end", nq)
        soft = self.shape.soft_ranges
        slack = ca.SX.sym("slack", 4 if soft else 0)
        sy = self._with_variables(self._parameter_symbols(ca.SX.sym("p", self.np)), t_final=t_final, X=[x0, x1],
                                  Us=[u], acc=[[acc[j * nq: (j + 1) * nq] for j in range(st)]], acc_end=[acc_end],
                                  slack=[slack[0:2], slack[2:4]] if soft else None)
        rows = RowCollector(self.rows.interval)
        self._interval(rows.add, sy, 0)
        y = ca.vertcat(t_final, x0, x1, u, acc, acc_end, slack)
        slack_of = (lambda k: b.range_slack.indices()[2 * k: 2 * k + 4]) if soft else (lambda k: np.zeros(0, int))
        columns = np.stack([np.concatenate([b.t_final.indices(), b.states.indices(k), b.states.indices(k + 1),
                                            b.controls.indices(k), b.stage_accelerations.indices(k),
                                            b.end_accelerations.indices(k), slack_of(k)])
                            for k in range(N)], axis=1)
        return ca.Function("slung_interval", [y, sy.p], [rows.rows()]), columns

    def node_block(self) -> tuple[ca.Function, np.ndarray]:
        """Node k's rows of ``g`` (separation and clearance, k = 1..N-1) as a function of its own
        variables ``y = [q_k, multipliers of node k]`` (with moving obstacles ``[t_N, q_k,
        multipliers]``, and ``p`` extended by the node's share of t_N, :meth:`node_fractions`):
        ``(rows, columns (ny, N-1))`` as in :meth:`interval_block`; they follow the ``N ni``
        interval rows in ``g``."""
        s, nq, b = self.shape, self.nq, self.layout.w
        z_of = (lambda k: b.multipliers.indices(k - 1)) if s.collision == "dual" else (lambda k: np.zeros(0, int))
        nz = int(np.prod(b.multipliers.shape[1:], dtype=int)) if s.collision == "dual" else 0  # one node's
        q, z, t_final = ca.SX.sym("q", nq), ca.SX.sym("z", nz), ca.SX.sym("t_final")
        p = ca.SX.sym("p", self.np + (1 if s.moving else 0))
        sy = self._parameter_symbols(p[: self.np])
        w_local = ca.vertcat(ca.SX.zeros(b.multipliers.start), z)  # node 1's multipliers at their offset
        rows = RowCollector(self.rows.node)
        self._node(rows.add, sy, 1, q, w_local, t_final * p[self.np] if s.moving else None)
        y = ca.vertcat(t_final, q, z) if s.moving else ca.vertcat(q, z)
        columns = np.array([np.concatenate([b.t_final.indices() if s.moving else [],
                                            b.states.indices(k)[:nq], z_of(k)])
                            for k in range(1, s.nodes)], dtype=int).reshape(s.nodes - 1, y.numel()).T
        return ca.Function("slung_node", [y, p], [rows.rows()]), columns

    def node_fractions(self) -> np.ndarray | None:
        """With moving obstacles, each interior node's time as a share of t_N, ``k / N`` (N-1,):
        the entry :meth:`node_block`'s parameter vector carries after ``p``; else None."""
        if not self.shape.moving:
            return None
        return np.arange(1, self.shape.nodes) / self.shape.nodes

    def _interval(self, add, sy: SimpleNamespace, k: int) -> None:
        """Interval k's rows (:func:`slung.planner.layout.interval_rows`): the transcribed
        dynamics, taut cables up to its end, the ranges and separation between the nodes, and
        the thrust tilt bound."""
        s, sm = self.shape, sy.model
        X, U, theta = sy.X, sy.U, sy.theta
        x_next, residual, substeps = step_implicit(sm.implicit, X[k], U[k], theta, sy.dt, sy.acc[k],
                                                   s.integrator, s.steps)
        add("stage_residuals", residual)
        add("continuity", x_next - X[k + 1])
        # the end of the interval under the same thrust: the cable must stay taut up to the switch
        q1, qd1 = X[k + 1][: self.nq], X[k + 1][self.nq:]
        end_residual, end_tension = sm.implicit(q1, qd1, sy.acc_end[k], U[k], theta)
        add("end_residual", end_residual)
        add("end_tension", end_tension - sy.t_min)
        for j, (xs, _, tension_s) in enumerate(substeps):
            add(f"substep{j}.tension", tension_s - sy.t_min)
            if j > 0:  # between the nodes, where no variable bound applies
                self._path_point(add, f"substep{j}", sy, xs, self._slack_between(sy, k, j / s.steps))
        if s.interior_points:
            a0 = substeps[0][1]
            for j, tau in enumerate(interior_taus(s.interior_points, s.steps)):
                self._path_point(add, f"hermite{j}", sy, hermite_state(X[k], X[k + 1], a0, sy.acc_end[k], sy.dt, tau),
                                 self._slack_between(sy, k, tau))
        tilt = []
        for i in range(s.n):
            ux, uy, uz = sy.Us[k][3 * i], sy.Us[k][3 * i + 1], sy.Us[k][3 * i + 2]
            tilt.append(sy.tan2_tilt * uz * uz - ux * ux - uy * uy)  # |u_xy| <= tan(tilt) u_z (u_z >= 0 by bounds)
        add("tilt", ca.vertcat(*tilt))
        if s.soft_ranges:  # node k+1 within its ranges widened by its slacks
            end = X[k + 1][3: 3 + self.nq]  # swing angles, payload velocity
            widen = self._widening(sy.slack[k + 1], self.nq)
            add("end_range_lo", end - sy.x_lo[: self.nq] + widen)
            add("end_range_hi", sy.x_hi[: self.nq] - end + widen)

    def _widening(self, slack, bounded: int):
        """What soft ranges add to the range rows of ``x[3: 3 + bounded]``: the angle slack
        (rad) on every swing angle, the velocity slack (m/s) on the payload velocity, none on
        the angle rates."""
        angles, rest = self.nq - 3, bounded - self.nq
        return ca.vertcat(ca.repmat(slack[0], angles, 1), ca.repmat(slack[1], 3, 1), ca.SX.zeros(rest))

    def _node(self, add, sy: SimpleNamespace, k: int, q, w, t_k) -> None:
        """Interior node k's rows (:func:`slung.planner.layout.node_rows`) at configuration
        ``q``: the UAV separation, then the clearance of every obstacle in the NLP (multipliers
        read from ``w``; with moving obstacles each where it is at ``t_k`` s)."""
        add("separation", self._separation(sy.model, q, sy.theta, sy.d_u))
        self._collision(add, k, q, sy.lengths, sy.half_width, sy.end_margin, sy.obs, w, sy.d_s, t_k)

    def _objective(self, sy: SimpleNamespace):
        """t_N plus the thrust-smoothing term ``reg sum_k |u_{k+1} - u_k|^2 / N``, and with soft
        ranges :data:`RANGE_SLACK_WEIGHT` times the nodes' slacks."""
        N = self.shape.nodes
        f = sy.t_final
        if N >= 2:
            f = f + sy.regularization * sum(ca.sumsqr(sy.Us[k + 1] - sy.Us[k]) for k in range(N - 1)) / N
        if sy.slack is not None:
            f = f + RANGE_SLACK_WEIGHT * ca.sum1(ca.vertcat(*sy.slack))  # rad and m/s alike
        return f

    @staticmethod
    def _slack_between(sy: SimpleNamespace, k: int, tau: float):
        """The range slacks (2,) at the fraction ``tau`` of interval k (linear between its
        nodes'), or None without soft ranges."""
        if sy.slack is None:
            return None
        return (1.0 - tau) * sy.slack[k] + tau * sy.slack[k + 1]

    def _path_point(self, add, prefix: str, sy: SimpleNamespace, xs, slack=None) -> None:
        """Swing-angle and velocity ranges and UAV separation at a point between the nodes; with
        soft ranges the ranges widened by ``slack`` (2,: rad, m/s)."""
        bounded = self.rows.interval[f"{prefix}.range_lo"].row.size  # angles and payload velocity
        widen = 0.0 if slack is None else self._widening(slack, bounded)
        add(f"{prefix}.range_lo", xs[3: 3 + bounded] - sy.x_lo[:bounded] + widen)
        add(f"{prefix}.range_hi", sy.x_hi[:bounded] - xs[3: 3 + bounded] + widen)
        add(f"{prefix}.separation", self._separation(sy.model, xs[: self.nq], sy.theta, sy.d_u))

    def _separation(self, sm, q, theta, d_u):
        """``|xi_i - xi_j|^2 - d_u^2`` for every pair i < j of UAVs at configuration ``q``."""
        xi, n = sm.uav_pos(q, theta), self.shape.n
        rows = []
        for i in range(n):
            for j in range(i + 1, n):
                diff = xi[:, i] - xi[:, j]
                rows.append(ca.dot(diff, diff) - d_u * d_u)
        return ca.vertcat(*rows)

    def _collision(self, add, k, q, lengths, half_width, end_margin, obs, w, d_s, t_k=None) -> None:
        """Clearance rows of node k (configuration ``q``) for every obstacle in the NLP; with
        moving obstacles each is where its velocity has taken it at ``t_k`` (s)."""
        s, n, ob = self.shape, self.shape.n, self.layout.obstacle
        p = q[0:3]
        etas = [cable_directions(q[System.alpha_index(i)], q[System.beta_index(i)]) for i in range(n)]
        for o in range(s.n_obstacles):
            par = obs[o * ob.size: (o + 1) * ob.size]
            if s.collision == "distance":
                points = col.distance_body_points(p, etas, [lengths[i] for i in range(n)], s.cable_samples)
                if s.moving:
                    v = ob.velocity.view(par)
                    par = ca.vertcat(ob.x.item(par) + v[0] * t_k, ob.y.item(par) + v[1] * t_k, ob.radius.item(par))
                add("clearance.distance", ca.vertcat(*col.distance_constraints(points, par, half_width, d_s)))
                continue
            A = ca.reshape(ob.A.view(par), 3, s.rows).T
            b = ob.b.view(par)
            if s.moving:  # {y : A (y - v t) <= b}
                b = b + A @ (ob.velocity.view(par) * t_k)
            for i in range(n):
                z0 = self.triple_index(k, o, i)
                lam, mu = w[z0: z0 + s.rows], w[z0 + s.rows: z0 + self.per_triple]
                dist, eq, norm = col.obca_constraints(p, etas[i], lengths[i], half_width, end_margin,
                                                      A, b, lam, mu, d_s)
                add("clearance.distance", dist)
                add("clearance.certificate", eq)
                add("clearance.norm", norm)

    @property
    def continuity_rows(self) -> slice:
        """Rows of ``x_{k+1}`` = the step from ``x_k`` within each interval's block of ``g``
        (the declared block ``continuity``)."""
        return self.rows.interval.local("continuity")

    def triple_index(self, k: int, o: int, i: int) -> int:
        """Offset in ``w`` of the multipliers of (node k in 1..N-1, obstacle o, cuboid i)."""
        return self.layout.triple_index(k, o, i)

    def triple_rows(self, k: int, o: int, i: int) -> slice:
        """Rows of ``g`` of (node k in 1..N-1, obstacle o, cuboid i): clearance, the three
        rows of the certificate's equality and the multiplier norm (:meth:`NlpRows.triple_rows`)."""
        return self.rows.triple_rows(k, o, i)

    # ---- solvers ------------------------------------------------------------------------------
    # One free variable appearing nowhere makes IPOPT skip the unperturbed KKT factorisation
    # that fails at nearly every iteration; stripped in solve() (see docs/design-notes/free-variable.md).

    def get_solver(self, ipopt: dict[str, Any], *, cache: bool = True) -> ca.Function:
        """An IPOPT instance with these options for the padded NLP (``nw + 1`` variables, see
        above); the derivatives are built once (:meth:`derivatives`) and shared. Instances are
        kept per set of options unless ``cache`` is False. A time limit is not an option of the
        instance but a deadline kept by the iteration callback (:class:`Deadline`, set by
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
        objective = self.objective_function()
        return {"x": x, "p": p, "f": objective(x[: self.nw], p), "g": constraints(x, p)}

    def solve(self, solver: ca.Function, args: dict[str, Any], deadline: float | None = None) -> dict[str, np.ndarray]:
        """Run ``solver`` (from :meth:`get_solver`) on ``args`` in terms of ``w`` (nw,): pads
        ``x0``/``lbx``/``ubx``/``lam_x0`` with the free variable and strips it from ``x`` and
        ``lam_x``; IPOPT stops before the iteration that would end past ``deadline``
        (``limit_clock()`` s; return status ``User_Requested_Stop``), and is not started when
        it could not reach its first iteration by then (:meth:`unsolved`; :class:`Deadline`).
        Returns numpy arrays ``x`` (nw,), ``f``, ``g``, ``lam_g``, ``lam_x`` (nw,)."""
        at = math.inf if deadline is None else float(deadline)
        padded = dict(args)
        for name, value in (("x0", 0.0), ("lbx", -np.inf), ("ubx", np.inf), ("lam_x0", 0.0)):
            if name in padded:
                padded[name] = np.append(np.asarray(padded[name], float).reshape(-1), value)
        if self.deadline.predicted_start() + self.deadline.tail_s > at:
            return self.unsolved(padded)
        self.deadline.start(at)
        try:
            out = {k: np.asarray(v).reshape(-1) for k, v in solver(**padded).items()}
        finally:
            self.deadline.finish()
        out["x"], out["lam_x"] = out["x"][: self.nw], out["lam_x"][: self.nw]
        return out

    def unsolved(self, padded: dict[str, Any]) -> dict[str, np.ndarray]:
        """What :meth:`solve` returns when the deadline leaves no time to start IPOPT: the
        starting point itself, its objective and constraints, the given multipliers, and
        ``skipped`` (:data:`slung.planner.rounds.NOT_STARTED` gives its statistics)."""
        x0 = np.asarray(padded["x0"], float)
        p = np.asarray(padded.get("p", np.zeros(self.np)), float)
        g = np.asarray(self.derivatives()["g"](x0, p)).reshape(-1)
        lam_g = np.asarray(padded.get("lam_g0", np.zeros(g.size)), float).reshape(-1)
        lam_x = np.asarray(padded.get("lam_x0", np.zeros(x0.size)), float).reshape(-1)
        return {"x": x0[: self.nw], "f": np.asarray(self.objective_function()(x0[: self.nw], p)).reshape(-1),
                "g": g, "lam_g": lam_g, "lam_x": lam_x[: self.nw], "skipped": np.ones(1)}

    def objective_function(self) -> ca.Function:
        """``f(w (nw,), p (np,)) -> t_final + regularisation``: the objective, without solving."""
        if self._f_function is None:
            self._f_function = ca.Function("slung_objective", [self.nlp["x"], self.nlp["p"]], [self.nlp["f"]])
        return self._f_function
