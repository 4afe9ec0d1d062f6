"""Library warm starts: the expert's training solutions as a trajectory library.

The forest suites' optima detour around the obstacles by up to ~1 m sideways, on whichever
side IPOPT happened to settle; a regression from the scenario to the trajectory averages those
detours and predicts little better than their mean (see ``policies/warmstart-forest-3uav.md``).
A library keeps the detours whole instead ("memory of motion"):

1. every training solution is carried over to the new scenario as its residual from its own
   cold guess added to the new cold guess (start and goal then exact, the detour kept);
2. each candidate is scored on the new scenario's obstacles with a cheap geometric check: the
   smallest horizontal clearance, over the interior nodes, between each obstacle cylinder and
   the payload-to-cable segments below the obstacle's top (:func:`clearance`);
3. the candidate with the least clearance shortfall below ``margin`` and then the shortest
   ``t_N`` is chosen (:func:`select`);
4. its primal point goes to IPOPT with the accelerations the model implies there, the chosen
   solution's own constraint and bound multipliers of the obstacle-free part (stored in the
   bank as a rank-limited basis, :func:`dual_bank`), and the OBCA multipliers of every
   (node, obstacle, cuboid) from the learned :class:`~slung.learn.warmstart.nets.TripleNet` at the chosen
   trajectory (they depend on the local geometry only, which that network does learn).

Lengths in m, times in s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from slung.errors import SlungError
from slung.learn.warmstart import features
from slung.learn.warmstart.layout import Canonical
from slung.learn.warmstart.targets import cold_base, primal_guess
from slung.model.system import cable_directions
from slung.planner.solve import check_options, choose_obstacles

MARGIN = 0.25  # m: clearance below which a candidate is penalised (cuboid half-width, d_s, slack)
TIME_WEIGHT = 0.02  # m of clearance shortfall one second of t_N is worth
DUAL_RANK = 128  # basis size of the stored obstacle-free multipliers


def clearance(scenario, states: np.ndarray) -> np.ndarray:
    """Smallest horizontal clearance (m) between the obstacles and each candidate's payload
    and cables below the obstacles' tops, over the interior nodes.

    Args:
        states: (C, N+1, nx) candidate node states.
    Returns:
        (C,) clearance; negative where a cable or the payload passes through an obstacle.
    """
    sys = scenario.system
    q = np.asarray(states, float)[:, 1:-1, : sys.nq]
    p = q[..., :3]
    eta = cable_directions(q[..., 3::2], q[..., 4::2])  # (C, T, n, 3)
    lengths = np.asarray(sys.cable_length, float)[None, None, :]
    out = np.full(len(q), np.inf)
    for cx, cy, radius, _, top in features.obstacle_axes(scenario):
        # the part of each cable below the top: from the payload up to height `top`
        reach = np.clip((top - p[..., 2:3]) / np.maximum(lengths * eta[..., 2], 1e-6), 0.0, 1.0)
        a = p[..., None, :2]
        d = (lengths * reach)[..., None] * eta[..., :2]
        c = np.array([cx, cy])
        t = np.clip(np.sum((c - a) * d, axis=-1) / np.maximum(np.sum(d * d, axis=-1), 1e-12), 0.0, 1.0)
        gap = np.linalg.norm(c - (a + t[..., None] * d), axis=-1) - radius
        out = np.minimum(out, gap.min(axis=(1, 2)))
    return out


def candidates(model, scenario) -> tuple[np.ndarray, np.ndarray]:
    """Every library solution carried over to ``scenario``: the primal part of ``w``
    ``(C, 1 + (N+1) nx + N nu)`` and the node states ``(C, N+1, nx)`` with exact end nodes."""
    lay = model.layout
    residual = model.bank["residual"].double().numpy()
    primal = cold_base(scenario, lay)[None, : residual.shape[1]] + residual
    states = primal[:, lay.ix: lay.iu].reshape(len(primal), lay.nodes + 1, lay.nx).copy()
    states[:, 0, : lay.nq] = scenario.start.q()
    states[:, -1, : lay.nq] = scenario.goal.q()
    states[:, [0, -1], lay.nq:] = 0.0
    return primal, states


def select(model, scenario, margin: float = MARGIN, time_weight: float = TIME_WEIGHT,
           exclude: int | None = None) -> tuple[int, float]:
    """Row of the library to start ``scenario`` from, and its clearance (m); ``exclude``: a row
    not to choose (leave-one-out checks on the library's own scenarios)."""
    row, room, _ = _choose(model, scenario, margin, time_weight, exclude)
    return row, room


def _choose(model, scenario, margin: float, time_weight: float,
            exclude: int | None) -> tuple[int, float, np.ndarray]:
    """:func:`select` and the chosen candidate's primal part of ``w``."""
    primal, states = candidates(model, scenario)
    room = clearance(scenario, states)
    score = np.maximum(margin - room, 0.0) + time_weight * primal[:, 0]
    if exclude is not None:
        score[exclude] = np.inf
    row = int(np.argmin(score))
    return row, float(room[row]), primal[row]


def dual_bank(duals: np.ndarray, rank: int = DUAL_RANK) -> dict[str, torch.Tensor]:
    """The obstacle-free multipliers ``[lam_g_fixed, lam_x_fixed]`` (R, G + F) of the library,
    compressed to their mean and a ``rank``-term basis (principal components; float16)."""
    duals = np.asarray(duals, float)
    mean = duals.mean(axis=0)
    _, _, vt = np.linalg.svd(duals - mean, full_matrices=False)
    basis = vt[: min(rank, len(vt))]
    return {"dual_mean": torch.as_tensor(mean, dtype=torch.float32),
            "dual_basis": torch.as_tensor(basis, dtype=torch.float16),
            "dual_coef": torch.as_tensor((duals - mean) @ basis.T, dtype=torch.float32)}


def library_duals(model, row: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``(lam_g_fixed (G,), lam_x_fixed (F,))`` of library row ``row``; None for a model file
    written before the library stored them."""
    bank = model.bank
    if "dual_basis" not in bank:
        return None
    v = bank["dual_mean"].double().numpy() + bank["dual_coef"][row].double().numpy() @ bank["dual_basis"].double().numpy()
    G = model.layout.g_fixed
    return v[:G], v[G:]


def library_guess(model, scenario, *, duals: bool = True) -> dict[str, Any]:
    """An ``initial_guess`` for :func:`slung.plan` from the selected library solution:
    ``t_final``, ``states``, ``controls`` and, with ``duals``, the solver vectors ``x`` /
    ``lam_g`` / ``lam_x`` and ``kept_obstacles`` (as :meth:`WarmStartModel.guess`)."""
    model.check_scenario(scenario)
    lay = model.layout
    row, _, chosen = _choose(model, scenario, MARGIN, TIME_WEIGHT, None)
    x_fixed = np.zeros(lay.w_fixed)
    x_fixed[: len(chosen)] = chosen
    primal = primal_guess(scenario, lay, x_fixed)
    if not duals:
        return primal
    fixed = library_duals(model, row)
    if fixed is None:
        raise SlungError("this warm-start model has no library multipliers (written by an older slung); retrain it")
    x_fixed[0] = primal["t_final"]
    x_fixed[lay.ix: lay.iu] = primal["states"].reshape(-1)
    x_fixed[len(chosen):] = model.accelerations(scenario, primal)
    x_tri, lam_x_tri, lam_g_tri = model.predict_triples(scenario, primal["states"])
    K = len(scenario.obstacles)
    canon = Canonical(x_fixed, fixed[1], fixed[0], x_tri, lam_x_tri, lam_g_tri, np.ones(K, bool))
    kept = choose_obstacles(scenario, primal, check_options(model.setup.options), "dual")
    return {**primal, **lay.assemble(canon, kept)}
