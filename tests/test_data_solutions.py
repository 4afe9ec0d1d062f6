"""Solution datasets: shards, manifest, loader, resume, guard, crash, kill, Ray (fake expert).

The fake expert (slung.data.testing) makes these tests fast and independent of the planner;
tests with the real planner are in test_data_planner.py.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from slung.data import DatasetError, load_solutions, solve_dataset
from slung.data.cli import main as cli_main
from slung.data.manifest import Manifest
from slung.families import Suite

FAKE = "slung.data.testing:fake_expert"
SRC = str(Path(__file__).resolve().parents[1] / "src")


def _solve(out: Path, count: int, **kwargs) -> object:
    kwargs.setdefault("expert", FAKE)
    kwargs.setdefault("progress", False)
    kwargs.setdefault("workers", 2)
    return solve_dataset("forest-2uav", out, count=count, **kwargs)


def _key(sols) -> list[tuple]:
    return list(zip(sols.index.tolist(), sols.global_index.tolist(), sols.status.tolist(),
                    np.round(sols.t_final, 12).tolist(), strict=True))


def test_solve_load_round_trip(tmp_path):
    summary = _solve(tmp_path / "d", 7, shard_size=3)
    assert summary.produced == 7 and sum(summary.statuses.values()) == 7
    assert "solves/min" in summary.format()
    sols = load_solutions(tmp_path / "d")
    assert sols.index.tolist() == list(range(7))
    suite = Suite.load("forest-2uav")
    assert sols.global_index.tolist() == list(suite.indices("train")[:7])
    assert sols.states.shape == (7, 11, 14) and sols.controls.shape == (7, 10, 6)
    assert sols.features.shape[0] == 7 and sols.features.dtype == np.float64
    assert set(sols.status) <= {"solved", "infeasible", "max_iter"}
    # failed solves are kept, with their status
    assert (~sols.success).sum() == (sols.status != "solved").sum()
    assert sols.scenario(4) == suite.scenario("train", 4)
    assert "dynamics" in sols.multipliers()
    manifest = json.loads((tmp_path / "d" / "manifest.json").read_text())
    assert manifest["count"] == 7 and len(manifest["shards"]) == 3
    assert manifest["job"]["expert"] == FAKE and manifest["slung_version"]


def test_resume_solves_only_missing(tmp_path):
    out = tmp_path / "d"
    assert _solve(out, 4).produced == 4
    again = _solve(out, 7)
    assert (again.present_before, again.produced) == (4, 3)
    assert _solve(out, 7).produced == 0
    assert load_solutions(out).index.tolist() == list(range(7))


def test_other_job_in_folder_is_refused(tmp_path):
    _solve(tmp_path / "d", 2)
    with pytest.raises(DatasetError, match="another job"):
        _solve(tmp_path / "d", 2, options={"nodes": 5})


def test_corrupt_shard_is_never_read_as_valid(tmp_path):
    out = tmp_path / "d"
    _solve(out, 6, shard_size=3)
    shard = out / Manifest.load(out).shards[0].file
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0xFF
    shard.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="checksum"):
        load_solutions(out)
    summary = _solve(out, 6, shard_size=3)  # resume drops the corrupt shard and re-solves it
    assert summary.dropped_corrupt == [shard.name] and summary.produced == 3
    sols = load_solutions(out)
    assert sols.index.tolist() == list(range(6))


def test_truncated_shard_and_missing_manifest(tmp_path):
    out = tmp_path / "d"
    _solve(out, 3)
    shard = out / Manifest.load(out).shards[0].file
    shard.write_bytes(shard.read_bytes()[:100])
    with pytest.raises(DatasetError):
        load_solutions(out)
    with pytest.raises(DatasetError, match="manifest"):
        load_solutions(tmp_path)


def test_malformed_manifests_are_dataset_errors(tmp_path):
    out = tmp_path / "d"
    _solve(out, 3)
    good = json.loads((out / "manifest.json").read_text())
    outside = {**good, "shards": [{**good["shards"][0], "file": "../elsewhere.h5"}]}
    cases = {b"\xff\xfe not text": "unreadable", b"[1, 2]": "not an object", b"null": "not an object",
             json.dumps(outside).encode(): "inside the folder",
             json.dumps({**good, "job": [1]}).encode(): "job must be an object"}
    for text, message in cases.items():
        (out / "manifest.json").write_bytes(text)
        with pytest.raises(DatasetError, match=message):
            load_solutions(out)
    (out / "manifest.json").write_text(json.dumps(good))
    shard = out / good["shards"][0]["file"]
    shard.unlink()
    shard.mkdir()  # a folder where a shard should be
    with pytest.raises(DatasetError, match="not a file"):
        load_solutions(out)


def test_leftovers_of_an_interrupted_run_are_removed(tmp_path):
    out = tmp_path / "d"
    _solve(out, 3)
    (out / "shard-00099.h5").write_bytes(b"renamed but never listed")
    (out / ".shard-00100.h5.abc.tmp").write_bytes(b"half written")
    summary = _solve(out, 3)
    assert sorted(summary.removed_leftovers) == [".shard-00100.h5.abc.tmp", "shard-00099.h5"]
    assert len(load_solutions(out)) == 3


def test_worker_guard_stops_a_hanging_solve(tmp_path):
    summary = _solve(tmp_path / "d", 4, options={"hang": [1]}, time_limit=0.5, guard_s=3.0)
    sols = load_solutions(tmp_path / "d")
    assert sols.status[1] == "time_limit" and "guard" in sols["message"][1]
    assert summary.statuses["time_limit"] == 1 and len(sols) == 4
    assert np.isnan(sols.states[1]).all() and sols.states.shape[1:] == (11, 14)


def test_crashed_worker_is_replaced_and_recorded(tmp_path):
    _solve(tmp_path / "d", 4, options={"crash": [2]}, retries=1)
    sols = load_solutions(tmp_path / "d")
    assert len(sols) == 4 and sols.status[2] == "error"
    assert "died" in sols["message"][2]
    assert set(sols.status[[0, 1, 3]]) <= {"solved", "infeasible", "max_iter"}


def test_cli_solve_in_process(tmp_path, capsys):
    # the fake solves records 4 and 5 of the first six (a run where every record fails ends with 1)
    rc = cli_main(["solve", "forest-2uav", "--count", "6", "--out", str(tmp_path / "d"), "--expert", FAKE,
                   "--no-progress", "--option", "sleep=0", "--json", str(tmp_path / "s.json")])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "solves/min" in printed and "6 produced now" in printed
    assert json.loads((tmp_path / "s.json").read_text())["produced"] == 6
    rc = cli_main(["solve", "forest-2uav", "--count", "3", "--out", str(tmp_path / "f"), "--expert", FAKE,
                   "--no-progress", "--option", "sleep=0"])
    assert rc == 1, "every one of the first three records fails"
    assert cli_main(["solve", "no-such-suite", "--out", str(tmp_path / "e")]) == 2


def _command(out: Path, count: int) -> list[str]:
    return [sys.executable, "-m", "slung.data", "solve", "forest-2uav", "--count", str(count),
            "--out", str(out), "--workers", "2", "--shard-size", "3", "--expert", FAKE,
            "--option", "sleep=0.3", "--no-progress"]  # 40 records take ~6 s: a signal lands mid-run


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_records(out: Path, at_least: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if len(Manifest.load(out).indices) >= at_least:
                return
        except DatasetError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"no {at_least} records in {out} within {timeout} s")


def test_kill_and_resume(tmp_path):
    """SIGKILL the generator mid-run, rerun: every requested record exactly once, all valid."""
    out, count = tmp_path / "killed", 40
    proc = subprocess.Popen(_command(out, count), env=_env(), stdout=subprocess.DEVNULL)
    _wait_for_records(out, 3)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    stored = len(Manifest.load(out).indices)
    assert 0 < stored < count, "the kill has to land mid-run"
    done = subprocess.run(_command(out, count), env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{stored} already stored, {count - stored} produced now" in done.stdout
    sols = load_solutions(out)  # verifies every checksum
    assert sols.index.tolist() == list(range(count))  # each once, none lost
    reference = tmp_path / "clean"
    _solve(reference, count)
    assert _key(sols) == _key(load_solutions(reference))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_keeps_finished_records(tmp_path, signum):
    out, count = tmp_path / "interrupted", 40
    # a shell that runs the suite in the background makes its children ignore SIGINT (POSIX),
    # and Python keeps an inherited SIG_IGN: give the child the terminal's default back
    proc = subprocess.Popen(_command(out, count), env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    _wait_for_records(out, 3)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130 and "rerun the same command" in err
    stored = Manifest.load(out).indices
    assert len(stored) >= 3
    subprocess.run(_command(out, count), env=_env(), check=True, capture_output=True, timeout=120)
    assert load_solutions(out).index.tolist() == list(range(count))


def test_ray_backend_matches_process_pool(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional 'distributed' extra: pip install 'slung[distributed]'")
    _solve(tmp_path / "pool", 6)
    summary = _solve(tmp_path / "ray", 6, backend="ray")
    assert summary.produced == 6
    assert _key(load_solutions(tmp_path / "ray")) == _key(load_solutions(tmp_path / "pool"))


@pytest.mark.parametrize("backend", ["process", "ray"])
def test_the_guard_times_the_solve_not_a_slow_worker_start(tmp_path, backend):
    if backend == "ray":
        pytest.importorskip("ray", reason="Ray is the optional 'distributed' extra: pip install 'slung[distributed]'")
    # each worker takes 3 s to build its expert, over the 2 s guard; the solves themselves are quick
    _solve(tmp_path / "d", 2, backend=backend, options={"setup_sleep": 3.0}, time_limit=0.5, guard_s=2.0)
    assert "time_limit" not in set(load_solutions(tmp_path / "d").status)


def test_ray_backend_stops_hangs_and_records_crashes(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional 'distributed' extra: pip install 'slung[distributed]'")
    faults = {"options": {"hang": [1], "crash": [2]}, "time_limit": 0.5, "guard_s": 10.0}
    _solve(tmp_path / "ray", 4, backend="ray", **faults)
    sols = load_solutions(tmp_path / "ray")
    assert sols.index.tolist() == [0, 1, 2, 3]
    assert (sols.status[1], sols.status[2]) == ("time_limit", "error")
    assert "guard" in sols["message"][1] and "died" in sols["message"][2]
    _solve(tmp_path / "pool", 4)
    clean = load_solutions(tmp_path / "pool")
    assert [sols.status[i] for i in (0, 3)] == [clean.status[i] for i in (0, 3)]


def test_worker_that_cannot_start_is_a_setup_error(tmp_path):
    """A worker dying before it is ready (e.g. an unguarded script re-run by spawn) stops the job
    instead of storing 'error' records for problems that were never tried."""
    from slung.data.pool import WorkerSetupError

    broken = "slung.data.testing:broken_expert"
    with pytest.raises(WorkerSetupError, match="could not prepare"):
        _solve(tmp_path / "d", 2, expert=broken)
    with pytest.raises(WorkerSetupError, match="before it was ready"):
        _solve(tmp_path / "e", 2, expert=broken, options={"exit": True})
    assert Manifest.load(tmp_path / "d").shards == Manifest.load(tmp_path / "e").shards == []


def test_folder_in_use_is_refused(tmp_path):
    from slung.data.manifest import locked

    with locked(tmp_path / "d"), pytest.raises(DatasetError, match="another process"):
        _solve(tmp_path / "d", 1)


def test_load_only_some_fields_and_plans_back(tmp_path):
    out = tmp_path / "d"
    _solve(out, 4, options={"hang": [3]}, time_limit=0.5, guard_s=3.0)
    full = load_solutions(out)
    part = load_solutions(out, only=["plan/states", "scenario/"])
    assert set(part.keys()) == {"index", "global_index", "status", "success", "plan/states",
                                "scenario/features", "scenario/toml"}
    np.testing.assert_array_equal(part.states, full.states)
    plan = full.plan(0)
    np.testing.assert_array_equal(plan.states, full.states[0])
    assert plan.status.value == full.status[0] and plan.scenario == full.scenario(0)
    np.testing.assert_array_equal(plan.multipliers["dynamics"], full.multipliers()["dynamics"][0])
    plan.save(tmp_path / "p.npz")
    with pytest.raises(DatasetError, match="no plan"):
        full.plan(3)  # stopped by the guard: nothing to fly or warm-start from


def test_ray_backend_without_ray_says_how_to_install(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the 'distributed' extra were missing
    rc = cli_main(["solve", "forest-2uav", "--count", "1", "--out", str(tmp_path / "d"), "--expert", FAKE,
                   "--backend", "ray", "--no-progress"])
    assert rc == 2 and "slung[distributed]" in capsys.readouterr().err


def test_cli_info_checks_and_summarises(tmp_path, capsys):
    _solve(tmp_path / "d", 4)
    assert cli_main(["info", str(tmp_path / "d")]) == 0
    printed = capsys.readouterr().out
    assert "4 records of forest-2uav / train" in printed and "checksums ok" in printed
    assert "solves/min" in printed
    shard = tmp_path / "d" / Manifest.load(tmp_path / "d").shards[0].file
    shard.write_bytes(shard.read_bytes()[:-10] + b"0123456789")
    assert cli_main(["info", str(tmp_path / "d")]) == 2
    assert "checksum" in capsys.readouterr().err


def test_resume_with_changed_solver_code_warns(tmp_path, capsys, monkeypatch):
    import slung.data.generate as generate

    _solve(tmp_path / "d", 2)
    assert "other planner code" not in capsys.readouterr().err
    monkeypatch.setattr(generate, "code_fingerprint", lambda expert: "0123456789ab")
    _solve(tmp_path / "d", 3)
    assert "other planner code" in capsys.readouterr().err
    runs = Manifest.load(tmp_path / "d").runs
    assert runs[-1]["expert_code"] == "0123456789ab" and runs[0]["expert_code"] != runs[-1]["expert_code"]
