"""The manifest of a solutions folder: what job made it, which shards hold which records.

``manifest.json`` is the single source of truth: a shard file counts only once the manifest
lists it with its sha256. It is rewritten atomically (temporary file + rename) after every
shard, by the one process that holds the folder's lock, so after any interruption it lists
exactly the shards that were completely written. Files it does not list (a shard renamed just
before a kill, temporary files) are leftovers and are removed when the job resumes.
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from slung.data.shards import FORMAT, FORMAT_VERSION, DatasetError
from slung.errors import SlungError
from slung.infra.atomic import atomic_write_text
from slung.infra.untrusted import parse_json, read_text

MANIFEST = "manifest.json"
LOCK = ".lock"


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second (the manifest's time stamps)."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _normalise(value: Any) -> Any:
    # JSON round trip: tuples become lists, so a job read back compares equal to a new one
    return json.loads(json.dumps(value, sort_keys=True))


@dataclass
class ShardEntry:
    """One shard: file name (relative to the folder), sha256, record indices, status counts."""

    file: str
    sha256: str
    indices: list[int]
    statuses: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        return {"file": self.file, "sha256": self.sha256, "count": len(self.indices),
                "indices": self.indices, "statuses": self.statuses}


@dataclass
class Manifest:
    """Parsed ``manifest.json``. ``job`` fixes what the records are (suite, split, solver, options)."""

    job: dict[str, Any]
    slung_version: str
    shards: list[ShardEntry] = field(default_factory=list)
    created: str = field(default_factory=utc_now)
    updated: str = field(default_factory=utc_now)
    runs: list[dict[str, Any]] = field(default_factory=list)

    @property
    def indices(self) -> set[int]:
        """Scenario indices already stored."""
        return {i for s in self.shards for i in s.indices}

    def next_shard_name(self) -> str:
        taken = {s.file for s in self.shards}
        k = len(self.shards)
        while f"shard-{k:05d}.h5" in taken:
            k += 1
        return f"shard-{k:05d}.h5"

    def to_dict(self) -> dict[str, Any]:
        statuses: dict[str, int] = {}
        for s in self.shards:
            for k, v in s.statuses.items():
                statuses[k] = statuses.get(k, 0) + v
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "slung_version": self.slung_version,
            "created": self.created,
            "updated": self.updated,
            "job": self.job,
            "count": sum(len(s.indices) for s in self.shards),
            "statuses": dict(sorted(statuses.items())),
            "shards": [s.to_dict() for s in self.shards],
            "runs": self.runs,
        }

    def save(self, directory: Path) -> None:
        self.updated = utc_now()
        atomic_write_text(directory / MANIFEST, _dumps(self.to_dict()))

    @classmethod
    def load(cls, directory: Path) -> Manifest:
        """Read ``directory/manifest.json``.

        Raises:
            DatasetError: if it is missing, not JSON, or of another format.
        """
        path = Path(directory) / MANIFEST
        if not path.exists():
            raise DatasetError(f"{directory}: no {MANIFEST}; not a slung solutions folder "
                               "(make one with `slung dataset solve`)")
        try:
            data = parse_json(read_text(path, "manifest"), "manifest", str(path))
        except SlungError as exc:
            raise DatasetError(f"{path}: unreadable manifest ({exc})") from exc
        if not isinstance(data, dict):
            raise DatasetError(f"{path}: malformed manifest (a JSON {type(data).__name__}, not an object)")
        if data.get("format") != FORMAT or data.get("format_version") != FORMAT_VERSION:
            raise DatasetError(f"{path}: format {data.get('format')!r} v{data.get('format_version')} "
                               f"is not {FORMAT!r} v{FORMAT_VERSION}")
        try:
            shards = [_shard_entry(s) for s in _typed(data, "shards", list)]
            job = _typed(data, "job", dict)
            for key, kind in _JOB_FIELDS.items():
                _typed(job, key, kind, where="job")
            runs = _typed(data, "runs", list, default=[])
            if not all(isinstance(run, dict) for run in runs):
                raise TypeError("runs must be a list of objects")
            return cls(job=job, slung_version=_typed(data, "slung_version", str), shards=shards,
                       created=_typed(data, "created", str, default=""), updated=_typed(data, "updated", str, default=""),
                       runs=runs)
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"{path}: malformed manifest ({exc})") from exc


# what `slung dataset info` and a resumed job read from a manifest's job (job_dict writes more)
_JOB_FIELDS: dict[str, type | tuple[type, ...]] = {"suite": str, "split": str, "expert": str, "options": dict,
                                                   "time_limit_s": (int, float, type(None))}


_KINDS: dict[type | tuple[type, ...], str] = {dict: "an object", list: "a list", str: "a string"}


def _typed(data: dict, key: str, kind: type | tuple[type, ...], *, where: str = "", default: Any = ...) -> Any:
    """``data[key]`` if it is a ``kind`` (``default`` where missing), else a KeyError / TypeError
    naming the key."""
    name = f"{where}.{key}" if where else key
    if key not in data:
        if default is ...:
            raise KeyError(f"{name} is missing")
        return default
    value = data[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        raise TypeError(f"{name} must be {_KINDS.get(kind, 'a number or null')}, got a {type(value).__name__}")
    return value


def _shard_entry(raw: Any) -> ShardEntry:
    if not isinstance(raw, dict):
        raise TypeError(f"a shard entry is a JSON {type(raw).__name__}, not an object")
    indices = _typed(raw, "indices", list, where="shards[]")
    if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in indices):
        raise ValueError("shards[].indices must be integers >= 0")
    statuses = _typed(raw, "statuses", dict, where="shards[]", default={})
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in statuses.values()):
        raise ValueError("shards[].statuses must count records (integers)")
    return ShardEntry(_shard_name(raw.get("file")), _typed(raw, "sha256", str, where="shards[]"), indices,
                      dict(statuses))


def _shard_name(name: Any) -> str:
    """A shard's file name: a plain name inside the folder (a manifest must not point elsewhere)."""
    if (not isinstance(name, str) or not name or len(name) > 200 or "\x00" in name or Path(name).name != name
            or name in (".", "..")):
        raise ValueError(f"shard file {name!r} is not a file name inside the folder")
    return name


def _dumps(data: dict[str, Any]) -> str:
    # one line per top-level key and per shard: readable, and small with 10^4 indices
    lines = []
    for key, value in data.items():
        if key in ("shards", "runs") and value:
            inner = ",\n  ".join(json.dumps(v, separators=(",", ":")) for v in value)
            lines.append(f' "{key}": [\n  {inner}\n ]')
        else:
            lines.append(f" {json.dumps(key)}: {json.dumps(value, separators=(',', ':'))}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def check_job(manifest: Manifest, job: dict[str, Any], directory: Path) -> None:
    """Raise :class:`DatasetError` if ``directory`` was made by a different job."""
    old, new = _normalise(manifest.job), _normalise(job)
    if old != new:
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        raise DatasetError(
            f"{directory} holds records of another job (differs in: {', '.join(diff)}); "
            "resume with the same suite, split, solver and options, or use another --out")


@contextmanager
def locked(directory: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``directory`` (released by the OS even on SIGKILL)."""
    directory.mkdir(parents=True, exist_ok=True)
    fd = os.open(directory / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise DatasetError(f"{directory} is being written by another process") from exc
        yield
    finally:
        os.close(fd)
