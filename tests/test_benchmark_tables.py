"""README.md's and docs/benchmarks.md's benchmark tables are those benchmarks/tables.py renders
from the JSON results (no figure typed by hand): run `python benchmarks/tables.py` after a
benchmark."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import tables  # noqa: E402


def test_tables_are_up_to_date_with_the_json_results():
    stale = [p.name for p in tables.FILES if tables.render(p.read_text(encoding="utf-8")) != p.read_text(encoding="utf-8")]
    assert not stale, f"{stale}: run `python benchmarks/tables.py`"


def test_every_block_names_a_known_table():
    names = {m.group("name") for p in tables.FILES for m in tables.BLOCK.finditer(p.read_text(encoding="utf-8"))}
    assert {"model", "planner", "env-speed", "warmstart"} <= names <= set(tables.TABLES)


def test_a_block_is_rewritten_from_its_json():
    text = "before\n<!-- table:planner -->\n| stale | 32 |\n<!-- /table -->\nafter\n"
    out = tables.render(text)
    assert "| stale |" not in out and out.startswith("before\n<!-- table:planner -->\n| scenario |")
    assert out.endswith("<!-- /table -->\nafter\n") and tables.sci(3780.3) == "3.8e3" and tables.sci(1.18e6, 3) == "1.18e6"
