"""One solved problem as a flat record: the plain arrays a shard stores and a loader stacks.

A record is a ``dict[str, value]`` whose keys are HDF5 dataset paths (``"plan/states"``) and
whose values are numpy arrays, numbers, booleans or strings. Every record of a dataset has the
same keys (a failed solve keeps its status and message and fills missing arrays with NaN of
the expected shape where it is known), so that records stack into training arrays.

Layout (``n`` UAVs, ``N`` nodes, ``nx = 2 (3 + 2n)``, ``nu = 3n``, ``K`` obstacles):

* ``index`` (int): scenario index within the split; ``global_index`` (int): index into the
  suite's seed stream (scenario drawn with ``default_rng([suite.seed, global_index])``);
* ``status`` (str: solved | infeasible | max_iter | time_limit | error), ``success`` (bool),
  ``message`` (str);
* ``scenario/toml`` (str, exact), ``scenario/features`` (F,) float64 (see
  :func:`scenario_features`);
* ``plan/options`` (JSON str: the options the planner used), ``plan/t_final`` (s), ``plan/times`` (N+1,) s, ``plan/states`` (N+1, nx),
  ``plan/controls`` (N, nu) N, ``plan/tensions`` (N+1 or N, n) N, ``plan/multipliers/<name>``;
* ``stats/iterations``, ``stats/solve_time_s``, ``stats/build_time_s``, ``stats/objective``,
  ``stats/constraint_violation``, ``stats/wall_time_s`` (time in the worker, s);
* ``verify/ok`` (bool), ``verify/message`` (str: why there is no report, else empty) and
  ``verify/<check>`` (float), ``verify/<check>_ok`` (bool) for each check of the verify report.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from slung.scenario import Scenario

STATUSES = ("solved", "infeasible", "max_iter", "time_limit", "error", "unverified")

Record = dict[str, Any]

_STAT_KEYS = ("iterations", "solve_time_s", "build_time_s", "objective", "constraint_violation")


def scenario_features(scenario: Scenario) -> np.ndarray:
    """Flat float64 description of a scenario for learning, shape (F,).

    ``F = 1 + 2n + 2 (3 + 2n) + 4K``: payload mass (kg), UAV masses (n, kg), cable lengths
    (n, m), start ``q`` (3 + 2n; m, rad), goal ``q`` (3 + 2n), then per obstacle ``[cx, cy,
    radius, height]`` (m) for cylinders, or ``[cx, cy, hx, hz]`` for boxes (half sizes).
    """
    s = scenario.system
    parts = [np.array([s.payload_mass]), np.asarray(s.uav_mass), np.asarray(s.cable_length),
             scenario.start.q(), scenario.goal.q()]
    for obstacle in scenario.obstacles:
        d = obstacle.to_dict()
        if d.get("type", "cylinder") == "cylinder":
            parts.append(np.array([*d["center"][:2], d["radius"], d["height"]], dtype=float))
        else:
            parts.append(np.array([*d["center"][:2], d["half_size"][0], d["half_size"][2]], dtype=float))
    return np.concatenate(parts).astype(np.float64)


def shapes(scenario: Scenario, nodes: int | None) -> dict[str, tuple[int, ...]]:
    """Expected array shapes of a plan for ``scenario`` with ``nodes`` intervals (None: unknown)."""
    nx, nu = scenario.system.nx, scenario.system.nu
    if nodes is None:
        return {}
    return {"plan/times": (nodes + 1,), "plan/states": (nodes + 1, nx), "plan/controls": (nodes, nu)}


def _number(value: Any) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return math.nan
    return out


def _status_name(status: Any) -> str:
    # the planner's status is an enum; accept its value, its name, or a plain string
    name = getattr(status, "value", status)
    name = str(getattr(status, "name", name) if not isinstance(name, str) else name).lower()
    return name if name in STATUSES else "error"


def _clean_key(name: str) -> str:
    return re.sub(r"[^0-9A-Za-z_]+", "_", str(name)).strip("_") or "value"


def _verify_figures(report: Any) -> Record:
    """``verify/ok``, ``verify/message`` and per check ``verify/<name>`` (its value, float) and
    ``verify/<name>_ok`` (bool), from a :class:`slung.verify.Report` (its ``checks``) or any
    object with ``ok`` and ``checks``/``rows`` (objects, mappings or tuples of name, value, ok)."""
    out: Record = {"verify/ok": bool(getattr(report, "ok", False)) if report is not None else False,
                   "verify/message": str(getattr(report, "message", "") if report is not None
                                         else "not verified")}
    if report is None:
        return out
    rows = getattr(report, "checks", None)
    if rows is None:
        rows = getattr(report, "rows", None)
    if rows is None:
        return out
    if isinstance(rows, Mapping):
        rows = [{"name": k, "value": v} for k, v in rows.items()]
    for row in rows:
        if isinstance(row, Mapping):
            name, value, ok = row.get("name"), row.get("value"), row.get("ok")
        elif isinstance(row, (tuple, list)):
            name, value = row[0], row[1] if len(row) > 1 else None
            ok = row[-1] if len(row) > 2 and isinstance(row[-1], (bool, np.bool_)) else None
        else:
            name = getattr(row, "name", None)
            value = getattr(row, "value", None)
            ok = getattr(row, "ok", None)
        if name is None:
            continue
        key = _clean_key(name)
        out[f"verify/{key}"] = _number(value)
        if ok is not None:
            out[f"verify/{key}_ok"] = bool(ok)
    return out


def _plain(value: Any) -> Any:
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "__dataclass_fields__"):
        from dataclasses import asdict

        return _plain(asdict(value))
    if hasattr(value, "value"):
        return _plain(value.value)
    return str(value)


def _array(value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    if value is None:
        return np.full(shape if shape is not None else (0,), np.nan)
    return np.asarray(value, dtype=np.float64)


def plan_record(plan: Any, report: Any, scenario: Scenario, *, index: int, global_index: int,
                nodes: int | None = None, wall_time_s: float = math.nan) -> Record:
    """Encode a planner result (a :class:`slung.Plan` or anything with its fields) as a record.

    Args:
        plan: the plan; its ``status``, ``states``, ``controls`` ... are read by name.
        report: the :func:`slung.verify` report of the plan, or None when verification failed.
        scenario: the planned scenario.
        index, global_index: scenario index in the split and in the suite's seed stream.
        nodes: number of intervals N, used to shape NaN arrays of a plan without them.
        wall_time_s: time the worker spent on this problem (s).
    """
    expected = shapes(scenario, nodes)
    record = base_record(scenario, index=index, global_index=global_index)
    record.update({
        "status": _status_name(getattr(plan, "status", "error")),
        "success": bool(getattr(plan, "success", False)),
        "message": str(getattr(plan, "message", "")),
        "plan/t_final": _number(getattr(plan, "t_final", math.nan)),
        # the options the planner actually used (its defaults included), for reproduction
        "plan/options": json.dumps(_plain(getattr(plan, "options", None)), sort_keys=True, default=str),
    })
    for key in ("times", "states", "controls"):
        record[f"plan/{key}"] = _array(getattr(plan, key, None), expected.get(f"plan/{key}"))
    tensions = getattr(plan, "tensions", None)
    record["plan/tensions"] = _array(tensions)
    multipliers = getattr(plan, "multipliers", None)
    if isinstance(multipliers, Mapping):
        for name, value in multipliers.items():
            record[f"plan/multipliers/{_clean_key(name)}"] = _array(value)
    elif multipliers is not None:
        record["plan/multipliers/all"] = _array(multipliers).reshape(-1)
    stats = getattr(plan, "stats", None)
    for key in _STAT_KEYS:
        value = stats.get(key) if isinstance(stats, Mapping) else getattr(stats, key, None)
        record[f"stats/{key}"] = _number(value)
    record["stats/wall_time_s"] = float(wall_time_s)
    record.update(_verify_figures(report))
    return record


def base_record(scenario: Scenario, *, index: int, global_index: int) -> Record:
    """The scenario part of a record (what is known before any solve)."""
    return {
        "index": int(index),
        "global_index": int(global_index),
        "scenario/toml": scenario.to_toml(),
        "scenario/features": scenario_features(scenario),
    }


def failure_record(scenario: Scenario, *, index: int, global_index: int, status: str,
                   message: str, nodes: int | None = None, wall_time_s: float = math.nan) -> Record:
    """A record for a problem that produced no plan (crash, hang stopped by the guard, bug)."""
    record = base_record(scenario, index=index, global_index=global_index)
    expected = shapes(scenario, nodes)
    record.update({
        "status": status if status in STATUSES else "error",
        "success": False,
        "message": message,
        "plan/t_final": math.nan,
        "plan/options": "null",
        "plan/times": _array(None, expected.get("plan/times")),
        "plan/states": _array(None, expected.get("plan/states")),
        "plan/controls": _array(None, expected.get("plan/controls")),
        "plan/tensions": _array(None),
        "stats/wall_time_s": float(wall_time_s),
        "verify/ok": False,
        "verify/message": "no plan to verify",
    })
    for key in _STAT_KEYS:
        record[f"stats/{key}"] = math.nan
    return record
