"""Generate (or resume) a solutions dataset: which indices are missing, who solves them, shards.

Resume logic, the point of this module: the manifest lists the shards that were completely
written; everything else in the folder is a leftover of an interrupted run and is removed.
The indices still missing are exactly the requested ones not listed, so rerunning the same
command after Ctrl-C, SIGKILL or a crash solves only those: no record is lost (an unlisted
record is solved again) and none is duplicated (a listed record is never solved again).
Records are flushed to a shard every ``shard_size`` records or ``flush_s`` seconds, so an
interruption costs at most that much work; Ctrl-C flushes what is done before stopping.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slung.choices import SolveBackend, Split
from slung.data.expert import DEFAULT_EXPERT, JobSpec, code_fingerprint, load_factory
from slung.data.manifest import MANIFEST, Manifest, ShardEntry, check_job, locked, utc_now
from slung.data.records import STATUSES, Record
from slung.data.shards import DatasetError, sha256, write_shard
from slung.errors import ValidationError
from slung.families import Suite
from slung.infra.untrusted import check_seconds


def default_out(suite: str, split: str) -> Path:
    """``out/datasets/<suite name>-<split>`` (a suite given as a path is named by its file stem)."""
    return Path("out") / "datasets" / f"{Path(suite).stem}-{split}"


@dataclass
class Summary:
    """What one run did. Times in s; ``rate_per_min`` = records produced this run per minute."""

    requested: int
    present_before: int
    produced: int
    statuses: dict[str, int]
    wall_s: float
    interrupted: bool = False
    removed_leftovers: list[str] = field(default_factory=list)
    dropped_corrupt: list[str] = field(default_factory=list)
    mean_solve_s: float = math.nan
    verified: int = 0

    @property
    def rate_per_min(self) -> float:
        return 60.0 * self.produced / self.wall_s if self.wall_s > 0 else math.nan

    @property
    def solved(self) -> int:
        return self.statuses.get("solved", 0)

    def to_dict(self) -> dict[str, Any]:
        return {"requested": self.requested, "present_before": self.present_before,
                "produced": self.produced, "statuses": self.statuses, "wall_s": round(self.wall_s, 3),
                "rate_per_min": round(self.rate_per_min, 3) if self.produced else 0.0,
                "mean_solve_s": self.mean_solve_s, "verified": self.verified, "interrupted": self.interrupted,
                "removed_leftovers": self.removed_leftovers, "dropped_corrupt": self.dropped_corrupt}

    def format(self) -> str:
        """Human-readable lines: counts by status with shares, time, solves per minute."""
        lines = [f"requested {self.requested} records: {self.present_before} already stored, "
                 f"{self.produced} produced now{' (interrupted)' if self.interrupted else ''}"]
        if self.produced:
            for status in STATUSES:
                k = self.statuses.get(status, 0)
                if k:
                    lines.append(f"  {status:<11} {k:6d}  {100.0 * k / self.produced:5.1f} %")
            lines.append(f"  {'verify ok':<11} {self.verified:6d}  {100.0 * self.verified / self.produced:5.1f} %")
            lines.append(f"  time {self.wall_s:.1f} s, {self.rate_per_min:.2f} solves/min, "
                         f"mean solve {self.mean_solve_s:.2f} s per problem in a worker")
        for name in self.dropped_corrupt:
            lines.append(f"  dropped corrupt shard {name} (its records were solved again)")
        if self.removed_leftovers:
            lines.append(f"  removed {len(self.removed_leftovers)} leftover file(s) of an interrupted run "
                         f"(not in the manifest): {', '.join(self.removed_leftovers)}")
        return "\n".join(lines)


def job_dict(spec: JobSpec, suite: Suite) -> dict[str, Any]:
    """What fixes the records of a folder (compared on resume)."""
    return {"suite": suite.name, "suite_seed": suite.seed,
            "suite_splits": {k: list(v) for k, v in suite.splits.items()},
            "suite_family": suite.family.to_dict(), "split": spec.split, "expert": spec.expert,
            "options": dict(spec.options), "time_limit_s": spec.time_limit}


def _clean(out: Path, manifest: Manifest, check: bool) -> tuple[list[str], list[str]]:
    """Remove files the manifest does not list; drop listed shards that fail their checksum."""
    listed = {s.file for s in manifest.shards}
    removed = []
    for path in out.iterdir():
        leftover = (path.name.startswith("shard-") and path.name.endswith(".h5") and path.name not in listed)
        if leftover or path.name.endswith(".tmp"):
            path.unlink()
            removed.append(path.name)
    dropped = []
    if check:
        keep = []
        for entry in manifest.shards:
            path = out / entry.file
            if path.is_file() and sha256(path) == entry.sha256:
                keep.append(entry)
            else:
                dropped.append(entry.file)
                if path.exists():
                    path.replace(out / f"corrupt-{entry.file}")  # kept for inspection, never read
        manifest.shards = keep
    return removed, dropped


def _progress(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="solve", dynamic_ncols=True, disable=not enabled,
                smoothing=0.1, file=sys.stderr, desc="solving")


def solve_dataset(suite: str, out: str | Path, *, split: Split = "train", count: int | None = None,
                  start: int = 0, workers: int = 2, backend: SolveBackend = "process",
                  address: str | None = None, options: dict[str, Any] | None = None,
                  time_limit: float | None = 120.0, guard_s: float | None = None,
                  expert: str = DEFAULT_EXPERT, shard_size: int = 25, flush_s: float = 60.0,
                  retries: int = 1, progress: bool = True, check_existing: bool = True) -> Summary:
    """Solve scenarios ``start .. start + count - 1`` of a suite's split into ``out`` (or resume).

    Args:
        suite: suite name or TOML path.
        out: dataset folder (made if missing; resumed if it holds this job's manifest).
        split: ``"train"``, ``"val"`` or ``"test"``.
        count: number of scenarios (default: the rest of the split from ``start``).
        start: first scenario index within the split.
        workers: parallel solves.
        backend: ``"process"`` (local pool) or ``"ray"``.
        address: Ray address (``backend="ray"``), None for a local instance.
        options: keyword options of the expert (for the planner: collision, integrator, nodes, ...).
        time_limit: per-problem solver time limit (s) given to the expert.
        guard_s: wall time (s) after which a worker is stopped; default ``2 time_limit + 60``.
        expert: dotted path of the expert factory.
        shard_size, flush_s: write a shard every this many records or seconds.
        retries: retries of a problem whose worker died.
        progress: show a progress bar (stderr).
        check_existing: verify the checksums of stored shards before resuming.

    Returns:
        the :class:`Summary` of this run.

    Raises:
        DatasetError: if ``out`` holds another job's records or is locked by a running job.
        KeyboardInterrupt: after flushing finished records, on Ctrl-C.
    """
    for name, value in (("count", count), ("start", start), ("workers", workers), ("shard_size", shard_size)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise ValidationError(name, f"must be an integer, got {value!r}")
    if not 1 <= workers <= 4096:
        raise ValidationError("workers", f"must lie in [1, 4096], got {workers}")
    suite_obj = Suite.load(suite)
    indices = suite_obj.indices(split)
    count = len(indices) - start if count is None else count
    if count < 1 or start < 0 or start + count > len(indices):
        raise ValidationError("count", f"split {split!r} has {len(indices)} scenarios; "
                                       f"start {start} + count {count} must lie in [1, {len(indices)}]")
    if backend not in ("process", "ray"):
        raise ValidationError("backend", f"must be 'process' or 'ray', got {backend!r}")
    if shard_size < 1:
        raise ValidationError("shard_size", f"must be >= 1, got {shard_size}")
    time_limit, guard_s = check_seconds("time_limit", time_limit), check_seconds("guard_s", guard_s)
    spec = JobSpec(suite=str(suite), split=split, expert=expert, options=dict(options or {}),
                   time_limit=time_limit)
    load_factory(expert)(dict(spec.options))  # bad options fail here, clearly, not in every worker
    if guard_s is None and time_limit is not None:
        guard_s = 2.0 * time_limit + 60.0
    out = Path(out)
    from slung import __version__

    with locked(out):
        job = job_dict(spec, suite_obj)
        manifest = Manifest.load(out) if (out / MANIFEST).exists() else Manifest(job, __version__)
        check_job(manifest, job, out)
        removed, dropped = _clean(out, manifest, check_existing)
        manifest.save(out)
        wanted = range(start, start + count)
        have = manifest.indices
        missing = [i for i in wanted if i not in have]
        summary = Summary(requested=count, present_before=count - len(missing), produced=0,
                          statuses={}, wall_s=0.0, removed_leftovers=removed, dropped_corrupt=dropped)
        if not missing:
            return summary
        fingerprint = code_fingerprint(expert)
        _warn_if_solver_changed(manifest, fingerprint, out)
        run_entry = {"started": utc_now(), "backend": backend, "workers": workers, "requested": [start, start + count],
                     "slung_version": __version__, "expert_code": fingerprint}
        manifest.runs.append(run_entry)
        statuses: Counter[str] = Counter()
        verified = 0
        solve_times: list[float] = []
        buffer: list[Record] = []
        last_flush = time.monotonic()
        began = time.monotonic()

        def flush() -> None:
            nonlocal last_flush
            if not buffer:
                return
            # take the records out first: a Ctrl-C landing inside this function reaches the
            # ``finally`` flush below, which must not write the same records into a second shard
            records = list(buffer)
            buffer.clear()
            name = manifest.next_shard_name()
            digest = write_shard(out / name, records, attrs={"suite": suite_obj.name, "split": split})
            manifest.shards.append(ShardEntry(name, digest, sorted(r["index"] for r in records),
                                              dict(Counter(r["status"] for r in records))))
            run_entry.update(produced=sum(statuses.values()), updated=utc_now())
            manifest.save(out)
            last_flush = time.monotonic()

        bar = _progress(count, count - len(missing), progress)
        try:
            with _backend(backend, spec, workers, address, guard_s, retries) as runner:
                for record in runner.run(missing):
                    buffer.append(record)
                    statuses[record["status"]] += 1
                    verified += bool(record.get("verify/ok", False))
                    solve_times.append(record.get("stats/wall_time_s", math.nan))
                    bar.update(1)
                    bar.set_postfix(solved=statuses["solved"], failed=sum(statuses.values()) - statuses["solved"],
                                    refresh=False)
                    if len(buffer) >= shard_size or time.monotonic() - last_flush > flush_s:
                        flush()
        except KeyboardInterrupt:
            summary.interrupted = True
            raise
        finally:
            bar.close()
            flush()  # what is finished is kept, also on Ctrl-C or a fatal error
            summary.produced = sum(statuses.values())
            summary.statuses = dict(statuses)
            summary.verified = verified
            summary.wall_s = time.monotonic() - began
            finite = [t for t in solve_times if math.isfinite(t)]
            summary.mean_solve_s = sum(finite) / len(finite) if finite else math.nan
            run_entry.update(finished=utc_now(), summary=summary.to_dict())
            manifest.save(out)
    return summary


def _warn_if_solver_changed(manifest: Manifest, fingerprint: str, out: Path) -> None:
    """Say so (stderr) when records already stored were made by other expert code."""
    before = {run.get("expert_code") for run in manifest.runs if run.get("produced", 0) or run.get("summary", {}).get("produced")}
    before.discard(None)
    if manifest.shards and before and before != {fingerprint}:
        print(f"warning: {out} holds records made by other planner code ({', '.join(sorted(str(b) for b in before))}); "
              f"new records use {fingerprint}. Use a new --out for a dataset from one solver.",
              file=sys.stderr)


def _backend(name: str, spec: JobSpec, workers: int, address: str | None, guard_s: float | None,
             retries: int) -> Any:
    if name == "ray":
        from slung.data.ray_backend import RayBackend

        return RayBackend(spec, workers, address=address, guard_s=guard_s, retries=retries)
    from slung.data.pool import ProcessPool

    return ProcessPool(spec, workers, guard_s=guard_s, retries=retries)


def iter_missing(out: Path, wanted: range) -> Iterator[int]:
    """Indices of ``wanted`` not yet stored in ``out`` (for inspection and tests)."""
    have = Manifest.load(out).indices if (out / MANIFEST).exists() else set()
    return (i for i in wanted if i not in have)


__all__ = ["DatasetError", "Summary", "iter_missing", "job_dict", "solve_dataset"]
