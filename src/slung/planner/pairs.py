"""Which (node, obstacle, cable cuboid) pairs of the dual model take part in a solve.

The NLP holds OBCA multipliers and clearance rows for every interior node, kept obstacle and
cable cuboid (``Planner.triple_index``), but along a trajectory most cuboids pass most obstacles
metres away: there the certificate is slack and only costs KKT rows, and its bilinear terms
make IPOPT's Hessian indefinite. A pair whose cuboid stays farther than ``node_prune_margin``
from the obstacle at a node and at the ``WINDOW`` nodes either side (exact distances along the
guess, :meth:`slung.geometry.DistanceEngine.distances`) is *switched off by bounds*: its
multipliers fixed at 0 (IPOPT removes fixed variables from the KKT system) and its rows given
infinite bounds. The NLP's structure, and so the built and compiled planner, stays the same.

Because the solution moves away from the guess, :func:`slung.planner.solve.solve_rounds` checks
it: every switched-off pair that the plan brings within the clearance its rows would hold
(:func:`switch_on_distance`) is switched on again and the problem solved once more from the
solution (primal-dual warm start), until none is left; the
:data:`MAX_ROUNDS`-th solve has every pair on, so a plan never rests on a switched-off pair.

:func:`slung.planner.solve.plan` uses the same exact distances for the obstacles it left out of
the NLP altogether (``prune_margin``): one the plan brings within the clearance at a node is put
back and the problem planned again from the plan.

Switching pairs off is not the default (``node_prune_margin=None``): measured side by side
(README, planner section) it saves iterations on some scenarios and costs them on others, and no
margin was better everywhere.
"""

from __future__ import annotations

import numpy as np

#: nodes either side of a node whose guess must also keep the cuboid away
WINDOW = 2
#: m above the clearance the rows hold: the NLP's prism is up to r (1 / cos(pi / sides) - 1) wider
#: than the cylinder that the exact distances measure (1.2 cm for r = 0.15 m and 8 sides)
SWITCH_ON_TOLERANCE = 0.02
#: solves at most (the first, the re-solves after switching pairs back on, the last with all on)
MAX_ROUNDS = 4


def pair_distances(scenario, states: np.ndarray, kept: list[int], margin: float) -> np.ndarray:
    """Exact distances (N-1, K, n) in m from each cable cuboid to each kept obstacle at the
    interior nodes of ``states`` (N+1, nx); values beyond ``margin + 1`` are clipped there."""
    sys = scenario.system
    payload, alpha, beta = sys.unpack_q(np.asarray(states, float)[1:-1, : sys.nq])
    from slung.system import cable_directions

    dist = scenario.distance_engine().distances(payload, cable_directions(alpha, beta), distmax=margin + 1.0)
    return np.transpose(dist[:, :, kept], (0, 2, 1))  # (N-1, n, K) -> (N-1, K, n)


def switch_on_distance(scenario, opts: dict) -> float:
    """Distance (m) under which a switched-off pair at the solution is switched on again: the
    clearance its rows would hold at the node, plus :data:`SWITCH_ON_TOLERANCE`."""
    return scenario.limits.obstacle_clearance_min + opts["clearance_margin"] + SWITCH_ON_TOLERANCE


def far_pairs(distances: np.ndarray, margin: float, window: int | None = None) -> np.ndarray:
    """Pairs (N-1, K, n) farther than ``margin`` at their node and ``window`` (default
    :data:`WINDOW`) nodes either side."""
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
    for k, o, i in zip(*np.nonzero(off), strict=True):
        z0 = planner.triple_index(int(k) + 1, int(o), int(i))
        lbx[z0: z0 + planner.per_triple] = ubx[z0: z0 + planner.per_triple] = 0.0
        rows = planner.triple_rows(int(k) + 1, int(o), int(i))
        lbg[rows], ubg[rows] = -np.inf, np.inf
    return lbx, ubx, lbg, ubg
