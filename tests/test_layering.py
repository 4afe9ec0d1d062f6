"""The package's layout: a short top level of public layers, and the old paths of moved modules.

The top level of ``src/slung`` holds at most :data:`TOP_LEVEL_MAX` modules; the rest lives in
subpackages (docs/architecture.md). A module that moved keeps its old import path for one
release (``slung.infra.moved``): the old path imports the same module object, with one
DeprecationWarning that names the new path. Those checks run in a fresh interpreter, where
nothing has imported the old paths yet.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from slung.infra.moved import MOVED

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = SRC.parent
TOP_LEVEL_MAX = 12
ENV = {**os.environ, "PYTHONPATH": str(SRC)}


def _run(code: str) -> dict:
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=ENV)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_top_level_is_short():
    modules = sorted(p.name for p in (SRC / "slung").glob("*.py"))
    assert len(modules) <= TOP_LEVEL_MAX, f"{len(modules)} modules at the top of src/slung: {modules}"


def test_architecture_page_lists_every_top_level_part():
    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    parts = sorted({p.stem for p in (SRC / "slung").glob("*.py") if p.stem != "__init__"}
                   | {p.name for p in (SRC / "slung").iterdir() if (p / "__init__.py").is_file()})
    missing = [part for part in parts if f"`slung.{part}`" not in page]
    assert not missing, f"docs/architecture.md does not list {missing}"


def test_old_paths_name_no_file():
    for old, new in MOVED.items():
        rel = Path(*old.split("."))
        assert not (SRC / rel.with_suffix(".py")).exists() and not (SRC / rel).exists(), old
        target = SRC / Path(*new.split("."))
        assert target.with_suffix(".py").is_file() or (target / "__init__.py").is_file(), new


def test_old_path_imports_the_same_module_and_warns_once():
    result = _run(
        "import json, warnings\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    import slung.geometry as old\n"
        "    import slung.geometry\n"
        "    from slung.geometry import Cylinder\n"
        "import slung.model.geometry as new\n"
        "print(json.dumps({'same': old is new, 'cls': Cylinder is new.Cylinder, 'spec': new.__spec__.name,\n"
        "    'warnings': [(w.category.__name__, str(w.message), w.filename) for w in caught]}))")
    assert result["same"] and result["cls"]
    assert result["spec"] == "slung.model.geometry"  # the module keeps its own spec
    assert len(result["warnings"]) == 1
    category, message, filename = result["warnings"][0]
    assert category == "DeprecationWarning" and "slung.model.geometry" in message
    assert filename == "<string>"  # attributed to the importing code, not the import machinery


def test_from_slung_import_old_name_warns_at_the_caller():
    result = _run(
        "import json, warnings\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    from slung import kinematics\n"
        "    import slung\n"
        "    dyn = slung.dynamics\n"
        "import slung.model.kinematics, slung.model.dynamics\n"
        "print(json.dumps({'same': kinematics is slung.model.kinematics and dyn is slung.model.dynamics,\n"
        "    'warnings': [(str(w.message), w.filename) for w in caught]}))")
    assert result["same"]
    assert [f for _, f in result["warnings"]] == ["<string>", "<string>"]
    assert "slung.model.kinematics" in result["warnings"][0][0] and "slung.model.dynamics" in result["warnings"][1][0]


@pytest.mark.parametrize("old", sorted(MOVED))
def test_every_old_path_imports(old):
    result = _run(
        "import importlib, json, warnings\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        f"    module = importlib.import_module({old!r})\n"
        f"print(json.dumps({{'name': module.__name__, 'same': module is importlib.import_module({MOVED[old]!r}),\n"
        "    'deprecated': sum(w.category is DeprecationWarning for w in caught)}))")
    assert result == {"name": MOVED[old], "same": True, "deprecated": 1}


def test_old_paths_leave_import_slung_light():
    result = _run("import json, sys, slung\n"
                  "print(json.dumps(sorted(m for m in sys.modules if m.startswith('slung.'))))")
    assert "slung.infra.moved" in result
    assert not [m for m in result if m.startswith(("slung.planner", "slung.closedloop", "slung.model.dynamics"))]


def test_pickle_naming_an_old_path_loads():
    result = _run(
        "import json, pickle, warnings\n"
        "warnings.simplefilter('ignore')\n"
        "from slung.model.geometry import Cylinder\n"
        "c = Cylinder(center=(1.0, 2.0), radius=0.3, height=2.0)\n"
        "blob = pickle.dumps(c, protocol=0)\n"
        "assert b'slung.model.geometry' in blob\n"
        "old = blob.replace(b'slung.model.geometry', b'slung.geometry')\n"
        "print(json.dumps({'equal': pickle.loads(old) == c}))")
    assert result == {"equal": True}
