"""Every script in examples/ runs (with tiny step counts)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TINY = {
    "quickstart.py": [],
    "ppo_batched.py": ["--steps", "256", "--n-envs", "4", "--n-steps", "64", "--episodes", "2"],
    "pettingzoo_sb3.py": ["--steps", "192", "--n-envs", "1", "--n-steps", "64", "--episodes", "1"],
    "bc_minari.py": ["--episodes", "2", "--epochs", "3", "--time-limit", "1.0"],
    "evaluate_shipped.py": ["--episodes", "1"],
    "replan_closed_loop.py": ["--backend", "analytic"],
    "dagger.py": ["--short"],
}


def test_every_example_is_exercised():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(TINY)


@pytest.mark.parametrize("name", sorted(TINY))
def test_example_runs(name, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [name, *TINY[name]])
    runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    out = capsys.readouterr().out
    assert "success" in out or "is_success" in out, out
