"""``slung plan`` end to end on paper-sim2: in process through ``slung.cli.main`` (one cold solve
per session, shared by the tests) and once through the installed ``slung`` script."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from slung.cli import main
from slung.planner.result import Plan

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_main(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` with stdout and stderr captured: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="session")
def solved(tmp_path_factory) -> dict:
    """One ``slung plan paper-sim2 --out --plot`` run (the text report)."""
    folder = tmp_path_factory.mktemp("cli")
    out, png = folder / "plan.npz", folder / "plan.png"
    rc, stdout, stderr = run_main(["plan", "paper-sim2", "--out", str(out), "--plot", str(png)])
    return {"rc": rc, "stdout": stdout, "stderr": stderr, "out": out, "png": png, "folder": folder}


def test_plan_paper_sim2_text_report(solved):
    assert solved["rc"] == 0, solved["stdout"] + solved["stderr"]
    text = solved["stdout"]
    assert "scenario   paper-sim2 (3 UAVs, 5 obstacles)" in text
    assert "status     solved" in text
    assert "t_N " in text and "build " in text and "solve " in text and "(derivatives: virtual machine)" in text
    assert ("verify: " in text) or ("verify skipped" in text)
    assert f"wrote {solved['out']}" in text and f"wrote {solved['png']}" in text


def test_plan_file_and_figure_written(solved):
    plan = Plan.load(solved["out"])
    assert plan.success and plan.scenario.name == "paper-sim2"
    assert plan.options["collision"] == "dual" and plan.options["integrator"] == "rk4"
    data = solved["png"].read_bytes()
    assert len(data) > 10_000 and data.startswith(PNG_MAGIC)
    assert not [p for p in solved["folder"].iterdir() if p.name.endswith(".tmp")]


def test_saved_plan_json_reverify_and_redraw(solved, tmp_path):
    png = tmp_path / "again.png"
    argv = ["plan", str(solved["out"]), "--json", "--strict", "--plot", str(png), "--nodes", "9"]
    rc, stdout, stderr = run_main(argv)
    result = json.loads(stdout)  # stdout holds exactly one JSON object
    verified = result["verify"] is None or result["verify"]["ok"]
    assert rc == (0 if verified else 1)  # --strict: a solved plan that fails verify exits 1
    plan = Plan.load(solved["out"])
    assert result["status"] == "solved" and result["success"] is True
    assert result["t_final"] == pytest.approx(plan.t_final)
    assert result["nodes"] == plan.nodes and result["scenario"] == "paper-sim2"
    assert result["written"] == {"plot": str(png)}
    assert "--nodes ignored" in stderr
    if result["verify"] is not None:
        assert isinstance(result["verify"]["ok"], bool) and result["verify"]["checks"]
    assert png.read_bytes().startswith(PNG_MAGIC)


def test_without_verify_module_the_table_is_skipped_with_a_note(solved, monkeypatch):
    import slung

    monkeypatch.setitem(sys.modules, "slung.verification", None)  # import of it now fails
    try:
        slung.verify  # noqa: B018 - probing the lazy attribute
        pytest.skip("slung.verify still resolves without slung.verification")
    except ImportError:
        pass
    rc, stdout, _ = run_main(["plan", str(solved["out"])])
    assert rc == 0
    assert "note: verify skipped: slung.verify is not available" in stdout
    assert "t_N " in stdout


def test_unsolved_plan_exits_1(solved):
    # the NLP of this shape is already built by the session's solve; 1 ms cannot finish it
    rc, stdout, _ = run_main(["plan", "paper-sim2", "--time-limit", "0.001", "--no-verify", "--json"])
    result = json.loads(stdout)
    assert rc == 1
    assert result["success"] is False and result["status"] != "solved"
    assert result["verify"] is None


def test_strict_needs_verify(solved):
    rc, _, stderr = run_main(["plan", str(solved["out"]), "--strict", "--no-verify"])
    assert rc == 2 and "error: --strict:" in stderr


def test_unknown_scenario_exits_2_naming_it():
    rc, stdout, stderr = run_main(["plan", "no-such-scenario"])
    assert rc == 2 and stdout == ""
    assert "no-such-scenario" in stderr and "paper-sim2" in stderr  # names it and what exists


@pytest.mark.parametrize(("argv", "field"), [
    (["--nodes", "1"], "--nodes"),
    (["--time-limit", "0"], "--time-limit"),
    (["--out", "plan.json"], "--out"),
    (["--plot", "plan.xyz"], "--plot"),
])
def test_bad_options_exit_2_naming_the_option(argv, field, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, stderr = run_main(["plan", "paper-sim2", *argv])
    assert rc == 2 and f"error: {field}:" in stderr
    assert list(tmp_path.iterdir()) == []


def test_invalid_scenario_file_exits_2_naming_the_field(tmp_path):
    from slung.scenario import Scenario

    text = Scenario.load("paper-sim2").to_toml().replace("payload_mass", "payload_weight")
    (tmp_path / "bad.toml").write_text(text)
    rc, _, stderr = run_main(["plan", str(tmp_path / "bad.toml")])
    assert rc == 2 and "system.payload_weight" in stderr


def test_missing_plan_file_exits_2(tmp_path):
    rc, _, stderr = run_main(["plan", str(tmp_path / "gone.npz")])
    assert rc == 2 and "gone.npz" in stderr


def test_unknown_choice_is_argparse_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["plan", "paper-sim2", "--collision", "nearest"])
    assert info.value.code == 2
    assert "--collision" in capsys.readouterr().err


def test_installed_script_end_to_end(tmp_path):
    script = Path(sys.executable).parent / "slung"
    if not script.exists():
        pytest.skip(f"no installed slung script beside {sys.executable}")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    out, png = tmp_path / "p.npz", tmp_path / "p.png"
    proc = subprocess.run([str(script), "plan", "paper-sim2", "--json", "--no-verify", "--out", str(out),
                           "--plot", str(png)], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["status"] == "solved" and result["t_final"] > 0
    assert result["written"] == {"out": str(out), "plot": str(png)}
    assert Plan.load(out).success and png.read_bytes().startswith(PNG_MAGIC)
    bad = subprocess.run([str(script), "plan", "no-such-scenario"], capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2 and "no-such-scenario" in bad.stderr
