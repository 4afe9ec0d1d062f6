"""The NLP's layout, declared once: named blocks of the decision vector ``w``, of the parameter
vector ``p`` and of the constraint vector ``g`` (with the bounds of each row), used by the
symbolic build (:mod:`slung.planner.problem`), the numeric packing (:mod:`slung.planner.inputs`),
pair switching (:mod:`slung.planner.pairs`), the shifted warm start (:mod:`slung.planner.shift`)
and the warm-start layout (:mod:`slung.learn.warmstart.layout`).

Decision vector, in order (N intervals, nq = 3 + 2n, nx = 2 nq, nu = 3n, :mod:`slung.model.system`)::

    t_final (1) | states (N+1, nx) | controls (N, nu), in units of each UAV's weight m_i g |
    stage_accelerations (N, stages, nq) | end_accelerations (N, nq) |
    multipliers (N-1, K, n, rows + 6): the dual model's [lambda, mu] per (node, obstacle, cuboid) |
    range_slack (N+1, 2): with soft ranges, how far each node's swing angles (rad, column 0) and
        payload velocity (m/s, column 1) may lie past their ranges, at a cost in the objective
        (an exact penalty; empty otherwise)

Parameter vector, in order::

    theta (2n + 2): the system (slung.model.system.parameter_blocks) | scalars (SCALARS) |
    obstacles (K, 4 rows) dual: [A row-major, b] / (K, 3) distance: [x, y, radius], each followed
        by its velocity (dual: vx, vy, vz; distance: vx, vy; m/s) in a shape with moving obstacles |
    x_lo (nx - 3), x_hi (nx - 3): bounds of x[3:] at the points between the nodes

Constraint vector (:class:`NlpRows`, declared by :func:`interval_rows` and :func:`node_rows`):
the N intervals' rows, one interval after another, then the N-1 interior nodes' rows::

    interval k: stage_residuals (stages nq, = 0) | continuity (nx, = 0) | end_residual (nq, = 0) |
        end_tension (n) | per sub-step j: substep<j>.tension (n), and for j > 0 the path point
        substep<j>.{range_lo, range_hi, separation} | per Hermite point j:
        hermite<j>.{range_lo, range_hi, separation} | tilt (n) | with soft ranges:
        end_range_lo, end_range_hi (nq)
    node k:     separation (n(n-1)/2) | clearance: dual (K, n) x [distance, certificate (3, = 0),
        norm]; distance (K,) x [distance (1 + n (cable_samples + 1))]

With soft ranges (``ProblemShape.soft_ranges``) each interval also has ``end_range_lo`` and
``end_range_hi`` (nq - 3 + 3): node k+1's swing angles and payload velocity within their ranges
widened by that node's slacks (they hold the nodes in place of variable bounds), and the rows
between the nodes are widened by the slacks interpolated between the interval's two nodes.

Rows are ``>= 0`` unless declared otherwise. The build supplies each block's expression by name
(:meth:`RowCollector.add`) and is checked against this declaration, so adding a parameter, a
variable block or a constraint means declaring it here, once (docs/design-notes/nlp-rows.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from slung.model.blocks import Block, Blocks
from slung.model.system import control_size, coordinate_size, parameter_blocks, state_size

__all__ = ["SCALARS", "SCALAR_VALUES", "NLP_OPTIONS", "Block", "Blocks", "Row", "RowBlock", "Section", "NlpRows",
           "NlpLayout", "interval_rows", "node_rows", "interior_taus", "velocity_size"]


# ---- the scalar parameters of p -----------------------------------------------------------------
@dataclass(frozen=True)
class Scalar:
    """One scalar of ``p``: its name (the build reads it as ``sy.<name>``), how its value is read
    off the scenario and the checked planner options, and the planner option it adds, if any:
    ``(name, default, (integer?, smallest allowed, whether the smallest is allowed))``."""

    name: str
    value: Callable[[Any, Mapping[str, Any]], float]
    option: tuple[str, Any, tuple[bool, float, bool]] | None = None


#: the scalar parameters, in order: clearance d_s (m, with the margin), UAV separation d_u (m),
#: tension T_min (N), tan^2 of the tilt limit, the cable cuboid's half width and end margin (m),
#: the thrust-smoothing weight
SCALAR_VALUES: tuple[Scalar, ...] = (
    Scalar("d_s", lambda sc, o: sc.limits.obstacle_clearance_min + o["clearance_margin"]),
    Scalar("d_u", lambda sc, o: sc.limits.uav_separation_min + o["separation_margin"]),
    Scalar("t_min", lambda sc, o: sc.limits.tension_min + o["tension_margin"]),
    Scalar("tan2_tilt", lambda sc, o: math.tan(sc.limits.tilt_max) ** 2),
    Scalar("half_width", lambda sc, o: sc.body.half_width),
    Scalar("end_margin", lambda sc, o: sc.body.end_margin),
    Scalar("regularization", lambda sc, o: o["regularization"]),
)
SCALARS = tuple(s.name for s in SCALAR_VALUES)
#: planner options that the scalars add (:mod:`slung.planner.options` takes them in):
#: name -> (default, range as in ``_OPTION_RANGES``)
NLP_OPTIONS: dict[str, tuple[Any, tuple[bool, float, bool]]] = {
    s.option[0]: (s.option[1], s.option[2]) for s in SCALAR_VALUES if s.option is not None}


def scalar_values(scenario, opts: Mapping[str, Any]) -> list[float]:
    """The scalars of ``p`` (in :data:`SCALARS` order) for ``scenario`` under the options ``opts``."""
    return [s.value(scenario, opts) for s in SCALAR_VALUES]


# ---- the rows of g ----------------------------------------------------------------------------
AT_LEAST_ZERO = (0.0, math.inf)
EQUAL_ZERO = (0.0, 0.0)


@dataclass(frozen=True)
class Row:
    """A declared block of rows of one instance (an interval, a node): ``size`` rows with the
    bounds ``lower <= g <= upper``; repeated over ``outer`` (e.g. (K, n) obstacle-cuboid pairs)
    with its ``parts`` (sub-blocks of one repetition, ``(name, size, (lower, upper))``) in turn."""

    name: str
    size: int = 0
    bounds: tuple[float, float] = AT_LEAST_ZERO
    outer: tuple[int, ...] = ()
    parts: tuple[tuple[str, int, tuple[float, float]], ...] = ()

    def pieces(self) -> list[tuple[str, int, tuple[float, float]]]:
        """One repetition's ``(qualified name, size, bounds)``, in order."""
        if not self.parts:
            return [(self.name, int(self.size), self.bounds)]
        return [(f"{self.name}.{part}", int(size), b) for part, size, b in self.parts]

    @property
    def width(self) -> int:
        return sum(size for _, size, _ in self.pieces())

    @property
    def total(self) -> int:
        return int(np.prod(self.outer, dtype=int)) * self.width


@dataclass(frozen=True)
class RowBlock:
    """A declared block placed in its instance: rows ``start .. start + total`` of one instance,
    read as (``outer``, ``width``)."""

    row: Row
    start: int

    @property
    def name(self) -> str:
        return self.row.name

    @property
    def stop(self) -> int:
        return self.start + self.row.total

    def part(self, name: str) -> slice:
        """Rows of part ``name`` within one repetition (0 .. width)."""
        at = 0
        for qualified, size, _ in self.row.pieces():
            if qualified.rsplit(".", 1)[-1] == name or qualified == name:
                return slice(at, at + size)
            at += size
        raise KeyError(f"row block {self.name!r} has no part {name!r}")


class Section:
    """The rows one instance adds (an interval, an interior node), repeated ``count`` times from
    row ``start`` of g."""

    def __init__(self, name: str, count: int, start: int, rows: Sequence[Row]) -> None:
        self.name, self.count, self.start = name, int(count), int(start)
        self.blocks: dict[str, RowBlock] = {}
        at = 0
        for row in rows:
            if row.name in self.blocks:
                raise ValueError(f"row block {row.name!r} declared twice in the {name} rows")
            self.blocks[row.name] = RowBlock(row, at)
            at += row.total
        self.size = at  # rows per instance
        self.stop = self.start + self.count * self.size

    def __getitem__(self, name: str) -> RowBlock:
        return self.blocks[name]

    def names(self) -> list[str]:
        return list(self.blocks)

    def pieces(self) -> list[tuple[str, int, tuple[float, float]]]:
        """Every ``(qualified name, size, bounds)`` of one instance, in the order of g (what the
        build must add, :class:`RowCollector`)."""
        out = []
        for block in self.blocks.values():
            out += block.row.pieces() * int(np.prod(block.row.outer, dtype=int))
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` (size,) of one instance's rows."""
        pieces = self.pieces()
        lower = np.concatenate([np.full(size, b[0]) for _, size, b in pieces]) if pieces else np.zeros(0)
        upper = np.concatenate([np.full(size, b[1]) for _, size, b in pieces]) if pieces else np.zeros(0)
        return lower, upper

    def rows(self, name: str, instance: int) -> slice:
        """Rows of g of block ``name`` in instance ``instance`` (0-based)."""
        block = self.blocks[name]
        r0 = self.start + instance * self.size
        return slice(r0 + block.start, r0 + block.stop)

    def local(self, name: str) -> slice:
        """Rows of block ``name`` within one instance."""
        block = self.blocks[name]
        return slice(block.start, block.stop)


def interior_taus(points: int, steps: int) -> list[float]:
    """Fractions of an interval (0, 1) where the Hermite interior points lie, avoiding the
    sub-step boundaries (which are constrained exactly)."""
    grid = [(j + 1) / (points + 1) for j in range(points)]
    return [t for t in grid if abs(t * steps - round(t * steps)) > 1e-9]


def _path_point(prefix: str, bounded: int, pairs: int) -> list[Row]:
    """The rows of one point between the nodes: ranges of x[3:3+bounded] from below and above
    (against the parameters x_lo, x_hi) and the UAV separations."""
    return [Row(f"{prefix}.range_lo", bounded), Row(f"{prefix}.range_hi", bounded), Row(f"{prefix}.separation", pairs)]


def interval_rows(shape, stages: int) -> list[Row]:
    """The rows of one interval (:meth:`slung.planner.problem.Planner._interval` builds them)."""
    n, nq, nx = shape.n, coordinate_size(shape.n), state_size(shape.n)
    pairs = n * (n - 1) // 2
    bounded = nx - 3 if shape.angle_rate_rows else nq  # angles and payload velocity (and angle rates)
    rows = [Row("stage_residuals", stages * nq, EQUAL_ZERO),  # M(q_s) a_s = h(q_s, qd_s, u) per stage
            Row("continuity", nx, EQUAL_ZERO),  # x_{k+1} = the step from x_k
            Row("end_residual", nq, EQUAL_ZERO),  # the acceleration at (x_{k+1}, u_k)
            Row("end_tension", n)]  # T - T_min >= 0 at the interval's end under u_k
    for j in range(shape.steps):
        rows.append(Row(f"substep{j}.tension", n))  # T - T_min at each sub-step's start
        if j:
            rows += _path_point(f"substep{j}", bounded, pairs)
    for j, _ in enumerate(interior_taus(shape.interior_points, shape.steps) if shape.interior_points else []):
        rows += _path_point(f"hermite{j}", bounded, pairs)
    rows.append(Row("tilt", n))  # tan^2(tilt) u_z^2 - |u_xy|^2 >= 0
    if shape.soft_ranges:  # node k+1: x - (lo - slack) >= 0, (hi + slack) - x >= 0
        rows += [Row("end_range_lo", nq), Row("end_range_hi", nq)]
    return rows


#: rows of g per (node, obstacle, cuboid) of the dual model: clearance, the certificate's equality, norm
OBCA_PARTS = (("distance", 1, AT_LEAST_ZERO), ("certificate", 3, EQUAL_ZERO), ("norm", 1, AT_LEAST_ZERO))


def node_rows(shape) -> list[Row]:
    """The rows of one interior node (:meth:`slung.planner.problem.Planner._node` builds them)."""
    n, K = shape.n, shape.n_obstacles
    rows = [Row("separation", n * (n - 1) // 2)]  # |xi_i - xi_j|^2 - d_u^2 >= 0 for i < j
    if shape.collision == "dual":
        rows.append(Row("clearance", outer=(K, n), parts=OBCA_PARTS))
    else:  # every body point against every obstacle
        rows.append(Row("clearance", outer=(K,), parts=(("distance", 1 + n * (shape.cable_samples + 1),
                                                         AT_LEAST_ZERO),)))
    return rows


class NlpRows:
    """The rows of g of one problem shape: :attr:`interval` (N instances) then :attr:`node`
    (N-1 instances), with their bounds (:attr:`lbg`, :attr:`ubg`)."""

    def __init__(self, shape, stages: int) -> None:
        N = shape.nodes
        self.shape = shape
        self.interval = Section("interval", N, 0, interval_rows(shape, stages))
        self.node = Section("node", max(N - 1, 0), self.interval.stop, node_rows(shape))
        self.size = self.node.stop
        lo_i, hi_i = self.interval.bounds()
        lo_n, hi_n = self.node.bounds()
        self.lbg = np.concatenate([np.tile(lo_i, N), np.tile(lo_n, self.node.count)])
        self.ubg = np.concatenate([np.tile(hi_i, N), np.tile(hi_n, self.node.count)])

    def sections(self) -> list[Section]:
        return [self.interval, self.node]

    def triple_rows(self, k: int, o: int, i: int) -> slice:
        """Rows of g of (node k in 1..N-1, obstacle o, cuboid i) of the dual model: clearance,
        the certificate's equality (3) and the multiplier norm."""
        clearance = self.node["clearance"]
        width = clearance.row.width
        r0 = self.node.rows("clearance", k - 1).start + (o * self.shape.n + i) * width
        return slice(r0, r0 + width)

    def triples(self) -> np.ndarray:
        """Rows of g of every triple (N-1, K, n, width) of the dual model (node-major)."""
        clearance = self.node["clearance"]
        width = clearance.row.width
        starts = self.node.start + np.arange(self.node.count)[:, None] * self.node.size + clearance.start
        local = np.arange(clearance.row.total).reshape(*clearance.row.outer, width)
        return starts.reshape(-1, *([1] * local.ndim)) + local[None]


class RowCollector:
    """What the build adds, block by block by declared name, checked against the declaration
    of one instance (:class:`Section`): ``add(name, expr)`` appends; :meth:`rows` is the
    instance's rows as one column, once every declared block has been added in order."""

    def __init__(self, section: Section) -> None:
        self.section = section
        self._expected = section.pieces()
        self.groups: list[Any] = []

    def add(self, name: str, expr: Any) -> None:
        import casadi as ca

        at = len(self.groups)
        if at >= len(self._expected):
            raise ValueError(f"the {self.section.name} build adds {name!r} past its declared rows")
        expected, size, _ = self._expected[at]
        expr = ca.vertcat(expr) if not isinstance(expr, ca.SX) else expr
        if name != expected or expr.numel() != size:
            raise ValueError(f"the {self.section.name} build adds {name!r} ({expr.numel()} rows) where "
                             f"slung.planner.layout declares {expected!r} ({size} rows)")
        self.groups.append(expr)

    def rows(self) -> Any:
        import casadi as ca

        if len(self.groups) != len(self._expected):
            missing = self._expected[len(self.groups)][0]
            raise ValueError(f"the {self.section.name} build stopped before {missing!r}")
        return ca.vertcat(*self.groups)


def velocity_size(collision: str) -> int:
    """Entries of an obstacle's velocity in ``p``: 3 (dual model), 2 (the distance model's
    cylinders move horizontally; their vertical extent is not in the NLP)."""
    return 3 if collision == "dual" else 2


def obstacle_blocks(collision: str, rows: int, moving: bool) -> Blocks:
    """One obstacle's entries in ``p``: dual model ``A`` (rows, 3) and ``b`` (rows,) of its
    polytope ``{y : A y <= b}``; distance model its cylinder's centre ``x``, ``y`` and ``radius``
    (m); each followed by its ``velocity`` (m/s, :func:`velocity_size`) when obstacles move."""
    entries: list[tuple[str, tuple[int, ...]]]
    if collision == "dual":
        entries = [("A", (rows, 3)), ("b", (rows,))]
    else:
        entries = [("x", (1,)), ("y", (1,)), ("radius", (1,))]
    if moving:
        entries.append(("velocity", (velocity_size(collision),)))
    return Blocks(*entries)


@dataclass(frozen=True)
class NlpLayout:
    """The blocks of ``w`` (:attr:`w`) and ``p`` (:attr:`p`) of one problem shape."""

    n: int
    nodes: int
    n_obstacles: int
    stages: int
    per_triple: int
    per_obstacle: int
    w: Blocks
    p: Blocks
    obstacle: Blocks  # one obstacle's entries in p (a row of the ``obstacles`` block)
    g: NlpRows | None = None  # the rows of g (NlpLayout.for_shape)

    @classmethod
    def for_shape(cls, shape) -> NlpLayout:
        """The layout of ``w``, ``p`` and ``g`` of one :class:`~slung.planner.problem.ProblemShape`."""
        from slung.planner.transcription import stages_per_interval

        stages = stages_per_interval(shape.integrator, shape.steps)
        layout = cls.of(shape.n, shape.nodes, shape.n_obstacles, shape.rows, shape.collision, stages, shape.moving,
                        shape.soft_ranges)
        return dataclasses.replace(layout, g=NlpRows(shape, stages))

    @property
    def nq(self) -> int:
        return coordinate_size(self.n)

    @property
    def nx(self) -> int:
        return state_size(self.n)

    @property
    def nu(self) -> int:
        return control_size(self.n)

    @classmethod
    def of(cls, n: int, nodes: int, n_obstacles: int, rows: int, collision: str, stages: int,
           moving: bool = False, soft_ranges: bool = False) -> NlpLayout:
        """The layout for ``n`` UAVs, ``nodes`` intervals, ``n_obstacles`` obstacles in the NLP
        (``rows`` half-spaces each, dual model; with their velocities when ``moving``),
        ``stages`` acceleration sets per interval (with the nodes' range slacks when
        ``soft_ranges``)."""
        nq, nx, nu, N = coordinate_size(n), state_size(n), control_size(n), nodes
        per_triple = rows + 6
        triples = (N - 1, n_obstacles, n, per_triple) if collision == "dual" else (0,)
        obstacle = obstacle_blocks(collision, rows, moving)
        per_obstacle = obstacle.size
        w = Blocks(("t_final", (1,)), ("states", (N + 1, nx)), ("controls", (N, nu)),
                   ("stage_accelerations", (N, stages, nq)), ("end_accelerations", (N, nq)),
                   ("multipliers", triples), ("range_slack", (N + 1 if soft_ranges else 0, 2)))
        p = Blocks(("theta", (parameter_blocks(n).size,)), ("scalars", (len(SCALARS),)),
                   ("obstacles", (n_obstacles, per_obstacle)), ("x_lo", (nx - 3,)), ("x_hi", (nx - 3,)))
        return cls(n, nodes, n_obstacles, stages, per_triple, per_obstacle, w, p, obstacle)

    def triple_index(self, k: int, o: int, i: int) -> int:
        """Offset in ``w`` of the multipliers of (node k in 1..N-1, obstacle o, cuboid i)."""
        return self.w.multipliers.start + (((k - 1) * self.n_obstacles + o) * self.n + i) * self.per_triple
