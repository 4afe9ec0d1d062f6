"""The planner's NLP vectors in a scenario-indexed ("canonical") form, and back.

The planner's decision vector ``w``, its constraints ``g`` and IPOPT's multipliers ``lam_g`` /
``lam_x`` depend on which obstacles the NLP keeps (``kept_obstacles``, a subset of the
scenario's K obstacles chosen from the guess). To learn them across scenarios we split each
vector into

* a **fixed** part, the same for every kept set: ``w[:iz]`` (``t_N``, states, scaled controls,
  stage accelerations; see :mod:`slung.planner.problem`), the matching ``lam_x[:iz]``, and the
  constraints that do not involve an obstacle (per interval: implicit dynamics residual
  ``stages * nq``, continuity ``nx``, tension ``n``, tilt ``n``; per interior node: the
  ``n (n-1) / 2`` UAV separations);
* a **triple** part per (interior node ``k`` in 1..N-1, scenario obstacle ``o`` in 0..K-1,
  cuboid ``i``): the OBCA multipliers ``z = [lambda (rows), mu (6)]`` in ``w``, their bound
  multipliers in ``lam_x``, and the 5 constraints (clearance 1, equality 3, norm 1) in ``lam_g``.

:class:`Layout` builds the index maps from the problem shape alone; ``tests/test_warmstart.py``
checks them against the sizes and the Jacobian sparsity of a built :class:`~slung.planner.Planner`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from slung.errors import ValidationError

G_PER_TRIPLE = 5  # OBCA clearance (1), equality G^T mu + R^T A^T lambda = 0 (3), ||A^T lambda|| <= 1 (1)


@dataclass(frozen=True)
class Canonical:
    """One NLP point in scenario-indexed form (``T = N - 1`` interior nodes, ``K`` obstacles).

    Attributes:
        x_fixed, lam_x_fixed: (F,) with ``F = Layout.w_fixed``.
        lam_g_fixed: (G,) with ``G = Layout.g_fixed``.
        x_tri, lam_x_tri: (T, K, n, rows + 6).
        lam_g_tri: (T, K, n, 5).
        kept: (K,) bool, which obstacles the NLP held (triples of the others are zero).
    """

    x_fixed: np.ndarray
    lam_x_fixed: np.ndarray
    lam_g_fixed: np.ndarray
    x_tri: np.ndarray
    lam_x_tri: np.ndarray
    lam_g_tri: np.ndarray
    kept: np.ndarray


@dataclass(frozen=True)
class Layout:
    """Index arithmetic of the planner's dual-model NLP for ``n`` UAVs, ``nodes`` intervals,
    ``stages`` acceleration stages per interval, ``rows`` half-spaces per obstacle and
    ``n_obstacles`` obstacles in the scenario."""

    n: int
    nodes: int
    stages: int
    rows: int
    n_obstacles: int

    @classmethod
    def of(cls, planner, n_obstacles: int) -> Layout:
        """The layout of ``planner`` (any kept count) for scenarios with ``n_obstacles``."""
        s = planner.shape
        if s.collision != "dual":
            raise ValidationError("collision", f"warm starts need the dual model, got {s.collision!r}")
        return cls(s.n, s.nodes, planner.stages, s.rows, int(n_obstacles))

    # ---- sizes ----------------------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return 3 + 2 * self.n

    @property
    def nx(self) -> int:
        return 2 * self.nq

    @property
    def nu(self) -> int:
        return 3 * self.n

    @property
    def per_triple(self) -> int:
        return self.rows + 6

    @property
    def w_fixed(self) -> int:
        N = self.nodes
        return 1 + self.nx * (N + 1) + self.nu * N + N * self.stages * self.nq

    @property
    def g_interval(self) -> int:
        return self.stages * self.nq + self.nx + 2 * self.n

    @property
    def g_pairs(self) -> int:
        return self.n * (self.n - 1) // 2

    @property
    def g_fixed(self) -> int:
        return self.nodes * self.g_interval + (self.nodes - 1) * self.g_pairs

    def nw(self, kept_count: int) -> int:
        """Length of ``w`` / ``lam_x`` with ``kept_count`` obstacles in the NLP."""
        return self.w_fixed + (self.nodes - 1) * kept_count * self.n * self.per_triple

    def ng(self, kept_count: int) -> int:
        """Length of ``g`` / ``lam_g`` with ``kept_count`` obstacles in the NLP."""
        return self.g_fixed + (self.nodes - 1) * kept_count * self.n * G_PER_TRIPLE

    # ---- index maps -------------------------------------------------------------------------------
    def g_indices(self, kept_count: int) -> tuple[np.ndarray, np.ndarray]:
        """``(fixed (G,), triple (N-1, kept_count, n, 5))``: positions in ``g`` of the fixed
        constraints and of each kept triple's constraints (kept obstacles in NLP order)."""
        return _g_indices(self.nodes, self.g_interval, self.g_pairs, self.n, kept_count)

    # ---- conversions ------------------------------------------------------------------------------
    def split(self, x: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray, kept) -> Canonical:
        """Planner vectors (``w`` / ``lam_x`` (nw,), ``lam_g`` (ng,)) of an NLP that held the
        scenario obstacles ``kept`` -> :class:`Canonical`."""
        kept = self._check_kept(kept)
        c = len(kept)
        x, lam_g, lam_x = (np.asarray(v, float).reshape(-1) for v in (x, lam_g, lam_x))
        for name, vec, size in (("x", x, self.nw(c)), ("lam_x", lam_x, self.nw(c)), ("lam_g", lam_g, self.ng(c))):
            if vec.size != size:
                raise ValidationError(name, f"has {vec.size} entries, the NLP with {c} kept obstacles has {size}")
        T, K, n, P = self.nodes - 1, self.n_obstacles, self.n, self.per_triple
        x_tri, lam_x_tri = np.zeros((T, K, n, P)), np.zeros((T, K, n, P))
        lam_g_tri = np.zeros((T, K, n, G_PER_TRIPLE))
        x_tri[:, kept] = x[self.w_fixed:].reshape(T, c, n, P)
        lam_x_tri[:, kept] = lam_x[self.w_fixed:].reshape(T, c, n, P)
        g_fix, g_tri = self.g_indices(c)
        lam_g_tri[:, kept] = lam_g[g_tri]
        mask = np.zeros(K, bool)
        mask[kept] = True
        return Canonical(x[: self.w_fixed].copy(), lam_x[: self.w_fixed].copy(), lam_g[g_fix],
                         x_tri, lam_x_tri, lam_g_tri, mask)

    def assemble(self, canon: Canonical, kept) -> dict[str, np.ndarray]:
        """:class:`Canonical` -> the planner's ``x``, ``lam_g``, ``lam_x`` (and
        ``kept_obstacles``) for an NLP holding the scenario obstacles ``kept``."""
        kept = self._check_kept(kept)
        c = len(kept)
        x = np.concatenate([canon.x_fixed, canon.x_tri[:, kept].reshape(-1)])
        lam_x = np.concatenate([canon.lam_x_fixed, canon.lam_x_tri[:, kept].reshape(-1)])
        lam_g = np.zeros(self.ng(c))
        g_fix, g_tri = self.g_indices(c)
        lam_g[g_fix] = canon.lam_g_fixed
        lam_g[g_tri] = canon.lam_g_tri[:, kept]
        return {"x": x, "lam_g": lam_g, "lam_x": lam_x, "kept_obstacles": np.asarray(kept, int)}

    def _check_kept(self, kept) -> np.ndarray:
        kept = np.asarray(kept, dtype=float).reshape(-1)
        kept = kept[np.isfinite(kept)].astype(int)  # datasets pad variable-length arrays with NaN
        if np.any(kept < 0) or np.any(kept >= self.n_obstacles) or len(set(kept.tolist())) != len(kept):
            raise ValidationError("kept_obstacles", f"must be distinct indices in [0, {self.n_obstacles}), "
                                                    f"got {kept.tolist()}")
        return kept


@lru_cache(maxsize=64)
def _g_indices(nodes: int, g_interval: int, g_pairs: int, n: int, kept_count: int
               ) -> tuple[np.ndarray, np.ndarray]:
    # g = [interval blocks k = 0..N-1] then, per interior node, [pairs, kept triples (o, i)]
    per_node = g_pairs + kept_count * n * G_PER_TRIPLE
    base = nodes * g_interval + np.arange(nodes - 1) * per_node  # start of each node block
    pairs = (base[:, None] + np.arange(g_pairs)).reshape(-1)
    fixed = np.concatenate([np.arange(nodes * g_interval), pairs])
    tri = (base[:, None] + g_pairs + np.arange(kept_count * n * G_PER_TRIPLE)).reshape(
        nodes - 1, kept_count, n, G_PER_TRIPLE)
    fixed.setflags(write=False)
    tri.setflags(write=False)
    return fixed, tri
