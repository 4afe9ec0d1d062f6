"""The NLP's layout, declared once: named blocks of the decision vector ``w`` and of the parameter
vector ``p``, used by the symbolic build (:mod:`slung.planner.problem`), the numeric packing
(:mod:`slung.planner.inputs`), pair switching (:mod:`slung.planner.pairs`) and the warm-start
layout (:mod:`slung.learn.warmstart.layout`).

Decision vector, in order (N intervals, nq = 3 + 2n, nx = 2 nq, nu = 3n)::

    t_final (1) | states (N+1, nx) | controls (N, nu), in units of each UAV's weight m_i g |
    stage_accelerations (N, stages, nq) | end_accelerations (N, nq) |
    multipliers (N-1, K, n, rows + 6): the dual model's [lambda, mu] per (node, obstacle, cuboid)

Parameter vector, in order::

    theta (2n + 2): the system (slung.System.parameters) | scalars (SCALARS) |
    obstacles (K, 4 rows) dual: [A row-major, b] / (K, 3) distance: [x, y, radius], each followed
        by its velocity (dual: vx, vy, vz; distance: vx, vy; m/s) in a shape with moving obstacles |
    x_lo (nx - 3), x_hi (nx - 3): bounds of x[3:] at the points between the nodes

Adding a parameter or a variable block means adding it here, once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

#: the scalar parameters, in order: clearance d_s (m, with the margin), UAV separation d_u (m),
#: tension T_min (N), tan^2 of the tilt limit, the cable cuboid's half width and end margin (m),
#: the thrust-smoothing weight
SCALARS = ("d_s", "d_u", "t_min", "tan2_tilt", "half_width", "end_margin", "regularization")


@dataclass(frozen=True)
class Block:
    """``size`` consecutive entries of a vector from ``start``, read as an array of ``shape``."""

    name: str
    start: int
    shape: tuple[int, ...]

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=int))

    @property
    def stop(self) -> int:
        return self.start + self.size

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)

    def view(self, vector: Any) -> Any:
        """The block of ``vector`` (numpy: a reshaped view; CasADi: the flat slice)."""
        if isinstance(vector, np.ndarray):
            return vector[self.slice].reshape(self.shape)
        return vector[self.start: self.stop]


class Blocks:
    """Named blocks laid end to end (``blocks.states``, ``blocks["states"]``, ``blocks.size``)."""

    def __init__(self, *entries: tuple[str, tuple[int, ...]]) -> None:
        self._blocks: dict[str, Block] = {}
        at = 0
        for name, shape in entries:
            block = Block(name, at, tuple(int(s) for s in shape))
            self._blocks[name] = block
            at = block.stop
        self.size = at

    def __getattr__(self, name: str) -> Block:
        try:
            return self.__dict__["_blocks"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __getitem__(self, name: str) -> Block:
        return self._blocks[name]

    def names(self) -> list[str]:
        return list(self._blocks)

    def pack(self, **values: Any) -> np.ndarray:
        """One vector from every block's values (each flattened; all blocks required)."""
        missing = set(self._blocks) - set(values)
        if missing or set(values) - set(self._blocks):
            raise KeyError(f"pack needs exactly the blocks {self.names()}, got {sorted(values)}")
        out = np.empty(self.size)
        for name, block in self._blocks.items():
            out[block.slice] = np.asarray(values[name], float).reshape(-1)
        return out


def velocity_size(collision: str) -> int:
    """Entries of an obstacle's velocity in ``p``: 3 (dual model), 2 (the distance model's
    cylinders move horizontally; their vertical extent is not in the NLP)."""
    return 3 if collision == "dual" else 2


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

    @classmethod
    def of(cls, n: int, nodes: int, n_obstacles: int, rows: int, collision: str, stages: int,
           moving: bool = False) -> NlpLayout:
        """The layout for ``n`` UAVs, ``nodes`` intervals, ``n_obstacles`` obstacles in the NLP
        (``rows`` half-spaces each, dual model; with their velocities when ``moving``),
        ``stages`` acceleration sets per interval."""
        nq = 3 + 2 * n
        nx, nu, N = 2 * nq, 3 * n, nodes
        per_triple = rows + 6
        triples = (N - 1, n_obstacles, n, per_triple) if collision == "dual" else (0,)
        per_obstacle = (4 * rows if collision == "dual" else 3) + (velocity_size(collision) if moving else 0)
        w = Blocks(("t_final", (1,)), ("states", (N + 1, nx)), ("controls", (N, nu)),
                   ("stage_accelerations", (N, stages, nq)), ("end_accelerations", (N, nq)),
                   ("multipliers", triples))
        p = Blocks(("theta", (2 * n + 2,)), ("scalars", (len(SCALARS),)),
                   ("obstacles", (n_obstacles, per_obstacle)), ("x_lo", (nx - 3,)), ("x_hi", (nx - 3,)))
        return cls(n, nodes, n_obstacles, stages, per_triple, per_obstacle, w, p)

    def triple_index(self, k: int, o: int, i: int) -> int:
        """Offset in ``w`` of the multipliers of (node k in 1..N-1, obstacle o, cuboid i)."""
        return self.w.multipliers.start + (((k - 1) * self.n_obstacles + o) * self.n + i) * self.per_triple
