"""Gymnasium registration of the ``slung`` environments.

Called by ``import slung.envs`` (and ``import slung``). Gymnasium 1.x no longer loads the
``gymnasium.envs`` plugin entry point that pyproject.toml declares (older Gymnasium did), so
without importing slung use Gymnasium's ``module:id`` form, which imports the module first:
``gymnasium.make("slung.envs:slung/Track-v0")``. Entry points are strings so that Minari can
record and re-create the environments.
"""

from __future__ import annotations

ENV_IDS = ("slung/Transport-v0", "slung/Track-v0", "slung/Reach-v0")

_ENTRY = {
    "slung/Transport-v0": ("slung.envs.gym_env:TransportEnv", {"task": "reach"}),
    "slung/Track-v0": ("slung.envs.gym_env:TrackEnv", {}),
    "slung/Reach-v0": ("slung.envs.gym_env:ReachEnv", {}),
}


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent)."""
    import gymnasium

    for env_id, (entry, kwargs) in _ENTRY.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(id=env_id, entry_point=entry, kwargs=dict(kwargs),
                           vector_entry_point=_vector_entry(env_id), disable_env_checker=False)


def _vector_entry(env_id: str) -> str:
    return {"slung/Transport-v0": "slung.envs.registration:make_transport_vector",
            "slung/Track-v0": "slung.envs.registration:make_track_vector",
            "slung/Reach-v0": "slung.envs.registration:make_reach_vector"}[env_id]


def make_transport_vector(num_envs: int = 1, **kwargs):
    """Native vector env of slung/Transport-v0 (reach task unless ``task`` is given)."""
    from slung.envs.vector import TransportVectorEnv

    return TransportVectorEnv(num_envs, **{"task": "reach", **kwargs})


def make_track_vector(num_envs: int = 1, **kwargs):
    """Native vector env of slung/Track-v0."""
    from slung.envs.vector import TransportVectorEnv

    kwargs.pop("task", None)
    return TransportVectorEnv(num_envs, task="track", **kwargs)


def make_reach_vector(num_envs: int = 1, **kwargs):
    """Native vector env of slung/Reach-v0."""
    from slung.envs.vector import TransportVectorEnv

    kwargs.pop("task", None)
    return TransportVectorEnv(num_envs, task="reach", **kwargs)
