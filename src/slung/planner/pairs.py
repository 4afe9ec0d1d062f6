"""Which (node, obstacle, cable cuboid) pairs of the dual model take part in a solve.

The NLP holds OBCA multipliers and clearance rows for every interior node, kept obstacle and
cable cuboid (``Planner.triple_index``), but along a trajectory most cuboids pass most obstacles
metres away: there the certificate is slack and only costs KKT rows, and its bilinear terms
make IPOPT's Hessian indefinite. A pair whose cuboid stays farther than ``node_prune_margin``
from the obstacle at a node and at the :data:`WINDOW` nodes either side (exact distances along
the guess, :func:`slung.planner.collision.node_clearances`) is *switched off by bounds*: its
multipliers fixed at 0 (IPOPT removes fixed variables from the KKT system) and its rows given
infinite bounds. The NLP's structure, and so the built and compiled planner, stays the same.

Because the solution moves away from the guess, :func:`slung.planner.solve.solve_rounds` checks
it: every switched-off pair that the plan brings within the clearance its rows would hold
(:func:`slung.planner.collision.clearance_needed`) is switched on again and the problem solved
once more from the solution (primal-dual warm start), until none is left; the
:data:`MAX_ROUNDS`-th solve has every pair on, so a plan never rests on a switched-off pair.

Switching pairs off is the default only for teams of 6 or more (``node_prune_margin="auto"``):
there the multipliers are most of the NLP and it halves the solve; for smaller teams, measured
side by side, it saves iterations on some scenarios and costs them on others, and no margin was
better everywhere (docs/design-notes/obstacle-pruning.md).
"""

from __future__ import annotations

import numpy as np

#: nodes either side of a node whose guess must also keep the cuboid away
WINDOW = 2
#: solves at most (the first, the re-solves after switching pairs back on, the last with all on)
MAX_ROUNDS = 4


def far_pairs(distances: np.ndarray, margin: float, window: int | None = None) -> np.ndarray:
    """Pairs (N-1, K, n) whose ``distances`` (N-1, K, n) exceed ``margin`` (m) at their node and
    at ``window`` (default :data:`WINDOW`) nodes either side."""
    window = WINDOW if window is None else window
    nearest = distances.copy()
    for shift in range(1, window + 1):
        nearest[shift:] = np.minimum(nearest[shift:], distances[:-shift])
        nearest[:-shift] = np.minimum(nearest[:-shift], distances[shift:])
    return nearest > margin


def switch_off(planner, off: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray,
               ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bounds (copies) with the pairs where ``off`` (N-1, K, n) is True switched off."""
    lbx, ubx, lbg, ubg = (np.array(b, float) for b in (lbx, ubx, lbg, ubg))
    off = np.asarray(off, bool)
    if not off.any():
        return lbx, ubx, lbg, ubg
    columns = planner.layout.w.multipliers.view(np.arange(planner.nw))[off].reshape(-1)  # (NLP layout)
    rows = planner.rows.triples()[off].reshape(-1)  # the declared clearance rows (NlpRows)
    lbx[columns] = ubx[columns] = 0.0
    lbg[rows], ubg[rows] = -np.inf, np.inf
    return lbx, ubx, lbg, ubg
