"""Worker processes die with their parent (no orphans solving on after SIGTERM/SIGKILL)."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from slung.infra.subprocesses import die_with_parent, parent_death_signal

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux only")

PARENT = r"""
import multiprocessing as mp, sys, time
from concurrent.futures import ProcessPoolExecutor
from slung.infra.subprocesses import die_with_parent

def pid_after(seconds):
    import os
    return os.getpid()

if __name__ == "__main__":
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=die_with_parent) as pool:
        print(pool.submit(pid_after, 0).result(), flush=True)
        pool.submit(time.sleep, 600)
        time.sleep(600)
"""


def _alive(pid: int) -> bool:
    status = Path(f"/proc/{pid}/status")
    try:
        return "\nState:\tZ" not in status.read_text()
    except FileNotFoundError:
        return False


def test_the_death_signal_is_set_in_a_spawned_child():
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(1, initializer=die_with_parent) as pool:
        assert pool.apply(parent_death_signal) == signal.SIGKILL


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGKILL])
def test_a_pool_worker_is_gone_soon_after_its_parent_is_killed(tmp_path, how):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")})
    try:
        ready, _, _ = select.select([parent.stdout], [], [], 120)  # a parent that fails to start must not hang the suite
        assert ready, "the parent never reported its worker"
        worker = int(parent.stdout.readline())
        assert _alive(worker)
        parent.send_signal(how)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 20
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker), f"worker {worker} outlived its parent ({how.name})"
    finally:
        parent.kill()
