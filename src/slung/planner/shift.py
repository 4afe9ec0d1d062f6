"""A plan shifted in time: the primal-dual warm start of a re-plan (receding horizon).

A plan over ``[0, t_N]`` on N intervals, re-planned at time ``t`` from the state then, becomes a
guess over the remaining ``t_N - t`` on the same N intervals (nodes ``t + j (t_N - t) / N`` of
the old clock): the node states re-integrated there (:meth:`slung.Plan.sample`), each new
interval's thrust the time average of the old thrusts over it (a new interval that straddles
an old switch would otherwise start with a velocity defect of ~0.2 m/s where the plan brakes),
the accelerations recomputed for those states and thrusts, and every node's OBCA multipliers
and constraint multipliers interpolated along the node index. The multipliers of the rows
that stand for an integral over an interval (the dynamics' stage residuals, the path
constraints, the node constraints, the bounds of the controls and interior states) scale with
the interval's length, so they are scaled by ``h_new / h_old``; those of the continuity rows
and of the fixed end states are costates and keep their values. Every
block of ``w``, ``lam_x`` and ``lam_g`` is moved by the layout's own declaration
(:class:`slung.planner.layout.NlpLayout` and its rows :class:`slung.planner.layout.NlpRows`),
so the guess fits the same built NLP and IPOPT starts from it as a primal-dual point.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slung.errors import ValidationError
from slung.planner.inputs import control_weight, end_accelerations, guess_accelerations
from slung.planner.problem import Planner


def shifted_guess(plan, t: float, start: np.ndarray | None = None, planner: Planner | None = None) -> dict[str, Any]:
    """The warm start (a guess dict for :func:`slung.plan`'s ``initial_guess``) of a re-plan at
    time ``t`` (s, 0 <= t < t_N) of ``plan``, from ``start`` (nx,; default the plan's own state
    at t). ``planner``: the NLP the plan was solved with (default: looked up from its options).
    Without solver vectors (a loaded or failed plan) only the trajectory is shifted."""
    t = float(t)
    if not (0.0 <= t < plan.t_final):
        raise ValidationError("t", f"must lie in [0, t_N = {plan.t_final:.3f} s), got {t!r}")
    N, remaining = plan.nodes, plan.t_final - t
    node_times = t + np.linspace(0.0, remaining, N + 1)
    states = np.asarray(plan.sample(node_times), dtype=float)
    if start is not None:
        states[0] = np.asarray(start, dtype=float)
    old_h = plan.t_final / N
    # fractional old indices: of each new interval's midpoint among the old intervals' midpoints,
    # and of each new node among the old nodes
    intervals = (node_times[:-1] + 0.5 * remaining / N) / old_h - 0.5
    node_index = node_times / old_h
    controls = overlap_weights(np.asarray(plan.times, float), node_times) @ np.asarray(plan.controls, float)
    guess: dict[str, Any] = {"t_final": remaining, "states": states, "controls": controls}
    vectors = plan.multipliers
    if "kept_obstacles" in vectors:  # the same obstacles, so the same NLP shape, whatever else is shifted
        guess["kept_obstacles"] = vectors["kept_obstacles"]
    if vectors.get("x") is None or vectors.get("lam_g") is None:
        return guess
    planner = planner or planner_of(plan)
    if np.size(vectors["x"]) != planner.nw or np.size(vectors["lam_g"]) != planner.lbg.size:
        return guess
    x = shift_primal(planner, np.asarray(vectors["x"], float), remaining, intervals, node_index)
    blocks = planner.layout.w
    blocks.states.view(x)[:] = states
    blocks.controls.view(x)[:] = controls / control_weight(plan.scenario.system)
    blocks.stage_accelerations.view(x)[:] = guess_accelerations(planner, plan.scenario, guess)
    blocks.end_accelerations.view(x)[:] = end_accelerations(plan.scenario, guess)
    ratio = remaining / plan.t_final
    lam_x = shift_primal(planner, np.asarray(vectors["lam_x"], float), None, intervals, node_index)
    bound_rates = np.ones(planner.nw, bool)
    bound_rates[blocks.t_final.slice] = False
    node_states = blocks.states.view(np.arange(planner.nw))
    bound_rates[node_states[0]] = bound_rates[node_states[-1]] = False
    lam_x[bound_rates] *= ratio
    guess.update({"x": x, "lam_x": lam_x,
                  "lam_g": shift_rows(planner, np.asarray(vectors["lam_g"], float), intervals, node_index, ratio)})
    return guess


def planner_of(plan) -> Planner:
    """The built NLP a plan was solved with (the cached one of its shape)."""
    from slung.planner.solve import get_planner, problem_shape

    opts = plan.options
    kept = np.atleast_1d(plan.multipliers.get("kept_obstacles", np.arange(len(plan.scenario.obstacles))))
    shape = problem_shape(plan.scenario, len(kept), plan.nodes, opts["collision"], opts["integrator"], opts)
    return get_planner(shape)


def shift_primal(planner: Planner, w: np.ndarray, t_final: float | None, intervals: np.ndarray,
                 node_index: np.ndarray) -> np.ndarray:
    """A vector laid out like ``w`` (nw,) (the primal point, or its bound multipliers
    ``lam_x``) moved onto the new grid: per-interval blocks interpolated at the fractional old
    interval indices ``intervals`` (N,), per-node
    blocks interpolated at the fractional old node indices ``node_index`` (N+1,); ``t_final``
    replaces t_N when given."""
    blocks = planner.layout.w
    out = w.copy()
    if t_final is not None:
        blocks.t_final.view(out)[0] = t_final
    blocks.states.view(out)[:] = along(blocks.states.view(w), node_index)
    for name in ("controls", "stage_accelerations", "end_accelerations"):
        blocks[name].view(out)[:] = along(blocks[name].view(w), intervals)
    if blocks.multipliers.size:
        # node k = 1..N-1 is row k - 1 of the block
        blocks.multipliers.view(out)[:] = along(blocks.multipliers.view(w), node_index[1:-1] - 1.0)
    if blocks.range_slack.size:
        blocks.range_slack.view(out)[:] = along(blocks.range_slack.view(w), node_index)
    return out


def shift_rows(planner: Planner, lam_g: np.ndarray, intervals: np.ndarray, node_index: np.ndarray,
               ratio: float) -> np.ndarray:
    """The constraint multipliers (ng,) moved onto the new grid: each interval's rows from
    interpolated at ``intervals`` (N,), each interior node's rows at ``node_index`` (N+1,); all
    but the continuity rows scaled by ``ratio`` (h_new / h_old)."""
    interval, node = planner.rows.interval, planner.rows.node  # the declared rows of g (NlpRows)
    out = np.empty_like(lam_g)
    span = slice(interval.start, interval.stop)
    rows = along(lam_g[span].reshape(interval.count, interval.size), intervals) * ratio
    rows[:, interval.local("continuity")] /= ratio
    out[span] = rows.reshape(-1)
    if node.count:
        span = slice(node.start, node.stop)
        nodes = lam_g[span].reshape(node.count, node.size)
        out[span] = ratio * along(nodes, node_index[1:-1] - 1.0).reshape(-1)
    return out


def overlap_weights(old_times: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """(N', N) weights: the share of new interval j (between ``new_times`` (N'+1,)) spent in
    old interval i (between ``old_times`` (N+1,)); rows sum to 1 (an interval of zero length
    takes the old interval it lies in)."""
    a, b = new_times[:-1, None], new_times[1:, None]
    overlap = np.clip(np.minimum(b, old_times[None, 1:]) - np.maximum(a, old_times[None, :-1]), 0.0, None)
    total = overlap.sum(axis=1, keepdims=True)
    inside = np.clip(np.searchsorted(old_times, new_times[:-1], side="right") - 1, 0, len(old_times) - 2)
    fallback = np.eye(len(old_times) - 1)[inside]
    return np.where(total > 1e-12, overlap / np.maximum(total, 1e-12), fallback)


def along(values: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``values`` (M, ...) linearly interpolated along axis 0 at fractional indices ``index``
    (M',), clipped to [0, M - 1]: (M', ...)."""
    values = np.asarray(values, float)
    index = np.clip(np.asarray(index, float), 0.0, len(values) - 1)
    lo = np.minimum(np.floor(index).astype(int), len(values) - 1)
    hi = np.minimum(lo + 1, len(values) - 1)
    frac = (index - lo).reshape(-1, *([1] * (values.ndim - 1)))
    return (1.0 - frac) * values[lo] + frac * values[hi]


def nearest_time(plan, payload: np.ndarray, samples: int = 200) -> float:
    """The time (s) along ``plan`` whose payload position is nearest ``payload`` (3,; m),
    among ``samples`` times over its flight: where a team that stopped flying it (held by
    the fallback) lies along it, which a re-plan's warm start is shifted to."""
    times = np.linspace(0.0, float(plan.t_final), samples)
    positions = np.asarray(plan.sample(times), float)[:, :3]
    return float(times[int(np.argmin(np.linalg.norm(positions - np.asarray(payload, float), axis=1)))])


def departure_time(plan, payload: np.ndarray, tolerance: float = 0.02, samples: int = 200) -> float:
    """How long (s) ``plan`` keeps its payload within ``tolerance`` (m) of ``payload`` (3,; m)
    from its start (sampled at ``samples`` times): the wait a held team's plan begins with, which
    the next held re-plan may spend without moving its start."""
    times = np.linspace(0.0, float(plan.t_final), samples)
    away = np.linalg.norm(np.asarray(plan.sample(times), float)[:, :3] - np.asarray(payload, float), axis=1) > tolerance
    return float(times[max(int(np.argmax(away)) - 1, 0)]) if away.any() else float(plan.t_final)
