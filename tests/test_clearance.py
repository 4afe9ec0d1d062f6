"""The safety guard's check (slung.closedloop.clearance): the cable cuboids against the
obstacles where an estimate puts them, measured as slung.verify measures them."""

from __future__ import annotations

import numpy as np
import pytest

import slung
from slung.closedloop.clearance import BodyCheck, ObstacleTrack
from slung.model.geometry import Box, Cylinder, DistanceEngine
from slung.model.system import cable_directions


def _world():
    sc = slung.Scenario.load("paper-sim1")
    obstacles = (Cylinder((1.0, 0.2), 0.3, 2.0, velocity=(0.3, -0.1, 0.0)),
                 Cylinder((2.5, -0.4), 0.25, 1.2, base=0.5),
                 Box((1.8, 1.0, 1.0), (0.3, 0.2, 0.6), velocity=(0.0, -0.2, 0.05)))
    return sc.replace(obstacles=obstacles)


def _random_states(sc, count: int, seed: int) -> np.ndarray:
    """Coordinates (count, nq): payloads around the obstacles, cables tilted up to 40 deg."""
    rng = np.random.default_rng(seed)
    q = np.tile(sc.start.q(), (count, 1))
    q[:, :3] = rng.uniform([0.0, -1.2, 0.0], [3.2, 1.5, 1.8], size=(count, 3))
    q[:, 3:] = rng.uniform(-0.7, 0.7, size=(count, q.shape[1] - 3))
    return q


def test_the_check_is_exact_near_the_obstacles_and_a_lower_bound_beyond():
    """Against MuJoCo's exact cuboid distances with every obstacle where the track puts it (a
    track whose velocities differ from the obstacles' own): equal wherever the clearance is below
    0.3 m (contacts included), never above it elsewhere."""
    sc = _world()
    sys = sc.system
    believed = np.array([[0.1, 0.2, 0.0], [0.0, 0.0, 0.0], [-0.3, 0.0, 0.0]])
    track = ObstacleTrack(sc.obstacles, believed, known=False)
    track.observe(0.5, tuple(o.at(0.5) for o in sc.obstacles))  # measured once: the belief stays
    times = np.linspace(0.0, 4.0, 400)
    q = _random_states(sc, len(times), 3)
    check = BodyCheck(sys, sc.body, sc.obstacles)
    got = check.pairs(track, times, q)

    payload, alpha, beta = sys.unpack_q(q)
    eta = cable_directions(alpha, beta)
    moved = track.at(times)  # (T, m, 3) reference points
    exact = np.empty_like(got)
    for t in range(len(times)):
        obstacles = tuple(_placed(o, moved[t, k]) for k, o in enumerate(sc.obstacles))
        engine = DistanceEngine(sys.cable_length, sc.body.half_width, sc.body.end_margin, obstacles)
        exact[t] = engine.distances(payload[t:t + 1], eta[t:t + 1])[0]
    near = exact < 0.3
    assert near.sum() > 50 and (exact < 0).sum() > 5, "the sample must hold contacts and near misses"
    np.testing.assert_allclose(got[near], exact[near], atol=1e-9)
    assert np.all(got[~near] <= exact[~near] + 1e-4)
    assert check(track, times, q) == pytest.approx(got.min(axis=(1, 2)))


def _placed(obstacle, point: np.ndarray):
    """``obstacle`` standing still with its reference point at ``point`` (3,)."""
    if isinstance(obstacle, Box):
        return Box(tuple(point), obstacle.half_size)
    return Cylinder((point[0], point[1]), obstacle.radius, obstacle.height, base=point[2])


def test_the_lower_bound_holds_for_every_pair():
    """The vectorised phase alone never reports more clearance than there is (a lower bound
    above the truth would let the guard fly into an obstacle); every contact is sent on to the
    exact phase (penetration depths are MuJoCo's estimate, not bounded)."""
    sc = _world()
    sys = sc.system
    track = ObstacleTrack(sc.obstacles, np.array([o.velocity for o in sc.obstacles]), known=True)
    times = np.linspace(0.0, 3.0, 300)
    q = _random_states(sc, len(times), 7)
    payload, alpha, beta = sys.unpack_q(q)
    eta = cable_directions(alpha, beta)
    bound = BodyCheck(sys, sc.body, sc.obstacles).lower_bound(payload, eta, track.shifts(times))
    exact = sc.distance_engine().distances(payload, eta, times=times)
    clear = exact > 0
    assert clear.sum() > 100 and (~clear).sum() > 5
    assert np.all(bound[clear] <= exact[clear] + 1e-4)
    assert np.all(bound[~clear] < 0.3)
    assert np.median(exact - bound) < 0.15  # and a useful one: within the cuboid's corner slack


def test_no_obstacles_is_far():
    sc = slung.Scenario.load("paper-sim1").replace(obstacles=())
    track = ObstacleTrack((), np.zeros((0, 3)), known=True)
    out = BodyCheck(sc.system, sc.body, ())(track, np.zeros(3), np.tile(sc.start.q(), (3, 1)))
    assert out.shape == (3,) and np.all(out >= 1.0)
