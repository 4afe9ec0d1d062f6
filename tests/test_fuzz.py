"""Fuzzing the input boundary (hypothesis): mutated scenario and suite files, plan files,
manifests and command lines must give a clean :class:`slung.SlungError` (or a subclass) or a
valid result, within a time bound, with nothing written half.

A fast subset runs by default (tens of cases per target); ``-m slow`` runs >= 5,000 cases in
all. With ``SLUNG_FUZZ_REPORT=PATH`` the counts per target are written there as JSON.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import shutil
import signal
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest
import tomli_w
import tomllib
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slung.errors import SlungError
from slung.families import Suite
from slung.planner.result import Plan, PlanStatus
from slung.scenario import Scenario, scenario_dirs

COUNTS: dict[str, Counter] = defaultdict(Counter)
COMMON = {"deadline": None, "database": None, "derandomize": False,
          "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much]}
# the default run draws the same examples every time (a CI run is reproducible, and a new find
# does not fail an unrelated change); the slow runs (-m slow) explore with fresh draws
FIXED = {**COMMON, "derandomize": True}
FAKE = "slung.data.testing:fake_expert"


class Hang(Exception):
    """A call that did not answer within its bound (not a SlungError: the test fails)."""


@contextlib.contextmanager
def time_bound(seconds: float):
    """Raise :class:`Hang` in the body after ``seconds`` of wall time (SIGALRM)."""
    def alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")
    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def outcome(target: str, call, seconds: float = 20.0):
    """``call()``'s result, or None for a SlungError; counts both under ``target``."""
    COUNTS[target]["cases"] += 1
    with time_bound(seconds):
        try:
            result = call()
        except SlungError:
            COUNTS[target]["slung_error"] += 1
            return None
    COUNTS[target]["valid"] += 1
    return result


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    path = os.environ.get("SLUNG_FUZZ_REPORT")
    if path:
        old = json.loads(Path(path).read_text()) if Path(path).exists() else {}
        for target, counts in COUNTS.items():
            merged = Counter(old.get(target, {}))
            merged.update(counts)
            old[target] = dict(merged)
        Path(path).write_text(json.dumps(old, indent=1, sort_keys=True) + "\n")


def _no_half_files(folder: Path) -> None:
    leftovers = [p for p in folder.rglob("*") if p.name.endswith(".tmp")]
    assert not leftovers, leftovers


# ---- mutations of nested data ------------------------------------------------------------------
ODD_NUMBERS = [0, -1, 1, 5e-324, 1e-300, 1e-6, 1e6, 1e154, 1e300, -1e300, 10**400, -(10**30), 2**63,
               float("nan"), float("inf"), float("-inf"), -0.0, 0.5, 180.0, 9810.0]
LEAVES = st.one_of(
    st.sampled_from(ODD_NUMBERS),
    st.integers(min_value=-(10**500), max_value=10**500),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.text(max_size=12),
    st.booleans(),
    st.lists(st.one_of(st.floats(allow_nan=False), st.integers(-5, 5)), max_size=6),
    st.lists(st.text(max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=6), st.integers(-3, 3), max_size=3),
    st.just([]), st.just({}), st.just([[[[1.0]]]]),
)
FACTORS = [0.0, -1.0, 1e-300, 1e300, 1.0000001, 0.999999, 10.0, 0.1, 1e6, 1e-6, float("nan")]


def _paths(data, prefix=()) -> list[tuple]:
    """Every key path (dict keys and list indices) into ``data``."""
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


def _apply(data, mutation) -> None:
    """Apply one ``(path, op, value)`` to ``data`` in place (a path that no longer exists: nothing)."""
    path, op, value = mutation
    value = copy.deepcopy(value)  # st.just({}) hands out one object: sharing it could make a cycle
    node = data
    try:
        for key in path[:-1]:
            node = node[key]
        last = path[-1]
        if op == "set":
            node[last] = value
        elif op == "delete":
            del node[last]
        elif op == "scale":
            old = node[last]
            if isinstance(old, bool) or not isinstance(old, (int, float)):
                node[last] = value
            else:
                try:
                    node[last] = old * value
                except OverflowError:  # a 400-digit integer times a float
                    node[last] = value
        elif op == "add" and isinstance(node[last], dict):
            node[last]["unknown_key"] = value
        elif op == "wrap":
            node[last] = [node[last]]
    except (KeyError, IndexError, TypeError):
        pass


def mutations(base) -> st.SearchStrategy:
    paths = _paths(base)
    one = st.tuples(st.sampled_from(paths), st.sampled_from(["set", "set", "scale", "scale", "delete", "add", "wrap"]),
                    st.one_of(LEAVES, st.sampled_from(FACTORS)))
    return st.lists(one, min_size=1, max_size=3)


def text_edits() -> st.SearchStrategy:
    """Raw edits of a file's text: (position fraction, deleted chars, inserted text)."""
    inserted = st.one_of(st.text(max_size=8), st.sampled_from(["[" * 2000, "{", "]]", "=", '"""', "\x00", "\\u",
                                                               "a = 1\n", "[[obstacles]]\n", "9" * 500]))
    return st.lists(st.tuples(st.floats(0, 1), st.integers(0, 30), inserted), min_size=1, max_size=3)


def _edit_text(text: str, edits) -> str:
    for where, cut, new in edits:
        at = int(where * len(text))
        text = text[:at] + new + text[at + cut:]
    return text


def _mutated(base, muts):
    data = copy.deepcopy(base)
    for m in muts:
        _apply(data, m)
    return data


def _dumps_toml(data) -> str | None:
    try:
        return tomli_w.dumps(data)
    except (TypeError, ValueError):  # a mutation TOML cannot hold (a None, a non-string key)
        return None


# ---- scenario files --------------------------------------------------------------------------------
SCENARIO_BASE = Scenario.load("paper-sim2").to_dict()
SCENARIO_TEXT = Scenario.load("paper-sim2").to_toml()
SCENARIO_CASES = st.one_of(mutations(SCENARIO_BASE).map(lambda m: ("data", m)),
                           text_edits().map(lambda e: ("text", e)))


def scenario_case(case) -> None:
    kind, change = case
    text = _dumps_toml(_mutated(SCENARIO_BASE, change)) if kind == "data" else _edit_text(SCENARIO_TEXT, change)
    if text is None:
        return
    scenario = outcome("scenario files", lambda: Scenario.from_toml(text))
    if scenario is not None:  # valid: it validates again and survives its own round trip
        assert Scenario.from_toml(scenario.to_toml()) == scenario.validate()


test_fuzz_scenario_files = settings(max_examples=40, **FIXED)(given(SCENARIO_CASES)(scenario_case))
test_fuzz_scenario_files_slow = pytest.mark.slow(
    settings(max_examples=2000, **COMMON)(given(SCENARIO_CASES)(scenario_case)))


# ---- suite files -----------------------------------------------------------------------------------
SUITE_TEXT = (scenario_dirs()[0] / "suites" / "forest-2uav.toml").read_text()
SUITE_BASE = tomllib.loads(SUITE_TEXT)
SUITE_CASES = st.one_of(mutations(SUITE_BASE).map(lambda m: ("data", m)), text_edits().map(lambda e: ("text", e)))


def suite_case(case) -> None:
    kind, change = case
    text = _dumps_toml(_mutated(SUITE_BASE, change)) if kind == "data" else _edit_text(SUITE_TEXT, change)
    if text is None:
        return
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "suite.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        suite = outcome("suite files", lambda: Suite.load(path))
        if suite is not None:
            assert suite.splits, "a loaded suite has a split"
            split = next(iter(suite.splits))
            outcome("suite files: first scenario", lambda: suite.scenario(split, 0), seconds=60.0)


test_fuzz_suite_files = settings(max_examples=25, **FIXED)(given(SUITE_CASES)(suite_case))
test_fuzz_suite_files_slow = pytest.mark.slow(settings(max_examples=600, **COMMON)(given(SUITE_CASES)(suite_case)))


# ---- plan files ------------------------------------------------------------------------------------
def _synthetic_plan() -> Plan:
    from slung.planner.solve import failed_plan

    scenario = Scenario.load("paper-sim2")
    record = {"collision": "dual", "integrator": "rk4", "nodes": 6, "solver": "ipopt", "steps": 2}
    plan = failed_plan(scenario, PlanStatus.SOLVED, "synthetic", 6, record)
    multipliers = {"x": np.arange(20.0), "lam_g": np.zeros(12), "lam_x": np.zeros(20),
                   "kept_obstacles": np.array([0, 2]), "obca_lambda": np.ones((5, 2, 3, 10)),
                   "obca_mu": np.ones((5, 2, 3, 6))}
    import dataclasses

    return dataclasses.replace(plan, multipliers=multipliers)


PLAN = _synthetic_plan()
_PLAN_DIR = Path(tempfile.mkdtemp(prefix="slung-fuzz-plan-"))
with np.load(PLAN.save(_PLAN_DIR / "plan.npz")) as _data:
    PLAN_ARRAYS = {k: _data[k] for k in _data.files}
PLAN_BYTES = (_PLAN_DIR / "plan.npz").read_bytes()
shutil.rmtree(_PLAN_DIR)
PLAN_META = json.loads(str(PLAN_ARRAYS["meta_json"]))
DTYPES = ["f8", "f4", ">f8", "i8", "u1", "?", "c16", "U3", "S3", "M8[s]", "m8[s]", [("a", "f8")], "f2"]


@st.composite
def array_edits(draw):
    name = draw(st.sampled_from([*PLAN_ARRAYS, "mult_unknown", "extra"]))
    op = draw(st.sampled_from(["dtype", "shape", "values", "delete", "meta", "scenario"]))
    if op == "meta":
        return ("meta", draw(mutations(PLAN_META)))
    if op == "scenario":
        return ("scenario", draw(st.one_of(mutations(SCENARIO_BASE).map(lambda m: ("data", m)),
                                           text_edits().map(lambda e: ("text", e)))))
    if op == "delete":
        return ("delete", name)
    shape = np.shape(PLAN_ARRAYS.get(name, np.zeros(3)))
    if op == "shape":
        shape = tuple(draw(st.lists(st.integers(0, 12), max_size=4)))
    dtype = draw(st.sampled_from(DTYPES)) if op == "dtype" else "f8"
    fill = draw(st.sampled_from([0.0, 1.0, -1.0, float("nan"), float("inf"), 1e300, 7.0]))
    return ("array", name, shape, dtype, fill)


PLAN_CASES = st.one_of(
    st.lists(array_edits(), min_size=1, max_size=3).map(lambda e: ("members", e)),
    st.lists(st.tuples(st.integers(0, len(PLAN_BYTES) - 1), st.integers(1, 16), st.integers(0, 255)),
             min_size=1, max_size=4).map(lambda e: ("bytes", e)),
    st.integers(0, len(PLAN_BYTES)).map(lambda n: ("truncate", n)),
)


def _plan_members(edits) -> dict[str, np.ndarray]:
    arrays = dict(PLAN_ARRAYS)
    meta = copy.deepcopy(PLAN_META)
    for edit in edits:
        if edit[0] == "meta":
            for m in edit[1]:
                _apply(meta, m)
        elif edit[0] == "scenario":
            kind, change = edit[1]
            text = (_dumps_toml(_mutated(SCENARIO_BASE, change)) if kind == "data"
                    else _edit_text(SCENARIO_TEXT, change))
            meta["scenario_toml"] = text if text is not None else 3
        elif edit[0] == "delete":
            arrays.pop(edit[1], None)
        else:
            _, name, shape, dtype, fill = edit
            dtype = np.dtype(dtype)
            try:
                value = np.full(shape, fill).astype(dtype)
            except (ValueError, TypeError, OverflowError):
                value = np.zeros(shape, dtype)
            arrays[name] = value
    try:
        arrays["meta_json"] = np.array(json.dumps(meta))
    except (TypeError, ValueError):
        pass
    return arrays


def _write_npz(path: Path, arrays) -> None:
    import zipfile

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, value in arrays.items():
            buffer = io.BytesIO()
            np.save(buffer, value, allow_pickle=False)
            z.writestr(f"{name}.npy", buffer.getvalue())


def plan_case(case) -> None:
    kind, change = case
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "plan.npz"
        if kind == "members":
            _write_npz(path, _plan_members(change))
        elif kind == "bytes":
            data = bytearray(PLAN_BYTES)
            for at, length, value in change:
                data[at:at + length] = bytes([value]) * len(data[at:at + length])
            path.write_bytes(bytes(data))
        else:
            path.write_bytes(PLAN_BYTES[:change])
        plan = outcome("plan files", lambda: Plan.load(path), seconds=10.0)
        if plan is not None:  # valid: it can be sampled, summarised and saved again
            def use():
                times = np.linspace(0.0, plan.t_final, 4)
                x = plan.sample(times)
                assert x.shape == (4, plan.scenario.system.nx)
                plan.summary()
                return Plan.load(plan.save(Path(folder) / "again.npz"))
            outcome("plan files: sample and save", use, seconds=10.0)
        _no_half_files(Path(folder))


test_fuzz_plan_files = settings(max_examples=60, **FIXED)(given(PLAN_CASES)(plan_case))
test_fuzz_plan_files_slow = pytest.mark.slow(settings(max_examples=1500, **COMMON)(given(PLAN_CASES)(plan_case)))


# ---- manifests -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from slung.data import solve_dataset

    out = tmp_path_factory.mktemp("fuzz-data") / "d"
    solve_dataset("forest-2uav", out, count=3, shard_size=2, expert=FAKE, progress=False, workers=1)
    return out


def _manifest_cases(manifest_text: str) -> st.SearchStrategy:
    base = json.loads(manifest_text)
    return st.one_of(mutations(base).map(lambda m: ("data", m)), text_edits().map(lambda e: ("text", e)))


def manifest_case(folder: Path, base_text: str, case) -> None:
    from slung.cli import main
    from slung.data import load_solutions

    kind, change = case
    if kind == "data":
        try:
            text = json.dumps(_mutated(json.loads(base_text), change))
        except (TypeError, ValueError):
            return
    else:
        text = _edit_text(base_text, change)
    (folder / "manifest.json").write_text(text, encoding="utf-8", errors="surrogatepass")
    outcome("manifests: load_solutions", lambda: load_solutions(folder))
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        status = outcome("manifests: dataset info", lambda: main(["dataset", "info", str(folder)]))
    assert status in (0, 2)
    COUNTS["manifests: dataset info"][f"exit {status}"] += 1
    if status == 2:
        assert err.getvalue().startswith("error: ") and err.getvalue().count("\n") == 1, err.getvalue()


def _manifest_test(examples: int, explore: bool = False):
    def test(dataset, tmp_path_factory):
        folder = tmp_path_factory.mktemp("fuzz-manifest") / "d"
        shutil.copytree(dataset, folder)
        base_text = (folder / "manifest.json").read_text()

        @settings(max_examples=examples, **(COMMON if explore else FIXED))
        @given(_manifest_cases(base_text))
        def run(case):
            manifest_case(folder, base_text, case)
        run()
    return test


test_fuzz_manifests = _manifest_test(30)
test_fuzz_manifests_slow = pytest.mark.slow(_manifest_test(600, explore=True))


# ---- command lines ---------------------------------------------------------------------------------
NUMBER_TEXTS = st.sampled_from(["-5", "nan", "inf", "0", "1", "2", "1e-300", "1e300", "abc", "", "10**9", "3.5",
                                "999999999999999999999", "-0"])
PATH_NAMES = ["plan.npz", "missing.npz", "scenario.npz", "folder.npz", "file/x.npz", "/proc/x.npz", "out/x.npz",
              "x.txt", "nofamily.toml", "folder", "file", "deep.toml", "data", "plot.png", "plot.xyz", "file/p.png"]


@st.composite
def command_lines(draw) -> list[str]:
    group = draw(st.sampled_from(["plan", "info", "solve", "junk"]))
    paths = st.sampled_from(PATH_NAMES)
    if group == "junk":
        return draw(st.lists(st.one_of(st.text(max_size=10), st.sampled_from(["plan", "dataset", "--help", "-"])),
                             max_size=5))
    if group == "info":
        return ["dataset", "info", draw(paths)]
    if group == "plan":
        argv = ["plan", draw(st.sampled_from(["plan.npz", "plan.npz", "missing.npz", "scenario.npz", "folder.npz",
                                              "deep.toml", "no-such-scenario", "file"]))]
        for flag, values in (("--nodes", NUMBER_TEXTS), ("--time-limit", NUMBER_TEXTS), ("--out", paths),
                             ("--plot", paths), ("--collision", st.sampled_from(["dual", "distance", "x"]))):
            if draw(st.booleans()):
                argv += [flag, draw(values)]
        argv += [f for f in ("--json", "--strict") if draw(st.booleans())]
        if draw(st.integers(0, 9)):  # verify takes ~1 s: mostly off
            argv.append("--no-verify")
        return argv
    argv = ["dataset", "solve", draw(st.sampled_from(["forest-2uav", "nofamily.toml", "folder", "missing", "deep.toml"])),
            "--expert", FAKE, "--no-progress", "--out", draw(st.sampled_from(["data-new", "file/d", "data", "/proc/d"]))]
    for flag, values in (("--count", NUMBER_TEXTS), ("--start", NUMBER_TEXTS), ("--time-limit", NUMBER_TEXTS),
                         ("--workers", st.sampled_from(["1", "0", "-1", "x", "1"])),
                         ("--shard-size", NUMBER_TEXTS), ("--option", st.sampled_from(
                             ["nodes=10", "nodes=NaN", "x=[[[[", "steps=-1", "=", "collision=dual", "a"]))):
        if draw(st.booleans()):
            argv += [flag, draw(values)]
    if "--count" not in argv:
        argv += ["--count", "1"]
    return argv


def _cli_folder(root: Path, dataset: Path) -> None:
    PLAN.save(root / "plan.npz")
    (root / "scenario.npz").write_text(SCENARIO_TEXT)
    (root / "folder.npz").mkdir()
    (root / "folder").mkdir()
    (root / "file").write_text("x")
    (root / "deep.toml").write_text("x = " + "[" * 3000 + "]" * 3000)
    (root / "nofamily.toml").write_text(SUITE_TEXT[: SUITE_TEXT.index("[family]")])
    shutil.copytree(dataset, root / "data")


def command_case(dataset: Path, argv: list[str]) -> None:
    from slung.cli import main

    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        _cli_folder(root, dataset)
        before = {p.name: p.stat().st_mtime_ns for p in root.iterdir()}
        err = io.StringIO()
        cwd = os.getcwd()
        os.chdir(root)
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                try:
                    status = outcome("command lines", lambda: main(argv), seconds=120.0)
                except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
                    status = exc.code
                    COUNTS["command lines"]["argparse exits"] += 1
        finally:
            os.chdir(cwd)
        assert status in (0, 1, 2), (argv, status, err.getvalue())
        COUNTS["command lines"][f"exit {status}"] += 1
        if status == 2 and "usage:" not in err.getvalue():
            assert err.getvalue().startswith("error: ") and err.getvalue().count("\n") == 1, (argv, err.getvalue())
        assert "Traceback" not in err.getvalue()
        _no_half_files(root)
        for name in ("out/x.npz",):
            if (root / name).exists():
                Plan.load(root / name)  # what was written is whole
        assert (root / "file").read_text() == "x" and (root / "folder.npz").is_dir()
        assert set(before) <= {p.name for p in root.iterdir()}


def _command_test(examples: int, explore: bool = False):
    def test(dataset):
        @settings(max_examples=examples, **(COMMON if explore else FIXED))
        @given(command_lines())
        def run(argv):
            command_case(dataset, argv)
        run()
    return test


test_fuzz_command_lines = _command_test(20)
test_fuzz_command_lines_slow = pytest.mark.slow(_command_test(400, explore=True))
