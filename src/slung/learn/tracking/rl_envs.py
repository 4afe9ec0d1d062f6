"""The environments PPO trains on: SB3 vector envs of the Gymnasium env, and of the PettingZoo
env through SuperSuit (one vector slot per UAV agent, one policy shared by all).

Centralised: ``gymnasium.make("slung/Track-v0", **options)`` copies, each in a
:class:`~stable_baselines3.common.monitor.Monitor`, in a ``DummyVecEnv`` (one process; the
machine has 2 cores). Multi-agent: SuperSuit's ``MarkovVectorEnv`` per PettingZoo env copy and
``ConcatVecEnv`` over the copies, wrapped for SB3 and in a ``VecMonitor``: the public
:func:`slung.envs.sb3.multiagent_vec_env`, which closes three gaps between SuperSuit 3.11 and
SB3 2.9 (``seed``, ``TimeLimit.truncated`` and the last step's infos).
"""

from __future__ import annotations

from typing import Any, cast

from slung.choices import Task
from slung.errors import ValidationError

ENV_IDS = {"track": "slung/Track-v0", "reach": "slung/Reach-v0"}


def split_options(env_options: dict[str, Any]) -> tuple[Task, dict[str, Any]]:
    """(task, the other options) of gymnasium.make / parallel_env keywords."""
    options = dict(env_options)
    task = options.pop("task", "track")
    if task not in ENV_IDS:
        raise ValidationError("task", f"must be one of {', '.join(ENV_IDS)}, got {task!r}")
    return cast(Task, task), options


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
        from slung.envs.sb3 import multiagent_vec_env

        task, options = split_options(env_options)
        return multiagent_vec_env(n_envs, seed, task=task, **options)
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: Monitor(make_single_env(env_options, False))] * n_envs)
    vec.seed(seed)
    return vec


__all__ = ["ENV_IDS", "make_single_env", "make_vec_env", "split_options"]
