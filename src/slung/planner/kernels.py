"""The planner NLP's derivatives assembled from compiled per-interval and per-node kernels.

CasADi evaluates SX derivatives on its virtual machine (a large share of IPOPT's time here), and
the whole NLP written as C is too large to compile (docs/design-notes/compiled-kernels.md). But
every interval's rows of ``g`` are one function of that interval's own variables, and every
node's rows another (:meth:`Planner.interval_block`, :meth:`Planner.node_block`): so the Jacobian and Lagrangian Hessian of *one* interval and *one*
node are generated as C (~1 MB), compiled once per problem shape and machine (cached on disk),
and the NLP's derivatives are assembled from N and N-1 calls of them (``Function.map``) plus a
constant scatter matrix. The values are those of CasADi's own derivatives to rounding (tested).

``SLUNG_COMPILE`` chooses: ``auto`` (default: compile when a C compiler is found, else evaluate
the same kernels on CasADi's virtual machine), ``0`` (never), ``1`` (always; an error when it
cannot). Either way the values are the same, so a plan does not depend on whether a compiler
is installed. The libraries are kept in :func:`cache_dir` (``$SLUNG_CACHE_DIR/kernels``, by
default ``~/.cache/slung/kernels``).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any, Protocol

import casadi as ca
import numpy as np

from slung.atomic import atomic_write

COMPILE_ENV = "SLUNG_COMPILE"
# -O1: the kernels are long straight-line code; -O2 took twice as long to compile and ran no faster
# (paper-sim2's interval Hessian: 33 us per evaluation at -O1, 43 us at -O2, 165 us on the VM).
CFLAGS = ("-O1", "-shared", "-fPIC")
COMPILE_TIMEOUT_S = 600


def compile_mode() -> str:
    """``"auto"``, ``"0"`` or ``"1"`` from ``SLUNG_COMPILE`` (a ValueError naming it otherwise)."""
    mode = os.environ.get(COMPILE_ENV, "auto").strip().lower() or "auto"
    if mode not in ("auto", "0", "1"):
        raise ValueError(f"{COMPILE_ENV} must be auto, 0 or 1, got {mode!r}")
    return mode


def c_compiler() -> list[str] | None:
    """The C compiler command (``$CC``, which may carry arguments such as ``ccache gcc``; else
    gcc, cc, clang), or None when none is found."""
    candidates = [shlex.split(os.environ["CC"])] if os.environ.get("CC", "").strip() else []
    candidates += [["gcc"], ["cc"], ["clang"]]
    for command in candidates:
        found = shutil.which(command[0])
        if found:
            return [found, *command[1:]]
    return None


def cache_dir() -> Path:
    """Where compiled kernel libraries are kept: ``$SLUNG_CACHE_DIR/kernels``, else
    ``$XDG_CACHE_HOME/slung/kernels`` or ``~/.cache/slung/kernels``."""
    base = os.environ.get("SLUNG_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "slung"
    return Path(base) / "kernels"


def wanted() -> bool:
    """Whether the next :class:`Planner` should compile its kernels."""
    mode, found = compile_mode(), c_compiler() is not None
    if mode == "1" and not found:
        raise RuntimeError(f"{COMPILE_ENV}=1 but no C compiler was found (set CC)")
    return mode == "1" or (mode == "auto" and found)


# ---- the kernels ------------------------------------------------------------------------------
def derivative_kernels(name: str, rows: ca.Function) -> list[ca.Function]:
    """``[jac (y, p) -> d rows / dy, hess (y, p, lam) -> triu d^2 (lam . rows) / dy^2]``."""
    y, p = ca.SX.sym("y", rows.size1_in(0)), ca.SX.sym("p", rows.size1_in(1))
    lam = ca.SX.sym("lam", rows.size1_out(0))
    g = rows(y, p)
    hess = ca.triu(ca.hessian(ca.dot(lam, g), y)[0])
    return [ca.Function(f"{name}_jac", [y, p], [ca.jacobian(g, y)]),
            ca.Function(f"{name}_hess", [y, p, lam], [hess])]


def kernel_source(functions: list[ca.Function]) -> str:
    """The C of ``functions`` (CasADi's code generator, deterministic for the same expressions)."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator("slung_kernels.c", {"with_header": False})
        for f in functions:
            gen.add(f)
        return Path(gen.generate(tmp + os.sep)).read_text()


def library_path(source: str, compiler: list[str] | None) -> Path:
    """Where the library compiled from ``source`` by ``compiler`` (:func:`c_compiler`) is cached:
    keyed by a hash of the source, the flags, the compiler and the machine (a cache folder may be
    shared between machines)."""
    key = "\n".join([source, " ".join(CFLAGS), str(compiler), platform.system(), platform.machine()])
    return cache_dir() / f"slung_{hashlib.sha256(key.encode()).hexdigest()[:20]}.so"


def load_compiled(functions: list[ca.Function]) -> list[ca.Function]:
    """The same functions, from a shared library compiled from their C (cached, see
    :func:`library_path`). A cached library that does not load (damaged) is compiled again once."""
    source, compiler = kernel_source(functions), c_compiler()
    library = library_path(source, compiler)  # the compiler that keys the library also builds it
    for attempt in range(2):
        if not library.exists():
            _compile(source, compiler, library)
        try:
            return [ca.external(f.name(), str(library)) for f in functions]
        except RuntimeError:
            if attempt:
                raise
            library.unlink(missing_ok=True)
    raise AssertionError("unreachable")


def _compile(source: str, compiler: list[str] | None, library: Path) -> None:
    """Compile ``source`` into ``library``: in a private temporary folder, then written into the
    cache atomically (a temporary file beside it, fsync, rename)."""
    if compiler is None:
        raise RuntimeError("no C compiler found for the planner's kernels (set CC, or SLUNG_COMPILE=0)")
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "kernels.c", Path(tmp) / "kernels.so"
        src.write_text(source)
        try:
            done = subprocess.run([*compiler, *CFLAGS, str(src), "-o", str(out), "-lm"],
                                  capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"compiling the planner's kernels took over {COMPILE_TIMEOUT_S} s") from None
        if done.returncode != 0:
            raise RuntimeError(f"compiling the planner's kernels failed: {done.stderr[-2000:]}")
        with open(out, "rb") as built:  # slung.atomic: another process sees all of it or none
            atomic_write(library, lambda target: shutil.copyfileobj(built, target))


# ---- assembly ---------------------------------------------------------------------------------
class _Block:
    """One kernel applied to many instances: where its inputs and outputs lie in the NLP."""

    def __init__(self, rows: ca.Function, columns: np.ndarray, row0: int, jac: ca.Function, hess: ca.Function,
                 extra: np.ndarray | None = None):
        self.columns, self.count = columns, columns.shape[1]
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


def assembled_derivatives(planner: BlockedNLP, compile_kernels: bool = True) -> dict[str, ca.Function]:
    """``grad_f``, ``jac_g`` and ``hess_lag`` of ``planner``'s padded NLP (``nw + 1`` variables,
    see :meth:`Planner.get_solver`) for ``nlpsol``, from the interval and node kernels."""
    nw, ng = planner.nw, int(planner.g.numel())
    interval_rows, interval_cols = planner.interval_block()
    node_rows, node_cols = planner.node_block()
    kernels = derivative_kernels("slung_interval", interval_rows) + derivative_kernels("slung_node", node_rows)
    if compile_kernels:
        kernels = load_compiled(kernels)
    n_intervals = interval_cols.shape[1]
    blocks = [_Block(interval_rows, interval_cols, 0, kernels[0], kernels[1]),
              _Block(node_rows, node_cols, n_intervals * interval_rows.size1_out(0), kernels[2], kernels[3],
                     extra=planner.node_fractions())]
    if blocks[1].row0 + blocks[1].count * blocks[1].ni != ng:
        raise ValueError("the interval and node kernels do not cover g")
    blocks = [b for b in blocks if b.count]  # N = 1 has no interior node

    x, p = ca.MX.sym("x", nw + 1), ca.MX.sym("p", planner.np)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    w = x[:nw]
    g = planner.constraint_function()(w, p)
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
    return {"grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.vertcat(grad, 0)], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac_g_x"]),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess],
                                    ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])}
