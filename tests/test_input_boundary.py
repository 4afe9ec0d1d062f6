"""Every defect of the input contract found by a hostile read (mutated scenario files, plan files
and environment inputs), one case each: the input that showed it must now give a clean :class:`slung.SlungError` naming the field."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import tomli_w

import slung
from slung.errors import SlungError, ValidationError
from slung.families import Suite
from slung.scenario import Scenario

SIM2 = Scenario.load("paper-sim2")


def _sim2_dict() -> dict:
    return copy.deepcopy(SIM2.to_dict())


def _toml(change) -> str:
    data = _sim2_dict()
    change(data)
    return tomli_w.dumps(data)


def _set(path: str, value):
    """A change that sets ``data[a][b]...`` (dotted path, list indices as numbers) to ``value``."""
    def change(data):
        *head, last = path.split(".")
        node = data
        for key in head:
            node = node[int(key)] if key.isdigit() else node[key]
        node[int(last) if last.isdigit() else last] = value
    return change


# ---- scenario files -------------------------------------------------------------------------
SCENARIO_TEXTS = {
    "400-digit payload mass": (_toml(_set("system.payload_mass", 0)).replace(
        "payload_mass = 0", "payload_mass = 1" + "0" * 400), "system.payload_mass"),
    "nesting 1000 deep": ('x = ' + "[" * 1000 + "]" * 1000 + "\n", "toml"),
    "nesting 40 deep": ('x = ' + "[" * 40 + "]" * 40 + "\n", "toml"),
    "subnormal obstacle height": (_toml(_set("obstacles.0.height", 5e-324)), "obstacles[0].height"),
    "start inside a huge cylinder": (_toml(_set("obstacles.0.radius", 1e154)), "obstacles[0].radius"),
    "half width 1e300": (_toml(_set("body.half_width", 1e300)), "body.half_width"),
    "tension_min above the thrust": (_toml(_set("limits.tension_min", 1000.0)), "limits.tension_min"),
    "g = 9810": (_toml(_set("system.g", 9810.0)), "system.g"),
    "swing range 200 deg": (_toml(lambda d: (d["ranges"].pop("alpha_deg"), d["ranges"].update(alpha_deg=200.0))),
                            "ranges.alpha[0]"),
    "UAV of 1e-6 kg": (_toml(_set("system.uav_mass", [1e-6, 1.22, 1.22])), "system.uav_mass[0]"),
    "payload of 1e6 kg": (_toml(_set("system.payload_mass", 1e6)), "system.payload_mass"),
    "masses of 1e308 kg": (_toml(_set("system.uav_mass", [1e308, 1e308, 1e308])), "system.uav_mass[0]"),
    "coordinate 1e300": (_toml(_set("goal.payload", [0.0, 1e300, 0.8])), "goal.payload[1]"),
}


@pytest.mark.parametrize("name", list(SCENARIO_TEXTS))
def test_bad_scenario_files_are_validation_errors_naming_the_field(name):
    text, field = SCENARIO_TEXTS[name]
    with pytest.raises(ValidationError) as info:
        Scenario.from_toml(text)
    assert info.value.field == field, str(info.value)
    assert "nan" not in str(info.value).lower()


def test_a_start_inside_a_big_but_plausible_cylinder_is_refused():
    text = _toml(_set("obstacles.0", {"type": "cylinder", "center": [0.0, -1.5], "radius": 5000.0,
                                      "height": 2.0, "base": 0.0}))
    with pytest.raises(ValidationError, match="inside"):
        Scenario.from_toml(text)


def test_the_ranges_are_one_table_that_the_shipped_scenarios_meet():
    from slung.scenario import PLAUSIBLE

    assert PLAUSIBLE["ranges"] == (0.0, math.pi)
    for name in ("paper-sim1", "paper-sim2"):
        Scenario.load(name).validate()
    for suite in ("forest-2uav", "forest-3uav", "forest-4uav"):
        Suite.load(suite).scenario("test", 0)


def test_lift_shortfall_never_prints_nan():
    from slung.model.system import System
    from slung.scenario import lift_shortfall

    reason = lift_shortfall(System((1e308, 1e308), 1e308, (1.0, 1.0)), SIM2.limits)
    assert reason and "nan" not in reason


REPLACED = {
    "payload of 2 values": (lambda s: s.replace(start=slung.scenario.Configuration((0.0, -1.5), s.start.alpha,
                                                                                     s.start.beta)), "start.payload"),
    "alpha of 2 values": (lambda s: s.replace(goal=slung.scenario.Configuration(s.goal.payload, s.goal.alpha[:2],
                                                                                  s.goal.beta)), "goal.alpha"),
    "range of 1 value": (lambda s: s.replace(alpha_range=(0.1,)), "ranges.alpha"),
    "range a float": (lambda s: s.replace(beta_range=0.1), "ranges.beta"),
    "limits a dict": (lambda s: s.replace(limits={"tilt_max": 1.0}), "limits"),
    "a string obstacle": (lambda s: s.replace(obstacles=("box",)), "obstacles[0]"),
}


@pytest.mark.parametrize("name", list(REPLACED))
def test_plan_of_a_replaced_scenario_of_wrong_sizes_names_the_field(name):
    change, field = REPLACED[name]
    with pytest.raises(ValidationError) as info:
        slung.plan(change(SIM2))
    assert info.value.field == field


def test_a_suite_without_family_or_as_a_folder_is_a_clean_error(tmp_path):
    text = (slung.scenario.scenario_dirs()[0] / "suites" / "forest-3uav.toml").read_text()
    no_family = tmp_path / "nofamily.toml"
    no_family.write_text(text[: text.index("[family]")])
    with pytest.raises(ValidationError) as info:
        Suite.load(no_family)
    assert info.value.field == "family"
    folder = tmp_path / "suite.toml"
    folder.mkdir()
    with pytest.raises(SlungError, match="folder"):
        Suite.load(folder)
    bad_split = tmp_path / "badsplit.toml"
    bad_split.write_text(text.replace("train = [0, 10000]", 'train = "all"'))
    with pytest.raises(ValidationError) as info:
        Suite.load(bad_split)
    assert info.value.field == "splits.train"
    bad_family = tmp_path / "badfamily.toml"
    bad_family.write_text(text.replace("uav_mass = [1.0, 1.4]", 'uav_mass = ["a", 1.4]'))
    with pytest.raises(ValidationError) as info:
        Suite.load(bad_family)
    assert info.value.field == "family.uav_mass[0]"


def test_readme_tour_reaches_suites_from_import_slung():
    """In a fresh interpreter: this test module's own imports must not make the attribute."""
    import subprocess
    import sys

    code = "import slung; print(slung.families.Suite.load('forest-3uav').name)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "forest-3uav"


# ---- plan files -------------------------------------------------------------------------------
def _synthetic_plan():
    """A plan of paper-sim2 without solving: the straight-line guess, 10 intervals, with solver
    vectors of the shapes the dual model stores."""
    from slung.planner.result import PlanStatus
    from slung.planner.solve import failed_plan

    record = {"collision": "dual", "integrator": "rk4", "nodes": 10, "solver": "ipopt", "steps": 1}
    plan = failed_plan(SIM2, PlanStatus.SOLVED, "synthetic", 10, record)
    n, K = SIM2.system.n, 3
    multipliers = {"x": np.zeros(50), "lam_g": np.zeros(40), "lam_x": np.zeros(50),
                   "kept_obstacles": np.array([0, 1, 2]), "obca_lambda": np.zeros((9, K, n, 10)),
                   "obca_mu": np.zeros((9, K, n, 6))}
    import dataclasses

    return dataclasses.replace(plan, multipliers=multipliers)


PLAN = _synthetic_plan()


def _plan_arrays(folder) -> dict[str, np.ndarray]:
    """The members of PLAN's file, by name."""
    with np.load(PLAN.save(folder / "base.npz")) as data:
        return {name: data[name] for name in data.files}


def _meta(change) -> dict:
    import json

    def edit(arrays):
        meta = json.loads(str(arrays["meta_json"]))
        change(meta)
        arrays["meta_json"] = np.array(json.dumps(meta))
    return edit


def _array(name, value):
    def edit(arrays):
        arrays[name] = value
    return edit


def _npy_header(shape, descr="<f8") -> bytes:
    import struct

    header = repr({"descr": descr, "fortran_order": False, "shape": shape}).encode()
    header += b" " * (-(len(header) + 11) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header


N, NX, NU = PLAN.nodes, SIM2.system.nx, SIM2.system.nu
PLAN_DEFECTS = {
    "string times": (_array("times", np.array(["a"] * (N + 1))), "times"),
    "structured states": (_array("states", np.zeros((N + 1, NX), dtype=[("a", "f8")])), "states"),
    "datetime controls": (_array("controls", np.zeros((N, NU), dtype="datetime64[s]")), "controls"),
    "format_version inf": (_array("format_version", np.array(np.inf)), "format_version"),
    "meta_json nested deep": (_array("meta_json", np.array("[" * 5000 + "]" * 5000)), "meta_json"),
    "scenario_toml nested deep": (_meta(lambda m: m.update(scenario_toml="x = " + "[" * 2000 + "]" * 2000)),
                                  "scenario_toml"),
    "scenario_toml an integer": (_meta(lambda m: m.update(scenario_toml=3)), "meta_json.scenario_toml"),
    "options a list": (_meta(lambda m: m.update(options=[1, 2])), "meta_json.options"),
    "stats null": (_meta(lambda m: m.update(stats=None)), "meta_json.stats"),
    "steps many": (_meta(lambda m: m["options"].update(steps="many")), "options.steps"),
    "steps 10**9": (_meta(lambda m: m["options"].update(steps=10**9)), "options.steps"),
    "0 intervals": (lambda a: a.update(controls=np.zeros((0, NU)), times=np.zeros(1), states=a["states"][:1],
                                       tensions=np.zeros((0, 3))), "controls"),
    "negative t_final": (lambda a: a.update(t_final=np.array(-1.0), times=np.linspace(0, -1, N + 1)), "t_final"),
    "decreasing times": (lambda a: a.update(times=a["times"][::-1].copy()), "times"),
    "complex states": (_array("states", np.zeros((N + 1, NX), complex)), "states"),
    "bool states": (_array("states", np.zeros((N + 1, NX), bool)), "states"),
    "kept_obstacles out of range": (_array("mult_kept_obstacles", np.array([0, 1, 7])), "mult_kept_obstacles"),
    "kept_obstacles repeated": (_array("mult_kept_obstacles", np.array([0, 1, 1])), "mult_kept_obstacles"),
    "obca_mu of 5 columns": (_array("mult_obca_mu", np.zeros((N - 1, 3, 3, 5))), "mult_obca_mu"),
    "obca_lambda of 2 obstacles": (_array("mult_obca_lambda", np.zeros((N - 1, 2, 3, 10))), "mult_obca_lambda"),
    "lam_x shorter than x": (_array("mult_lam_x", np.zeros(49)), "mult_lam_x"),
    "unknown multiplier": (_array("mult_other", np.zeros(3)), "mult_other"),
}


def _write_plan(path, arrays, raw: dict[str, bytes] | None = None):
    import io
    import zipfile

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, value in arrays.items():
            buffer = io.BytesIO()
            np.save(buffer, value, allow_pickle=False)
            z.writestr(f"{name}.npy", buffer.getvalue())
        for name, data in (raw or {}).items():
            z.writestr(name, data)
    return path


@pytest.mark.parametrize("name", list(PLAN_DEFECTS))
def test_bad_plan_files_are_validation_errors_naming_the_field(name, tmp_path):
    change, field = PLAN_DEFECTS[name]
    arrays = _plan_arrays(tmp_path)
    change(arrays)
    path = _write_plan(tmp_path / "bad.npz", arrays)
    with pytest.raises(ValidationError) as info:
        slung.Plan.load(path)
    assert info.value.field == field, str(info.value)
    assert "not a slung plan file" in str(info.value) or field == "format_version"


def test_the_synthetic_plan_round_trips(tmp_path):
    loaded = slung.Plan.load(_write_plan(tmp_path / "ok.npz", _plan_arrays(tmp_path)))
    np.testing.assert_array_equal(loaded.states, PLAN.states)
    assert loaded.multipliers.keys() == PLAN.multipliers.keys()
    assert loaded.sample(np.array([0.0, 1.0])).shape == (2, NX)


RAW_MEMBERS = {
    "a member that is not .npy": {"readme.txt": b"hello"},
    "a header claiming 10^12 nodes": {"states.npy": _npy_header((10**12, NX))},
    "a header claiming 10^12 elements of x": {"mult_x.npy": _npy_header((10**12,))},
    "a header with a negative size": {"mult_x.npy": _npy_header((-5,))},
}


@pytest.mark.parametrize("name", list(RAW_MEMBERS))
def test_odd_members_and_lying_headers_are_refused_before_allocating(name, tmp_path):
    import tracemalloc

    arrays = _plan_arrays(tmp_path)
    raw = RAW_MEMBERS[name]
    for member in raw:
        arrays.pop(member[:-4], None)
    path = _write_plan(tmp_path / "bad.npz", arrays, raw)
    tracemalloc.start()
    try:
        with pytest.raises(ValidationError, match="not a slung plan file"):
            slung.Plan.load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 * 2**20


def test_a_deflate_bomb_is_refused_from_the_sizes_in_the_zip_directory(tmp_path, monkeypatch):
    import slung.planner.result as result

    monkeypatch.setattr(result, "MAX_PLAN_BYTES", 2**20)
    arrays = _plan_arrays(tmp_path)
    arrays["mult_x"] = np.zeros(2**18)  # 2 MiB of zeros: a few kB deflated
    arrays["mult_lam_x"] = np.zeros(2**18)
    path = _write_plan(tmp_path / "bomb.npz", arrays)
    assert path.stat().st_size < 2**17
    with pytest.raises(ValidationError, match="more than"):
        slung.Plan.load(path)


def test_a_toml_file_named_npz_is_not_called_pickled(tmp_path):
    path = tmp_path / "scenario.npz"
    path.write_text(SIM2.to_toml())
    with pytest.raises(SlungError) as info:
        slung.Plan.load(path)
    assert "pickle" not in str(info.value) and "not a zip archive" in str(info.value)


def test_sample_refuses_plans_it_cannot_follow():
    import dataclasses

    with pytest.raises(ValidationError, match="options.steps"):
        dataclasses.replace(PLAN, options={**PLAN.options, "steps": 10**9}).sample(0.5)
    empty = dataclasses.replace(PLAN, controls=PLAN.controls[:0], states=PLAN.states[:1], times=PLAN.times[:1],
                                tensions=PLAN.tensions[:0])
    with pytest.raises(ValidationError, match="1 interval"):
        empty.sample(0.5)
    with pytest.raises(ValidationError, match="options"):
        dataclasses.replace(PLAN, options=[1]).sample(0.5)
    with pytest.raises(ValidationError, match="finite"):
        PLAN.sample(np.nan)
    assert "?" in dataclasses.replace(PLAN, stats={"build_time_s": "x"}).summary()


# ---- datasets, manifests and the command line -----------------------------------------------------
FAKE = "slung.data.testing:fake_expert"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A small solutions folder made with the fake expert (no planner)."""
    from slung.data import solve_dataset

    out = tmp_path_factory.mktemp("data") / "d"
    solve_dataset("forest-2uav", out, count=3, expert=FAKE, progress=False, workers=1)
    return out


def _copy_dataset(dataset, tmp_path):
    import shutil

    shutil.copytree(dataset, tmp_path / "d")
    return tmp_path / "d"


def _slung(argv, capsys) -> tuple[int, str, str]:
    from slung.cli import main

    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def _one_clean_line(err: str) -> None:
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err, err


def test_a_manifest_with_an_empty_job_is_a_clean_error(dataset, tmp_path, capsys):
    import json

    folder = _copy_dataset(dataset, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps({**manifest, "job": {}}))
    status, _, err = _slung(["dataset", "info", folder], capsys)
    assert status == 2
    _one_clean_line(err)
    assert "job.suite" in err


@pytest.mark.parametrize("where", ["job", "runs"])
def test_deeply_nested_manifests_are_clean_errors(dataset, tmp_path, capsys, where):
    import json

    from slung.data import DatasetError, load_solutions

    folder = _copy_dataset(dataset, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest[where] = {**manifest["job"], "suite": "NEST"} if where == "job" else "NEST"
    nested = "[" * 5000 + "]" * 5000
    (folder / "manifest.json").write_text(json.dumps(manifest).replace('"NEST"', nested))
    with pytest.raises(DatasetError, match="nested deeper"):
        load_solutions(folder)
    status, _, err = _slung(["dataset", "info", folder], capsys)
    assert status == 2
    _one_clean_line(err)


@pytest.mark.parametrize("value", ["-5", "nan", "inf", "0"])
def test_dataset_solve_refuses_bad_time_limits(value, tmp_path, capsys):
    from slung.data import solve_dataset

    status, _, err = _slung(["dataset", "solve", "forest-2uav", "--count", "1", "--out", tmp_path / "d",
                             "--expert", FAKE, "--no-progress", "--time-limit", value], capsys)
    assert status == 2
    _one_clean_line(err)
    assert "--time-limit" in err
    assert not (tmp_path / "d").exists()
    with pytest.raises(ValidationError) as info:
        solve_dataset("forest-2uav", tmp_path / "d", count=1, expert=FAKE, progress=False,
                      time_limit=float(value))
    assert info.value.field == "time_limit"


def test_removed_leftovers_of_a_killed_run_are_reported(dataset, tmp_path):
    from slung.data import solve_dataset

    folder = _copy_dataset(dataset, tmp_path)
    (folder / "shard-00099.h5").write_bytes(b"half a shard")
    (folder / ".manifest.json.x.tmp").write_bytes(b"{")
    summary = solve_dataset("forest-2uav", folder, count=3, expert=FAKE, progress=False, workers=1)
    text = summary.format()
    assert "leftover" in text and "shard-00099.h5" in text and ".manifest.json.x.tmp" in text


@pytest.fixture
def plan_file(tmp_path):
    return PLAN.save(tmp_path / "plan.npz")


def test_unwritable_or_odd_output_paths_are_one_line_errors(plan_file, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    folder = tmp_path / "taken.npz"
    folder.mkdir()
    for out in (blocker / "x.npz", folder, "/proc/x.npz", blocker / "deeper" / "x.npz"):
        status, _, err = _slung(["plan", plan_file, "--no-verify", "--out", out], capsys)
        assert status == 2, out
        _one_clean_line(err)
    assert folder.is_dir() and blocker.read_text() == "x"
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_closed_pipe_ends_the_command_quietly():
    import subprocess
    import sys

    code = ("import sys; from slung.infra.console import run_handler\n"
            "def handler(args):\n"
            "    for k in range(200000): print('line', k)\n"
            "sys.exit(run_handler(handler, None))\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()  # what `| head -1` does
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 141
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_the_real_command_survives_head(dataset):
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    proc = subprocess.run(f"{sys.executable} -m slung.cli dataset info {dataset} | head -1", shell=True,
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.stdout.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_suite_files_without_family_or_as_folders_exit_2(tmp_path, capsys):
    text = (slung.scenario.scenario_dirs()[0] / "suites" / "forest-2uav.toml").read_text()
    no_family = tmp_path / "nofamily.toml"
    no_family.write_text(text[: text.index("[family]")])
    folder = tmp_path / "suite.toml"
    folder.mkdir()
    for suite in (no_family, folder):
        status, _, err = _slung(["dataset", "solve", suite, "--count", "1", "--out", tmp_path / "d",
                                 "--expert", FAKE, "--no-progress"], capsys)
        assert status == 2
        _one_clean_line(err)


def test_a_toml_file_named_npz_at_the_command_line(tmp_path, capsys):
    path = tmp_path / "scenario.npz"
    path.write_text(SIM2.to_toml())
    status, _, err = _slung(["plan", path], capsys)
    assert status == 2
    _one_clean_line(err)
    assert "pickle" not in err and "not a zip archive" in err


def test_the_key_value_parser_is_public_and_bounded():
    import argparse

    from slung.infra.console import key_value

    assert key_value("nodes=30") == ("nodes", 30)
    assert key_value("collision=dual") == ("collision", "dual")
    for bad in ("x=" + "[" * 5000 + "]" * 5000, "x=NaN", "x=Infinity", "novalue", "=3"):
        with pytest.raises(argparse.ArgumentTypeError):
            key_value(bad)


# ---- found by tests/test_fuzz.py -------------------------------------------------------------------
def test_a_damaged_zip_header_claiming_an_unknown_zip_version(tmp_path):
    data = bytearray(PLAN.save(tmp_path / "plan.npz").read_bytes())
    at = data.rfind(b"PK\x01\x02")  # the last central directory entry: its "version needed" field
    data[at + 6:at + 8] = bytes([64, 6])
    (tmp_path / "bad.npz").write_bytes(bytes(data))
    with pytest.raises(ValidationError, match="not a slung plan file"):
        slung.Plan.load(tmp_path / "bad.npz")


@pytest.mark.parametrize("workers", [0, -1])
def test_dataset_solve_needs_a_worker(workers, tmp_path):
    from slung.data import solve_dataset

    with pytest.raises(ValidationError) as info:
        solve_dataset("forest-2uav", tmp_path / "d", count=1, expert=FAKE, progress=False, workers=workers)
    assert info.value.field == "workers"


def test_a_suite_without_splits_is_refused():
    data = __import__("tomllib").loads((slung.scenario.scenario_dirs()[0] / "suites" / "forest-2uav.toml").read_text())
    data["splits"] = {}
    with pytest.raises(ValidationError) as info:
        Suite.from_dict(data)
    assert info.value.field == "splits"


def test_a_nul_byte_in_a_path_is_a_clean_error():
    for load in (Scenario.load, Suite.load, slung.Plan.load):
        with pytest.raises(SlungError):
            load("a\x00b.toml")


def test_a_family_value_too_large_for_a_float_is_refused():
    data = __import__("tomllib").loads((slung.scenario.scenario_dirs()[0] / "suites" / "forest-2uav.toml").read_text())
    data["family"]["obstacle_spacing_min"] = 10**400
    with pytest.raises(ValidationError) as info:
        Suite.from_dict(data)
    assert info.value.field == "family.obstacle_spacing_min" and "digits" in info.value.reason


def test_a_shard_name_the_file_system_refuses_is_a_dataset_error(dataset, tmp_path):
    import json

    from slung.data import DatasetError, load_solutions

    folder = _copy_dataset(dataset, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["shards"][0]["file"] = "shard-" + "[" * 300 + ".h5"
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError):
        load_solutions(folder)


def test_plan_refuses_an_absurd_number_of_nodes_before_solving(capsys):
    status, _, err = _slung(["plan", "paper-sim2", "--nodes", str(10**9)], capsys)
    assert status == 2 and "--nodes" in err
    _one_clean_line(err)
