"""The one file format of every learned tracking policy (behaviour cloning, PPO; centralised or
one shared per-UAV policy).

    tp = TrackingPolicy.load("policies/track-ppo-forest-3uav.pt")  # or slung.policies.load(name)
    env = tp.make_env(scenario=..., plan=...)                 # the env it acts in (+ options)
    action = tp.action(obs)                                   # (dim,) -> (act,) float32 in [-1, 1]
    action, _ = tp.predict(obs)                               # the same, SB3's predict signature
    model = PPO("MlpPolicy", env, policy_kwargs=tp.policy_kwargs())
    model.policy.load_state_dict(tp.policy.state_dict())      # PPO starts from this policy

A :class:`TrackingPolicy` is a stable-baselines3 ``ActorCriticPolicy`` (whose features
extractor is a fixed observation normaliser, :class:`ObsNormaliser`, so the statistics travel
in the state dict) plus what is needed to act with it again: ``env_kwargs`` (task, backend,
action mode and the EnvConfig fields that fix the observation layout and the action meaning),
``multiagent`` (the policy acts per UAV in the PettingZoo env), sizes, and the model ``card``
(command, seed, data, hyperparameters, train_seconds, curves, metrics).

The file is one ``.pt`` (torch, ``weights_only`` loadable) written atomically, tagged with
:data:`FORMAT` and :data:`FORMAT_VERSION`.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from slung.errors import SlungError, ValidationError
from slung.infra._reduce import clip
from slung.infra.atomic import atomic_write
from slung.learn.torch_files import read_torch_file
from slung.learn.tracking.inference import (
    CLAMP,
    NumpyForward,
    actor_tensors,
    numpy_forward,
    tensors_version,
)

FORMAT = "slung-tracking-policy"
FORMAT_VERSION = 1
ALGOS = ("bc", "ppo", "dagger")
ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}
# EnvConfig fields that fix the observation layout or what an action means: a policy records
# them so that the env it acts in is the env it was trained in
ENV_CONFIG_KEYS = ("control_dt", "lookahead", "obstacles_observed", "obstacle_slots", "setpoint_pos_range",
                   "setpoint_vel_range", "residual_scale", "integral_gain", "integral_limit", "observe_integral",
                   "residual_in_hold")
# what a policy file that does not record a key was trained with (files written before the key)
ENV_CONFIG_BEFORE = {"obstacle_slots": "nearest"}
DEFAULT_NET = {"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "activation": "tanh", "log_std_init": -1.0,
               "use_sde": False}


class ObsNormaliser(BaseFeaturesExtractor):
    """Features = (obs - mean) / std, clipped to +-10; mean and std (dim,) are buffers, set
    from data by :meth:`fit` and kept in the state dict (zeros / ones until then)."""

    mean: torch.Tensor  # buffers, registered in __init__
    std: torch.Tensor

    def __init__(self, observation_space: spaces.Box) -> None:
        dim = int(np.prod(observation_space.shape))
        super().__init__(observation_space, features_dim=dim)
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, obs: np.ndarray, floor: float = 1e-3) -> None:
        """Statistics from observations (N, dim); a constant feature keeps scale ``floor``."""
        obs = np.asarray(obs, dtype=np.float64).reshape(-1, self.features_dim)
        self.mean.copy_(torch.as_tensor(obs.mean(axis=0), dtype=torch.float32))
        self.std.copy_(torch.as_tensor(np.maximum(obs.std(axis=0), floor), dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.clamp((obs.flatten(1) - self.mean) / self.std, -CLAMP, CLAMP)


def check_net(net: dict[str, Any]) -> dict[str, Any]:
    """A network spec ``{"net_arch": {"pi": [..], "vf": [..]}, "activation", "log_std_init",
    "use_sde"}`` (missing keys from :data:`DEFAULT_NET`), validated, JSON-safe. ``use_sde``:
    SB3's generalised state-dependent exploration (noise from the actor's last hidden layer
    times a noise matrix resampled every few steps: smooth in time)."""
    net = {**DEFAULT_NET, **net}
    arch = net["net_arch"]
    if isinstance(arch, list):
        arch = {"pi": list(arch), "vf": list(arch)}
    if not (isinstance(arch, dict) and set(arch) == {"pi", "vf"}
            and all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for k in arch for h in arch[k])):
        raise ValidationError("net_arch", f"needs positive layer sizes, a list or {{'pi': [..], 'vf': [..]}}, got {arch!r}")
    if net["activation"] not in ACTIVATIONS:
        raise ValidationError("activation", f"must be one of {', '.join(ACTIVATIONS)}, got {net['activation']!r}")
    return {"net_arch": {k: [int(h) for h in arch[k]] for k in ("pi", "vf")}, "activation": net["activation"],
            "log_std_init": float(net["log_std_init"]), "use_sde": bool(net["use_sde"])}


def policy_kwargs(net: dict[str, Any]) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of a network spec (for ``PPO("MlpPolicy", env, policy_kwargs=...,
    use_sde=net["use_sde"])``: SB3 passes ``use_sde`` to the policy itself)."""
    net = check_net(net)
    return {"net_arch": net["net_arch"], "activation_fn": ACTIVATIONS[net["activation"]],
            "log_std_init": net["log_std_init"], "features_extractor_class": ObsNormaliser}


def build_policy(obs_size: int, act_size: int, net: dict[str, Any]) -> ActorCriticPolicy:
    """A fresh SB3 policy on Box(obs_size) -> Box(-1, 1, act_size)."""
    obs_space = spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
    act_space = spaces.Box(-1.0, 1.0, (act_size,), np.float32)
    return ActorCriticPolicy(obs_space, act_space, lambda _: 0.0, use_sde=check_net(net)["use_sde"], **policy_kwargs(net))


def env_kwargs_of(task: str, backend: str, action: str, config) -> dict[str, Any]:
    """The ``env_kwargs`` a policy records: task, backend, action and :data:`ENV_CONFIG_KEYS`
    of the EnvConfig ``config`` it was trained with (JSON-safe)."""
    out: dict[str, Any] = {"task": task, "backend": backend, "action": action}
    for key in ENV_CONFIG_KEYS:
        if hasattr(config, key):
            value = getattr(config, key)
            out[key] = list(value) if isinstance(value, tuple) else value
    return out


@dataclass
class TrackingPolicy:
    """A learned tracking policy (see the module docstring).

    Attributes:
        policy: the SB3 ``ActorCriticPolicy`` (observation Box(obs_size), action Box(-1, 1, act_size)).
        algo: "bc" or "ppo".
        multiagent: True: one shared policy per UAV on the PettingZoo env (obs per agent).
        env_kwargs: keywords to make the env again (task, backend, action, EnvConfig fields).
        net: the network spec (:func:`check_net`) the policy was built from.
        card: model card fields (command, seed, data, hyperparameters, train_seconds, curves, metrics).
        numpy_inference: True computes the deterministic action in numpy
            (:mod:`~slung.learn.tracking.inference`; torch's per-call overhead is most of a
            batch-1 call), False always through torch.
    """

    policy: ActorCriticPolicy
    algo: str
    multiagent: bool
    env_kwargs: dict[str, Any]
    net: dict[str, Any]
    card: dict[str, Any] = field(default_factory=dict)
    numpy_inference: bool = True
    _forward: NumpyForward | None = field(default=None, init=False, repr=False, compare=False)
    _forward_key: tuple[Any, tuple[torch.Tensor, ...], tuple[int, ...]] | None = field(
        default=None, init=False, repr=False, compare=False)  # (the policy, its actor's tensors, their versions)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValidationError("algo", f"must be one of {', '.join(ALGOS)}, got {self.algo!r}")
        self.net = check_net(self.net)
        self.policy.set_training_mode(False)

    @property
    def obs_size(self) -> int:
        """Observation length (per agent when ``multiagent``)."""
        shape = self.policy.observation_space.shape
        assert shape is not None  # a Box space
        return int(shape[0])

    @property
    def act_size(self) -> int:
        """Action length (per agent when ``multiagent``)."""
        shape = self.policy.action_space.shape
        assert shape is not None  # a Box space
        return int(shape[0])

    def policy_kwargs(self) -> dict[str, Any]:
        """SB3 ``policy_kwargs`` that build this policy's architecture (with ``use_sde=self.net["use_sde"]``)."""
        return policy_kwargs(self.net)

    # ---- acting -------------------------------------------------------------------------------
    def predict(self, observation: np.ndarray, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """Stable-baselines3's ``predict``: ``(action, state)`` with the action of :meth:`action`
        and ``state`` None (the policy has no memory; ``state`` and ``episode_start`` are
        accepted and unused), so that ``evaluate_policy(policy, env)`` runs."""
        return self.action(observation, deterministic), None

    def action(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """Actions for observations: (obs_size,) -> (act_size,), (B, obs_size) -> (B, act_size)
        (multiagent: B = n agents), float32 clipped to [-1, 1]. ``deterministic``: the mean
        action, else a sample of the Gaussian."""
        x, size = np.asarray(obs, dtype=np.float32), self.obs_size
        if x.ndim not in (1, 2) or x.shape[-1] != size:
            raise ValidationError("obs", f"needs shape ({size},) or (B, {size}), got {x.shape}")
        if not math.isfinite(x.sum(dtype=np.float64)):  # one op; a float32 array's float64 sum cannot overflow
            raise ValidationError("obs", "contains NaN or inf")
        fast = self._numpy_forward() if deterministic and self.numpy_inference else None
        if fast is not None:
            actions = fast(x.reshape(-1, size))
        else:
            with torch.no_grad():
                actions = self.policy._predict(torch.as_tensor(x.reshape(-1, size)), deterministic=deterministic).numpy()
        out = clip(actions.astype(np.float32, copy=False), -1.0, 1.0)
        return out[0] if x.ndim == 1 else out

    def _numpy_forward(self) -> NumpyForward | None:
        """The deterministic action's numpy forward pass (:mod:`~slung.learn.tracking.inference`),
        made again after any write to the weights (a PPO update); None: torch acts."""
        key = self._forward_key
        if key is None or key[0] is not self.policy or tensors_version(key[1]) != key[2]:
            extractor = self.policy.pi_features_extractor
            self._forward = (numpy_forward(self.policy, extractor.mean.numpy(), extractor.std.numpy())
                             if isinstance(extractor, ObsNormaliser) else None)
            tensors = actor_tensors(self.policy)
            self._forward_key = (self.policy, tensors, tensors_version(tensors))
        return self._forward

    def act(self, observations: dict[str, np.ndarray], deterministic: bool = True) -> dict[str, np.ndarray]:
        """Multiagent: PettingZoo observations {agent: (obs_size,)} -> actions {agent: (act_size,)}."""
        agents = list(observations)
        actions = self.action(np.stack([observations[a] for a in agents]), deterministic)
        return dict(zip(agents, actions))

    def make_env(self, **options: Any):
        """The env this policy acts in: ``gymnasium.make("slung/Track-v0" | "slung/Reach-v0")``, or
        for a multiagent policy ``slung.envs.parallel_env``, with :attr:`env_kwargs` and
        ``options`` (scenario, plan, disturbances, ...; they win over env_kwargs); a key of
        :data:`ENV_CONFIG_BEFORE` the policy does not record takes the value it was trained with."""
        kwargs = {**ENV_CONFIG_BEFORE, **self.env_kwargs, **options}
        if self.multiagent:
            from slung.envs import parallel_env

            return parallel_env(**kwargs)
        import gymnasium

        import slung.envs  # noqa: F401 - registers the ids

        task = kwargs.pop("task", "track")
        return gymnasium.make("slung/Track-v0" if task == "track" else "slung/Reach-v0", **kwargs)

    # ---- persistence --------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the policy to one ``.pt`` file atomically; returns the path."""
        blob = {"format": FORMAT, "version": FORMAT_VERSION, "algo": self.algo, "multiagent": bool(self.multiagent),
                "env_kwargs": _plain(self.env_kwargs), "obs_size": self.obs_size, "act_size": self.act_size,
                "net": self.net, "state": {k: v.detach().cpu().clone() for k, v in self.policy.state_dict().items()},
                "card": _plain(self.card)}
        buf = io.BytesIO()
        torch.save(blob, buf)  # serialise first: a failure leaves no file behind
        return atomic_write(path, lambda handle: handle.write(buf.getvalue()))

    @classmethod
    def load(cls, path: str | os.PathLike) -> TrackingPolicy:
        """Read a policy file. A missing, corrupt, truncated, foreign or newer-format file raises
        :class:`SlungError` naming the file and what is wrong."""
        blob = read_blob(path)
        check_blob(path, blob)
        try:
            policy = build_policy(int(blob["obs_size"]), int(blob["act_size"]), blob["net"])
            policy.load_state_dict(blob["state"])
            return cls(policy, blob["algo"], bool(blob["multiagent"]), dict(blob["env_kwargs"]), blob["net"],
                       dict(blob.get("card", {})))
        except (KeyError, TypeError, RuntimeError, ValueError) as exc:
            raise SlungError(f"{path}: inconsistent tracking policy file ({type(exc).__name__}: {exc})") from exc


def read_blob(path: str | os.PathLike) -> Any:
    """The unpickled content of a ``.pt`` file (tensors and plain types only);
    :class:`SlungError` if it is missing or unreadable."""
    return read_torch_file(path, "policy file")


def check_blob(path: str | os.PathLike, blob: Any) -> None:
    """Raise :class:`SlungError` unless ``blob`` is a tracking policy of this format version."""
    fmt = blob.get("format") if isinstance(blob, dict) else None
    if fmt != FORMAT:
        what = f"format {fmt!r}" if isinstance(blob, dict) else f"a {type(blob).__name__}"
        raise SlungError(f"{path}: not a slung tracking policy ({what}; expected format {FORMAT!r})")
    if blob.get("version") != FORMAT_VERSION:
        raise SlungError(f"{path}: tracking policy format version {blob.get('version')!r}; "
                         f"this slung reads version {FORMAT_VERSION}")
    missing = [k for k in ("algo", "multiagent", "env_kwargs", "obs_size", "act_size", "net", "state") if k not in blob]
    if missing:
        raise SlungError(f"{path}: tracking policy file lacks {', '.join(missing)}")


def _plain(value: Any) -> Any:
    """Tuples -> lists, numpy scalars/arrays -> Python numbers/lists (what weights_only loads)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return value


__all__ = ["FORMAT", "FORMAT_VERSION", "ObsNormaliser", "TrackingPolicy", "build_policy", "check_net",
           "env_kwargs_of", "policy_kwargs"]
