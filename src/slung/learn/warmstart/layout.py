"""The planner's NLP vectors in a scenario-indexed ("canonical") form, and back.

The planner's decision vector ``w``, its constraints ``g`` and IPOPT's multipliers ``lam_g`` /
``lam_x`` depend on which obstacles the NLP keeps (``kept_obstacles``, a subset of the
scenario's K obstacles chosen from the guess). To learn them across scenarios each vector is
split into

* a **fixed** part, the same for every kept set: ``w[:iz]`` (``t_N``, states, scaled controls,
  accelerations, whatever else the planner puts before its multiplier block ``iz``), the
  matching ``lam_x[:iz]``, and every constraint that involves no OBCA multiplier;
* a **triple** part per (interior node ``k`` in 1..N-1, scenario obstacle ``o`` in 0..K-1,
  cuboid ``i``): the OBCA multipliers ``z = [lambda (rows), mu (6)]`` in ``w``
  (:meth:`slung.planner.Planner.triple_index`), their bound multipliers in ``lam_x``, and the
  constraints that involve them in ``lam_g``.

The offsets and the constraint map are read from the planner's declaration of its vectors and
rows (:class:`slung.planner.layout.NlpLayout`, the ``clearance`` rows of each node), so they
follow the planner when its transcription changes, without building it; a model trained on
another layout is refused with a clear error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from slung.errors import SlungError, ValidationError
from slung.planner import ProblemShape
from slung.planner.layout import NlpLayout


@dataclass(frozen=True)
class Canonical:
    """One NLP point in scenario-indexed form (``T = N - 1`` interior nodes, ``K`` obstacles).

    Attributes:
        x_fixed, lam_x_fixed: (F,) with ``F = Layout.w_fixed``.
        lam_g_fixed: (G,) with ``G = Layout.g_fixed``.
        x_tri, lam_x_tri: (T, K, n, P) with ``P = Layout.per_triple``.
        lam_g_tri: (T, K, n, Layout.g_per_triple).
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
    """Index arithmetic of the planner's dual-model NLP for one problem family: ``n`` UAVs,
    ``nodes`` intervals, ``rows`` half-spaces per obstacle, ``n_obstacles`` obstacles in the
    scenario, and the sizes read from the built planner (``w_fixed = iz``, ``per_triple``,
    ``g_fixed``, ``g_per_triple``)."""

    n: int
    nodes: int
    rows: int
    n_obstacles: int
    integrator: str
    steps: int
    cable_samples: int
    ix: int
    iu: int
    w_fixed: int
    per_triple: int
    g_fixed: int
    g_per_triple: int
    interior_points: int = 3
    # models saved before the planner dropped the angle-rate rows (ProblemShape) lack the field
    angle_rate_rows: bool = True

    @classmethod
    def for_problem(cls, n: int, nodes: int, rows: int, n_obstacles: int, integrator: str,
                    steps: int = 1, cable_samples: int = 1, interior_points: int = 3,
                    angle_rate_rows: bool = False) -> Layout:
        """Read the layout off the planner built for one kept obstacle (cached)."""
        return _for_problem(int(n), int(nodes), int(rows), int(n_obstacles), str(integrator), int(steps),
                            int(cable_samples), int(interior_points), bool(angle_rate_rows))

    @classmethod
    def of(cls, planner, n_obstacles: int) -> Layout:
        """The layout of ``planner``'s problem family for scenarios with ``n_obstacles``."""
        s = planner.shape
        if s.collision != "dual":
            raise ValidationError("collision", f"warm starts need the dual model, got {s.collision!r}")
        return cls.for_problem(s.n, s.nodes, s.rows, n_obstacles, s.integrator, s.steps, s.cable_samples,
                               s.interior_points, s.angle_rate_rows)

    def to_dict(self) -> dict:
        return asdict(self)

    # ---- sizes, read off the planner's declaration (slung.planner.layout) -------------------------
    @property
    def nlp(self) -> NlpLayout:
        """The planner's layout of ``w``, ``p`` and ``g`` with one kept obstacle."""
        return _nlp_layout(self.shape(1))

    @property
    def nq(self) -> int:
        return self.nlp.nq

    @property
    def nx(self) -> int:
        return self.nlp.nx

    @property
    def nu(self) -> int:
        return self.nlp.nu

    @property
    def ia(self) -> int:
        """Offset in ``w`` where the accelerations start: ``t_N``, states and controls lie before."""
        return self.nlp.w.stage_accelerations.start

    def nw(self, kept_count: int) -> int:
        """Length of ``w`` / ``lam_x`` with ``kept_count`` obstacles in the NLP."""
        return self.w_fixed + (self.nodes - 1) * kept_count * self.n * self.per_triple

    def ng(self, kept_count: int) -> int:
        """Length of ``g`` / ``lam_g`` with ``kept_count`` obstacles in the NLP."""
        return self.g_fixed + (self.nodes - 1) * kept_count * self.n * self.g_per_triple

    def shape(self, kept_count: int):
        """The planner's :class:`~slung.planner.ProblemShape` with ``kept_count`` obstacles."""
        return ProblemShape(self.n, int(kept_count), self.rows, self.nodes, "dual", self.integrator,
                            self.steps, self.cable_samples, self.interior_points, self.angle_rate_rows)

    def g_indices(self, kept_count: int) -> tuple[np.ndarray, np.ndarray]:
        """``(fixed (G,), triple (N-1, kept_count, n, g_per_triple))``: positions in ``g`` of the
        fixed constraints and of each kept triple's constraints (kept obstacles in NLP order).
        Read off the planner's declaration (nothing is built)."""
        fixed, tri = _g_map(self.shape(kept_count))
        if len(fixed) != self.g_fixed or (kept_count and tri.shape[-1] != self.g_per_triple):
            raise SlungError(f"the planner's NLP layout changed since this warm-start model was trained "
                             f"(fixed constraints {len(fixed)} vs {self.g_fixed}); retrain the model")
        return fixed, tri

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
        lam_g_tri = np.zeros((T, K, n, self.g_per_triple))
        x_tri[:, kept] = x[self.w_fixed:].reshape(T, c, n, P)
        lam_x_tri[:, kept] = lam_x[self.w_fixed:].reshape(T, c, n, P)
        g_fix, g_tri = self.g_indices(c)
        if c:  # with no obstacle kept the NLP has no triple rows at all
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
        if c:
            lam_g[g_tri] = canon.lam_g_tri[:, kept]
        return {"x": x, "lam_g": lam_g, "lam_x": lam_x, "kept_obstacles": np.asarray(kept, int)}

    def _check_kept(self, kept) -> np.ndarray:
        kept = np.asarray(kept, dtype=float).reshape(-1)
        kept = kept[np.isfinite(kept)].astype(int)  # datasets pad variable-length arrays with NaN
        if np.any(kept < 0) or np.any(kept >= self.n_obstacles) or len(set(kept.tolist())) != len(kept):
            raise ValidationError("kept_obstacles", f"must be distinct indices in [0, {self.n_obstacles}), "
                                                    f"got {kept.tolist()}")
        return kept


@lru_cache(maxsize=16)
def _for_problem(n, nodes, rows, n_obstacles, integrator, steps, cable_samples, interior_points,
                 angle_rate_rows) -> Layout:
    shape = ProblemShape(n, 1, rows, nodes, "dual", integrator, steps, cable_samples, interior_points,
                         angle_rate_rows)
    fixed, tri = _g_map(shape)
    nlp = _nlp_layout(shape)  # the planner's one declaration of its vectors (slung.planner.layout)
    return Layout(n, nodes, rows, n_obstacles, integrator, steps, cable_samples, nlp.w.states.start,
                  nlp.w.controls.start, nlp.w.multipliers.start, nlp.per_triple, len(fixed), int(tri.shape[-1]),
                  interior_points, angle_rate_rows)


@lru_cache(maxsize=64)
def _nlp_layout(shape) -> NlpLayout:
    return NlpLayout.for_shape(shape)


@lru_cache(maxsize=64)
def _g_map(shape) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``g``: those of no triple, and each triple's (N-1, c, n, 5), as the planner
    declares them (:class:`slung.planner.layout.NlpRows`: the ``clearance`` block of each node)."""
    rows = _nlp_layout(shape).g
    assert rows is not None
    tri = rows.triples() if shape.n_obstacles else np.zeros((shape.nodes - 1, 0, shape.n, 0), int)
    owned = np.zeros(rows.size, bool)
    owned[tri.reshape(-1)] = True
    fixed = np.flatnonzero(~owned)
    fixed.setflags(write=False)
    tri.setflags(write=False)
    return fixed, tri
