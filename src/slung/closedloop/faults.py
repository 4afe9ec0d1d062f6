"""Solver faults injected into the re-plans (benchmarks, tests): does the re-planner fly on
when a solve crashes?"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any


class InjectedSolverFault(RuntimeError):
    """What :func:`inject_solver_faults` raises inside a re-plan's solve."""


@contextlib.contextmanager
def inject_solver_faults(rate: float, seed: int = 0) -> Iterator[dict[str, int]]:
    """Within the block, a share ``rate`` of the re-plans (drawn with ``seed``) raise
    :class:`InjectedSolverFault` inside their solve (``slung.closedloop.replanning.solve_replan``), as a
    solver crash would: the re-planner must keep the plan in force and fly on. Yields counts
    ``{"replans": ..., "injected": ...}``."""
    import numpy as np

    import slung.closedloop.replanning as replanning
    from slung.infra.untrusted import check_number

    rate = check_number("rate", rate, low=0.0, high=1.0)
    rng, counts = np.random.default_rng(seed), {"replans": 0, "injected": 0}
    original = replanning.solve_replan

    def faulty(*args: Any, **kwargs: Any):
        counts["replans"] += 1
        if rng.random() < rate:
            counts["injected"] += 1
            raise InjectedSolverFault("injected solver fault")
        return original(*args, **kwargs)

    replanning.solve_replan = faulty
    try:
        yield counts
    finally:
        replanning.solve_replan = original
