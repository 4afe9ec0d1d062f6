"""A few copies' observations as one affine map (:mod:`slung.envs.observe_affine`) equal the
layout's own assembly to the bit, for both layouts and every optional part, and the env falls
back to the assembly where the map does not apply (many copies, a non-finite state); the
tracker's thrusts as a map of the same rows (:mod:`slung.envs.tracker_affine`) equal the
tracker's to rounding."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from slung.envs import observe
from slung.envs.observe_affine import FEW_COPIES, AffineObservation
from slung.envs.tracker_affine import AffineTrackerBase


def _step_rows(elapsed: np.ndarray, rows: np.ndarray | None) -> np.ndarray:
    """The elapsed fractions (B,) and the plan's rows (B, W) (None: no track task) as one input block."""
    return elapsed[:, None] if rows is None else np.concatenate([elapsed[:, None], rows], axis=1)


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
        got = layout(layout.inputs(snap, weight, _step_rows(elapsed, rows), integral_term), slot_values)
        assert got.dtype == np.float32 and got.shape == want.shape
        np.testing.assert_array_equal(got, want)


def test_the_map_bounds_as_the_assembly_does():
    rng = np.random.default_rng(0)
    layout = AffineObservation(False, 3, np.zeros(3), 1, 1, False)
    snap = _snap(rng, 1, 3)
    snap.payload[0, 0] = 1e6
    got = layout(layout.inputs(snap, 1.0, _step_rows(np.zeros(1), None)), np.zeros((1, 4), np.float32))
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
    few._version += 1  # (a new state: the env's caches are per state, and only step and reset make one)
    assert few._affine_inputs(False) is None
    obs = few.observation()
    assert np.isfinite(obs).all() and obs[0, 0] == 0.0 and obs[1, 0] != 0.0


@pytest.mark.parametrize("integral", [False, True])
def test_the_tracker_base_as_a_map_is_the_tracker_to_rounding(integral):
    from slung import Scenario
    from slung.control import Reference
    from slung.control.tracker import PlanTracker
    from slung.envs.scenarios import plan_for

    scenario = Scenario.load("paper-sim2")
    tracker = PlanTracker(Reference.from_plan(plan_for(scenario), 0.02, 1.0))
    n, weight = scenario.system.n, 2.943
    layout = AffineObservation(False, n, np.zeros(3), 2, 3, True, False, integral)
    base = AffineTrackerBase(tracker, layout, weight, integral)
    rng = np.random.default_rng(3)
    for _ in range(10):
        snap, k = _snap(rng, 3, n), rng.integers(-2, tracker.reference.steps + 5, 3)
        term = rng.normal(size=(3, 3))
        rows = rng.normal(size=(3, observe.track_row_size(n, 3, False)))
        z = layout.inputs(snap, weight, _step_rows(rng.uniform(0, 1, 3), rows), term / weight if integral else None)
        want = tracker(k, snap.uav, snap.uav_vel, snap.payload, snap.payload_vel)
        if integral:
            want = want + term[:, None]
        np.testing.assert_allclose(base(k, z), want, rtol=0, atol=1e-12)


def test_the_env_s_base_through_the_map_is_the_tracker_s():
    from slung.envs.config import EnvConfig

    ep = _env(2, config=EnvConfig(observe_integral=True, sensor_noise_pos=0.01))
    ep.reset(np.random.default_rng(4))
    ep.step(np.random.default_rng(5).uniform(-1, 1, (2, ep.n * 3)))
    got = ep._residual_base()
    assert ep._base_map is not None  # the map was taken
    s = ep.core.observed
    force = ep.tracker(ep.core.step_index, s.uav, s.uav_vel, s.payload, s.payload_vel) + ep.integral_now()[:, None]
    np.testing.assert_allclose(got, ep.core.force_to_action(force), rtol=0, atol=1e-12)


def test_radial_gains_are_not_a_map():
    from slung import Scenario
    from slung.control import Reference
    from slung.control.tracker import PlanTracker, TrackerGains
    from slung.envs.scenarios import plan_for

    tracker = PlanTracker(Reference.from_plan(plan_for(Scenario.load("paper-sim2")), 0.02, 1.0),
                          TrackerGains(kp_cable_radial=1.0))
    assert not tracker.plain
    with pytest.raises(ValueError, match="radial or across"):
        AffineTrackerBase(tracker, AffineObservation(False, 3, np.zeros(3), 2, 3, True), 1.0, False)


def test_an_absurd_state_is_left_to_the_assembly():
    ep = _env(1)
    ep.reset(np.random.default_rng(6))
    ep.core.observed.uav[0, 1, 2] = 1e200  # finite, but products of it may overflow
    ep._version += 1
    assert ep._affine_inputs(False) is None
    obs = ep.observation()
    assert np.isfinite(obs).all() and np.abs(obs).max() <= observe.OBS_BOUND


def test_the_step_table_and_its_fallback_give_the_same_rows(monkeypatch):
    import slung.envs.episodes as episodes_module
    from slung.envs.config import EnvConfig

    config = EnvConfig(observe_integral=True)
    tabled, built = _env(2, config=config), _env(2, config=config)
    for ep in (tabled, built):
        ep.reset(np.random.default_rng(7))
    tabled._step_rows()  # its table made before the limit drops
    monkeypatch.setattr(episodes_module, "STEP_TABLE_MAX", 0)  # the second env puts its rows together
    action = np.zeros((2, tabled.n * 3))
    for _ in range(3):
        np.testing.assert_array_equal(tabled.observation(), built.observation())
        np.testing.assert_array_equal(tabled.agent_observations(), built.agent_observations())
        tabled.step(action)
        built.step(action)
    assert tabled._step_cache[1] is not None and built._step_cache[1] is None
