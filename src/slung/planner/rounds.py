"""The solves of one NLP: the time budget of a ``plan`` call, and the rounds of pair switching.

:class:`TimeBudget` holds the caller's ``time_limit`` over every solve of one call;
:func:`solve_rounds` solves, and while pairs of the dual model are switched off
(:mod:`slung.planner.pairs`) and the solution comes near one, switches those on and solves
again from the solution.
"""

from __future__ import annotations

import math
import time
from typing import Any, NamedTuple

import numpy as np

from slung.planner import collision as col
from slung.planner import pairs
from slung.planner.inputs import resume_inputs, states_of
from slung.planner.problem import Planner, limit_clock
from slung.planner.result import PlanStatus, map_status


class TimeBudget:
    """The caller's ``time_limit`` (s) over one :func:`plan` call, on the limits' clock
    (:func:`slung.planner.problem.limit_clock`: the wall clock unless the re-planner swaps in its
    CPU clock) from the call's start (``started``; else the first IPOPT solve): the precheck and
    the guess, the IPOPT instances, the checks at the solution, refinements, the other guesses of a search and
    the NLP builds after the first solve count; building the call's first NLP does not
    (:meth:`exclude_build`). Each solve's deadline keeps ``reserve`` s back for the verify
    after it. Each solve stops at the deadline
    (:class:`slung.planner.problem.Deadline`: before an IPOPT iteration that would end past it)."""

    @staticmethod
    def clock() -> float:
        return limit_clock()

    def __init__(self, limit: float | None, started: float | None = None, reserve: float = 0.0):
        self.limit = limit
        self.started: float | None = started
        #: s kept back from each solve's deadline for the checks after it (verify): their cost
        #: measured on the last call of the same problem (``slung.plan`` sets it)
        self.reserve = reserve

    def next_solve(self) -> float | None:
        """The deadline (``limit_clock()`` s) of the solve about to start, or None (no limit);
        the first call starts the clock (unless it was started at the call's start)."""
        if self.started is None:
            self.started = self.clock()
        self.solving = True
        left = self.left()
        return None if left is None else limit_clock() + max(left - self.reserve, 0.0)

    solving = False  # whether a solve has started (builds after it count)

    def exclude_build(self, seconds: float) -> None:
        """Leave ``seconds`` (the build of the call's first NLP, before any solve) out of the budget."""
        if self.started is not None and not self.solving:
            self.started += seconds

    def left(self) -> float | None:
        """Seconds left (<= 0 once spent), the whole limit before the first solve, or None."""
        if self.limit is None:
            return None
        return self.limit if self.started is None else self.limit - (self.clock() - self.started)

    def spent(self) -> bool:
        """Whether the limit has run out."""
        left = self.left()
        return left is not None and left <= 0


class Rounds(NamedTuple):
    """What :func:`solve_rounds` ends with."""

    out: dict[str, np.ndarray]  # the last solve's x, f, g, lam_g, lam_x
    used: dict[str, Any]        # the arguments (bounds) it was solved with
    rounds: list[dict[str, Any]]  # each solve's IPOPT statistics and its wall time ``wall_s``
    off: np.ndarray | None      # (N-1, K, n) pairs switched off in the last solve, or None
    unresolved: int             # switched-off pairs the last solution is near (time ran out)


def solve_rounds(planner: Planner, scenario, kept: list[int], guess: dict[str, Any], opts: dict[str, Any],
                 args: dict[str, Any], ipopt: dict[str, Any], budget: TimeBudget) -> Rounds:
    """Solve, and while pairs are switched off (:mod:`slung.planner.pairs`) and the solution
    comes near one of them, switch those on and solve again from the solution, each solve
    within what is left of ``budget``."""
    margin = pair_margin(planner, opts)
    off = None if margin is None else pairs.far_pairs(
        col.node_clearances(scenario, guess["states"], kept, margin + 1.0, float(guess["t_final"])), margin)
    rounds: list[dict[str, Any]] = []
    while True:
        out, used, stats, wall = solve_round(planner, args, ipopt, off, budget.next_solve())
        rounds.append({**stats, "wall_s": wall})
        solved = map_status(stats.get("return_status", "")) is PlanStatus.SOLVED
        if off is None or not off.any() or not solved:
            return Rounds(out, used, rounds, off, 0)
        t_final = float(planner.layout.w.t_final.view(out["x"])[0])
        near = off & (col.node_clearances(scenario, states_of(planner, out["x"]), kept, 2.0, t_final)
                      < col.clearance_needed(scenario, opts, kept))
        if not near.any():
            return Rounds(out, used, rounds, off, 0)
        if budget.spent():
            return Rounds(out, used, rounds, off, int(near.sum()))
        # the last round solves with every pair on, so that no plan rests on a switched-off pair
        switched_on = near if len(rounds) < pairs.MAX_ROUNDS - 1 else off
        off = off & ~switched_on
        args, ipopt = resume_inputs(planner, scenario, kept, args, out, opts, switched_on)


#: ``node_prune_margin="auto"``: switch far pairs off for teams of this size or more, where the
#: multipliers are most of the NLP (forest-8uav: 12k of its 16k variables) and half the solve
#: time goes (docs/design-notes/obstacle-pruning.md)
AUTO_PAIR_TEAM, AUTO_PAIR_MARGIN = 6, 0.5


def pair_margin(planner: Planner, opts: dict[str, Any]) -> float | None:
    """The margin (m) that switches pairs off in this NLP, or None when every pair stays on."""
    margin = opts["node_prune_margin"]
    s = planner.shape
    if isinstance(margin, str) and margin == "auto":
        margin = AUTO_PAIR_MARGIN if s.n >= AUTO_PAIR_TEAM else None
    if margin is None or margin == math.inf or s.collision != "dual" or not s.n_obstacles:
        return None
    return float(margin)


def solve_round(planner: Planner, args: dict[str, Any], ipopt: dict[str, Any], off: np.ndarray | None,
                deadline: float | None) -> tuple[dict[str, np.ndarray], dict[str, Any], dict[str, Any], float]:
    """One IPOPT solve with the pairs in ``off`` switched off, stopped at ``deadline``
    (``time.perf_counter()`` s, or None): ``(out, args used, stats, wall s)``."""
    used = {**args, "lbg": planner.lbg, "ubg": planner.ubg}
    if off is not None:
        used["lbx"], used["ubx"], used["lbg"], used["ubg"] = pairs.switch_off(
            planner, off, args["lbx"], args["ubx"], planner.lbg, planner.ubg)
    used["x0"] = np.clip(args["x0"], used["lbx"], used["ubx"])
    solver = planner.get_solver(dict(ipopt))
    t_solve = time.perf_counter()
    out = planner.solve(solver, used, deadline)
    stats = NOT_STARTED if out.pop("skipped", None) is not None else solver.stats()
    return out, used, dict(stats), time.perf_counter() - t_solve


#: the statistics of a solve the deadline left no time to start (:meth:`Planner.unsolved`)
NOT_STARTED = {"return_status": "User_Requested_Stop", "iter_count": 0, "success": False, "not_started": True}
