"""A user's script: what the type checker should accept with slung's own annotations."""
from __future__ import annotations

import gymnasium
import numpy as np

import slung
import slung.envs

env = gymnasium.make("slung/Track-v0", scenario="paper-sim2", backend="mujoco")
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

track = slung.envs.TrackEnv(scenario="paper-sim2", backend="analytic", disturbances="default", time_limit=2.0)
o, i = track.reset(seed=1)
o2, r, term, trunc, info2 = track.step(np.zeros(track.action_space.shape, np.float32))
total: float = r
done: bool = term or trunc
first: np.ndarray = o2

pz = slung.envs.parallel_env(scenario="paper-sim2", task="track", backend="analytic", action="force")
observations, infos = pz.reset(seed=0)
actions = {a: pz.action_space(a).sample() for a in pz.agents}
observations, rewards, terms, truncs, infos = pz.step(actions)
team: float = sum(rewards.values())

scenario = slung.Scenario.load("paper-sim2")
plan = slung.plan(scenario)
t_end: float = plan.t_final
