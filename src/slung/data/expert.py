"""What a worker does with one scenario index: draw the scenario, solve it, verify, encode.

The expert is named by a dotted path ``"module:factory"``; ``factory(options)`` returns a
function ``solve(scenario, time_limit) -> (plan, report)``. Naming it (instead of passing a
callable) lets spawned processes and Ray workers rebuild it, and lets the manifest record it.
Each worker process builds its expert once per job and keeps it (:func:`solve_task` caches it),
so a planner that reuses one built NLP per problem shape builds it once per worker, not once
per problem.
"""

from __future__ import annotations

import importlib
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from slung.data.records import Record, failure_record, plan_record
from slung.families import Suite
from slung.scenario import Scenario

Solve = Callable[[Scenario, "float | None"], "tuple[Any, Any]"]

DEFAULT_EXPERT = "slung.data.expert:planner_expert"


@dataclass(frozen=True)
class JobSpec:
    """Everything a worker needs to produce the record of any index of one job.

    Attributes:
        suite: suite name (``"forest-3uav"``) or path to its TOML file.
        split: ``"train"``, ``"val"`` or ``"test"``.
        expert: dotted path of the expert factory.
        options: keyword options given to the expert factory (the planner's options).
        time_limit: per-problem solver time limit (s), or None for none.
    """

    suite: str
    split: str
    expert: str = DEFAULT_EXPERT
    options: dict[str, Any] = field(default_factory=dict)
    time_limit: float | None = 120.0

    def key(self) -> tuple:
        return (self.suite, self.split, self.expert, repr(sorted(self.options.items())), self.time_limit)


def load_factory(dotted: str) -> Callable[[dict[str, Any]], Solve]:
    """Import ``"package.module:name"``."""
    module, _, name = dotted.partition(":")
    if not module or not name:
        from slung.errors import ValidationError

        raise ValidationError("expert", f"needs 'module:function', got {dotted!r}")
    return getattr(importlib.import_module(module), name)


def planner_expert(options: dict[str, Any]) -> Solve:
    """The planner as expert: :func:`slung.planner.plan` with ``options``, then :func:`slung.verify`.

    The planner keeps built problems per shape in its own process-wide cache, so one worker
    builds the NLP of a suite once.
    """
    from slung.planner import plan
    from slung.verify import verify

    def solve(scenario: Scenario, time_limit: float | None) -> tuple[Any, Any]:
        result = plan(scenario, time_limit=time_limit, **options)
        try:
            report = verify(result) if result.states is not None else None
        except Exception:  # a failed plan may not be verifiable; the record keeps verify/ok False
            report = None
        return result, report

    return solve


# per-process cache: job key -> (suite, solve); lives as long as the worker process
_CACHE: dict[tuple, tuple[Suite, Solve]] = {}


def _prepare(spec: JobSpec) -> tuple[Suite, Solve]:
    key = spec.key()
    if key not in _CACHE:
        _CACHE.clear()  # one job at a time per worker: drop the previous job's built problems
        suite = Suite.load(spec.suite)
        _CACHE[key] = (suite, load_factory(spec.expert)(dict(spec.options)))
    return _CACHE[key]


def scenario_of(spec: JobSpec, index: int) -> tuple[Scenario, int]:
    """The scenario of ``index`` in the job's split and its global (seed) index."""
    suite = Suite.load(spec.suite)
    return suite.scenario(spec.split, index), suite.indices(spec.split)[index]


def solve_task(spec: JobSpec, index: int) -> Record:
    """Solve scenario ``index`` of the job; never raises for a solver failure.

    An exception inside the expert becomes a record with status ``"error"`` and the exception
    as message, so a buggy or failing solve is kept, not dropped.
    """
    suite, solve = _prepare(spec)
    scenario = suite.scenario(spec.split, index)
    global_index = suite.indices(spec.split)[index]
    nodes = spec.options.get("nodes")
    start = time.perf_counter()
    try:
        plan, report = solve(scenario, spec.time_limit)
    except Exception as exc:
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return failure_record(scenario, index=index, global_index=global_index, status="error",
                              message=f"expert raised {last}", nodes=nodes,
                              wall_time_s=time.perf_counter() - start)
    return plan_record(plan, report, scenario, index=index, global_index=global_index, nodes=nodes,
                       wall_time_s=time.perf_counter() - start)


def stopped_record(spec: JobSpec, index: int, status: str, message: str,
                   wall_time_s: float = math.nan) -> Record:
    """Record for a problem the orchestrator had to stop (hang) or whose worker died."""
    scenario, global_index = scenario_of(spec, index)
    return failure_record(scenario, index=index, global_index=global_index, status=status,
                          message=message, nodes=spec.options.get("nodes"), wall_time_s=wall_time_s)
