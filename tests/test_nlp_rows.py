"""The rows of g declared once (slung.planner.layout.NlpRows): for every problem shape the
declared blocks tile g exactly (no gap, no overlap, their sizes add up to g's length), their
bounds are the built NLP's, and each block holds the rows the build wrote under its name.

Each shape is only built symbolically (no derivatives, no solver), so the whole file takes a
few seconds."""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np
import pytest

from slung.planner.layout import NlpLayout, NlpRows, RowCollector
from slung.planner.problem import Planner, ProblemShape

# n = 2, 3, 4; both collision models; static and moving obstacles; RK4 with Hermite points and
# Euler with two sub-steps and the angle-rate rows in turn; and no obstacle at all (the floor is
# a variable bound, not a row: planner/floor.py)
SHAPES = [ProblemShape(n, 2, 10, 4, collision, integrator, steps=steps, interior_points=points, angle_rate_rows=rates,
                       moving=moving)
          for n, collision, moving in itertools.product((2, 3, 4), ("dual", "distance"), (False, True))
          for integrator, steps, points, rates in [("rk4", 1, 3, False) if (n + moving) % 2 else ("euler", 2, 1, True)]]
SHAPES += [ProblemShape(3, 0, 10, 4, collision, "rk4") for collision in ("dual", "distance")]
# soft swing ranges: the node rows and the slacks between the nodes
SHAPES += [ProblemShape(2, 2, 10, 4, "dual", "rk4", moving=True, soft_ranges=True),
           ProblemShape(3, 1, 10, 4, "distance", "euler", steps=2, interior_points=1, soft_ranges=True)]


def shape_id(s: ProblemShape) -> str:
    return (f"n{s.n}-K{s.n_obstacles}-{s.collision}-{'moving' if s.moving else 'static'}-{s.integrator}"
            f"{s.steps}-h{s.interior_points}{'-rates' if s.angle_rate_rows else ''}{'-soft' if s.soft_ranges else ''}")


class _Symbolic(Planner):
    """The planner's symbolic build (g, its bounds) without the derivatives and the solver."""

    def __init__(self, shape: ProblemShape) -> None:
        self.shape = shape
        self._layout()
        self._build()


def _spans(rows: NlpRows) -> list[tuple[str, int, int]]:
    """Every declared block of every instance as (name, first row, stop) in g, in order."""
    out = []
    for section in rows.sections():
        for instance in range(section.count):
            for name in section.names():
                span = section.rows(name, instance)
                out.append((f"{section.name}{instance}.{name}", span.start, span.stop))
    return out


@pytest.mark.parametrize("shape", SHAPES, ids=shape_id)
def test_declared_rows_tile_g_exactly(shape):
    planner = _Symbolic(shape)
    rows = planner.rows
    spans = _spans(rows)
    assert spans[0][1] == 0
    assert all(a[2] == b[1] for a, b in zip(spans, spans[1:])), "a gap or an overlap between declared blocks"
    assert spans[-1][2] == rows.size == planner.g.numel()
    assert sum(stop - start for _, start, stop in spans) == planner.g.numel()
    # the bounds are the declaration's and the NLP's
    np.testing.assert_array_equal(planner.lbg, rows.lbg)
    np.testing.assert_array_equal(planner.ubg, rows.ubg)
    assert rows.lbg.size == rows.ubg.size == planner.g.numel()
    for section in rows.sections():
        lower, upper = section.bounds()
        for name, size, (lo, hi) in section.pieces():
            assert size >= 0 and lo <= hi, name
        assert lower.size == upper.size == section.size
    # equalities are exactly the dynamics and the certificates
    equal = {name for section in rows.sections() for name, _, (lo, hi) in section.pieces() if lo == hi}
    assert equal <= {"stage_residuals", "continuity", "end_residual", "clearance.certificate"}


@pytest.mark.parametrize("shape", [s for s in SHAPES if s.collision == "dual" and s.n_obstacles and s.n == 3],
                         ids=shape_id)
def test_triple_rows_are_the_clearance_block_of_their_node(shape):
    rows = NlpLayout.for_shape(shape).g
    tri = rows.triples()
    assert tri.shape == (shape.nodes - 1, shape.n_obstacles, shape.n, 5)
    assert np.unique(tri).size == tri.size
    for k in range(1, shape.nodes):
        block = rows.node.rows("clearance", k - 1)
        assert tri[k - 1].min() == block.start and tri[k - 1].max() == block.stop - 1
        assert list(range(*rows.triple_rows(k, 1, 2).indices(rows.size))) == tri[k - 1, 1, 2].tolist()


def test_each_block_holds_what_the_build_wrote_under_its_name():
    """g evaluated block by block: the continuity block of each interval is x_{k+1} minus the
    step, so with every variable zero but x_{k+1} it reads -x_{k+1}."""
    shape = ProblemShape(3, 1, 10, 3, "dual", "rk4")
    planner = _Symbolic(shape)
    g = ca.Function("g", [planner.nlp["x"], planner.nlp["p"]], [planner.g])
    w = np.zeros(planner.nw)
    states = planner.layout.w.states.view(w)
    states[2] = np.arange(1.0, planner.nx + 1)
    values = np.asarray(g(w, np.ones(planner.np))).ravel()
    np.testing.assert_array_equal(values[planner.rows.interval.rows("continuity", 1)], -states[2])


def test_the_build_is_checked_against_the_declaration():
    section = NlpRows(ProblemShape(2, 0, 10, 3, "dual", "euler", interior_points=0), 1).interval
    collector = RowCollector(section)
    collector.add("stage_residuals", ca.SX.zeros(section["stage_residuals"].row.size))
    with pytest.raises(ValueError, match="declares 'continuity'"):
        collector.add("tilt", ca.SX.zeros(2))
    with pytest.raises(ValueError, match="continuity"):
        collector.add("continuity", ca.SX.zeros(3))  # the wrong size
    with pytest.raises(ValueError, match="stopped before 'continuity'"):
        collector.rows()
