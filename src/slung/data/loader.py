"""Read a solutions folder back as stacked arrays ready for training.

``load_solutions(DIR)`` checks the manifest, every shard's sha256 and that no scenario index
appears twice, then stacks every field over all records (sorted by scenario index), padding
arrays with NaN to a common shape (their true shapes are kept in ``shapes``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slung.data.manifest import Manifest
from slung.data.shards import DatasetError, read_shard, sha256
from slung.infra.untrusted import parse_json
from slung.scenario import Scenario


@dataclass(frozen=True)
class Solutions:
    """All records of a folder. Every array has leading size R (records, sorted by ``index``).

    Attributes:
        directory: the folder.
        manifest: the manifest as a dict (job, versions, shards, runs).
        fields: key -> stacked array, keys as in :mod:`slung.data.records`
            (``"plan/states"`` (R, N+1, nx), ``"scenario/features"`` (R, F), ...).
        shapes: key -> (R, ndim) true shape of each record's array before padding.
    """

    directory: Path
    manifest: dict[str, Any]
    fields: dict[str, np.ndarray]
    shapes: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.fields["index"])

    def __getitem__(self, key: str) -> np.ndarray:
        return self.fields[key]

    def keys(self) -> list[str]:
        return sorted(self.fields)

    @property
    def index(self) -> np.ndarray:
        """Scenario index within the split (R,) int64."""
        return self.fields["index"]

    @property
    def global_index(self) -> np.ndarray:
        """Index into the suite's seed stream (R,): scenario seed is ``[suite.seed, global_index]``."""
        return self.fields["global_index"]

    @property
    def status(self) -> np.ndarray:
        """Planner status per record (R,) str."""
        return self.fields["status"]

    @property
    def success(self) -> np.ndarray:
        return self.fields["success"]

    @property
    def features(self) -> np.ndarray:
        """Scenario features (R, F); see :func:`slung.data.records.scenario_features`."""
        return self.fields["scenario/features"]

    @property
    def states(self) -> np.ndarray:
        """Planned states (R, N+1, nx), NaN where a solve produced none."""
        return self.fields["plan/states"]

    @property
    def controls(self) -> np.ndarray:
        """Planned controls (R, N, nu) in N."""
        return self.fields["plan/controls"]

    @property
    def t_final(self) -> np.ndarray:
        """Planned final time t_N (R,) in s."""
        return self.fields["plan/t_final"]

    def multipliers(self) -> dict[str, np.ndarray]:
        """Constraint multipliers by name, each (R, ...)."""
        prefix = "plan/multipliers/"
        return {k[len(prefix):]: v for k, v in self.fields.items() if k.startswith(prefix)}

    def scenario(self, r: int) -> Scenario:
        """The exact scenario of record ``r`` (parsed from its stored TOML)."""
        return Scenario.from_toml(str(self.fields["scenario/toml"][r]))

    def array(self, key: str, r: int) -> np.ndarray:
        """Record ``r``'s array ``key`` with its true shape (the NaN padding cut off)."""
        value = self.fields[key][r]
        shape = self.shapes.get(key)
        if shape is None:
            return np.asarray(value)
        return np.asarray(value)[tuple(slice(0, int(s)) for s in shape[r])]

    def plan(self, r: int) -> Any:
        """Record ``r`` as a :class:`slung.Plan` (for tracking, warm starts, ``Plan.save``).

        Raises:
            DatasetError: if the record holds no trajectory (a failed solve without a plan).
        """
        from slung.planner import Plan, PlanStatus

        states = self.array("plan/states", r)
        if states.size == 0 or not np.all(np.isfinite(states)):
            raise DatasetError(f"record {r} (index {self.index[r]}, status {self.status[r]}) holds no plan")
        prefix = "plan/multipliers/"
        multipliers = {k[len(prefix):]: self.array(k, r) for k in self.fields if k.startswith(prefix)}
        if "kept_obstacles" in multipliers:
            multipliers["kept_obstacles"] = multipliers["kept_obstacles"].astype(np.int64)
        stats = {k[len("stats/"):]: float(v[r]) for k, v in self.fields.items() if k.startswith("stats/")}
        options = parse_json(str(self.fields["plan/options"][r]), "plan/options") or {}
        return Plan(status=PlanStatus(str(self.status[r])), message=str(self.fields["message"][r]),
                    t_final=float(self.t_final[r]), times=self.array("plan/times", r), states=states,
                    controls=self.array("plan/controls", r), tensions=self.array("plan/tensions", r),
                    scenario=self.scenario(r), options=options, stats=stats, multipliers=multipliers)

    def status_counts(self) -> dict[str, int]:
        names, counts = np.unique(self.status.astype(str), return_counts=True)
        return {str(n): int(c) for n, c in zip(names, counts, strict=True)}

    def select(self, mask: np.ndarray) -> Solutions:
        """Records where ``mask`` (R,) is true, e.g. ``sols.select(sols.status == "solved")``."""
        mask = np.asarray(mask, dtype=bool)
        return Solutions(self.directory, self.manifest, {k: v[mask] for k, v in self.fields.items()},
                         {k: v[mask] for k, v in self.shapes.items()})


def _fill(dtype: np.dtype) -> Any:
    if dtype.kind == "b":
        return False
    if dtype.kind in "iu":
        return -1
    if dtype.kind in "OUS":
        return ""
    return np.nan


def _concat(parts: list[np.ndarray | None], rows: list[int]) -> np.ndarray:
    """Concatenate per-shard arrays, padding trailing dimensions and filling absent shards."""
    present = [p for p in parts if p is not None]
    dtype = present[0].dtype
    if dtype.kind in "OUS":
        dtype = np.dtype(object)
    ndim = max(p.ndim for p in present)
    tail = tuple(max(p.shape[d] if p.ndim > d else 1 for p in present) for d in range(1, ndim))
    out = np.full((sum(rows), *tail), _fill(dtype), dtype=dtype)
    at = 0
    for part, r in zip(parts, rows, strict=True):
        if part is not None:
            shape: tuple[int, ...] = part.shape + (1,) * (ndim - part.ndim)
            where: tuple[slice, ...] = (slice(at, at + r), *(slice(0, s) for s in shape[1:]))
            out[where] = part.reshape(shape)
        at += r
    return out


def iter_shards(directory: str | Path, *, check: bool = True,
                only: tuple[str, ...] | None = None) -> Iterator[tuple[str, dict, dict]]:
    """Yield ``(file, fields, shapes)`` per shard listed in the manifest, checksums verified;
    ``only`` selects keys or key prefixes as in :func:`load_solutions`."""
    directory = Path(directory)
    manifest = Manifest.load(directory)
    for entry in manifest.shards:
        path = directory / entry.file
        try:
            present = path.is_file()
        except OSError as exc:  # a name the file system refuses
            raise DatasetError(f"{directory}: shard {entry.file!r:.80} cannot be opened ({exc.strerror})") from exc
        if not present:
            raise DatasetError(f"{path}: shard listed in the manifest is missing (or not a file)")
        if check and sha256(path) != entry.sha256:
            raise DatasetError(f"{path}: checksum mismatch (file is corrupt or was changed); "
                               "rerun `slung dataset solve` with the same arguments to re-solve its records")
        fields, shapes = read_shard(path, only)
        stored = sorted(int(i) for i in fields["index"])
        if stored != sorted(entry.indices):
            raise DatasetError(f"{path}: holds indices that do not match the manifest")
        yield entry.file, fields, shapes


def load_solutions(directory: str | Path, *, check: bool = True, only: Iterable[str] | None = None) -> Solutions:
    """Load every record of a solutions folder.

    Args:
        directory: a folder made by ``slung dataset solve``.
        check: verify each shard's sha256 against the manifest (on by default).
        only: load just these keys or key prefixes, e.g. ``["scenario/features", "plan/states",
            "plan/controls", "plan/t_final"]`` (``index``, ``global_index``, ``status``, ``success``
            always come along); None loads everything. The multipliers (``"plan/multipliers/"``)
            are most of the bytes: ~0.2 MB per forest-3uav record at N = 25.

    Raises:
        DatasetError: missing/corrupt manifest or shard, checksum mismatch, duplicate records.
    """
    directory = Path(directory)
    manifest = Manifest.load(directory)
    shards = list(iter_shards(directory, check=check, only=tuple(only) if only is not None else None))
    if not shards:
        raise DatasetError(f"{directory}: the manifest lists no shards (nothing solved yet)")
    keys = sorted({k for _, f, _ in shards for k in f})
    shape_keys = sorted({k for _, _, s in shards for k in s})
    rows = [len(f["index"]) for _, f, _ in shards]
    fields = {k: _concat([f.get(k) for _, f, _ in shards], rows) for k in keys}
    shapes = {}
    for k in shape_keys:
        parts = [s.get(k) for _, _, s in shards]
        if any(p is None for p in parts):
            ndim = max(p.shape[1] for p in parts if p is not None)
            parts = [np.zeros((r, ndim), dtype=np.int64) if p is None else p for p, r in zip(parts, rows, strict=True)]
        shapes[k] = _concat(parts, rows)
    order = np.argsort(fields["index"], kind="stable")
    fields = {k: v[order] for k, v in fields.items()}
    shapes = {k: v[order] for k, v in shapes.items()}
    duplicated = fields["index"][1:][np.diff(fields["index"]) == 0]
    if len(duplicated):
        raise DatasetError(f"{directory}: scenario indices stored twice: {sorted(set(duplicated.tolist()))[:10]}")
    return Solutions(directory, manifest.to_dict(), fields, shapes)
