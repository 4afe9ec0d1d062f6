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
import importlib.util
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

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
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as exc:
        from slung.errors import ValidationError

        raise ValidationError("expert", f"cannot import {dotted!r}: {exc}") from exc


# keyword arguments of slung.plan; every other expert option goes into its ``options=``
PLAN_KEYWORDS = ("collision", "integrator", "nodes", "solver")


def split_planner_options(options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(keywords, planner_options)``: the job's options as ``plan(**keywords, options=...)``."""
    keywords = {k: v for k, v in options.items() if k in PLAN_KEYWORDS}
    rest = {k: v for k, v in options.items() if k not in PLAN_KEYWORDS}
    return keywords, rest


def check_plan_keywords(keywords: dict[str, Any]) -> None:
    """The :func:`slung.plan` keywords of a job (``collision``, ``integrator``, ``nodes``,
    ``solver``, ...) checked as :func:`slung.plan` checks them, before the first record."""
    from slung.errors import ValidationError
    from slung.infra.untrusted import check_number
    from slung.planner import collision
    from slung.planner.solve import MAX_NODES
    from slung.planner.transcription import check_integrator

    if "collision" in keywords:
        collision.check_collision(keywords["collision"])
    if "integrator" in keywords:
        check_integrator(keywords["integrator"])
    if "nodes" in keywords:
        check_number("nodes", keywords["nodes"], low=2, high=MAX_NODES, integer=True)
    if "solver" in keywords and keywords["solver"] != "ipopt":
        raise ValidationError("solver", f"only 'ipopt' is supported, got {keywords['solver']!r}")


def planner_expert(options: dict[str, Any]) -> Solve:
    """The planner as expert: :func:`slung.plan` with ``options``, then :func:`slung.verify`.

    ``options`` may hold ``collision``, ``integrator``, ``nodes``, ``solver`` (keywords of
    :func:`slung.plan`) and any key of :data:`slung.planner.DEFAULT_OPTIONS` (its ``options=``);
    unknown keys raise :class:`slung.ValidationError` when the expert is built, before any solve.
    The planner keeps built problems per shape in its own process-wide cache, so one worker
    builds the NLP of a problem shape once.
    """
    from slung import verify
    from slung.planner import plan
    from slung.planner.solve import check_options

    keywords, planner_options = split_planner_options(options)
    check_options(planner_options)  # a typo in --option fails the job at once, not every record
    check_plan_keywords(keywords)

    def solve(scenario: Scenario, time_limit: float | None) -> tuple[Any, Any]:
        result = plan(scenario, time_limit=time_limit, options=planner_options, **keywords)
        states = np.asarray(result.states, dtype=float)
        if states.size == 0 or not np.all(np.isfinite(states)):
            return result, VerifyFailure("no finite trajectory to verify")
        try:
            report = verify(result)
        except Exception as exc:  # a failed plan may not be verifiable: kept, with the reason
            return result, VerifyFailure(f"verify raised {type(exc).__name__}: {exc}")
        return result, report

    return solve


@dataclass(frozen=True)
class VerifyFailure:
    """Stands for a verify report that could not be made: ``ok`` is False, ``message`` says why."""

    message: str
    ok: bool = False


def code_fingerprint(expert: str) -> str:
    """Short sha256 of the source of the expert's package code (for the planner: slung.planner
    and slung.verification), recorded per run so that a folder resumed after the solver changed
    says so. Empty if the source cannot be read."""
    import hashlib
    from pathlib import Path

    module = expert.partition(":")[0]
    names = ["slung.planner", "slung.verification"] if module == "slung.data.expert" else [module]
    digest = hashlib.sha256()
    for name in names:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            return ""
        if spec is None or spec.origin is None:
            return ""
        origin = Path(spec.origin)
        files = sorted(origin.parent.glob("*.py")) if origin.name == "__init__.py" else [origin]
        for path in files:
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


# per-process cache: job key -> (suite, solve); lives as long as the worker process
_CACHE: dict[tuple, tuple[Suite, Solve]] = {}


def prepare(spec: JobSpec) -> tuple[Suite, Solve]:
    """The job's suite and built expert, cached for the life of this process."""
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
    suite, solve = prepare(spec)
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


def job_prepare(spec: Any) -> Any:
    """Build what a job's worker keeps (:func:`prepare` for a :class:`JobSpec`). Another job
    (e.g. DAgger's labelling, :class:`slung.learn.tracking.dagger.LabelJob`) brings its own
    ``prepare()``, ``run_index(index)`` and ``stopped(index, status, message, wall_time_s)``: the
    process pool and the Ray backend run either kind."""
    return spec.prepare() if hasattr(spec, "run_index") else prepare(spec)


def job_run(spec: Any, index: int) -> Record:
    """The record of ``index``: :func:`solve_task`, or the job's own ``run_index``."""
    return spec.run_index(index) if hasattr(spec, "run_index") else solve_task(spec, index)


def job_stopped(spec: Any, index: int, status: str, message: str, wall_time_s: float = math.nan) -> Record:
    """The record of an index the orchestrator stopped: :func:`stopped_record`, or the job's own."""
    if hasattr(spec, "run_index"):
        return spec.stopped(index, status, message, wall_time_s)
    return stopped_record(spec, index, status, message, wall_time_s)


def stopped_record(spec: JobSpec, index: int, status: str, message: str,
                   wall_time_s: float = math.nan) -> Record:
    """Record for a problem the orchestrator had to stop (hang) or whose worker died."""
    scenario, global_index = scenario_of(spec, index)
    return failure_record(scenario, index=index, global_index=global_index, status=status,
                          message=message, nodes=spec.options.get("nodes"), wall_time_s=wall_time_s)
