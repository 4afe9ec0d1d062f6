"""The benchmark tables of README.md and docs/benchmarks.md, rendered from the JSON results.

    .venv/bin/python benchmarks/tables.py            # rewrite every marked block
    .venv/bin/python benchmarks/tables.py --check    # exit 1 (and name them) if a block is stale

A table lives in a marked block, ``<!-- table:NAME -->`` ... ``<!-- /table -->``; NAME is one of
:data:`TABLES`, each a function that reads its JSON file(s) under benchmarks/results and returns
the block's text (the table and the line saying where the figures come from). No figure in a
block is typed by hand: re-run the benchmark (``make bench``), then this script.
tests/test_benchmark_tables.py checks that the files are up to date with the JSONs.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

import harness

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
FILES = (ROOT / "README.md", ROOT / "docs" / "benchmarks.md")
BLOCK = re.compile(r"(<!-- table:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /table -->)", re.S)


def sci(x: float, digits: int = 2) -> str:
    """``3.8e3``, ``1.18e6``: ``digits`` significant figures, exponent without sign or zeros."""
    if x == 0 or not math.isfinite(x):
        return str(x)
    exp = math.floor(math.log10(abs(x)))
    mant = round(x / 10**exp, digits - 1)
    if abs(mant) >= 10:
        mant, exp = mant / 10, exp + 1
    return f"{mant:.{digits - 1}f}e{exp}"


def _load(name: str) -> tuple[Any, dict[str, Any]]:
    """(results, the file's provenance: command, commit, machine) of benchmarks/results/NAME."""
    doc = harness.read_json(RESULTS / name)
    if not (isinstance(doc, dict) and "machine" in doc):
        return doc, {}
    top = {k: v for k, v in doc.items() if k not in ("results", "machine")}
    return harness.results_of(doc), {**doc["machine"], **top}


def _source(meta: dict[str, Any], file: str, how: str = "") -> str:
    """'`COMMAND`HOW, at COMMIT (`benchmarks/results/FILE`)' (plus the CasADi release when
    the file records it)."""
    command = meta.get("command") or f"benchmarks/{Path(file).stem}.py"
    if not command.startswith("benchmarks/"):
        command = f"benchmarks/{command}"
    casadi = meta.get("libraries", {}).get("casadi")
    at = f"at {meta.get('commit') or 'an unrecorded commit'}" + (f" with CasADi {casadi}" if casadi else "")
    return textwrap.fill(f"`{command}`{how}, {at} (`benchmarks/results/{file}`)", width=99,
                         break_long_words=False, break_on_hyphens=False)


def _power(x: int) -> str:
    """``10^5`` for 100000, else the number."""
    exp = round(math.log10(x))
    return f"10^{exp}" if x == 10**exp else str(x)


def model_table() -> str:
    rows, meta = _load("model_speed.json")
    lines = [f"| n UAVs | `Model.qdd` on {_power(rows[0]['batch'])} states, s | states/s |",
             "|---|---|---|"]
    lines += [f"| {r['n']} | {r['median_s']:.3f} | {sci(r['states_per_s'])} |" for r in rows if r["n"] in (2, 3, 6)]
    return "\n".join(lines) + f"\n\n{_source(meta, 'model_speed.json')}.\n"


PAPER_MODEL = {"dual": "dual (OBCA)", "distance": "distance"}


def planner_table() -> str:
    rows, meta = _load("planner.json")
    lines = ["| scenario | model | solve s | IPOPT iterations | t_N s | verify | paper: solve s, t_N s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["integrator"] != "rk4":
            continue
        lines.append(f"| {r['scenario']} | {PAPER_MODEL[r['collision']]} | {r['solve_time_s']:.2f} | "
                     f"{r['iterations']} | {r['t_final']:.3f} | {'ok' if r['verify_ok'] else 'FAIL'} | "
                     f"{r['paper_solve_time_s']:.2f}, {r['paper_t_final']:.2f} |")
    runs = meta.get("runs")
    how = (f" (cold solves, median of {runs}, NLP build excluded)" if runs else " (cold solves, NLP build excluded)")
    how += ", RK4, N = 25, compiled derivatives"
    return "\n".join(lines) + f"\n\n{_source(meta, 'planner.json', how)}.\n"


ENV_ROWS = (("env mujoco (Track-v0)", "MuJoCo env (`slung/Track-v0`)"),
            ("env analytic (Track-v0)", "analytic env, single"),
            ("vector analytic B=4096", "analytic vector env, B = 4096"))


def env_table() -> str:
    data, meta = _load("env_speed.json")
    by_case = {r["case"]: r for r in data["rows"]}
    lines = [f"| case ({data['scenario']}, 3 UAVs, 50 Hz control) | env steps/s | UAV-steps/s | x real time |",
             "|---|---|---|---|"]
    for case, label in ENV_ROWS:
        r = by_case[case]
        vector = case.startswith("vector")
        lines.append(f"| {label} | {'-' if vector else round(r['env_steps_per_s'])} | "
                     f"{sci(r['uav_steps_per_s'], 3 if vector else 2)} | "
                     f"{'-' if vector else round(r['real_time_factor'])} |")
    return "\n".join(lines) + f"\n\n{_source(meta, 'env_speed.json')}.\n"


def model_full_table() -> str:
    rows, meta = _load("model_speed.json")
    lines = ["| n | median s | states/s |", "|---|---|---|"]
    lines += [f"| {r['n']} | {r['median_s']:.3f} | {sci(r['states_per_s'])} |" for r in rows]
    how = f" (`Model.qdd` on {_power(rows[0]['batch'])} random states, median of {meta.get('repeats', '?')}, one process)"
    return "\n".join(lines) + f"\n\n{_source(meta, 'model_speed.json', how)}.\n"


def planner_full_table() -> str:
    rows, meta = _load("planner.json")
    lines = ["| scenario | model | transcription | status | solve s (median) | IPOPT iters | build s | t_N s | "
             "verify | dual/distance time | paper: solve s, t_N s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        verify = "ok" if r["verify_ok"] else "fails: " + ", ".join(r["verify_failed"])
        lines.append(f"| {r['scenario']} | {r['collision']} | {r['integrator']}, N={r['nodes']} | {r['status']} | "
                     f"{r['solve_time_s']:.2f} | {r['iterations']} | {r['build_time_s']:.2f} | {r['t_final']:.3f} | "
                     f"{verify} | {r['dual_over_distance_time']:.2f} | "
                     f"{r['paper_solve_time_s']:.2f}, {r['paper_t_final']:.2f} |")
    how = f" (cold solves, median of {meta.get('runs', '?')}, NLP build excluded)"
    return "\n".join(lines) + f"\n\n{_source(meta, 'planner.json', how)}.\n"


# commits of results written before the files recorded theirs (the provenance, not a figure)
COMMITS = {"warmstart-forest-3uav-compiled.json": "57f797a"}
WARMSTART_ROWS = (("cold", "cold (straight-line guess)"), ("learned-primal-dual", "learned, primal + dual"),
                  ("library-primal-dual", "library, primal + dual"))


def _percent(x: float) -> str:
    """``99.5 %``, ``100 %``."""
    return f"{100 * x:.1f}".rstrip("0").rstrip(".") + " %"


def _g(x: float) -> str:
    """``80.5``, ``25``: an integer without a decimal point."""
    return f"{x:g}"


def warmstart_table() -> str:
    file = "warmstart-forest-3uav-compiled.json"
    doc = harness.read_json(RESULTS / file)
    summary, meta = doc["summary"], doc["meta"]
    lines = [f"| {meta['suite']}, {meta['count']} {meta['split']} scenarios | success | IPOPT iterations med | "
             "wall s med | vs cold (iterations / wall) | t_N gap to cold med |", "|---|---|---|---|---|---|"]
    for method, label in WARMSTART_ROWS:
        s = summary[method]
        vs = s.get("vs_cold")
        ratios = f"{vs['iterations_ratio']:.2f}x / {vs['wall_ratio']:.2f}x" if vs else "1.00x / 1.00x"
        gap = f"{100 * vs['median_t_final_rel_diff']:.2f} %" if vs else "-"
        lines.append(f"| {label} | {_percent(s['success_rate'])} | {_g(s['iterations']['median'])} | "
                     f"{s['wall_s']['median']:.2f} | {ratios} | {gap} |")
    command = re.sub(r" --(json|plots) \S+| --no-progress", "", meta["command"])
    source = textwrap.fill(f"`{command}`, compiled derivatives, at {COMMITS[file]} (`benchmarks/results/{file}`).",
                           width=99, break_long_words=False, break_on_hyphens=False)
    return "\n".join(lines) + f"\n\n{source}\n"


def time_limits_table() -> str:
    rows, meta = _load("time_limits.json")
    lines = ["| case | limit s | wall s (median) | wall s (max) | allowed s | ok | status | slowest call: IPOPT / rest s |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b = r["slowest"]
        rest = b["prepare_s"] + b["verify_s"] + b["rest_s"]
        lines.append(f"| {r['case']} | {r['limit_s']:g} | {r['wall_s_median']:.3f} | {r['wall_s_max']:.3f} | "
                     f"{r['allowed_s']:.2f} | {'yes' if r['ok'] else '**no**'} | {', '.join(r['statuses'])} | "
                     f"{b['ipopt_s']:.3f} / {rest:.3f} |")
    passed = sum(r["ok"] for r in rows)
    load = meta.get("load_1min")
    how = f" ({passed} of {len(rows)} rows within the limit plus 0.05 s" + (f"; load {load:.1f}" if load else "") + ")"
    return "\n".join(lines) + f"\n\n{_source(meta, 'time_limits.json', how)}.\n"


#: the team sizes of the re-plan scaling table, each a forest-Nuav closed loop's JSON
SCALING_TEAMS = (2, 3, 4, 6, 8)


def replan_scaling_table() -> str:
    """Re-plans in closed loop by team size: ``slung evaluate tracking --controller replan`` JSONs."""
    from slung.closedloop.replanning import replan_statistics

    lines = ["| team | episodes | delivered | contacts | tension lost | re-plans | IPOPT iterations median / p95 "
             "| CPU median / p95 | cut by the time limit | took effect |", "|---|---|---|---|---|---|---|---|---|---|"]
    commits = set()
    for n in SCALING_TEAMS:
        doc = harness.read_json(RESULTS / f"replan-scaling-forest-{n}uav.json")
        meta, summary = doc["meta"], doc["summary"]["replan"]
        stats = replan_statistics(meta["replans"])
        commits.add(meta["machine"]["commit"])
        lines.append(f"| forest-{n}uav | {summary['episodes']} | {_percent(summary['delivered_rate'])} | "
                     f"{summary['contacts']} | {summary['tension_lost']} | {stats['replans']} | "
                     f"{_g(stats['iterations_median'])} / {_g(stats['iterations_p95'])} | "
                     f"{1e3 * stats['wall_median_s']:.0f} / {1e3 * stats['wall_p95_s']:.0f} ms | "
                     f"{_percent(stats['cut_rate'])} | {_percent(stats['used_rate'])} |")
    source = (f"`slung evaluate tracking --controller replan --no-expert --suite forest-Nuav --split test --count C "
              f"--seeds 2 --backend mujoco --disturbances default --replan-option clock=cpu`, at "
              f"{', '.join(sorted(commits))} (`benchmarks/results/replan-scaling-forest-2uav.json`, and the same for "
              f"{', '.join(str(n) for n in SCALING_TEAMS[1:-1])} and {SCALING_TEAMS[-1]} UAVs)")
    return "\n".join(lines) + "\n\n" + textwrap.fill(source, width=99, break_long_words=False,
                                                     break_on_hyphens=False) + ".\n"


TABLES: dict[str, Callable[[], str]] = {"replan-scaling": replan_scaling_table, "time-limits": time_limits_table, "warmstart": warmstart_table, "model": model_table, "model-full": model_full_table,
                                        "planner": planner_table, "planner-full": planner_full_table,
                                        "env-speed": env_table}


def render(text: str) -> str:
    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in TABLES:
            raise SystemExit(f"unknown table {name!r}; known: {', '.join(TABLES)}")
        return m.group(1) + TABLES[name]() + m.group(4)

    return BLOCK.sub(one, text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a file is stale")
    args = parser.parse_args(argv)
    stale = []
    for path in FILES:
        text = path.read_text(encoding="utf-8")
        new = render(text)
        if new != text:
            stale.append(path.relative_to(ROOT).as_posix())
            if not args.check:
                from slung.infra.atomic import atomic_write_text

                atomic_write_text(path, new)
    if stale:
        print(("stale: " if args.check else "rewrote: ") + ", ".join(stale))
    return 1 if (stale and args.check) else 0


if __name__ == "__main__":
    sys.exit(main())
