"""The deterministic action of an SB3 MLP policy in numpy: one observation's forward pass in a
few microseconds, where torch's per-call overhead costs a hundred or more at batch 1.

Covers what :func:`slung.learn.tracking.policy.build_policy` builds: the observation normaliser
(standardise, clamp), the policy branch of the MLP extractor (``Linear`` layers and ``tanh`` /
``relu`` / ``elu`` activations) and the Gaussian's mean (``action_net``). Anything else is
``None`` from :func:`numpy_forward`, and the caller keeps torch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

from slung.infra._reduce import clip

#: the activations a numpy forward pass knows, by torch module type
_ACTIVATIONS: dict[type, Callable[[np.ndarray], np.ndarray]] = {
    torch.nn.Tanh: np.tanh,
    torch.nn.ReLU: lambda x: np.maximum(x, 0.0),
    torch.nn.ELU: lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0))),
}

#: the observation normaliser's clamp of the standardised observation (ObsNormaliser's too)
CLAMP = 10.0


@dataclass(frozen=True)
class NumpyForward:
    """The deterministic action (B, act) of observations (B, obs), float32, unclipped: the
    normaliser (``mean``, ``std``: (obs,)), then each layer (weight transposed (in, out), bias
    (out,), activation or None)."""

    mean: np.ndarray
    std: np.ndarray
    layers: tuple[tuple[np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray] | None], ...]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = clip((np.asarray(obs, np.float32) - self.mean) / self.std, -CLAMP, CLAMP)
        for weight, bias, activation in self.layers:
            x = x @ weight + bias
            if activation is not None:
                x = activation(x)
        return x


def actor_tensors(policy: ActorCriticPolicy) -> tuple[torch.Tensor, ...]:
    """The tensors the deterministic action reads: the features extractor's buffers and
    parameters, the policy branch's and ``action_net``'s parameters."""
    modules = (policy.pi_features_extractor, policy.mlp_extractor.policy_net, policy.action_net)
    return tuple(t for m in modules for t in (*m.parameters(), *m.buffers()))


def tensors_version(tensors: tuple[torch.Tensor, ...]) -> tuple[int, ...]:
    """A key that changes whenever one of ``tensors`` is written in place (an optimiser step,
    ``load_state_dict``): their version counters."""
    return tuple(t._version for t in tensors)


def numpy_forward(policy: ActorCriticPolicy, mean: np.ndarray, std: np.ndarray) -> NumpyForward | None:
    """The numpy forward pass of ``policy``'s deterministic action after its observation
    normaliser (``mean`` and ``std`` (obs,): standardised, then clamped to +-:data:`CLAMP`), or
    None where the MLP is not the plain one this module knows."""
    layers = _linear_layers([*policy.mlp_extractor.policy_net, policy.action_net])
    if layers is None:
        return None
    return NumpyForward(np.asarray(mean, np.float32), np.asarray(std, np.float32), layers)


def _linear_layers(modules: list[torch.nn.Module]):
    """(weight.T, bias, activation) per Linear of ``modules`` with the activation after it;
    None if a module is neither a Linear nor a known activation."""
    layers: list[list] = []
    for module in modules:
        if isinstance(module, torch.nn.Linear):
            bias = module.bias.detach().cpu().numpy() if module.bias is not None else np.zeros(module.out_features)
            layers.append([module.weight.detach().cpu().numpy().T.astype(np.float32).copy(),
                           bias.astype(np.float32), None])
        elif type(module) in _ACTIVATIONS and layers and layers[-1][2] is None:
            layers[-1][2] = _ACTIVATIONS[type(module)]
        else:
            return None
    return tuple(tuple(layer) for layer in layers)


__all__ = ["CLAMP", "NumpyForward", "actor_tensors", "numpy_forward", "tensors_version"]
