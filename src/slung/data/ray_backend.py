"""The same generation on a Ray cluster (``--backend ray [--address ...]``).

Each index is one Ray task running :func:`slung.data.expert.solve_task`. Ray reuses worker
processes for tasks of one function, so the expert (and the planner's built problem) is built
once per Ray worker, as in the process pool. The guard, as in the pool, times the solve and not
the start of a worker: each task reports on a small queue when its expert is ready, and a task
that has run past ``guard_s`` since then is cancelled with ``force=True`` (its worker process is
killed) and recorded with status ``"time_limit"``; so is a task whose worker has not got its
expert ready ``SETUP_GRACE_S`` after the guard (a hung start-up). (Timing from submission instead, a task
waiting for a fresh worker to import and build on a loaded machine was stopped as a hang.) A
task whose worker dies is submitted again ``retries`` times (each attempt with a fresh guard
clock), then recorded with status ``"error"``.

Needs the optional ``distributed`` extra (``pip install "slung[distributed]"``); on a remote
cluster every node needs slung installed.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

from slung.data.expert import JobSpec, job_prepare, job_run, job_stopped
from slung.data.pool import SETUP_GRACE_S, WorkerSetupError
from slung.data.records import Record
from slung.errors import SlungError


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise SlungError("--backend ray needs Ray: pip install 'slung[distributed]' "
                         "(or pip install 'ray>=2.9')") from exc
    return ray


def _task(spec: JobSpec, index: int, attempt: int, ready: Any) -> tuple[str, int, Any]:
    try:
        job_prepare(spec)  # built once per worker; the guard clock starts after it
        ready.put_nowait((index, attempt))
        return "ok", index, job_run(spec, index)
    except Exception as exc:  # setup failed: the orchestrator stops the job
        return "fatal", index, f"{type(exc).__name__}: {exc}"


class RayBackend:
    """Run a job's indices as Ray tasks.

    Args:
        spec: the job.
        workers: tasks in flight at once (default: the cluster's CPU count).
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``); None starts a local
            instance with ``workers`` CPUs.
        guard_s: wall-time guard per task (s), or None.
        retries: new attempts at a task whose worker died.
    """

    def __init__(self, spec: JobSpec, workers: int | None = None, *, address: str | None = None,
                 guard_s: float | None = None, retries: int = 1) -> None:
        self.ray = _import_ray()
        self.spec, self.workers, self.address, self.guard_s, self.retries = spec, workers, address, guard_s, retries
        self._started_here = False

    def __enter__(self) -> RayBackend:
        ray = self.ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                      "runtime_env": {"env_vars": {"OMP_NUM_THREADS": "1"}}}
            if self.address is None:
                kwargs["num_cpus"] = self.workers or 2
            ray.init(address=self.address, **kwargs)
            self._started_here = True
        if self.workers is None:
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._started_here:
            self.ray.shutdown()
            self._started_here = False

    def run(self, indices: Iterable[int]) -> Iterator[Record]:
        """Yield one record per index, in completion order."""
        ray = self.ray
        # retries are ours, not Ray's, so that the guard clock restarts with each attempt (as in
        # the process pool) and a crash is told apart from a hang
        remote = ray.remote(num_cpus=1, max_retries=0)(_task)
        from ray.util.queue import Queue

        pending = deque(indices)
        attempts: dict[int, int] = {}  # index -> attempts made (crashes and the one in flight)
        in_flight: dict[Any, tuple[int, int, float]] = {}  # ref -> (index, attempt, submitted)
        solving_since: dict[tuple[int, int], float] = {}  # (index, attempt) -> expert ready
        # (index, attempt) of tasks whose expert is built: the guard clock starts then; the queue
        # actor takes no CPU from the tasks
        ready = Queue(actor_options={"num_cpus": 0})
        try:
            while pending or in_flight:
                while pending and len(in_flight) < (self.workers or 1):
                    index = pending.popleft()
                    attempt = attempts.get(index, 0)
                    in_flight[remote.remote(self.spec, index, attempt, ready)] = (index, attempt, time.monotonic())
                done, _ = ray.wait(list(in_flight), num_returns=1, timeout=0.2)
                now = time.monotonic()
                current = {(index, attempt) for index, attempt, _ in in_flight.values()}
                for key in ready.get_nowait_batch(ready.qsize()):
                    if tuple(key) in current:  # not a late message of an attempt already over
                        solving_since[tuple(key)] = now
                for ref in done:
                    index, attempt, submitted = in_flight.pop(ref)
                    started = solving_since.pop((index, attempt), submitted)
                    try:
                        kind, _, payload = ray.get(ref)
                    except ray.exceptions.TaskCancelledError:
                        continue
                    except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError,
                            ray.exceptions.RaySystemError) as exc:
                        attempts[index] = attempt + 1
                        if attempts[index] <= self.retries:
                            pending.appendleft(index)
                            continue
                        yield job_stopped(self.spec, index, "error",
                                             f"Ray worker died ({type(exc).__name__}) "
                                             f"{attempts[index]} times on this problem",
                                             time.monotonic() - started)
                        continue
                    if kind == "fatal":
                        raise WorkerSetupError(f"Ray worker could not prepare the job: {payload}")
                    yield payload
                if self.guard_s is not None:
                    yield from self._stop_overdue(in_flight, solving_since)
        finally:
            try:
                for ref in in_flight:
                    ray.cancel(ref, force=True)
            finally:
                ready.shutdown(force=True)

    def _stop_overdue(self, in_flight: dict, solving_since: dict) -> Iterator[Record]:
        """Cancel (and record) tasks solving for longer than the guard, and tasks whose worker
        has not got its expert ready within the guard plus ``SETUP_GRACE_S`` (a hung start-up)."""
        now = time.monotonic()
        assert self.guard_s is not None  # called only with a guard
        for ref, (index, attempt, submitted) in list(in_flight.items()):
            since = solving_since.get((index, attempt))
            if since is not None and now - since > self.guard_s:
                message = f"stopped by the worker guard after {now - since:.1f} s (guard {self.guard_s:.1f} s)"
                elapsed = now - since
            elif since is None and now - submitted > self.guard_s + SETUP_GRACE_S:
                message = (f"stopped: its worker did not start solving within {now - submitted:.1f} s "
                           f"(guard {self.guard_s:.1f} s + {SETUP_GRACE_S:.0f} s for start-up)")
                elapsed = now - submitted
            else:
                continue
            self.ray.cancel(ref, force=True)
            del in_flight[ref]
            solving_since.pop((index, attempt), None)
            yield job_stopped(self.spec, index, "time_limit", message, elapsed)
