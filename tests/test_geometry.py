"""Obstacle polytopes, cable cuboid poses and the exact distance engine."""

from __future__ import annotations

import numpy as np
import pytest

from slung.model.geometry import Box, Cylinder, DistanceEngine, cable_box_halfspaces, cable_rotation


def test_prism_circumscribes_the_cylinder(rng):
    cyl = Cylinder((0.5, -0.3), 0.2, 1.5, base=0.1)
    prism = cyl.polytope(sides=8)
    theta = rng.uniform(0, 2 * np.pi, 200)
    rim = np.stack([0.5 + 0.2 * np.cos(theta), -0.3 + 0.2 * np.sin(theta), rng.uniform(0.1, 1.6, 200)], 1)
    assert prism.contains(rim, tol=1e-12).all()
    outside = np.array([[0.5 + 0.2 / np.cos(np.pi / 8) + 1e-6, -0.3, 1.0], [0.5, -0.3, 1.61]])
    assert not prism.contains(outside).any()


def test_rotation_takes_e3_onto_the_cable(rng):
    v = rng.normal(size=(50, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.1
    eta = v / np.linalg.norm(v, axis=1, keepdims=True)
    R = cable_rotation(eta)
    np.testing.assert_allclose(R @ np.array([0, 0, 1.0]), eta, atol=1e-12)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_distance_engine_against_hand_geometry():
    cyl = Cylinder((1.0, 0.0), 0.15, 2.0)
    engine = DistanceEngine([1.0], 0.1, 0.05, [cyl, Box((-1.0, 0.0, 0.5), (0.1, 0.1, 0.5))])
    # a vertical cable from the payload at the origin: a box |x|,|y| <= 0.1, z in [-0.05, 1.05]
    d = engine.distances(np.zeros((1, 3)), np.array([[[0.0, 0.0, 1.0]]]))[0, 0]
    assert d[0] == pytest.approx(1.0 - 0.15 - 0.1, abs=1e-6)
    assert d[1] == pytest.approx(1.0 - 0.1 - 0.1, abs=1e-6)
    inside = engine.distances(np.array([[1.0, 0.0, 0.5]]), np.array([[[0.0, 0.0, 1.0]]]))[0, 0, 0]
    assert inside < 0


def test_cable_box_halfspaces_cover_payload_and_uav():
    box = cable_box_halfspaces(1.5, 0.2, 0.1)
    assert box.contains(np.array([[0, 0, 0.0], [0, 0, 1.5], [0.2, -0.2, -0.1]]), tol=1e-12).all()
    assert not box.contains(np.array([[0, 0, 1.61]])).any()
