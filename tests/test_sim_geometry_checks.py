"""Fast clearance checks against brute force."""

from __future__ import annotations

import numpy as np

from slung.model.geometry import Box, Cylinder
from slung.sim.geometry_checks import cable_obstacle_clearance, point_obstacle_distance

OBSTACLES = (Cylinder((0.3, -0.2), 0.15, 2.0, 0.0), Cylinder((-1.0, 0.8), 0.25, 1.0, 0.5),
             Box((1.0, 1.0, 1.0), (0.2, 0.3, 0.4)))


def brute_point_distance(p: np.ndarray, obs) -> float:
    if isinstance(obs, Cylinder):
        radial = np.hypot(p[0] - obs.center[0], p[1] - obs.center[1]) - obs.radius
        vertical = max(obs.base - p[2], p[2] - obs.base - obs.height)
    else:
        d = np.abs(p - np.asarray(obs.center)) - np.asarray(obs.half_size)
        if np.all(d <= 0):
            return float(d.max())
        return float(np.linalg.norm(np.maximum(d, 0)))
    if radial > 0 and vertical > 0:
        return float(np.hypot(radial, vertical))
    return float(max(radial, vertical))


def test_point_distances_match_brute_force(rng):
    points = rng.uniform([-2, -2, -0.5], [2, 2, 3], (300, 3))
    fast = point_obstacle_distance(points, OBSTACLES)
    brute = np.array([[brute_point_distance(p, o) for o in OBSTACLES] for p in points])
    np.testing.assert_allclose(fast, brute, atol=1e-12)


def test_segment_clearance_matches_dense_sampling(rng):
    payload = rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 2.5], (200, 3))
    uav = payload[:, None, :] + rng.normal(0, 1.0, (200, 2, 3))
    fast = cable_obstacle_clearance(payload, uav, OBSTACLES)
    s = np.linspace(0, 1, 4001)
    points = payload[:, None, None, :] + s[None, None, :, None] * (uav - payload[:, None, :])[:, :, None, :]
    dense = point_obstacle_distance(points, OBSTACLES).min(axis=2)
    cyl = [0, 1]
    # cylinders: never below the truth, exact in most cases (84 % here: closest point on a wall or a
    # cap), above it when the closest point is near a rim (measured: 1 % of random cables by
    # more than 5 cm) -- but a cable that cuts a cylinder is always found (sign exact)
    f, d = fast[..., cyl], dense[..., cyl]
    assert np.all(f >= d - 1e-3)
    assert np.mean(np.abs(f - d) < 1e-3) > 0.8
    assert np.all(f[d < -1e-3] <= 0)
    exact = cable_obstacle_clearance(payload, uav, OBSTACLES, refine=12)[..., cyl]
    np.testing.assert_allclose(exact, d, atol=2e-4)  # 12 golden steps: exact near rims too
    # boxes: 16 samples per cable, within the sampling bound
    length = np.linalg.norm(uav - payload[:, None, :], axis=-1)
    assert np.all(fast[..., 2] - dense[..., 2] <= length / 15 + 1e-6)


def test_no_obstacles_gives_an_empty_table():
    assert cable_obstacle_clearance(np.zeros((4, 3)), np.ones((4, 3, 3)), ()).shape == (4, 3, 0)


def test_broad_phase_is_exact_below_far_and_a_lower_bound_above():
    rng = np.random.default_rng(3)
    obstacles = [Cylinder(center=(float(x), float(y)), radius=0.15, base=0.0, height=2.0)
                 for x, y in rng.uniform(-4, 4, (6, 2))]
    payload = rng.uniform(-3, 3, (500, 3)) * [1, 1, 0.3] + [0, 0, 1]
    uav = payload[:, None] + rng.normal(0, 1, (500, 3, 3)) * [1, 1, 0.2] + [0, 0, 1.2]
    exact = cable_obstacle_clearance(payload, uav, obstacles)
    for far in (0.3, 1.0):
        pruned = cable_obstacle_clearance(payload, uav, obstacles, far=far)
        close = exact <= far
        np.testing.assert_allclose(pruned[close], exact[close], atol=1e-12)
        assert np.all(pruned <= exact + 1e-12)
        assert np.all((pruned[~close] > far) | (pruned[~close] == exact[~close]))
    # one copy alone near each obstacle: nothing is pruned for it
    few = cable_obstacle_clearance(payload[:1], uav[:1], obstacles, far=0.3)
    near = exact[:1] <= 0.3
    np.testing.assert_allclose(few[near], exact[:1][near], atol=1e-12)
