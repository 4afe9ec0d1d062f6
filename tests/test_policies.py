"""Shipped policies load by name and fit the planner of their suite."""

from __future__ import annotations

import pytest

from slung import policies
from slung.errors import SlungError
from slung.families import Suite
from slung.planner.solve import check_options, problem_shape


def test_unknown_name_lists_what_is_shipped():
    with pytest.raises(SlungError, match="shipped"):
        policies.load("no-such-policy")


def test_missing_path_is_a_clear_error(tmp_path):
    with pytest.raises(SlungError, match="does not exist"):
        policies.load(tmp_path / "nothing.pt")


@pytest.mark.parametrize("suite", ["forest-2uav", "forest-3uav", "forest-4uav"])
def test_every_suite_ships_a_warmstart_model_that_fits_its_planner(suite):
    import torch

    torch.set_num_threads(1)
    model = policies.load(f"warmstart-{suite}")
    scenario = Suite.load(suite).scenario("test", 0)
    guess = model.guess(scenario)
    lay = model.layout
    kept = len(guess["kept_obstacles"])
    assert guess["states"].shape == (lay.nodes + 1, lay.nx)
    assert guess["controls"].shape == (lay.nodes, lay.nu)
    assert guess["x"].shape == (lay.nw(kept),) and guess["lam_x"].shape == (lay.nw(kept),)
    assert guess["lam_g"].shape == (lay.ng(kept),)
    # the model plans with the NLP it was trained for (the shipped ones keep the angle-rate rows)
    kw = model.planner_kwargs()
    opts = check_options(kw["options"])
    assert problem_shape(scenario, kept, kw["nodes"], "dual", kw["integrator"], opts) == lay.shape(kept)
    assert opts["angle_rate_rows"] is True


def test_subpackages_are_attributes_of_slung():
    import slung
    import slung.policies as policies

    assert slung.policies is policies and "wind_gust" in slung.envs.DISTURBANCES
    with pytest.raises(AttributeError, match="nothing_here"):
        slung.nothing_here  # noqa: B018


@pytest.mark.parametrize("name", [name for name in policies.available() if name.startswith("track-")])
def test_every_shipped_tracking_policy_acts_in_the_env_it_records(name, sim2_plan):
    """Loaded by name, the policy makes its env (Gymnasium, or PettingZoo per UAV) and its actions
    fit the action space for a few steps, in the analytic backend."""
    import numpy as np
    import torch

    torch.set_num_threads(1)
    policy = policies.load(name)
    env = policy.make_env(scenario="paper-sim2", plan=sim2_plan, backend="analytic")
    if policy.multiagent:
        observations, _ = env.reset(seed=0)
        for _ in range(3):
            actions = policy.act(observations)
            assert all(env.action_space(a).contains(actions[a]) for a in actions)
            observations, *_ = env.step(actions)
    else:
        obs, _ = env.reset(seed=0)
        for _ in range(3):
            action = policy.action(obs)
            assert env.action_space.contains(action) and np.all(np.isfinite(action))
            obs, *_ = env.step(action)
    env.close()
