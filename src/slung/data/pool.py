"""A process pool that survives its workers: hung solves are killed, crashed workers replaced.

Why not ``multiprocessing.Pool`` / ``ProcessPoolExecutor``: neither can stop one hung task (a
solver stuck in C code ignores everything but SIGKILL), and a worker killed mid-task breaks a
shared result queue or the whole executor. Here every worker has its own pipe; the parent
knows which index each worker is on and since when, kills a worker past its guard time, and
starts a fresh one. Workers are spawned (not forked) so they inherit neither the parent's
threads nor its lock on the dataset folder, and on Linux they die with the parent (SIGKILL of
the parent leaves no orphan solving on).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, cast

from slung.data.expert import JobSpec, job_prepare, job_run, job_stopped
from slung.data.records import Record
from slung.errors import SlungError
from slung.infra.subprocesses import die_with_parent

# a worker that has not got its expert ready this long past the guard is stopped (a hung import or
# build); generous, since a fresh process on a loaded machine takes tens of seconds to start
SETUP_GRACE_S = 120.0


class WorkerSetupError(SlungError):
    """A worker could not prepare the job (e.g. the expert cannot be imported): nothing is stored."""


def _worker_main(spec: JobSpec, conn: Connection, quiet: bool) -> None:
    """Prepare the job, send ``("ready", None, None)``; then loop: receive an index, send back
    ``("ok", index, record)`` or ``("fatal", index, text)``."""
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if quiet:
        # solvers print banners on the C level stdout; keep the parent's progress bar clean
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
    try:
        job_prepare(spec)  # build the expert once, before the first problem
    except Exception as exc:
        conn.send(("fatal", None, f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None, None))
    while True:
        try:
            index = conn.recv()
        except (EOFError, OSError):
            return
        if index is None:
            return
        try:
            record = job_run(spec, index)
        except Exception as exc:  # setup failed (solve errors are records already)
            conn.send(("fatal", index, f"{type(exc).__name__}: {exc}"))
            return
        conn.send(("ok", index, record))


@dataclass
class _Worker:
    process: Any
    conn: Connection
    index: int | None = None
    started: float = 0.0
    ready: bool = False  # the job was prepared in this process (a later death is a crash, not a setup failure)


class ProcessPool:
    """Run :func:`solve_task` over indices on ``workers`` local processes.

    Args:
        spec: the job.
        workers: number of processes (>= 1).
        guard_s: wall time (s) after which a worker still on one index is killed and the index
            recorded with status ``"time_limit"``; None for no guard.
        retries: how many times an index whose worker died is tried again before it is
            recorded with status ``"error"``.
        quiet: silence the workers' stdout.
    """

    def __init__(self, spec: JobSpec, workers: int = 2, *, guard_s: float | None = None,
                 retries: int = 1, quiet: bool = True) -> None:
        if workers < 1:
            raise SlungError(f"workers: needs >= 1, got {workers}")
        self.spec, self.workers, self.guard_s, self.retries, self.quiet = spec, workers, guard_s, retries, quiet
        self._ctx = mp.get_context("spawn")
        self._pool: list[_Worker] = []

    # ---- lifecycle -------------------------------------------------------------------------
    def _start(self) -> _Worker:
        parent, child = self._ctx.Pipe(duplex=True)
        # numerical libraries read their thread count at load time: one thread per worker
        saved = {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
        os.environ.update({k: v or "1" for k, v in saved.items()})
        try:
            process = self._ctx.Process(target=_worker_main, args=(self.spec, child, self.quiet), daemon=True)
            process.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        return _Worker(process, parent)

    def _kill(self, worker: _Worker) -> None:
        if worker.process.is_alive():
            worker.process.kill()
        worker.process.join(timeout=5)
        worker.conn.close()

    def __enter__(self) -> ProcessPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Stop every worker now (a solve in progress is abandoned, not stored)."""
        for worker in self._pool:
            self._kill(worker)
        self._pool.clear()

    # ---- running -----------------------------------------------------------------------------
    def run(self, indices: Iterable[int]) -> Iterator[Record]:
        """Yield one record per index, in completion order."""
        pending = deque(indices)
        attempts: dict[int, int] = {}
        self._pool = [self._start() for _ in range(min(self.workers, max(len(pending), 1)))]
        while pending or any(w.index is not None for w in self._pool):
            for worker in self._pool:
                if worker.index is None and pending:
                    worker.index, worker.started = pending.popleft(), time.monotonic()
                    worker.conn.send(worker.index)
            busy = {w.conn: w for w in self._pool if w.index is not None}
            for handle in wait(list(busy), timeout=0.2):
                conn = cast(Connection, handle)
                worker = busy[conn]
                try:
                    kind, index, payload = conn.recv()
                except (EOFError, OSError):
                    continue  # died: handled below with its exit code
                if kind == "ready":
                    # the guard times the solve, not the start of a fresh process
                    worker.ready, worker.started = True, time.monotonic()
                    continue
                if kind == "fatal":
                    raise WorkerSetupError(f"worker could not prepare the job: {payload}")
                worker.index = None
                yield payload
            now = time.monotonic()
            for k, worker in enumerate(self._pool):
                if worker.index is None:
                    continue
                index, elapsed = worker.index, now - worker.started
                if not worker.process.is_alive():
                    code = worker.process.exitcode
                    if not worker.ready:
                        raise WorkerSetupError(
                            f"a worker process exited (code {code}) before it was ready: workers are "
                            "spawned, so a script that starts generation must do it under "
                            "`if __name__ == '__main__':`")
                    self._kill(worker)
                    self._pool[k] = self._start()
                    attempts[index] = attempts.get(index, 0) + 1
                    if attempts[index] <= self.retries:
                        pending.appendleft(index)
                    else:
                        yield job_stopped(self.spec, index, "error",
                                             f"worker process died (exit code {code}) "
                                             f"{attempts[index]} times on this problem", elapsed)
                elif self.guard_s is not None and elapsed > self.guard_s + (0.0 if worker.ready else SETUP_GRACE_S):
                    # before "ready" the clock runs from the assignment and covers the start-up too
                    self._kill(worker)
                    self._pool[k] = self._start()
                    message = (f"stopped by the worker guard after {elapsed:.1f} s (guard {self.guard_s:.1f} s)"
                               if worker.ready else
                               f"stopped: its worker did not get its expert ready within {elapsed:.1f} s "
                               f"(guard {self.guard_s:.1f} s + {SETUP_GRACE_S:.0f} s for start-up)")
                    yield job_stopped(self.spec, index, "time_limit", message, elapsed)
        self.close()
