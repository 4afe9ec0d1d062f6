"""A few copies' observations as one affine map (:mod:`slung.envs.observe_affine`) equal the
layout's own assembly to the bit, for both layouts and every optional part, and the env falls
back to the assembly where the map does not apply (many copies, a non-finite state)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from slung.envs import observe
from slung.envs.observe_affine import FEW_COPIES, AffineObservation


def _snap(rng, B: int, n: int) -> SimpleNamespace:
    return SimpleNamespace(payload=rng.normal(size=(B, 3)), payload_vel=rng.normal(size=(B, 3)),
                           uav=rng.normal(size=(B, n, 3)), uav_vel=rng.normal(size=(B, n, 3)),
                           tension=rng.uniform(0, 30, (B, n)))


@pytest.mark.parametrize("agents", [False, True])
@pytest.mark.parametrize(("n", "track", "thrust", "integral"),
                         [(2, True, True, True), (3, True, False, False), (3, False, False, False), (6, True, True, False)])
def test_the_affine_map_is_the_assembly_to_the_bit(agents, n, track, thrust, integral):
    rng = np.random.default_rng(n + 10 * agents)
    B, K, L, weight = 3, 2, 3, 2.943
    goal = rng.normal(size=3)
    layout = AffineObservation(agents, n, goal, K, L, track, thrust, integral)
    assert set(np.unique(layout.A)) <= {-1.0, 0.0, 1.0}  # what makes the product exact
    for _ in range(20):
        snap, elapsed = _snap(rng, B, n), rng.uniform(0, 1, B)
        rows = rng.normal(size=(B, observe.track_row_size(n, L, thrust))) * 5 if track else None
        integral_term = rng.normal(size=(B, 3)) if integral else None
        slot_values = rng.normal(size=(B, n, 4 * K) if agents else (B, 4 * K)).astype(np.float32)
        pieces = None
        if track:
            pieces = observe.track_pieces(rows, n, L, thrust)
            if integral:
                pieces["payload_integral"] = integral_term
        slots = lambda points, times, v=slot_values: v.reshape(len(points), -1)  # noqa: E731 - stands for ObstacleSlots
        assemble = observe.per_agent if agents else observe.centralised
        want = assemble(snap, goal, weight, (), K, elapsed, pieces, slots)
        got = layout(layout.inputs(snap, weight, elapsed, rows, integral_term), slot_values)
        assert got.dtype == np.float32 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)


def test_the_map_bounds_as_the_assembly_does():
    rng = np.random.default_rng(0)
    layout = AffineObservation(False, 3, np.zeros(3), 1, 1, False)
    snap = _snap(rng, 1, 3)
    snap.payload[0, 0] = 1e6
    got = layout(layout.inputs(snap, 1.0, np.zeros(1)), np.zeros((1, 4), np.float32))
    assert got[0, 0] == observe.OBS_BOUND and np.abs(got).max() <= observe.OBS_BOUND


def _env(copies: int, **options):
    from slung import Scenario
    from slung.envs.episodes import Episodes

    return Episodes(Scenario.load("paper-sim2"), num=copies, action="residual-tracker-integral", **options)


def test_the_env_takes_the_map_for_a_few_copies_and_the_assembly_otherwise():
    from slung.envs.config import EnvConfig

    config = EnvConfig(observe_integral=True, sensor_noise_pos=0.01)
    rng = np.random.default_rng(1)
    few, many = _env(2, config=config), _env(FEW_COPIES + 1, config=config)
    for ep in (few, many):
        ep.reset(rng)
    assert few._affine_inputs(False) is not None and many._affine_inputs(False) is None
    for agents in (False, True):
        obs = few.agent_observations() if agents else few.observation()
        assemble = observe.per_agent if agents else observe.centralised
        slots = observe.ObstacleSlots(2 * (few.n if agents else 1), few.obstacles, few.config.obstacles_observed)
        want = assemble(few.core.observed, few.goal, few.weight, few.obstacles, few.config.obstacles_observed,
                        few._elapsed(), few._track_pieces(), slots, few.core.obstacle_times())
        np.testing.assert_array_equal(obs, want)
    few.core.observed.payload[0, 0] = np.nan  # a diverged copy: the assembly bounds it entry by entry
    assert few._affine_inputs(False) is None
    obs = few.observation()
    assert np.isfinite(obs).all() and obs[0, 0] == 0.0 and obs[1, 0] != 0.0
