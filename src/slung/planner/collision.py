"""Obstacle-clearance constraints: the dual-variable model (OBCA) and the distance baseline.

Dual model (paper eq. (18)-(22)). Obstacle ``O = {y : A y <= b}`` (m rows, unit normals), cable
cuboid ``i`` in its body frame ``B = {z : G z <= g}`` with ``G = [I; -I]`` and
``g = [w, w, l+e, w, w, e]``, posed as ``y = R z + p`` (``R`` takes e3 onto the cable, ``p`` the
payload). For multipliers ``lam >= 0`` (m) and ``mu >= 0`` (6)::

    (A p - b)^T lam - g^T mu >= d_s,    G^T mu + R^T A^T lam = 0,    |A^T lam|^2 <= 1

implies ``dist(O, R B + p) >= d_s`` (weak duality: for y in O and z in B,
``lam^T A (R z + p - y) >= (A p - b)^T lam - g^T mu``, and ``|A^T lam| <= 1`` makes the left side
a lower bound of ``|R z + p - y|``). The converse holds at the optimal multipliers, so the
constraint is exact for the polytopes. Checked against direct distances in
``tests/test_planner.py::test_obca_dual_bound_equals_polytope_distance``.

Distance baseline (the paper's "relative distance" method, Section 4). The payload, each UAV
and ``cable_samples`` evenly spaced points inside each cable are vertical cylinders of radius
``half_width`` (the cable cuboid's half width); each obstacle is its own vertical cylinder (a box
obstacle: the cylinder through its horizontal corners). For every pair whose vertical extents
overlap (all pairs in the shipped scenarios: the 2 m obstacles are taller than the system's
z-range) the clearance is the horizontal centre distance minus both radii, written smoothly as
``|c_body - c_obs|^2 >= (r_body + r_obs + d_s)^2``. Pairs that cannot overlap vertically are left
out. It does not cover the cable between the sample points (the paper's baseline covers only
the UAVs and the payload); :func:`slung.verify.verify` measures what that leaves.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from slung.choices import COLLISIONS
from slung.model.geometry import Box, Cylinder, cable_box_bounds, cable_rotation
from slung.model.system import cable_directions


def check_collision(name: str) -> str:
    from slung.errors import ValidationError

    if name not in COLLISIONS:
        raise ValidationError("collision", f"must be one of {', '.join(COLLISIONS)}, got {name!r}")
    return name


def cable_unit_symbolic(alpha, beta):
    """Deprecated alias of :func:`slung.model.kinematics.cable_directions` (which takes CasADi
    scalars too); kept for one release."""
    import warnings

    warnings.warn("slung.planner.collision.cable_unit_symbolic is deprecated: use slung.model.kinematics.cable_directions",
                  DeprecationWarning, stacklevel=2)
    return cable_directions(alpha, beta)


# ---- geometry shared by both models ---------------------------------------------------------
def rotation_symbolic(eta):
    """CasADi ``R = 2 a a^T - I`` with ``a = (eta + e3)/|eta + e3|`` (paper eq. (19), angle pi).

    ``|eta + e3|^2 = 2 (1 + eta_z)``, so ``R = (eta + e3)(eta + e3)^T / (1 + eta_z) - I``, smooth
    for any cable not pointing straight down.
    """
    v = eta + ca.DM([0.0, 0.0, 1.0])
    return v @ v.T / (1.0 + eta[2]) - ca.DM.eye(3)


def obstacle_rows(obstacles, sides: int) -> int:
    """Number of half-space rows every obstacle is padded to (the largest polytope)."""
    return max((len(o.polytope(sides).b) for o in obstacles), default=sides + 2)


def polytope_parameters(obstacle, sides: int, rows: int) -> np.ndarray:
    """``[A (rows, 3) row-major, b (rows,)]`` of one obstacle, padded by repeating the last row
    (a repeated half-space changes neither the set nor the dual bound)."""
    poly = obstacle.polytope(sides)
    A, b = np.asarray(poly.A, float), np.asarray(poly.b, float)
    pad = rows - len(b)
    if pad > 0:
        A = np.vstack([A, np.repeat(A[-1:], pad, axis=0)])
        b = np.concatenate([b, np.repeat(b[-1:], pad)])
    return np.concatenate([A.reshape(-1), b])


def obca_constraints(p, eta, length, half_width, end_margin, A, b, lam, mu, d_s):
    """The three OBCA constraint groups for one (node, obstacle, cuboid) triple.

    Returns ``(distance - d_s >= 0, equality (3) == 0, 1 - |A^T lam|^2 >= 0)``.
    """
    R = rotation_symbolic(eta)
    g_body = ca.vertcat(half_width, half_width, length + end_margin, half_width, half_width, end_margin)
    At_lam = A.T @ lam
    bound = ca.dot(A @ p - b, lam) - ca.dot(g_body, mu)
    equality = mu[0:3] - mu[3:6] + R.T @ At_lam
    return bound - d_s, equality, 1.0 - ca.dot(At_lam, At_lam)


def obca_multiplier_guess(
    payload: np.ndarray, eta: np.ndarray, lengths: np.ndarray, half_width: float, end_margin: float,
    A: np.ndarray, b: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form feasible OBCA multipliers at given poses (the "face certificate").

    For each obstacle face j, ``lam = e_j`` (unit normal, so ``|A^T lam| = 1``) and
    ``mu = [max(s, 0), max(-s, 0)]`` with ``s = -R^T a_j`` satisfy the equality exactly; their
    bound ``a_j^T p - b_j - g^T mu`` is the separation of the cuboid from the face's half-space.
    The face with the largest bound is kept: the optimal single-face certificate, exact whenever
    the closest obstacle feature is a face (H-OBCA solves a small QP per pose instead; this costs
    one vectorised numpy pass).

    Args:
        payload: (K, 3) payload positions; eta: (K, n, 3) cable directions; lengths: (n,).
        A: (O, m, 3), b: (O, m) obstacle polytopes.
    Returns:
        lam (K, O, n, m), mu (K, O, n, 6), bound (K, O, n) in m.
    """

    R = cable_rotation(eta)  # (K, n, 3, 3)
    # s[k, o, i, j] = -R_ki^T a_oj  -> (K, O, n, m, 3)
    s = -np.einsum("kiba,ojb->koija", R, A)
    bounds = cable_box_bounds(lengths, half_width, end_margin)  # (n, 6)
    g_body, g_minus = bounds[:, :3], bounds[0, 3:]  # the + rows per cable; the - rows: w, w, e
    cost = np.einsum("koija,ia->koij", np.maximum(s, 0.0), g_body) + np.maximum(-s, 0.0) @ g_minus
    bound = np.einsum("ojb,kb->koj", A, payload)[:, :, None, :] - b[None, :, None, :] - cost
    best = np.argmax(bound, axis=-1)  # (K, O, n)
    K, O, n = best.shape
    m = A.shape[1]
    lam = np.zeros((K, O, n, m))
    np.put_along_axis(lam, best[..., None], 1.0, axis=-1)
    s_best = np.take_along_axis(s, best[..., None, None], axis=3)[..., 0, :]  # (K, O, n, 3)
    mu = np.concatenate([np.maximum(s_best, 0.0), np.maximum(-s_best, 0.0)], axis=-1)
    return lam, mu, np.take_along_axis(bound, best[..., None], axis=-1)[..., 0]


# ---- the distance baseline --------------------------------------------------------------------
def obstacle_cylinder(obstacle) -> tuple[float, float, float, float, float]:
    """``(cx, cy, radius, z_low, z_high)`` of the vertical cylinder standing for an obstacle."""
    if isinstance(obstacle, Cylinder):
        return (*obstacle.center, obstacle.radius, obstacle.base, obstacle.top)
    if isinstance(obstacle, Box):
        c, h = obstacle.center, obstacle.half_size
        return (c[0], c[1], float(np.hypot(h[0], h[1])), c[2] - h[2], c[2] + h[2])
    raise TypeError(f"unknown obstacle type {type(obstacle).__name__}")


def distance_body_points(p, etas, lengths, cable_samples: int) -> list:
    """Centres of the baseline's body cylinders: payload, points inside each cable, UAVs."""
    points = [p]
    for eta, length in zip(etas, lengths):
        for s in range(1, cable_samples + 1):
            points.append(p + (s / (cable_samples + 1)) * length * eta)
        points.append(p + length * eta)
    return points


def distance_constraints(points, obstacle_params, radius, d_s) -> list:
    """``|c_xy - o_xy|^2 - (r + r_o + d_s)^2 >= 0`` for every body point and obstacle."""
    cx, cy, r_o = obstacle_params[0], obstacle_params[1], obstacle_params[2]
    out = []
    for c in points:
        dx, dy = c[0] - cx, c[1] - cy
        out.append(dx * dx + dy * dy - (radius + r_o + d_s) ** 2)
    return out


# ---- leaving out obstacles that cannot be reached ---------------------------------------------
def reachable_obstacles(scenario, payload: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
                        margin: float | None) -> list[int]:
    """Indices of obstacles within ``margin`` (m) of any cable cuboid along a reference
    trajectory (payload (K, 3), angles (K, n)); ``None`` keeps all. Exact distances (MuJoCo).

    The planner leaves the others out of the NLP (fewer multipliers, fewer iterations);
    :func:`slung.verify.verify` still checks every obstacle on the final plan.
    """
    if margin is None or not scenario.obstacles:
        return list(range(len(scenario.obstacles)))
    dist = cuboid_distances(scenario, payload, alpha, beta, distmax=margin + 1.0)
    return [k for k in range(len(scenario.obstacles)) if float(dist[:, :, k].min()) < margin]


def cuboid_distances(scenario, payload: np.ndarray, alpha: np.ndarray, beta: np.ndarray,
                     distmax: float, times: np.ndarray | None = None) -> np.ndarray:
    """Exact distances (T, n, n_obstacles) in m from each cable cuboid to each obstacle for
    payload positions (T, 3) and angles (T, n) (MuJoCo, true geometry), clipped at ``distmax``;
    moving obstacles where they are at ``times`` (T,) s when given."""
    return scenario.distance_engine().distances(payload, cable_directions(alpha, beta), distmax=distmax,
                                                times=times)


# ---- exact clearance at the nodes (what the NLP's rows hold there) ------------------------------
def node_clearances(scenario, states: np.ndarray, obstacles: list[int], distmax: float = 2.0,
                    t_final: float | None = None) -> np.ndarray:
    """Exact distances (N-1, K, n) in m from each cable cuboid to each of ``obstacles`` (K
    indices) at the interior nodes of ``states`` (N+1, nx) (MuJoCo, true geometry); clipped at
    ``distmax``; moving obstacles where they are at the nodes' times of a ``t_final`` s plan."""
    sys = scenario.system
    states = np.asarray(states, float)
    payload, alpha, beta = sys.unpack_q(states[1:-1, : sys.nq])
    times = None
    if t_final is not None and scenario.moving:
        times = np.arange(1, len(states) - 1) * t_final / (len(states) - 1)
    dist = cuboid_distances(scenario, payload, alpha, beta, distmax, times)
    return np.transpose(dist[:, :, list(obstacles)], (0, 2, 1))  # (N-1, n, K) -> (N-1, K, n)


def clearance_needed(scenario, opts: dict, obstacles: list[int]) -> float:
    """The exact clearance (m) the NLP's rows hold at a node for ``obstacles``: d_s plus
    ``clearance_margin`` plus how far an ``opts["sides"]``-sided prism circumscribing a cylinder
    reaches beyond it (``r (1 / cos(pi / sides) - 1)``: 1.2 cm for r = 0.15 m and 8 sides), plus
    1 cm for the solver's tolerance."""
    widening = max((scenario.obstacles[k].radius * (1.0 / np.cos(np.pi / opts["sides"]) - 1.0)
                    for k in obstacles if isinstance(scenario.obstacles[k], Cylinder)), default=0.0)
    return scenario.limits.obstacle_clearance_min + opts["clearance_margin"] + widening + 0.01
