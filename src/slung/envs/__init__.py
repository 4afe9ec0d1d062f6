"""Gymnasium and PettingZoo environments of the transport task.

Ids (namespace ``slung``): ``slung/Track-v0`` (follow a plan), ``slung/Reach-v0`` (deliver the
payload, no reference) and ``slung/Transport-v0`` (either, ``task=``; reach by default).
``slung.envs.parallel_env(...)`` is the PettingZoo version, one agent per UAV;
:mod:`slung.envs.sb3` holds the stable-baselines3 vector envs (the batched fast path, the native
vector env for SB3, the multi-agent one). Reference: ``docs/environments.md``.
"""

from slung.envs.config import DISTURBANCES, PUSH, EnvConfig
from slung.envs.gym_env import ReachEnv, TrackEnv, TransportEnv
from slung.envs.pettingzoo_env import TransportParallelEnv, parallel_env
from slung.envs.registration import ENV_IDS, register_envs
from slung.envs.scenarios import clear_plan_cache, plan_cache_dir
from slung.envs.vector import TransportVectorEnv

register_envs()

__all__ = ["DISTURBANCES", "PUSH", "ENV_IDS", "EnvConfig", "ReachEnv", "TrackEnv", "TransportEnv", "TransportParallelEnv",
           "TransportVectorEnv", "clear_plan_cache", "parallel_env", "plan_cache_dir", "register_envs"]
