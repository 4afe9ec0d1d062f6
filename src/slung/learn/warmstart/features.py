"""Model inputs from a scenario (and, for the per-triple dual model, from a trajectory).

* :func:`global_inputs` (D_G,): the system, start and goal, with every azimuth as (cos, sin)
  because the forest families draw the formation's yaw over the whole circle;
* :func:`obstacle_inputs` (K, D_O): one row per obstacle, absolute and relative to start/goal,
  read by a permutation-invariant (deep-set) encoder;
* :func:`triple_inputs` (T, K, n, D_T): for every (interior node, obstacle, cable cuboid) the
  local geometry that decides the OBCA multipliers: payload and UAV positions relative to the
  obstacle axis, the cable direction, and the horizontal gap between cable segment and axis.

Lengths in m, angles in rad, masses in kg.
"""

from __future__ import annotations

import numpy as np

from slung.errors import ValidationError
from slung.model.geometry import Cylinder
from slung.model.system import cable_directions
from slung.planner.guess import time_lower_bound

D_OBSTACLE = 10
D_TRIPLE = 16


def global_inputs(scenario) -> np.ndarray:
    """``[m_p, m_i (n), l_i (n), start p (3), goal p (3), cos/sin alpha start (2n),
    cos/sin alpha goal (2n), beta start (n), beta goal (n), t_lb]``, shape (D_G,) with
    ``D_G = 8 + 9n``."""
    s, a, b = scenario.system, scenario.start, scenario.goal
    parts = [[s.payload_mass], s.uav_mass, s.cable_length, a.payload, b.payload,
             np.cos(a.alpha), np.sin(a.alpha), np.cos(b.alpha), np.sin(b.alpha), a.beta, b.beta,
             [time_lower_bound(scenario)]]
    return np.concatenate([np.asarray(p, float).reshape(-1) for p in parts])


def global_size(n: int) -> int:
    return 8 + 9 * n


def obstacle_axes(scenario) -> np.ndarray:
    """``[cx, cy, radius, base, top]`` per obstacle (K, 5); only vertical cylinders."""
    rows = []
    for k, o in enumerate(scenario.obstacles):
        if not isinstance(o, Cylinder):
            raise ValidationError(f"obstacles[{k}]", "learned warm starts handle cylinder obstacles only")
        rows.append([o.center[0], o.center[1], o.radius, o.base, o.top])
    return np.asarray(rows, float).reshape(-1, 5)


def obstacle_inputs(scenario) -> np.ndarray:
    """``[cx, cy, r, height, c - start_xy (2), c - goal_xy (2), lateral offset from the
    start-goal line, progress along it]`` per obstacle, shape (K, 10)."""
    ax = obstacle_axes(scenario)
    c = ax[:, :2]
    s0, s1 = np.asarray(scenario.start.payload[:2]), np.asarray(scenario.goal.payload[:2])
    d = s1 - s0
    length = float(np.linalg.norm(d)) or 1.0
    e = d / length
    rel = c - s0
    along = rel @ e / length
    lateral = rel[:, 0] * e[1] - rel[:, 1] * e[0]
    return np.column_stack([c, ax[:, 2], ax[:, 4] - ax[:, 3], c - s0, c - s1, lateral, along])


def triple_inputs(scenario, states: np.ndarray) -> np.ndarray:
    """Local geometry of every (interior node k = 1..N-1, obstacle, cuboid) for the node
    states ``states`` (N+1, nx); shape (N-1, K, n, 16)."""
    sys = scenario.system
    states = np.asarray(states, float)
    N = len(states) - 1
    payload, alpha, beta = sys.unpack_q(states[1:-1, : sys.nq])  # (T, 3), (T, n), (T, n)
    eta = cable_directions(alpha, beta)  # (T, n, 3)
    lengths = np.asarray(sys.cable_length, float)
    uav = payload[:, None, :] + lengths[None, :, None] * eta  # (T, n, 3)
    ax = obstacle_axes(scenario)  # (K, 5)
    T, n, K = len(payload), sys.n, len(ax)
    c = ax[None, :, None, :2]  # (1, K, 1, 2)
    p_rel = np.broadcast_to(payload[:, None, None, :2], (T, K, n, 2)) - c
    u_rel = uav[:, None, :, :2] - c
    gap = _segment_axis_gap(payload[:, None, None, :2], uav[:, None, :, :2], c) - ax[None, :, None, 2]
    frac = np.broadcast_to((np.arange(1, N) / N)[:, None, None, None], (T, K, n, 1))
    feats = [
        frac,
        p_rel, np.broadcast_to(payload[:, None, None, 2:3], (T, K, n, 1)),
        u_rel, uav[:, None, :, 2:3].repeat(K, axis=1),
        np.broadcast_to(eta[:, None], (T, K, n, 3)),
        np.broadcast_to(lengths[None, None, :, None], (T, K, n, 1)),
        np.broadcast_to(ax[None, :, None, 2:3], (T, K, n, 1)),
        np.broadcast_to(ax[None, :, None, 4:5] - ax[None, :, None, 3:4], (T, K, n, 1)),
        gap[..., None],
        np.broadcast_to(np.arctan2(p_rel[..., 1:2], p_rel[..., 0:1]), (T, K, n, 1)),
        np.broadcast_to(np.arctan2(u_rel[..., 1:2], u_rel[..., 0:1]), (T, K, n, 1)),
    ]
    out = np.concatenate([np.broadcast_to(f, (T, K, n, f.shape[-1])) for f in feats], axis=-1)
    return np.ascontiguousarray(out)


def _segment_axis_gap(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Horizontal distance (m) from the point ``c`` (..., 2) to the segment ``a``-``b``."""
    d = b - a
    t = np.clip(np.sum((c - a) * d, axis=-1) / np.maximum(np.sum(d * d, axis=-1), 1e-12), 0.0, 1.0)
    closest = a + t[..., None] * d
    return np.linalg.norm(c - closest, axis=-1)
