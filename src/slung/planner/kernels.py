"""The planner NLP's derivatives assembled from compiled per-interval and per-node kernels.

CasADi evaluates SX derivatives on its virtual machine (a large share of IPOPT's time here), and
the whole NLP written as C is too large to compile (docs/design-notes/compiled-kernels.md). But
every interval's rows of ``g`` are one function of that interval's own variables, and every
node's rows another (:meth:`Planner.interval_block`, :meth:`Planner.node_block`): so the Jacobian and Lagrangian Hessian of *one* interval and *one*
node are generated as C (~1 MB), compiled once per problem shape and machine (cached on disk),
and the NLP's derivatives are assembled from N and N-1 calls of them (``Function.map``) plus a
constant scatter matrix. The values are those of CasADi's own derivatives to rounding (tested).

``SLUNG_COMPILE`` chooses whether they are compiled (:mod:`slung.model.compiled`: compiled and
cached on disk, or evaluated on CasADi's virtual machine); either way the values are the same,
so a plan does not depend on whether a compiler is installed.
"""

from __future__ import annotations

from typing import Any, Protocol

import casadi as ca
import numpy as np

from slung.model.compiled import compiled_or_vm


# ---- the kernels ------------------------------------------------------------------------------
def derivative_kernels(name: str, rows: ca.Function) -> list[ca.Function]:
    """``[jac (y, p) -> d rows / dy, hess (y, p, lam) -> triu d^2 (lam . rows) / dy^2]``."""
    y, p = ca.SX.sym("y", rows.size1_in(0)), ca.SX.sym("p", rows.size1_in(1))
    lam = ca.SX.sym("lam", rows.size1_out(0))
    g = rows(y, p)
    hess = ca.triu(ca.hessian(ca.dot(lam, g), y)[0])
    return [ca.Function(f"{name}_jac", [y, p], [ca.jacobian(g, y)]),
            ca.Function(f"{name}_hess", [y, p, lam], [hess])]


def kernel_functions(interval_rows: ca.Function, node_rows: ca.Function) -> list[ca.Function]:
    """What is compiled for one NLP: the interval's and the node's rows, each followed by its
    two :func:`derivative_kernels`."""
    return ([interval_rows, *derivative_kernels("slung_interval", interval_rows)]
            + [node_rows, *derivative_kernels("slung_node", node_rows)])


# ---- assembly ---------------------------------------------------------------------------------
class _Block:
    """One kernel applied to many instances: where its inputs and outputs lie in the NLP."""

    def __init__(self, rows: ca.Function, columns: np.ndarray, row0: int, jac: ca.Function, hess: ca.Function,
                 extra: np.ndarray | None = None):
        self.rows, self.columns, self.count = rows, columns, columns.shape[1]
        self.extra = extra  # (count,): one number per instance appended to p (the node's share of t_N)
        self.ni, self.row0 = rows.size1_out(0), row0
        self.jac, self.hess = jac, hess
        if np.any(np.diff(columns, axis=0) <= 0):
            raise ValueError("kernel columns must increase (the local upper triangle is the global one)")

    def inputs(self, w: ca.MX) -> ca.MX:
        return ca.reshape(w[self.columns.reshape(-1, order="F").tolist()], self.columns.shape[0], self.count)

    def parameters(self, p: ca.MX) -> ca.MX:
        """``p`` for every instance: shared, or one column each with the instance's extra entry."""
        if self.extra is None:
            return p
        return ca.vertcat(ca.repmat(p, 1, self.count), ca.DM(np.asarray(self.extra, float)).T)

    def jac_entries(self) -> tuple[np.ndarray, np.ndarray]:
        """Global (row, column) of each nonzero of the mapped Jacobian, in its storage order."""
        r, c, k = self._tiled(self.jac.sparsity_out(0))
        return self.row0 + r + k * self.ni, self.columns[c, k]

    def hess_entries(self) -> tuple[np.ndarray, np.ndarray]:
        """Global (row, column) of each nonzero of the mapped Hessian, in its storage order."""
        r, c, k = self._tiled(self.hess.sparsity_out(0))
        return self.columns[r, k], self.columns[c, k]

    def _tiled(self, sparsity: ca.Sparsity) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Local (row, column) of every instance's nonzeros one instance after another (how
        ``Function.map`` stores them) and the instance each belongs to."""
        r, c = (np.asarray(v, dtype=int) for v in sparsity.get_triplet())
        return np.tile(r, self.count), np.tile(c, self.count), np.repeat(np.arange(self.count), r.size)


def _gather(shape: tuple[int, int], rows: np.ndarray, cols: np.ndarray) -> tuple[ca.Sparsity, ca.DM]:
    """The sparsity of the entries (rows, cols) (duplicates summed) and the constant 0/1 matrix
    that maps the entries' values, in the given order, to its nonzeros."""
    linear = cols.astype(np.int64) * shape[0] + rows.astype(np.int64)
    unique, where = np.unique(linear, return_inverse=True)
    sparsity = ca.Sparsity.triplet(shape[0], shape[1], (unique % shape[0]).tolist(), (unique // shape[0]).tolist())
    scatter = ca.DM(ca.Sparsity(unique.size, linear.size, list(range(linear.size + 1)), where.tolist()),
                    np.ones(linear.size))
    return sparsity, scatter


def _nonzeros(m: ca.MX) -> ca.MX:
    """The structural nonzeros of ``m`` as a column, in storage (column-major) order."""
    return ca.vec(m.nz[:])


def _assemble(shape: tuple[int, int], parts: list[tuple[np.ndarray, np.ndarray, ca.MX]]) -> ca.MX:
    """The sparse matrix whose entry (r, c) sums every part's values placed at (r, c)."""
    rows, cols = (np.concatenate([part[j] for part in parts]) for j in (0, 1))
    sparsity, scatter = _gather(shape, rows, cols)
    return ca.MX(sparsity, ca.mtimes(scatter, ca.vertcat(*[part[2] for part in parts])))


_Array = np.ndarray  # the protocol's attribute ``np`` hides numpy inside its body


class BlockedNLP(Protocol):
    """What the kernels read of an NLP built in interval and node blocks
    (:class:`slung.planner.problem.Planner`): typed here so that this module needs no import of
    the problem that imports it."""

    nw: int  # decision variables
    np: int  # parameters
    g: Any  # constraint expression (CasADi SX)
    nlp: dict[str, Any]  # {"x", "p", "f", "g"}

    def interval_block(self) -> tuple[ca.Function, _Array]: ...

    def node_block(self) -> tuple[ca.Function, _Array]: ...

    def node_fractions(self) -> _Array | None: ...

    def constraint_function(self) -> ca.Function: ...


def assembled_derivatives(planner: BlockedNLP, compile_kernels: bool = True,
                          stacklevel: int = 2) -> tuple[dict[str, ca.Function], bool]:
    """``grad_f``, ``jac_g`` and ``hess_lag`` of ``planner``'s padded NLP (``nw + 1`` variables,
    see :meth:`Planner.get_solver`) for ``nlpsol``, and ``g`` itself, from the interval and
    node kernels (the rows, their Jacobians and Hessians, compiled together when
    ``compile_kernels``), and whether they were compiled (a failed compile under
    ``SLUNG_COMPILE=auto`` is a warning, :func:`slung.model.compiled.compiled_or_vm`, at
    ``stacklevel`` from the caller)."""
    nw, ng = planner.nw, int(planner.g.numel())
    interval_rows, interval_cols = planner.interval_block()
    node_rows, node_cols = planner.node_block()
    kernels = kernel_functions(interval_rows, node_rows)
    if compile_kernels:
        # finite differences only so that CasADi can set up derivatives of g it never evaluates
        kernels, compile_kernels = compiled_or_vm(kernels, "planner kernels", {"enable_fd": True},
                                                  stacklevel=stacklevel + 1)
    n_intervals = interval_cols.shape[1]
    blocks = [_Block(kernels[0], interval_cols, 0, kernels[1], kernels[2]),
              _Block(kernels[3], node_cols, n_intervals * interval_rows.size1_out(0), kernels[4], kernels[5],
                     extra=planner.node_fractions())]
    if blocks[1].row0 + blocks[1].count * blocks[1].ni != ng:
        raise ValueError("the interval and node kernels do not cover g")
    blocks = [b for b in blocks if b.count]  # N = 1 has no interior node

    x, p = ca.MX.sym("x", nw + 1), ca.MX.sym("p", planner.np)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    w = x[:nw]
    # each instance's rows one after another: the order of g (interval k's rows at row0 + k ni)
    g = ca.vertcat(*[ca.vec(b.rows.map(b.count)(b.inputs(w), b.parameters(p))) for b in blocks])
    f_sx = ca.Function("slung_f", [planner.nlp["x"], planner.nlp["p"]],
                       [planner.nlp["f"], ca.gradient(planner.nlp["f"], planner.nlp["x"]),
                        ca.triu(ca.hessian(planner.nlp["f"], planner.nlp["x"])[0])])
    f, grad, hess_f = f_sx(w, p)

    jac_parts, hess_parts = [], []  # (global rows, global columns, values in the same order)
    for b in blocks:
        y, pb = b.inputs(w), b.parameters(p)
        lam = ca.reshape(lam_g[b.row0: b.row0 + b.count * b.ni], b.ni, b.count)
        jac_parts.append((*b.jac_entries(), _nonzeros(b.jac.map(b.count)(y, pb))))
        hess_parts.append((*b.hess_entries(), _nonzeros(b.hess.map(b.count)(y, pb, lam))))
    fr, fc = (np.asarray(v) for v in f_sx.sparsity_out(2).get_triplet())
    hess_parts.append((fr, fc, lam_f * _nonzeros(hess_f)))
    jac = _assemble((ng, nw + 1), jac_parts)
    hess = _assemble((nw + 1, nw + 1), hess_parts)
    functions = {"grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.vertcat(grad, 0)], ["x", "p"], ["f", "grad_f_x"]),
                 "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
                 "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess],
                                         ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
                 "g": ca.Function("nlp_g", [x, p], [g], ["x", "p"], ["g"])}
    return functions, compile_kernels
