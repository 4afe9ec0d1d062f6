"""Exact symmetries of problem (26), to multiply the warm-start training data.

Two maps take a scenario to another one whose optimum is the image of the first's optimum:

* :func:`mirror_scenario`: the reflection ``x -> -x`` of the world (payload and obstacle x,
  cable azimuth ``alpha -> pi - alpha``; elevations, masses and limits unchanged);
* :func:`shift_uavs`: the UAVs relabelled ``i -> i + k (mod n)``.

The dynamics, every constraint and the objective are invariant under both (the cylinders'
prisms included: their faces are symmetric about the x axis), so a KKT point of the original
NLP maps to a KKT point of the image NLP. :func:`transform_solution` carries a solution's fixed
part over: the decision vector by its :class:`VariableMap` (a signed permutation plus an offset,
written from the variable layout) and the constraint multipliers by a signed permutation of the
rows *read off the built NLP* (:func:`constraint_map`: ``g`` at a random point and at its image
are matched row by row), so the map follows the planner when its transcription changes.

Used by :func:`slung.learn.warmstart.targets.augment_targets` (``slung train warmstart --augment``).
Angles in rad, lengths in m.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from slung.errors import SlungError
from slung.model.geometry import Cylinder
from slung.model.system import System, coordinate_size
from slung.planner import get_planner
from slung.planner.inputs import parameters
from slung.planner.options import check_options


# ---- the scenario maps -----------------------------------------------------------------------
def uav_order(n: int, shift: int) -> list[int]:
    """After relabelling ``i -> i + shift (mod n)``, new UAV ``j`` is old UAV ``uav_order[j]``."""
    return [(j - shift) % n for j in range(n)]


def mirror_scenario(scenario):
    """The scenario reflected through the plane ``x = 0`` (cylinder obstacles only)."""
    def config(c):
        return dataclasses.replace(c, payload=(-c.payload[0], c.payload[1], c.payload[2]),
                                   alpha=tuple(math.pi - a for a in c.alpha))

    obstacles = []
    for k, o in enumerate(scenario.obstacles):
        if not isinstance(o, Cylinder):
            raise SlungError(f"obstacles[{k}]: only cylinder obstacles are mirrored")
        obstacles.append(dataclasses.replace(o, center=(-o.center[0], o.center[1])))
    return dataclasses.replace(scenario, name=f"{scenario.name}~mirror", start=config(scenario.start),
                               goal=config(scenario.goal), obstacles=tuple(obstacles))


def shift_uavs(scenario, k: int):
    """The scenario with UAV ``i`` renamed ``(i + k) mod n`` (masses, cables, angles, ranges)."""
    n = scenario.system.n
    order = uav_order(n, k)

    def pick(values):
        return tuple(values[i] for i in order)

    def config(c):
        return dataclasses.replace(c, alpha=pick(c.alpha), beta=pick(c.beta))

    system = dataclasses.replace(scenario.system, uav_mass=pick(scenario.system.uav_mass),
                                 cable_length=pick(scenario.system.cable_length))
    return dataclasses.replace(scenario, name=f"{scenario.name}~shift{k % n}", system=system,
                               start=config(scenario.start), goal=config(scenario.goal),
                               alpha_range=pick(scenario.alpha_range), beta_range=pick(scenario.beta_range))


# ---- the decision vector -----------------------------------------------------------------------
@dataclass(frozen=True)
class VariableMap:
    """``w' = sign * w[perm] + offset`` on the fixed part of ``w`` (F,); ``lam_x`` maps with
    ``sign * lam_x[perm]`` (a flipped variable swaps its lower and upper bound)."""

    perm: np.ndarray
    sign: np.ndarray
    offset: np.ndarray

    def apply(self, w: np.ndarray) -> np.ndarray:
        return self.sign * np.asarray(w, float)[..., self.perm] + self.offset

    def apply_multipliers(self, lam: np.ndarray) -> np.ndarray:
        return self.sign * np.asarray(lam, float)[..., self.perm]


def _q_map(n: int, mirror: bool, shift: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(perm, sign, offset) of the generalised coordinates ``q = [p (3), (alpha_i, beta_i)]``."""
    order = uav_order(n, shift)
    perm = [0, 1, 2] + [System.alpha_index(order[j]) + a for j in range(n) for a in (0, 1)]
    sign = np.ones(coordinate_size(n))
    offset = np.zeros(coordinate_size(n))
    if mirror:
        sign[0] = -1.0
        sign[3::2] = -1.0
        offset[3::2] = math.pi
    return np.asarray(perm), sign, offset


@lru_cache(maxsize=32)
def variable_map(layout, mirror: bool, shift: int) -> VariableMap:
    """The map of ``w[:w_fixed]`` (``t_N``, states, scaled controls, accelerations)."""
    n, nq, N = layout.n, layout.nq, layout.nodes
    qp, qs, qo = _q_map(n, mirror, shift)
    order = uav_order(n, shift)
    up = np.asarray([3 * order[j] + a for j in range(n) for a in range(3)])
    us = np.tile([-1.0 if mirror else 1.0, 1.0, 1.0], n)
    perm, sign, offset = [np.array([0])], [np.array([1.0])], [np.array([0.0])]

    def block(start: int, count: int, p, s, o) -> None:
        size = len(p)
        for j in range(count):
            perm.append(start + j * size + p)
            sign.append(s)
            offset.append(o)

    # states: [q, qd]; velocities flip like q but carry no offset
    block(layout.ix, N + 1, np.concatenate([qp, nq + qp]), np.concatenate([qs, qs]),
          np.concatenate([qo, np.zeros(nq)]))
    block(layout.iu, N, up, us, np.zeros(len(up)))
    rest = layout.w_fixed - layout.ia  # stage and interval-end accelerations, nq each
    if rest % nq:
        raise SlungError(f"unexpected acceleration block of {rest} entries (nq = {nq})")
    block(layout.ia, rest // nq, qp, qs, np.zeros(nq))
    vm = VariableMap(np.concatenate(perm), np.concatenate(sign), np.concatenate(offset))
    if len(vm.perm) != layout.w_fixed or sorted(vm.perm.tolist()) != list(range(layout.w_fixed)):
        raise SlungError("the variable map does not cover the fixed part of w exactly once")
    return vm


# ---- the constraints ---------------------------------------------------------------------------
def constraint_map(layout, setup, scenario, image, vmap: VariableMap,
                   seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(perm, sign)`` with ``g_image(vmap(w))[i] = sign[i] * g(w)[perm[i]]`` for the fixed
    (obstacle-free) constraints, read off the built NLP at a random ``w``.

    Raises:
        SlungError: if some row has no unique partner (the map is not a symmetry of the NLP).
    """
    planner = get_planner(layout.shape(0))
    opts = check_options(setup.options)
    g_fun = planner.constraint_function()
    rng = np.random.default_rng(seed)
    w = rng.normal(size=planner.nw)
    w[0] = 4.0 + rng.random()  # t_N > 0
    g = np.asarray(g_fun(w, parameters(planner, scenario, [], opts))).reshape(-1)
    g2 = np.asarray(g_fun(vmap.apply(w), parameters(planner, image, [], opts))).reshape(-1)
    if len(g) != layout.g_fixed:
        raise SlungError(f"obstacle-free NLP has {len(g)} constraints, the layout {layout.g_fixed}")
    return _match_rows(g, g2)


def _match_rows(g: np.ndarray, g2: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(g)
    ranked = g[order]
    perm, sign = np.empty(len(g2), int), np.empty(len(g2))
    for i, v in enumerate(g2):
        found = []
        for s in (1.0, -1.0):
            j = np.searchsorted(ranked, s * v)
            for c in (j - 1, j, j + 1):
                if 0 <= c < len(g) and abs(ranked[c] - s * v) <= tol * max(1.0, abs(v)):
                    found.append((order[c], s))
        partners = {f[0] for f in found}
        if len(partners) != 1:
            raise SlungError(f"constraint row {i} has {len(partners)} partners under the map; "
                             "it is not a symmetry of the NLP")
        perm[i], sign[i] = found[0]
    if len(set(perm.tolist())) != len(perm):
        raise SlungError("the constraint map is not a permutation")
    return perm, sign


# ---- a whole solution --------------------------------------------------------------------------
def images(scenario, mirror: bool = True, shifts: bool = True) -> list[tuple[bool, int]]:
    """The (mirror, shift) pairs other than the identity that augmentation uses."""
    n = scenario.system.n
    out = [(m, k) for m in ((False, True) if mirror else (False,)) for k in (range(n) if shifts else (0,))]
    return [pair for pair in out if pair != (False, 0)]


def apply(scenario, mirror: bool, shift: int):
    """The image scenario of ``(mirror, shift)`` (mirror first, then the relabelling)."""
    out = mirror_scenario(scenario) if mirror else scenario
    return shift_uavs(out, shift) if shift % scenario.system.n else out


def transform_solution(layout, setup, scenario, x_fixed: np.ndarray, lam_g_fixed: np.ndarray,
                       lam_x_fixed: np.ndarray, mirror: bool, shift: int, constraint_rows=None):
    """``(image scenario, x_fixed', lam_g_fixed', lam_x_fixed')`` of one solution's fixed part.

    ``constraint_rows``: a ``(perm, sign)`` from :func:`constraint_map` for this (mirror, shift)
    (it depends only on the layout, so callers compute it once per family and reuse it)."""
    image = apply(scenario, mirror, shift)
    vmap = variable_map(layout, bool(mirror), int(shift) % layout.n)
    if constraint_rows is None:
        constraint_rows = constraint_map(layout, setup, scenario, image, vmap)
    perm, sign = constraint_rows
    return (image, vmap.apply(x_fixed), sign * np.asarray(lam_g_fixed, float)[perm],
            vmap.apply_multipliers(lam_x_fixed))
