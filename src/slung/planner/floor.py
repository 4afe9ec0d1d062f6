"""The floor in the NLP: a lower bound on the payload's height at the interior nodes.

Every cable body (the cuboid around a cable, which holds the payload and UAV ends) must stay
``limits.floor_clearance_min`` above the scenario's ``floor``. How far a cuboid reaches below
the payload depends only on its cable's angles (:func:`slung.model.geometry.cable_body_bottom`), and
those are bounded by the swing ranges, so the deepest reach over the ranges turns the floor into
a plain variable bound on the payload's z: no constraint rows, the NLP's structure unchanged.
Between the nodes the bound is held by ``floor_margin`` and checked densely by
:func:`slung.verify` (:mod:`slung.planner.refine` raises the margin where it fails).

With the planner option ``floor="auto"`` (the default) the bound enters the NLP only once
:func:`slung.verify` finds a plan below the floor: an inactive bound still moves IPOPT's path
(paper-sim1 32 -> 49 iterations, sim2 33 -> 39, the same plans), so plans that never come near
the floor stay those of a planner without it; ``floor="on"`` bounds from the first solve.
"""

from __future__ import annotations

import numpy as np

from slung.model.geometry import cable_body_bottom
from slung.model.system import cable_directions

#: grid points per angle range; the reach is smooth in the angles, so the grid's error is far
#: below the 1 mm added to the bound
_GRID = 33


def deepest_reach(scenario) -> float:
    """Largest depth (m) any cable body reaches below the payload over the swing ranges."""
    sys = scenario.system
    lo, hi = scenario.angle_bounds()
    alpha = np.linspace(lo[0::2], hi[0::2], _GRID)  # (G, n)
    beta = np.linspace(lo[1::2], hi[1::2], _GRID)
    alpha, beta = np.broadcast_arrays(alpha[:, None, :], beta[None, :, :])  # (G, G, n)
    eta = cable_directions(alpha, beta)  # (G, G, n, 3)
    bottom = cable_body_bottom(np.zeros(3), eta, sys.cable_length, scenario.body.half_width,
                               scenario.body.end_margin)
    return float(-bottom.min())


def payload_floor(scenario, margin: float) -> float:
    """Lowest payload height (m) at an interior node: the floor, its clearance, the deepest
    reach of a cable body below the payload, ``margin`` (m) and 1 mm."""
    return (float(scenario.floor) + scenario.limits.floor_clearance_min + deepest_reach(scenario)
            + float(margin) + 1e-3)
