"""The environments PPO trains on: SB3 vector envs of the Gymnasium env, and of the PettingZoo
env through SuperSuit (one vector slot per UAV agent, one policy shared by all).

Centralised: ``gymnasium.make("slung/Track-v0", **options)`` copies, each in a
:class:`~stable_baselines3.common.monitor.Monitor`, in a ``DummyVecEnv`` (one process; the
machine has 2 cores). Multi-agent: SuperSuit's ``MarkovVectorEnv`` per PettingZoo env copy and
``ConcatVecEnv`` over the copies, wrapped for SB3 and in a ``VecMonitor``. The copies are built
here rather than cloudpickled from one env as ``supersuit.concat_vec_envs_v1`` does, and three
gaps between SuperSuit 3.11 and SB3 2.9 are closed: ``seed`` (SuperSuit's wrapper has none),
``TimeLimit.truncated`` in the infos (PPO then bootstraps the value at the time limit) and the
last step's infos (SuperSuit overwrites them with the next episode's reset infos).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slung.errors import ValidationError

ENV_IDS = {"track": "slung/Track-v0", "reach": "slung/Reach-v0"}


def split_options(env_options: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """(task, the other options) of gymnasium.make / parallel_env keywords."""
    options = dict(env_options)
    task = options.pop("task", "track")
    if task not in ENV_IDS:
        raise ValidationError("task", f"must be one of {', '.join(ENV_IDS)}, got {task!r}")
    return task, options


def make_single_env(env_options: dict[str, Any], multiagent: bool):
    """One env of the options: the Gymnasium env, or the PettingZoo env (``multiagent``)."""
    task, options = split_options(env_options)
    if multiagent:
        from slung.envs import parallel_env

        return parallel_env(task=task, **options)
    import gymnasium

    import slung.envs  # noqa: F401 - registers the ids

    return gymnasium.make(ENV_IDS[task], **options)


def make_vec_env(env_options: dict[str, Any], n_envs: int, multiagent: bool, seed: int):
    """The SB3 VecEnv PPO trains on (module docstring); copy i first resets with seed + i."""
    if multiagent:
        from stable_baselines3.common.vec_env import VecMonitor
        from supersuit.vector import ConcatVecEnv

        markov = _markov_env()
        vec = VecMonitor(_sb3_wrapper()(ConcatVecEnv([lambda: markov(make_single_env(env_options, True))] * n_envs)))
    else:
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv

        vec = DummyVecEnv([lambda: Monitor(make_single_env(env_options, False))] * n_envs)
    vec.seed(seed)
    return vec


def _markov_env():
    from supersuit.vector import MarkovVectorEnv

    class FinalInfoMarkovVectorEnv(MarkovVectorEnv):
        # SuperSuit merges the reset infos into the infos of an episode's last step, which
        # hides its termination and tracking figures; returning no reset infos keeps them
        def reset(self, seed=None, options=None):
            obs, _ = super().reset(seed=seed, options=options)
            return obs, [{} for _ in range(self.num_envs)]

    return FinalInfoMarkovVectorEnv


def _sb3_wrapper():
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeededSB3VecEnv(SB3VecEnvWrapper):
        def seed(self, seed: int | None = None) -> list[None]:
            if seed is not None:  # later resets go on from each copy's generator
                self.venv.reset(seed=seed)
            return [None] * self.num_envs

        def get_attr(self, attr_name: str, indices=None) -> list:
            if attr_name == "render_mode":  # SuperSuit's ConcatVecEnv has no get_attr
                return [None] * self.num_envs
            return super().get_attr(attr_name, indices)

        def step_wait(self):
            obs, rewards, terminations, truncations, infos = self.venv.step_wait()
            for info, term, trunc in zip(infos, terminations, truncations):
                if trunc and not term:
                    info["TimeLimit.truncated"] = True
            return obs, rewards, np.logical_or(terminations, truncations), infos

    return SeededSB3VecEnv


__all__ = ["ENV_IDS", "make_single_env", "make_vec_env", "split_options"]
