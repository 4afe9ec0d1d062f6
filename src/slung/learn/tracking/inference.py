"""The deterministic action of an SB3 MLP policy in numpy: one observation's forward pass in a
few microseconds, where torch's per-call overhead costs a hundred or more at batch 1.

Covers what :func:`slung.learn.tracking.policy.build_policy` builds: the observation normaliser
(standardise, clamp), the policy branch of the MLP extractor (``Linear`` layers and ``tanh`` /
``relu`` / ``elu`` activations) and the Gaussian's mean (``action_net``). Anything else is
``None`` from :func:`numpy_forward`, and the caller keeps torch.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy

#: the activations a numpy forward pass knows, by torch module type (they may overwrite their argument)
_ACTIVATIONS: dict[type, Callable[[np.ndarray], np.ndarray]] = {
    torch.nn.Tanh: lambda x: np.tanh(x, out=x),
    torch.nn.ReLU: lambda x: np.maximum(x, 0.0, out=x),
    torch.nn.ELU: lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0))),
}

#: the observation normaliser's clamp of the standardised observation (ObsNormaliser's too)
CLAMP = 10.0
#: a tensor's version counter (bumped by every in-place write)
_VERSION = operator.attrgetter("_version")


@dataclass(frozen=True)
class NumpyForward:
    """The deterministic action (B, act) of observations (B, obs), float32, unclipped: each
    observation clipped to [``lo``, ``hi``] (obs,), then each layer (weight transposed (in,
    out), bias (out,), activation or None).

    The normaliser is folded into the first layer (:func:`numpy_forward`): clamping the
    standardised observation to +-:data:`CLAMP` is clipping the raw one to mean -+ CLAMP std,
    and the standardisation is affine, so it joins the first layer's weights and bias."""

    lo: np.ndarray
    hi: np.ndarray
    layers: tuple[tuple[np.ndarray, np.ndarray, Callable[[np.ndarray], np.ndarray] | None], ...]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (B, act) float32 of observations (B, obs) (a view of the product's rows)."""
        obs = np.asarray(obs, np.float32)
        rows = len(obs)
        # 3 (7, 11, ...) rows get a row of zeros: OpenBLAS's float32 product takes a slow path for a
        # remainder of 3 rows (25 against 13 µs for 3 and 4 rows here; design-notes/dagger-students.md)
        x = np.empty((rows + 1 if rows % 4 == 3 else rows, obs.shape[1]), np.float32)
        np.maximum(obs, self.lo, out=x[:rows])
        np.minimum(x[:rows], self.hi, out=x[:rows])
        x[rows:] = 0.0
        for weight, bias, activation in self.layers:
            x = x @ weight
            x += bias
            if activation is not None:
                x = activation(x)
        return x[:rows]


def actor_tensors(policy: ActorCriticPolicy) -> tuple[torch.Tensor, ...]:
    """The tensors the deterministic action reads: the features extractor's buffers and
    parameters, the policy branch's and ``action_net``'s parameters."""
    modules = (policy.pi_features_extractor, policy.mlp_extractor.policy_net, policy.action_net)
    return tuple(t for m in modules for t in (*m.parameters(), *m.buffers()))


def tensors_version(tensors: tuple[torch.Tensor, ...]) -> tuple[int, ...]:
    """A key that changes whenever one of ``tensors`` is written in place (an optimiser step,
    ``load_state_dict``): their version counters."""
    return tuple(map(_VERSION, tensors))  # (a C loop: a generator costs ~3x as much per call)


def numpy_forward(policy: ActorCriticPolicy, mean: np.ndarray, std: np.ndarray) -> NumpyForward | None:
    """The numpy forward pass of ``policy``'s deterministic action after its observation
    normaliser (``mean`` and ``std`` (obs,): standardised, then clamped to +-:data:`CLAMP`), or
    None where the MLP is not the plain one this module knows."""
    layers = _linear_layers([*policy.mlp_extractor.policy_net, policy.action_net])
    if layers is None:
        return None
    mean, std = np.asarray(mean, np.float64), np.asarray(std, np.float64)
    (weight, bias, activation), rest = layers[0], layers[1:]
    folded = ((weight / std[:, None]).astype(np.float32), (bias - (mean / std) @ weight).astype(np.float32), activation)
    return NumpyForward((mean - CLAMP * std).astype(np.float32), (mean + CLAMP * std).astype(np.float32),
                        (folded, *rest))


def _linear_layers(modules: list[torch.nn.Module]):
    """(weight.T, bias, activation) per Linear of ``modules`` with the activation after it;
    None if a module is neither a Linear nor a known activation."""
    layers: list[list] = []
    for module in modules:
        if isinstance(module, torch.nn.Linear):
            bias = module.bias.detach().cpu().numpy() if module.bias is not None else np.zeros(module.out_features)
            layers.append([np.ascontiguousarray(module.weight.detach().cpu().numpy().T, dtype=np.float32),
                           bias.astype(np.float32), None])
        elif type(module) in _ACTIVATIONS and layers and layers[-1][2] is None:
            layers[-1][2] = _ACTIVATIONS[type(module)]
        else:
            return None
    return tuple(tuple(layer) for layer in layers)


__all__ = ["CLAMP", "NumpyForward", "actor_tensors", "numpy_forward", "tensors_version"]
