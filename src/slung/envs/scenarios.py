"""What the ``scenario=`` option of the environments accepts, and the plans of track tasks.

``scenario`` is a :class:`~slung.Scenario`, a shipped name (``"paper-sim2"``), a path to a
TOML file, or a suite name (``"forest-3uav"``): a suite draws a new scenario of its ``split``
at every reset from the environment's seeded RNG. Track tasks need a plan for each scenario:
computed on first use (``slung.plan(scenario)``, with a one-line note on stderr) and kept in
memory and on disk (:func:`plan_cache_dir`, keyed by the scenario's content, the planner
options and the slung version), so that a later process, or a SubprocVecEnv worker, loads the
plan in milliseconds instead of planning again. Each file is written to a temporary name and
renamed (concurrent writers leave one complete file); the folder is kept under
``SLUNG_PLAN_CACHE_MB`` (default 256 MB) by dropping the least recently used plans;
:func:`clear_plan_cache` empties it; ``SLUNG_PLAN_CACHE=0`` turns the disk cache off.

``solutions`` (a ``slung dataset solve`` folder, or a list of (scenario, plan) pairs) instead
draws one of its solved records at every reset, scenario and plan together: training a
tracking policy on many scenarios then costs no planning.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

from slung.errors import SlungError, ValidationError
from slung.scenario import Scenario, shipped_scenarios

_PLANS: dict[str, object] = {}
PLANNER_OPTIONS: dict = {}  # what the environments pass to slung.plan (its defaults)
DEFAULT_CACHE_MB = 256.0


class ScenarioSource:
    """A fixed scenario or a suite to draw from.

    Args:
        scenario: see the module docstring (ignored when ``solutions`` is given).
        split: the suite split to draw from ("train", "val", "test").
        solutions: a solutions folder (``slung dataset solve``), or a list of (Scenario, Plan)
            pairs, to draw solved (scenario, plan) records from.
    """

    def __init__(self, scenario: Scenario | str | os.PathLike = "paper-sim2", split: str = "train",
                 solutions=None) -> None:
        self.suite = None
        self.split = split
        self.records: list[tuple[Scenario, object]] | None = None
        self.fixed: Scenario | None = None
        if solutions is not None:
            self.records = _solved_records(solutions)
        elif isinstance(scenario, Scenario):
            self.fixed = scenario
        elif isinstance(scenario, (str, os.PathLike)):
            name = str(scenario)
            if name in shipped_scenarios() or Path(name).suffix == ".toml" or Path(name).exists():
                self.fixed = Scenario.load(scenario)
            else:
                from slung.families import Suite, shipped_suites

                if name not in shipped_suites():
                    raise ValidationError("scenario", f"{name!r} is neither a shipped scenario "
                                          f"({', '.join(shipped_scenarios())}), a scenario file, nor a suite "
                                          f"({', '.join(shipped_suites())})")
                self.suite = Suite.load(name)
                self.suite.indices(split)  # validates the split
        else:
            raise ValidationError("scenario", f"must be a Scenario, a name or a path, got {type(scenario).__name__}")

    @property
    def varies(self) -> bool:
        """Whether every reset draws a new scenario."""
        return self.fixed is None

    @property
    def first(self) -> tuple[Scenario, object]:
        """The scenario the spaces are built from (a suite's first of the split, the first
        record) and its plan (None: plan it, or the one the caller gave)."""
        if self.records is not None:
            return self.records[0]
        if self.fixed is not None:
            return self.fixed, None
        assert self.suite is not None  # neither records nor a fixed scenario: a suite
        return self.suite.scenario(self.split, 0), None

    def draw(self, rng: np.random.Generator) -> tuple[Scenario, object]:
        """The fixed scenario, a suite scenario or a solved record picked by ``rng``, and its
        plan (None where the environment plans it)."""
        if self.records is not None:
            return self.records[int(rng.integers(len(self.records)))]
        if self.fixed is not None:
            return self.fixed, None
        assert self.suite is not None  # neither records nor a fixed scenario: a suite
        count = len(self.suite.indices(self.split))
        return self.suite.scenario(self.split, int(rng.integers(count))), None


def _solved_records(directory) -> list[tuple[Scenario, object]]:
    """Every solved record of a solutions folder as (scenario, plan), or the solved pairs of
    a list of (scenario, plan)."""
    if isinstance(directory, (list, tuple)):
        return _solved_pairs(directory)
    from slung.data import load_solutions
    from slung.data.shards import DatasetError

    try:
        sols = load_solutions(directory)
    except (DatasetError, OSError) as exc:
        raise ValidationError("solutions", f"{directory}: {exc}") from exc
    records: list[tuple[Scenario, object]] = [(sols.scenario(int(r)), sols.plan(int(r)))
                                              for r in np.flatnonzero(sols.success)]
    if not records:
        raise ValidationError("solutions", f"{directory} holds no solved record")
    return records


def _solved_pairs(pairs) -> list[tuple[Scenario, object]]:
    from slung.planner import Plan

    records: list[tuple[Scenario, object]] = []
    for i, pair in enumerate(pairs):
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2 and isinstance(pair[0], Scenario)
                and isinstance(pair[1], Plan)):
            raise ValidationError("solutions", f"item {i} must be a (Scenario, Plan) pair, got {type(pair).__name__}")
        if pair[1].success:
            records.append((pair[0], pair[1]))
    if not records:
        raise ValidationError("solutions", "holds no solved (scenario, plan) pair")
    return records


def plan_for(scenario: Scenario, plan=None):
    """The plan to track in ``scenario``: ``plan`` (a Plan or a path to a saved one) if given,
    else a cached (memory, then disk) or new ``slung.plan(scenario)``. Raises SlungError if
    planning fails."""
    from slung.planner import Plan

    if plan is not None:
        plan = plan if isinstance(plan, Plan) else Plan.load(plan)
        if plan.scenario.system.n != scenario.system.n:
            raise ValidationError("plan", f"is for {plan.scenario.system.n} UAVs, the scenario has {scenario.system.n}")
        return plan
    key = scenario.to_toml()
    if key not in _PLANS:
        _PLANS[key] = _cached_or_new_plan(scenario, key)
    return _PLANS[key]


def _cached_or_new_plan(scenario: Scenario, toml: str):
    from slung.planner import Plan
    from slung.planner import plan as make_plan

    path = plan_cache_path(toml) if _disk_cache_on() else None
    if path is not None and path.exists():
        try:
            plan = Plan.load(path)
            why = cached_plan_problem(plan, toml)
        except (SlungError, OSError) as exc:  # unreadable (another version, a damaged file)
            why = f"unreadable ({str(exc)[:200]})"
        if not why:
            os.utime(path)  # recently used: kept longest
            return plan
        print(f"slung: cached plan {path.name} refused, planning again: {why}", file=sys.stderr, flush=True)
        path.unlink(missing_ok=True)
    print(f"slung: planning scenario {scenario.name!r} for the environment (once; cached"
          f"{' in ' + str(path.parent) if path is not None else ' for this process'})", file=sys.stderr, flush=True)
    result = make_plan(scenario, **PLANNER_OPTIONS)
    if not result.success:
        raise SlungError(f"scenario {scenario.name!r}: the planner found no plan to track ({result.message})")
    if path is not None:
        try:
            result.save(path)
            _bound_cache(path.parent)
        except OSError as exc:  # a read-only home: go on with the plan in memory
            print(f"slung: plan cache not written ({exc})", file=sys.stderr, flush=True)
    return result


def cached_plan_problem(plan, toml: str) -> str:
    """Why a plan read from the cache must not be flown for the scenario of TOML text ``toml``,
    or ``""``: it must be for that scenario (the TOML inside it the same), a success, and pass
    :func:`slung.verify` as the planner ran it (its ``verify_substeps``, 2 .. 20 RK4 steps per
    interval: a few ms), since a cache file is one anyone with write access to the folder may
    have replaced or damaged."""
    from slung.verification import verify

    if plan.scenario.to_toml() != toml:
        return f"it is a plan for scenario {plan.scenario.name!r}, not this one"
    if not plan.success:
        return f"its status is {plan.status.value}"
    substeps = plan.options.get("verify_substeps", 20)
    substeps = substeps if isinstance(substeps, int) and not isinstance(substeps, bool) and 2 <= substeps <= 20 else 20
    report = verify(plan, substeps=substeps)
    if not report.ok:
        return f"it fails verify ({', '.join(c.name for c in report.failed[:4])})"
    return ""


def plan_cache_dir() -> Path:
    """The disk cache of the environments' plans: ``$SLUNG_CACHE_DIR/plans``, else
    ``$XDG_CACHE_HOME/slung/plans`` or ``~/.cache/slung/plans``."""
    base = os.environ.get("SLUNG_CACHE_DIR") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "slung"
    return Path(base) / "plans"


def plan_cache_path(toml: str) -> Path:
    """The cache file of a scenario (its TOML text) planned with :data:`PLANNER_OPTIONS`."""
    from slung import __version__

    key = json.dumps({"scenario": toml, "planner": PLANNER_OPTIONS, "slung": __version__}, sort_keys=True)
    return plan_cache_dir() / f"{hashlib.sha256(key.encode()).hexdigest()[:32]}.npz"


def clear_plan_cache() -> int:
    """Delete every cached plan file (and the in-process cache); returns the files removed."""
    _PLANS.clear()
    folder = plan_cache_dir()
    removed = 0
    for path in folder.glob("*.npz") if folder.is_dir() else ():
        path.unlink(missing_ok=True)
        removed += 1
    return removed


def _disk_cache_on() -> bool:
    return os.environ.get("SLUNG_PLAN_CACHE", "1") not in ("0", "off", "false", "no")


def _cache_limit_bytes() -> float:
    raw = os.environ.get("SLUNG_PLAN_CACHE_MB", str(DEFAULT_CACHE_MB))
    try:
        value = float(raw)
    except ValueError:
        raise ValidationError("SLUNG_PLAN_CACHE_MB", f"must be a number of megabytes, got {raw!r}") from None
    if not value >= 0:
        raise ValidationError("SLUNG_PLAN_CACHE_MB", f"must be >= 0, got {raw!r}")
    return value * 1e6


def _bound_cache(folder: Path) -> None:
    """Drop the least recently used plans until the folder holds at most the size bound."""
    files = []
    for path in folder.glob("*.npz"):
        try:
            stat = path.stat()
        except OSError:  # removed meanwhile by another process
            continue
        files.append((stat.st_mtime, stat.st_size, path))
    total, limit = sum(size for _, size, _ in files), _cache_limit_bytes()
    for _, size, path in sorted(files, key=lambda f: f[0]):
        if total <= limit:
            break
        path.unlink(missing_ok=True)
        total -= size
