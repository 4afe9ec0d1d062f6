"""The benchmark scripts' one harness: threads, warm-up, A-B alternation, statistics, JSON.

A script imports it first and calls :func:`single_threaded` before numpy, CasADi or MuJoCo are
imported (their thread pools read the environment once)::

    import harness
    harness.single_threaded()

    import slung  # noqa: E402
    ...
    times = harness.timed(lambda: model.qdd(q, qd, u), repeats=7, warmup=1)
    print(harness.stats(times))                 # samples, median, p90, p95, min, max, mean
    pairs = harness.alternate({"dual": solve_dual, "distance": solve_distance}, rounds=5)
    harness.write_json(path, rows, benchmark="planner", argv=sys.argv)

:func:`write_json` writes atomically (a half-written file is never left behind) and records the
machine (CPU, cores, OS, Python), the commit (and whether the tree had local changes), the
library versions and the thread settings beside the results:
``{"benchmark", "results", "machine"}``. :func:`results_of` reads that layout and the older
files (the results at the top level) alike. Statistics are numpy's default (linearly
interpolated) percentiles, computed without numpy so that this module imports nothing heavy.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")
REPO = Path(__file__).resolve().parents[1]


def single_threaded(threads: int = 1) -> None:
    """One thread for OpenMP (CasADi's maps, MUMPS' BLAS) unless the caller's shell set it:
    benchmarks run beside other work and compare like with like. Call before the imports."""
    os.environ.setdefault("OMP_NUM_THREADS", str(threads))


def timed(fn: Callable[[], Any], repeats: int, warmup: int = 1) -> list[float]:
    """Wall seconds of ``repeats`` calls of ``fn`` after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def alternate(variants: Mapping[str, Callable[[], T]], rounds: int, warmup: int = 1,
              clock: Callable[[T, float], float] | None = None) -> dict[str, list[tuple[float, T]]]:
    """A-B(-C...) alternation: each round calls every variant once, the order reversed every
    other round (A B, B A, ...), so drift of the machine falls on all alike. ``warmup`` rounds
    first, untimed. Returns per variant ``(seconds, result)`` per round; ``clock(result,
    wall)`` picks the seconds (e.g. the solver's own time from the result), wall by default."""
    names = list(variants)
    for _ in range(warmup):
        for name in names:
            variants[name]()
    out: dict[str, list[tuple[float, T]]] = {name: [] for name in names}
    for r in range(rounds):
        for name in (names if r % 2 == 0 else names[::-1]):
            t0 = time.perf_counter()
            result = variants[name]()
            wall = time.perf_counter() - t0
            out[name].append((clock(result, wall) if clock else wall, result))
    return out


def paired_ratio(a: Sequence[float], b: Sequence[float]) -> float:
    """Median of the per-round ratios b / a (rounds of :func:`alternate`)."""
    return median([y / x for x, y in zip(a, b, strict=True)])


def percentile(values: Iterable[float], q: float) -> float:
    """The q-th percentile (0-100), linearly interpolated as numpy's default; nan when empty."""
    v = sorted(float(x) for x in values)
    if not v:
        return math.nan
    pos = (len(v) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


def median(values: Iterable[float]) -> float:
    return percentile(values, 50.0)


def stats(values: Iterable[float], prefix: str = "", suffix: str = "") -> dict[str, float]:
    """``samples``, ``median``, ``p90``, ``p95``, ``min``, ``max``, ``mean`` of ``values`` (keys
    as ``{prefix}median{suffix}``, e.g. ``stats(walls, "wall_", "_s")``)."""
    v = [float(x) for x in values]
    out = {"samples": len(v), "median": median(v), "p90": percentile(v, 90), "p95": percentile(v, 95),
           "min": min(v) if v else math.nan, "max": max(v) if v else math.nan,
           "mean": sum(v) / len(v) if v else math.nan}
    return {(k if k == "samples" else f"{prefix}{k}{suffix}"): x for k, x in out.items()}


def _started_at() -> dict[str, Any]:
    """The commit and local changes of the tree when the script started (what it runs)."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": git("rev-parse", "--short=7", "HEAD"), "dirty": bool(status) if status is not None else None}


STARTED_AT = _started_at()


def machine() -> dict[str, Any]:
    """Where and with what the figures were measured (:func:`slung.infra.provenance.machine`),
    with the commit the script started at."""
    # imported here, not at the top: this module is imported before numpy (single_threaded)
    from slung.infra.provenance import machine as measured_on

    return {**measured_on(REPO), **STARTED_AT}


def write_json(path: str | Path, results: Any, benchmark: str | None = None,
               argv: Sequence[str] | None = None, **meta: Any) -> Path:
    """Write ``{"benchmark", "command", **meta, "results", "machine"}`` to ``path`` atomically
    (parent folders made)."""
    from slung.infra.atomic import atomic_write_text

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    command = None if argv is None else " ".join([Path(argv[0]).as_posix(), *argv[1:]])
    doc = {"benchmark": benchmark or Path(sys.argv[0]).stem, "command": command, **meta,
           "results": results, "machine": machine()}
    atomic_write_text(path, json.dumps(doc, indent=1, default=_jsonable) + "\n")
    return path


def read_json(path: str | Path) -> Any:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def results_of(doc: Any) -> Any:
    """The results of a harness file, or an older file as it is."""
    if isinstance(doc, dict) and "results" in doc and "machine" in doc:
        return doc["results"]
    return doc


def tasks(scenarios: Sequence[str], suites: Sequence[str], split: str, count: int) -> list[tuple[str, Any]]:
    """``(label, Scenario)`` of each named (or TOML) scenario, then of the first ``count``
    scenarios of each suite's ``split`` (labelled ``"<suite> <split> <i>"``)."""
    from slung.families import Suite
    from slung.scenario import Scenario

    named = [(name, Scenario.load(name)) for name in scenarios]
    for suite in suites:
        family = Suite.load(suite)
        named += [(f"{suite} {split} {i}", family.scenario(split, i)) for i in range(count)]
    return named


def _jsonable(value: Any) -> Any:
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON: {type(value).__name__}")
