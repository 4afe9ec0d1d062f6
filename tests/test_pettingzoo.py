"""The PettingZoo ParallelEnv: PettingZoo's own tests for both tasks and backends."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

import slung.envs
from slung import SlungError, ValidationError

BACKENDS = ["analytic", "mujoco"]
TASKS = ["track", "reach"]


@pytest.fixture(scope="module")
def plan(sim2_plan):
    return sim2_plan  # tests/conftest.py: planned once per test session


def options(task: str, backend: str, plan, **kw) -> dict:
    return {"task": task, "backend": backend, **({"plan": plan} if task == "track" else {}), **kw}


@pytest.mark.parametrize("action", ["force", "setpoint"])
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("task", TASKS)
def test_parallel_api_test(task, backend, action, plan):
    env = slung.envs.parallel_env(**options(task, backend, plan, action=action))
    parallel_api_test(env, num_cycles=1000)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("task", TASKS)
def test_parallel_seed_test(task, backend, plan):
    parallel_seed_test(lambda: slung.envs.parallel_env(**options(task, backend, plan)), num_cycles=200)


@pytest.mark.parametrize("task", TASKS)
def test_aec_api_test_of_the_converted_env(task, plan):
    # the AEC test checks dtypes, bounds and bool types that parallel_api_test does not
    api_test(parallel_to_aec(slung.envs.parallel_env(**options(task, "analytic", plan))), num_cycles=200)


def test_agents_spaces_and_state(plan):
    env = slung.envs.parallel_env(**options("track", "analytic", plan))
    obs, infos = env.reset(seed=0)
    assert env.agents == ["uav_0", "uav_1", "uav_2"] == list(obs) == list(infos)
    assert env.state().shape == env.state_space.shape and env.state().dtype == np.float32
    for agent in env.agents:
        assert env.observation_space(agent).contains(obs[agent])
        assert env.action_space(agent).shape == (3,)
    setpoint = slung.envs.parallel_env(**options("reach", "analytic", plan, action="setpoint"))
    assert setpoint.action_space("uav_0").shape == (6,)


def test_expert_actions_deliver_the_payload(plan):
    env = slung.envs.parallel_env(**options("track", "mujoco", plan))
    env.reset(seed=0)
    infos = {}
    while env.agents:
        _, rewards, terms, truncs, infos = env.step(env.expert_actions())
        assert len(set(rewards.values())) == 1  # one team reward
    assert all(truncs.values()) and not any(terms.values())
    assert infos["uav_0"]["payload_error"] < 0.05


def test_bad_joint_actions(plan):
    env = slung.envs.parallel_env(**options("reach", "analytic", plan))
    env.reset(seed=0)
    actions = {a: np.zeros(3, np.float32) for a in env.agents}
    with pytest.raises(ValidationError, match="missing"):
        env.step({"uav_0": actions["uav_0"]})
    with pytest.raises(ValidationError, match="unknown agents"):
        env.step({**actions, "uav_9": np.zeros(3, np.float32)})
    with pytest.raises(ValidationError, match=r"shape \(3,\)") as info:
        env.step({**actions, "uav_1": np.zeros(4, np.float32)})
    assert info.value.field == "actions['uav_1']"
    actions["uav_1"] = np.array([np.nan, 0, 0], np.float32)
    with pytest.raises(ValidationError, match="NaN"):
        env.step(actions)
    env2 = slung.envs.parallel_env(**options("reach", "analytic", plan, time_limit=0.04))
    env2.reset(seed=0)
    zero = {a: np.zeros(3, np.float32) for a in env2.agents}
    while env2.agents:
        env2.step(zero)
    with pytest.raises(SlungError, match="reset"):
        env2.step(zero)


def _per_agent_spelled_out(snap, goal, weight, near, elapsed, track):
    """The per-agent layout of slung.envs.observe's docstring, agent by agent (float32)."""
    B, n = snap.uav.shape[:2]
    rows = []
    for i in range(n):
        others = [(i + j) % n for j in range(1, n)]
        parts = [snap.uav[:, i] - snap.payload, snap.uav_vel[:, i], snap.payload - goal, snap.payload_vel,
                 snap.tension[:, i:i + 1] / weight,
                 (snap.uav[:, others] - snap.uav[:, i:i + 1]).reshape(B, -1), snap.uav_vel[:, others].reshape(B, -1),
                 near[:, i], elapsed[:, None],
                 track["uav_pos"][:, i] - snap.uav[:, i], track["uav_vel"][:, i],
                 (track["payload_ahead"] - snap.payload[:, None]).reshape(B, -1), track["uav_thrust"][:, i],
                 track["payload_integral"]]
        rows.append(np.concatenate(parts, axis=-1))
    return np.stack(rows, axis=1).astype(np.float32)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_per_agent_observations_follow_the_documented_layout(n):
    from types import SimpleNamespace

    from slung.envs.observe import agent_size, per_agent

    rng = np.random.default_rng(n)
    B, L, K = 2, 3, 2
    snap = SimpleNamespace(uav=rng.normal(size=(B, n, 3)), uav_vel=rng.normal(size=(B, n, 3)),
                           payload=rng.normal(size=(B, 3)), payload_vel=rng.normal(size=(B, 3)),
                           tension=rng.uniform(1, 5, (B, n)))
    track = {"payload_ahead": rng.normal(size=(B, L, 3)), "uav_pos": rng.normal(size=(B, n, 3)),
             "uav_vel": rng.normal(size=(B, n, 3)), "uav_thrust": rng.normal(size=(B, n, 3)),
             "payload_integral": rng.normal(size=(B, 3))}
    near = rng.normal(size=(B, n, 4 * K)).astype(np.float32)
    slots = lambda points, times: near.reshape(B * n, -1)  # noqa: E731 - stands for ObstacleSlots
    goal, elapsed = rng.normal(size=3), rng.uniform(0, 1, B)
    got = per_agent(snap, goal, 9.81, (), K, elapsed, track, slots)
    assert got.shape == (B, n, agent_size(n, K, L, True, True, True)) and got.dtype == np.float32
    np.testing.assert_array_equal(got, _per_agent_spelled_out(snap, goal, 9.81, near, elapsed, track))
