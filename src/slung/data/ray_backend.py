"""The same generation on a Ray cluster (``--backend ray [--address ...]``).

Each index is one Ray task running :func:`slung.data.expert.solve_task`. Ray reuses worker
processes for tasks of one function, so the expert (and the planner's built problem) is built
once per Ray worker, as in the process pool. At most ``workers`` tasks are in flight, so a
task's submission time is close to its start time and the same guard applies: a task over
``guard_s`` is cancelled with ``force=True`` (its worker process is killed) and recorded with
status ``"time_limit"``. A task whose worker dies is submitted again ``retries`` times (each
attempt with a fresh guard clock), then recorded with status ``"error"``.

Needs the optional ``distributed`` extra (``pip install "slung[distributed]"``); on a remote
cluster every node needs slung installed.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any

from slung.data.expert import JobSpec, solve_task, stopped_record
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


def _task(spec: JobSpec, index: int) -> tuple[str, int, Any]:
    try:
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
        pending = deque(indices)
        attempts: dict[int, int] = {}
        in_flight: dict[Any, tuple[int, float]] = {}
        try:
            while pending or in_flight:
                while pending and len(in_flight) < (self.workers or 1):
                    index = pending.popleft()
                    in_flight[remote.remote(self.spec, index)] = (index, time.monotonic())
                done, _ = ray.wait(list(in_flight), num_returns=1, timeout=0.2)
                for ref in done:
                    index, started = in_flight.pop(ref)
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
                for ref, (index, started) in list(in_flight.items()):
                    if now - started > self.guard_s:
                        ray.cancel(ref, force=True)
                        del in_flight[ref]
                        yield stopped_record(self.spec, index, "time_limit",
                                             f"stopped by the worker guard after {now - started:.1f} s "
                                             f"(guard {self.guard_s:.1f} s)", now - started)
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)
