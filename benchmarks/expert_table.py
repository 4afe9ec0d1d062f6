"""The expert-quality table of docs/benchmarks.md from benchmarks/expert_quality.py's JSON files.

    .venv/bin/python benchmarks/expert_table.py benchmarks/results/expert-*-test*.json
"""

from __future__ import annotations

import sys
from pathlib import Path

import harness


def row(path: Path) -> str:
    data = harness.results_of(harness.read_json(path))
    s = data["summary"]
    return (f"| {data['suite']} | {data['split']} | {s['scenarios']} | {s['chosen_success']} | "
            f"{s['chosen_verified']} | {s.get('refined', '-')} | {s['lowest_floor_clearance_m']:.3f} | "
            f"{s.get('wall_s_median', s['straight']['wall_s_median']):.1f} | {s.get('wall_s_max', float('nan')):.1f} | "
            f"{path.name} |")


def main(paths: list[str]) -> int:
    print("| suite | split | scenarios | success | of them verified | refined | lowest cable body above the floor (m) "
          "| median wall s | max wall s | file |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for p in sorted(paths):
        print(row(Path(p)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
