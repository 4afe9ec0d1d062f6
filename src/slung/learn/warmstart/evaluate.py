"""Warm starts versus IPOPT cold solves on held-out scenarios: one harness for every method.

Methods (each one IPOPT solve of the same NLP configuration the model was trained for):

* ``cold``: the planner's default straight-line guess and its default IPOPT options;
* ``nearest``: primal guess from the nearest training scenario (:mod:`slung.learn.warmstart.neighbour`);
* ``learned-primal``: the model's ``t_N``, states and controls only;
* ``learned-primal-dual``: the model's full primal-dual point (``x``, ``lam_g``, ``lam_x``)
  with IPOPT's warm-start options;
* ``library-primal`` / ``library-primal-dual``: the training solution that, carried over to
  the scenario, clears its obstacles best (:mod:`slung.learn.warmstart.library`), primal only, or with
  its own obstacle-free multipliers and the learned OBCA multipliers;
* ``oracle``: the cold solution itself fed back as a primal-dual warm start (the floor).

Per scenario and method: status, iterations, inference time, solve time (the wall time of
:func:`slung.plan`, NLP building excluded: every problem shape and IPOPT option set is built
before timing starts when ``prewarm``), ``t_N`` and its gap to the best ``t_N`` any method
found, and :func:`slung.verify` ok.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import slung
from slung.errors import SlungError, ValidationError
from slung.families import Suite
from slung.infra.atomic import atomic_write_text
from slung.infra.provenance import with_machine
from slung.infra.subprocesses import die_with_parent
from slung.learn.warmstart.library import library_guess
from slung.learn.warmstart.model import WarmStartModel
from slung.learn.warmstart.neighbour import neighbour_guess
from slung.planner import get_planner, warm_start
from slung.planner.guess import WARM_START_OPTIONS
from slung.plot.common import save_figure

METHODS = ("cold", "nearest", "learned-primal", "learned-primal-dual", "library-primal", "library-primal-dual",
           "oracle")
# the methods the bars (success, iterations and wall time against cold, t_N within 1 %) are read
# for: the learned ones with multipliers
BAR_METHODS = ("learned-primal-dual", "library-primal-dual")

# IPOPT options per method on top of the planner's defaults (primal-dual starts also get the
# planner's WARM_START_OPTIONS). A predicted point violates some inequality rows, so its slacks
# start further inside their bounds, and it solves the barrier problem at mu_target (well posed
# next to a solution; a cold start must not get it): see docs/design-notes/mu-target.md.
_PREDICTED = {"mu_init": 1e-3, "warm_start_slack_bound_push": 1e-2, "mu_target": 2e-5}
METHOD_IPOPT: dict[str, dict[str, Any]] = {
    "cold": {},
    "nearest": {},
    "learned-primal": {},
    "learned-primal-dual": dict(_PREDICTED),
    "library-primal": {},
    "library-primal-dual": dict(_PREDICTED),
    "oracle": {},
}
PRIMAL_DUAL = ("learned-primal-dual", "library-primal-dual", "oracle")


@dataclass(frozen=True)
class Row:
    """One (scenario, method) result; times in s, ``t_final`` in s."""

    scenario: int
    method: str
    status: str
    success: bool
    iterations: int
    inference_s: float
    solve_s: float
    wall_s: float
    t_final: float
    t_gap: float  # (t_N - best t_N of this scenario) / best, NaN if this method failed
    verify_ok: bool
    warm_start: bool


def effective_ipopt(method: str) -> dict[str, Any]:
    """The IPOPT options ``method`` actually runs with (what the JSON records)."""
    base = dict(WARM_START_OPTIONS) if method in PRIMAL_DUAL else {}
    return {**base, **METHOD_IPOPT[method]}


def prewarm(model, scenario, methods: Sequence[str], time_limit: float | None) -> float:
    """Build the NLP for every kept-obstacle count and the IPOPT instance of every method, so
    that no timed solve pays for building; returns the seconds spent."""
    t0 = time.perf_counter()
    lay = model.layout
    for count in range(lay.n_obstacles + 1):
        planner = get_planner(lay.shape(count))
        lay.g_indices(count)  # the constraint map of this shape, read once
        for method in methods:
            ipopt = dict(METHOD_IPOPT[method])
            if method in PRIMAL_DUAL:
                ipopt = {**WARM_START_OPTIONS, **ipopt}
            if time_limit is not None:
                ipopt["max_wall_time"] = float(time_limit)
            planner.get_solver(ipopt)
    return time.perf_counter() - t0


def _verify_ok(plan) -> bool:
    try:
        return bool(slung.verify(plan).ok)
    except Exception:  # noqa: BLE001 - a plan that cannot be verified is not ok
        return False


def solve_method(model, scenario, method: str, cold_plan, time_limit: float | None,
                 ipopt: dict[str, Any] | None = None):
    """One timed solve of ``scenario`` by ``method``; returns ``(plan or None, inference_s,
    solve_s)``. The oracle needs a successful ``cold_plan`` (else it is skipped: None).
    ``ipopt`` replaces the method's :data:`METHOD_IPOPT` entry (for option sweeps)."""
    kw = model.planner_kwargs()
    kw["options"] = {**kw["options"], "ipopt": dict(METHOD_IPOPT[method] if ipopt is None else ipopt)}
    t0 = time.perf_counter()
    if method == "cold":
        guess = None
    elif method == "nearest":
        guess = neighbour_guess(model, scenario)
    elif method == "learned-primal":
        guess = model.guess(scenario, duals=False)
    elif method == "learned-primal-dual":
        guess = model.guess(scenario, duals=True)
    elif method in ("library-primal", "library-primal-dual"):
        guess = library_guess(model, scenario, duals=method == "library-primal-dual")
    elif method == "oracle":
        if cold_plan is None or not cold_plan.success:
            return None, 0.0, 0.0
        guess = warm_start(cold_plan)
    else:
        raise ValidationError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    inference = time.perf_counter() - t0 if method not in ("cold", "oracle") else 0.0
    t1 = time.perf_counter()
    plan = slung.plan(scenario, initial_guess=guess, time_limit=time_limit, **kw)
    return plan, inference, time.perf_counter() - t1


def evaluate(model, scenarios: Sequence[tuple[int, Any]], methods: Sequence[str] = METHODS, *,
             time_limit: float | None = 60.0, progress: bool = True, verify: bool = True,
             do_prewarm: bool = True, on_scenario: Callable[[list[Row]], None] | None = None) -> list[Row]:
    """Run every method on every ``(index, scenario)``; rows in scenario then method order;
    ``on_scenario(rows so far)`` after each scenario."""
    from tqdm.auto import tqdm

    _check_methods(methods)
    if do_prewarm and scenarios:
        prewarm(model, scenarios[0][1], methods, time_limit)
    rows: list[Row] = []
    for index, scenario in tqdm(scenarios, desc="evaluate", disable=not progress):
        rows.extend(_scenario_rows(model, index, scenario, methods, time_limit, verify))
        if on_scenario is not None:
            on_scenario(rows)
    return rows


def _scenario_rows(model, index: int, scenario, methods: Sequence[str], time_limit: float | None,
                   verify: bool) -> list[Row]:
    """Every method on one scenario (cold first, so the oracle can use its solution)."""
    results, cold_plan = {}, None
    for method in methods:
        plan, inference, solve = solve_method(model, scenario, method, cold_plan, time_limit)
        if method == "cold":
            cold_plan = plan
        if plan is not None:
            results[method] = (plan, inference, solve)
    finite = [p.t_final for p, _, _ in results.values() if p.success]
    best = min(finite) if finite else np.nan
    rows = []
    for method, (plan, inference, solve) in results.items():
        ok = plan.success
        rows.append(Row(int(index), method, plan.status.value, bool(ok), int(plan.stats.get("iterations", -1)),
                        float(inference), float(solve), float(inference + solve), float(plan.t_final),
                        float((plan.t_final - best) / best) if ok else float("nan"),
                        _verify_ok(plan) if (verify and ok) else False,
                        bool(plan.stats.get("warm_start", False))))
    return rows


# one model per worker process of evaluate_parallel
_WORKER: dict[str, Any] = {}


def _worker_init(model_path: str, suite: str, split: str, methods: tuple[str, ...],
                 time_limit: float | None, verify: bool) -> None:
    import torch


    # a parent stopped by SIGTERM/SIGKILL leaves no ProcessPoolExecutor worker solving on
    die_with_parent()
    torch.set_num_threads(1)
    model = WarmStartModel.load(model_path)
    s = Suite.load(suite)
    prewarm(model, s.scenario(split, 0), methods, time_limit)
    _WORKER.update(model=model, suite=s, split=split, methods=methods, time_limit=time_limit, verify=verify)


def _worker_task(index: int) -> list[Row]:
    w = _WORKER
    return _scenario_rows(w["model"], index, w["suite"].scenario(w["split"], index), w["methods"],
                          w["time_limit"], w["verify"])


def evaluate_parallel(model_path: str | Path, suite: str, split: str, indices: Sequence[int],
                      methods: Sequence[str] = METHODS, *, workers: int = 2,
                      time_limit: float | None = 60.0, verify: bool = True, progress: bool = True,
                      on_scenario: Callable[[list[Row]], None] | None = None) -> list[Row]:
    """:func:`evaluate` over ``workers`` processes, one scenario per task (each worker loads the
    model and builds every NLP once before its first timed solve). All methods of a scenario
    run in the same process one after another, so their times stay comparable.
    ``on_scenario(rows so far)`` is called after each finished scenario (e.g. to checkpoint)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm.auto import tqdm

    _check_methods(methods)
    rows: dict[int, list[Row]] = {}
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                             initargs=(str(model_path), suite, split, tuple(methods), time_limit, verify)) as pool:
        futures = {pool.submit(_worker_task, int(i)): int(i) for i in indices}
        for fut in tqdm(as_completed(futures), total=len(futures), desc="evaluate", disable=not progress):
            rows[futures[fut]] = fut.result()
            if on_scenario is not None:
                on_scenario([r for i in sorted(rows) for r in rows[i]])
    return [r for i in sorted(rows) for r in rows[i]]


def _check_methods(methods: Sequence[str]) -> None:
    for m in methods:
        if m not in METHODS:
            raise ValidationError("methods", f"unknown method {m!r}; known: {', '.join(METHODS)}")
    if "oracle" in methods and "cold" not in methods:
        raise ValidationError("methods", "the oracle needs the cold solve: include 'cold'")
    if "oracle" in methods and list(methods).index("oracle") < list(methods).index("cold"):
        raise ValidationError("methods", "'cold' must come before 'oracle'")


# ---- summary --------------------------------------------------------------------------------
def _stats(values: np.ndarray) -> dict[str, float]:
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {"median": float("nan"), "p90": float("nan"), "max": float("nan")}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)), "max": float(np.max(v))}


def summarise(rows: Sequence[Row]) -> dict[str, Any]:
    """Per method: success rate, verify rate, iterations / inference / solve / wall / t_N gap
    (median, p90, max over all its scenarios; t_N gap over its successes), and the ratios to
    cold on the scenarios both ran."""
    by: dict[str, list[Row]] = {}
    for r in rows:
        by.setdefault(r.method, []).append(r)
    cold = {r.scenario: r for r in by.get("cold", [])}
    out: dict[str, Any] = {}
    for method, rs in by.items():
        entry: dict[str, Any] = {
            "scenarios": len(rs),
            "success_rate": float(np.mean([r.success for r in rs])),
            "verify_rate": float(np.mean([r.verify_ok for r in rs])),
            "iterations": _stats(np.array([r.iterations for r in rs])),
            "inference_s": _stats(np.array([r.inference_s for r in rs])),
            "solve_s": _stats(np.array([r.solve_s for r in rs])),
            "wall_s": _stats(np.array([r.wall_s for r in rs])),
            "t_gap": _stats(np.array([r.t_gap for r in rs])),
            "ipopt": effective_ipopt(method),
        }
        both = [(cold[r.scenario], r) for r in rs if r.scenario in cold]
        if both and method != "cold":
            c_it = np.median([c.iterations for c, _ in both])
            m_it = np.median([r.iterations for _, r in both])
            c_w = np.median([c.wall_s for c, _ in both])
            m_w = np.median([r.wall_s for _, r in both])
            signed = [(r.t_final - c.t_final) / c.t_final for c, r in both if c.success and r.success]
            dt = np.abs(signed)
            entry["vs_cold"] = {
                "scenarios": len(both),
                "cold_success_rate": float(np.mean([c.success for c, _ in both])),
                "iterations_ratio": float(c_it / max(m_it, 1)),
                "wall_ratio": float(c_w / m_w) if m_w > 0 else float("inf"),
                "median_t_final_rel_diff": float(np.median(dt)) if len(dt) else float("nan"),
                # signed: negative when this method found a faster plan than cold (another
                # local optimum); the bar reads the absolute difference above
                "median_t_final_signed_rel_diff": float(np.median(signed)) if signed else float("nan"),
                "t_final_faster_than_cold_rate": float(np.mean(np.asarray(signed) < -1e-3)) if signed else float("nan"),
                "both_succeeded": len(dt),
            }
        out[method] = entry
    return out


def bars(summary: dict[str, Any], method: str = "learned-primal-dual") -> dict[str, Any]:
    """The warm-start bars for ``method`` against cold (success, median iterations and wall time,
    median |t_N - cold's|): pass/fail with the measured figures."""
    m = summary.get(method, {}).get("vs_cold")
    if not m:
        return {}
    return {
        "success_rate_at_least_cold": {"ok": summary[method]["success_rate"] >= m["cold_success_rate"],
                                       "value": summary[method]["success_rate"], "cold": m["cold_success_rate"]},
        "median_iterations_3x_fewer": {"ok": m["iterations_ratio"] >= 3.0, "value": m["iterations_ratio"]},
        "median_wall_2x_lower": {"ok": m["wall_ratio"] >= 2.0, "value": m["wall_ratio"]},
        "median_t_final_within_1pct": {"ok": bool(m["median_t_final_rel_diff"] <= 0.01),
                                       "value": m["median_t_final_rel_diff"],
                                       "signed_median": m.get("median_t_final_signed_rel_diff"),
                                       "faster_than_cold_rate": m.get("t_final_faster_than_cold_rate")},
    }


def all_bars(summary: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """:func:`bars` of every method in :data:`BAR_METHODS`."""
    return {method: bars(summary, method) for method in BAR_METHODS}


def table(summary: dict[str, Any]) -> str:
    """Markdown table: one line per method."""
    head = ("| method | n | success | verify ok | iterations med / p90 / max | wall s (inference incl.) "
            "med / p90 / max | inference s med | t_N gap med / p90 / max | iters vs cold | wall vs cold |")
    lines = [head, "|" + "---|" * 11]
    order = [m for m in METHODS if m in summary]
    for method in order:
        e = summary[method]
        it, w, g = e["iterations"], e["wall_s"], e["t_gap"]
        vs = e.get("vs_cold", {})
        lines.append(
            f"| {method} | {e['scenarios']} | {e['success_rate']:.1%} | {e['verify_rate']:.1%} | "
            f"{it['median']:.0f} / {it['p90']:.0f} / {it['max']:.0f} | "
            f"{w['median']:.3f} / {w['p90']:.3f} / {w['max']:.3f} | {e['inference_s']['median']:.4f} | "
            f"{g['median']:.2%} / {g['p90']:.2%} / {g['max']:.2%} | "
            f"{vs.get('iterations_ratio', 1.0):.2f}x | {vs.get('wall_ratio', 1.0):.2f}x |")
    return "\n".join(lines)


def write_json(path: str | Path, rows: Sequence[Row], summary: dict[str, Any], meta: dict[str, Any]) -> Path:
    """Rows, summary, bars and run metadata (with :func:`slung.infra.provenance.machine`) as one
    JSON file (atomic write)."""
    path = Path(path)
    doc = {"meta": with_machine(meta), "summary": summary, "bars": all_bars(summary), "rows": [asdict(r) for r in rows]}
    atomic_write_text(path, json.dumps(doc, indent=1, default=float, allow_nan=True))
    return path


def read_rows(path: str | Path) -> tuple[list[Row], dict[str, Any]]:
    """Rows and metadata back from a JSON written by :func:`write_json` (possibly partial)."""
    doc = json.loads(Path(path).read_text())
    return [Row(**r) for r in doc["rows"]], doc.get("meta", {})


#: what must agree between a partial JSON and a new run for the old rows to be reused
RESUME_KEYS = ("model", "suite", "split", "methods", "time_limit_s", "planner")


def resumable_rows(path: str | Path, meta: dict[str, Any], indices: Sequence[int]) -> list[Row]:
    """Rows of an earlier run at ``path`` that a run described by ``meta`` can keep: those of
    scenarios in ``indices`` with every method done. Raises :class:`SlungError` when the earlier
    run used another model, suite, split, method list, time limit or planner setup."""
    rows, old = read_rows(path)
    differ = [k for k in RESUME_KEYS if json.loads(json.dumps(old.get(k), default=float))
              != json.loads(json.dumps(meta.get(k), default=float))]
    if differ:
        raise SlungError(f"{path}: cannot resume, the earlier run differs in {', '.join(differ)}")
    wanted, methods = set(int(i) for i in indices), set(meta["methods"])
    by_scenario: dict[int, list[Row]] = {}
    for r in rows:
        if r.scenario in wanted:
            by_scenario.setdefault(r.scenario, []).append(r)
    return [r for i in sorted(by_scenario) if {r.method for r in by_scenario[i]} == methods
            for r in by_scenario[i]]


def plot_cdfs(path: str | Path, rows: Sequence[Row]) -> Path:
    """Two panels: empirical CDF of wall time (inference + solve) and of IPOPT iterations per
    method (failed solves included at their values). Written as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for method in METHODS:
        rs = [r for r in rows if r.method == method]
        if not rs:
            continue
        for ax, key in zip(axes, ("wall_s", "iterations"), strict=True):
            v = np.sort([getattr(r, key) for r in rs])
            ax.step(np.maximum(v, 1e-3 if key == "wall_s" else 0.5), np.arange(1, len(v) + 1) / len(v),
                    where="post", label=method)
    for ax, label in zip(axes, ("wall time per solve, inference included (s)", "IPOPT iterations"), strict=True):
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of scenarios")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
