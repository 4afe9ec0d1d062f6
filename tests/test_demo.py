"""``slung demo``: plan -> expert flight in MuJoCo -> printout, figures, metrics."""

from __future__ import annotations

import argparse
import json

import pytest

from slung.demo import add_demo_commands, run_demo


@pytest.fixture(scope="module")
def plan(sim2_plan):
    return sim2_plan  # tests/conftest.py: planned once per test session


def test_demo_flies_prints_and_writes_its_files(plan, tmp_path):
    lines = []
    result = run_demo("paper-sim2", tmp_path / "demo", plan=plan, gif=False, echo=lines.append)
    text = "\n".join(lines)
    for expected in ("payload error at the end", "min cable-obstacle clearance", "min UAV distance",
                     "max swing", "slack cable", "delivered within 5 cm with no contact: YES", str(tmp_path)):
        assert expected in text
    assert result["delivered"] and result["mujoco"]["payload_error_final_m"] < 0.05
    saved = json.loads((tmp_path / "demo" / "metrics.json").read_text())
    assert saved["scenario"] == "paper-sim2" and saved["delivered"]
    for name in ("flight_paths.png", "flight_series.png", "flight_safety.png", "backend_drift.png", "plan.png",
                 "plan.npz"):
        assert (tmp_path / "demo" / name).stat().st_size > 0


def test_demo_command_registration(tmp_path):
    parser = argparse.ArgumentParser()
    add_demo_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["demo", "--out", str(tmp_path)])
    assert args.scenario == "paper-sim2" and args.out == tmp_path and callable(args.handler)
    args = parser.parse_args(["demo", "paper-sim1", "--no-gif"])
    assert args.scenario == "paper-sim1" and args.no_gif


@pytest.mark.slow
def test_cli_demo_with_gif(tmp_path):
    from slung.cli import main

    assert main(["demo", "paper-sim1", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "metrics.json").exists()


def test_flight_gif(plan, tmp_path):
    from PIL import Image

    from slung.envs.render import gl_available, write_flight_gif
    from slung.sim.flight import fly_plan

    if not gl_available():
        pytest.skip("no OpenGL context (MUJOCO_GL=egl/osmesa unavailable)")
    flight = fly_plan(plan, "mujoco", hold=0.0)
    path = write_flight_gif(flight, plan.scenario, tmp_path / "f.gif", fps=5, width=160, height=120)
    with Image.open(path) as gif:
        assert gif.size == (160, 120) and gif.n_frames == len(range(0, len(flight.times), 10))
