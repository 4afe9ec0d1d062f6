"""slung ships its annotations (``py.typed``) and a user's script type-checks against them:
``gymnasium.make("slung/Track-v0", ...)``, the env classes, ``slung.envs.parallel_env(...)``
with its explicit parameters, and ``slung.plan`` (``tests/data/typed_user_script.py``)."""

from __future__ import annotations

import os
import subprocess
import sys

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
USER_SCRIPT = ROOT / "tests" / "data" / "typed_user_script.py"


def test_py_typed_is_in_the_package_the_wheel_ships():
    assert (ROOT / "src" / "slung" / "py.typed").is_file()
    wheel = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["hatch"]["build"]["targets"]["wheel"]
    assert "src/slung" in wheel["packages"]  # hatchling ships every file of the package folder
    assert not any("py.typed" in str(x) for x in wheel.get("exclude", []))


def _mypy(*args: str) -> subprocess.CompletedProcess:
    pytest.importorskip("mypy")
    # MYPYPATH: this checkout's slung (as an installed copy with py.typed would be seen)
    env = {**os.environ, "MYPYPATH": str(ROOT / "src")}
    return subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"), *args],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)


def test_a_user_script_type_checks_with_slungs_annotations():
    done = _mypy(str(USER_SCRIPT))
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]


def test_the_type_checker_catches_a_misspelt_option(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('import slung.envs\nenv = slung.envs.parallel_env(backend="mujcoo")\n'
                   'obs, info = slung.envs.TrackEnv().step(0.5)\n', encoding="utf-8")
    done = _mypy(str(bad))
    assert done.returncode == 1, done.stdout
    assert "mujcoo" in done.stdout and "step" in done.stdout, done.stdout
