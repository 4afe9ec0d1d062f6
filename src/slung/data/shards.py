"""HDF5 shards: a batch of records stacked per field, written atomically, checked by sha256.

A shard holds ``R`` records. Each record key becomes one HDF5 dataset of leading size ``R``:
numbers as float64 / int64 (R,), booleans (R,), strings as UTF-8 (R,), arrays padded with NaN
to the largest shape in the shard (R, *max_shape), with their true shapes in
``_shapes/<key>`` (R, ndim) so that nothing is lost by padding. A key missing from a record
(e.g. multipliers of a failed solve) is stored as NaN with true shape all zeros.

A shard is written to a temporary name in the same folder, flushed to disk, hashed, then
renamed (``os.replace``), so a reader never sees a half-written file under a shard name.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from slung.data.records import Record
from slung.errors import SlungError
from slung.infra.atomic import temporary_beside

FORMAT = "slung-solutions"
FORMAT_VERSION = 1
_SHAPES = "_shapes"


class DatasetError(SlungError):
    """A dataset folder or shard is missing, corrupt or does not match its manifest."""


def sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _kind(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "bool"
    if isinstance(value, str):
        return "str"
    if isinstance(value, (int, np.integer)):
        return "int"
    if isinstance(value, (float, np.floating)):
        return "float"
    return "array"


def _stack(key: str, values: list[Any]) -> tuple[np.ndarray, np.ndarray | None]:
    """Stack one field over records; returns (data, true shapes or None)."""
    present = [v for v in values if v is not None]
    kinds = {_kind(v) for v in present}
    if kinds <= {"int"}:
        return np.array([-1 if v is None else int(v) for v in values], dtype=np.int64), None
    if kinds <= {"int", "float"}:
        return np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64), None
    if kinds == {"bool"}:
        return np.array([bool(v) if v is not None else False for v in values], dtype=bool), None
    if kinds == {"str"}:
        return np.array(["" if v is None else v for v in values], dtype=object), None
    if kinds != {"array"}:
        raise SlungError(f"record field {key!r} mixes kinds {sorted(kinds)}")
    arrays = [np.asarray(v, dtype=np.float64) for v in present]
    ndim = max(a.ndim for a in arrays)
    arrays = [a.reshape(a.shape + (1,) * (ndim - a.ndim)) for a in arrays]
    max_shape = tuple(max(a.shape[d] for a in arrays) for d in range(ndim))
    data = np.full((len(values), *max_shape), np.nan)
    true_shapes = np.zeros((len(values), ndim), dtype=np.int64)
    it = iter(arrays)
    for r, value in enumerate(values):
        if value is None:
            continue
        a = next(it)
        where: tuple[int | slice, ...] = (r, *(slice(0, s) for s in a.shape))
        data[where] = a
        true_shapes[r] = a.shape
    return data, true_shapes


def write_shard(path: Path, records: Sequence[Record], attrs: dict[str, Any] | None = None) -> str:
    """Write ``records`` to ``path`` atomically; return the file's sha256.

    Records are sorted by ``index`` so a shard's content does not depend on completion order.
    """
    if not records:
        raise SlungError("a shard needs at least one record")
    records = sorted(records, key=lambda r: r["index"])
    keys = sorted({k for r in records for k in r})
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = temporary_beside(path)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["count"] = len(records)
            for name, value in (attrs or {}).items():
                f.attrs[name] = value
            for key in keys:
                data, true_shapes = _stack(key, [r.get(key) for r in records])
                if data.dtype == object:
                    f.create_dataset(key, data=data.astype(str).astype(object),
                                     dtype=h5py.string_dtype("utf-8"))
                else:
                    f.create_dataset(key, data=data, compression="gzip" if data.size > 1024 else None)
                if true_shapes is not None:
                    f.create_dataset(f"{_SHAPES}/{key}", data=true_shapes)
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        digest = sha256(tmp)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
        return digest
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _fsync_dir(directory: Path) -> None:
    # the rename is only durable once the folder entry is on disk
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


ALWAYS = ("index", "global_index", "status", "success")  # read even when ``only`` leaves them out


def wanted(key: str, only: tuple[str, ...] | None) -> bool:
    """Whether ``key`` is selected by ``only`` (keys or key prefixes such as ``"plan/"``)."""
    return only is None or key in ALWAYS or any(key == k or key.startswith(k.rstrip("/") + "/") for k in only)


def read_shard(path: Path, only: tuple[str, ...] | None = None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Read a shard: ``(fields, true_shapes)``, each a dict key -> array with leading size R.

    ``only``: read just these keys or key prefixes (plus :data:`ALWAYS`); None reads all.

    Raises:
        DatasetError: if the file is not a readable slung shard.
    """
    fields: dict[str, np.ndarray] = {}
    true_shapes: dict[str, np.ndarray] = {}
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise DatasetError(f"{path}: not a slung solutions shard")
            if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
                raise DatasetError(f"{path}: shard format version {f.attrs.get('format_version')} "
                                   f"is not {FORMAT_VERSION}")

            def visit(name: str, obj: Any) -> None:
                if not isinstance(obj, h5py.Dataset):
                    return
                key = name[len(_SHAPES) + 1:] if name.startswith(f"{_SHAPES}/") else name
                if not wanted(key, only):
                    return
                if name.startswith(f"{_SHAPES}/"):
                    true_shapes[key] = obj[()]
                elif h5py.check_string_dtype(obj.dtype) is not None:
                    fields[name] = obj.asstr()[()]
                else:
                    fields[name] = obj[()]

            f.visititems(visit)
            count = int(f.attrs["count"])
    except DatasetError:
        raise
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(f"{path}: unreadable shard ({exc})") from exc
    for key, value in fields.items():
        if len(value) != count:
            raise DatasetError(f"{path}: field {key!r} has {len(value)} rows, shard says {count}")
    return fields, true_shapes
