"""The same generation on a Ray cluster (``--backend ray [--address ...]``).

Each index is one Ray task running :func:`slung.data.expert.solve_task`. Ray reuses worker
processes for tasks of one function, so the expert (and the planner's built problem) is built
once per Ray worker, as in the process pool. The guard, as in the pool, times the solve and not
the start of a worker: each task reports on a small queue when its expert is ready, and a task
that has run past ``guard_s`` since then is cancelled with ``force=True`` (its worker process is
killed) and recorded with status ``"time_limit"``. (Timing from submission instead, a task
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

from slung.data.expert import JobSpec, prepare, solve_task, stopped_record
from slung.data.pool import WorkerSetupError
from slung.data.records import Record
from slung.errors import SlungError


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise SlungError("--backend ray needs Ray: pip install 'slung[distributed]' "
                         "(or pip install 'ray>=2.9')") from exc
    return ray


def _task(spec: JobSpec, index: int, ready: Any) -> tuple[str, int, Any]:
    try:
        prepare(spec)  # built once per worker; the guard clock starts after it
        ready.put_nowait(index)
        return "ok", index, solve_task(spec, index)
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

        ready = Queue()  # indices whose task has its expert built: the guard clock starts then
        pending = deque(indices)
        attempts: dict[int, int] = {}
        in_flight: dict[Any, int] = {}
        solving_since: dict[int, float] = {}
        try:
            while pending or in_flight:
                while pending and len(in_flight) < (self.workers or 1):
                    index = pending.popleft()
                    solving_since.pop(index, None)  # a retry's clock starts afresh
                    in_flight[remote.remote(self.spec, index, ready)] = index
                done, _ = ray.wait(list(in_flight), num_returns=1, timeout=0.2)
                running = set(in_flight.values())
                for index in ready.get_nowait_batch(ready.qsize()):
                    if index in running:  # not a late message from an attempt already over
                        solving_since[index] = time.monotonic()
                for ref in done:
                    index = in_flight.pop(ref)
                    started = solving_since.pop(index, time.monotonic())
                    try:
                        kind, _, payload = ray.get(ref)
                    except ray.exceptions.TaskCancelledError:
                        continue
                    except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError,
                            ray.exceptions.RaySystemError) as exc:
                        attempts[index] = attempts.get(index, 0) + 1
                        if attempts[index] <= self.retries:
                            pending.appendleft(index)
                            continue
                        yield stopped_record(self.spec, index, "error",
                                             f"Ray worker died ({type(exc).__name__}) "
                                             f"{attempts[index]} times on this problem",
                                             time.monotonic() - started)
                        continue
                    if kind == "fatal":
                        raise WorkerSetupError(f"Ray worker could not prepare the job: {payload}")
                    yield payload
                if self.guard_s is None:
                    continue
                now = time.monotonic()
                for ref, index in list(in_flight.items()):
                    if index in solving_since and now - solving_since[index] > self.guard_s:
                        ray.cancel(ref, force=True)
                        del in_flight[ref]
                        elapsed = now - solving_since.pop(index)
                        yield stopped_record(self.spec, index, "time_limit",
                                             f"stopped by the worker guard after {elapsed:.1f} s "
                                             f"(guard {self.guard_s:.1f} s)", elapsed)
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)
            ready.shutdown()
