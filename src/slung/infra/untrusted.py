"""Reading user-supplied text with bounds: file size, nesting depth, and parse errors as
:class:`~slung.errors.ValidationError` naming the field.

Scenario and suite files (TOML), plan metadata and dataset manifests (JSON) go through here, so a
file nested a thousand levels deep or of a gigabyte is refused before anything large is built,
and no parser's own exception (``RecursionError``, ``OverflowError``) escapes.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from slung.errors import SlungError, ValidationError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

MAX_DEPTH = 32  # tables / arrays / objects inside one another; slung's own files use <= 5
MAX_TEXT_BYTES = 16 * 2**20  # a scenario is ~2 kB, a manifest of 10^5 records ~2 MB


def read_text(path: str | os.PathLike, what: str, *, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of the file ``path`` (a ``what`` file: "scenario", "suite", ...).

    Raises:
        SlungError: if it is missing, a folder, unreadable or larger than ``max_bytes``.
        ValidationError: (field ``what``) if it is not UTF-8.
    """
    path = check_path(path)
    with open_regular(path, what, max_bytes) as handle:
        try:
            data = handle.read(max_bytes + 1)
        except OSError as exc:
            raise SlungError(f"{path!s:.200}: cannot read {what} file ({exc.strerror or exc})") from exc
    if len(data) > max_bytes:  # grew since the stat (or a special file reporting size 0)
        raise SlungError(f"{path}: a {what} file larger than the {max_bytes} bytes allowed")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValidationError(what, f"{path} is not UTF-8 text ({exc})") from exc


def parse_toml(text: Any, where: str, origin: str = "<string>") -> dict[str, Any]:
    """``tomllib.loads(text)`` with depth and size bounds; errors name ``where``."""
    if not isinstance(text, str):
        raise ValidationError(where, f"must be TOML text, got {type(text).__name__}")
    _check_size(text, where)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError(where, f"{origin} is not valid TOML: {exc}") from exc
    except RecursionError:
        raise ValidationError(where, f"{origin} is nested deeper than {MAX_DEPTH} levels") from None
    except ValueError as exc:  # an integer literal over Python's digit limit
        raise ValidationError(where, f"{origin} is not valid TOML: {exc}") from None
    check_depth(data, where)
    return data


def parse_json(text: Any, where: str, origin: str = "<string>") -> Any:
    """``json.loads(text)`` with depth and size bounds; errors name ``where``."""
    if not isinstance(text, (str, bytes)):
        raise ValidationError(where, f"must be JSON text, got {type(text).__name__}")
    _check_size(text, where)
    try:
        data = json.loads(text)
    except RecursionError:
        raise ValidationError(where, f"{origin} is nested deeper than {MAX_DEPTH} levels") from None
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, over-long integer literals
        raise ValidationError(where, f"{origin} is not valid JSON: {exc}") from None
    check_depth(data, where)
    return data


def check_depth(value: Any, where: str, max_depth: int = MAX_DEPTH) -> None:
    """Raise :class:`ValidationError` if lists / dicts in ``value`` nest deeper than ``max_depth``
    (iterative, so it never recurses itself)."""
    stack = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list, tuple)):
            if depth >= max_depth:
                raise ValidationError(where, f"is nested deeper than {max_depth} levels")
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, depth + 1) for child in children)


def check_seconds(field: str, value: Any, *, allow_none: bool = True) -> float | None:
    """``value`` as a time limit in s (finite, > 0; None where ``allow_none``), else a
    :class:`ValidationError` naming ``field``."""
    if value is None and allow_none:
        return None
    none = " or None" if allow_none and not field.startswith("--") else ""
    return check_number(field, value, low=0.0, low_open=True, what=f"a finite number of seconds > 0{none}")


REALS = (int, float, np.integer, np.floating)
INTEGERS = (int, np.integer)


def check_number(field: str, value: Any, *, low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False, integer: bool = False,
                 allow_none: bool = False, what: str = "") -> Any:
    """``value`` as a finite real number (``int`` where ``integer``) within ``[low, high]``
    (``low_open`` / ``high_open``: the bound itself excluded), or None where ``allow_none``;
    else a :class:`ValidationError` naming ``field``. A bool, a string, a complex number, NaN,
    infinity or an integer too large for a float are refused: the one check of "a finite
    number, not a bool" that slung's arguments share. ``what`` replaces the message's
    description of what is wanted."""
    if value is None and allow_none:
        return None
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, INTEGERS if integer else REALS)
    if ok:
        try:
            real = float(value)
        except OverflowError:  # an integer beyond a float
            real = math.inf if value > 0 else -math.inf
        ok = math.isfinite(real) and (low is None or (real > low if low_open else real >= low)) \
            and (high is None or (real < high if high_open else real <= high))
    if not ok:
        if not what:
            what = "an integer" if integer else "a finite number"
            if low is not None:
                what += f" {'>' if low_open else '>='} {low:g}"
            if high is not None:
                what += f"{' and' if low is not None else ''} {'<' if high_open else '<='} {high:g}"
            if allow_none:
                what += " or None"
        raise ValidationError(field, f"must be {what}, got {short_repr(value)}")
    return int(value) if integer else float(value)


def real_array(field: str, value: Any, shape: tuple[int | None, ...] | None = None, *, finite: bool = True,
               what: str = "") -> np.ndarray:
    """``value`` as a float64 array of ``shape`` (None entries: any size) holding real numbers
    (finite ones where ``finite``); a :class:`ValidationError` naming ``field`` for strings,
    complex numbers, objects, a ragged list, another shape or (``finite``) NaN / infinity,
    which numpy would otherwise convert, drop (an imaginary part) or broadcast silently."""
    try:
        array = np.asarray(value)
    except (ValueError, TypeError) as exc:  # ragged nested lists
        raise ValidationError(field, f"needs an array of real numbers ({exc})") from None
    if array.dtype.kind not in "biuf" or array.dtype.kind == "b" and array.ndim == 0:
        raise ValidationError(field, f"must hold real numbers, got {short_repr(value)} (dtype {array.dtype})")
    if shape is not None and (array.ndim != len(shape)
                              or any(s is not None and s != d for s, d in zip(shape, array.shape))):
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValidationError(field, f"needs shape {want}{' (' + what + ')' if what else ''}, got {array.shape}")
    array = array.astype(float)
    if finite and not np.all(np.isfinite(array)):
        raise ValidationError(field, "must be finite (no NaN or infinity)")
    return array


# ---- paths ------------------------------------------------------------------------------------
MAX_PATH_CHARS = 4096  # PATH_MAX of Linux; a file name part at most 255 bytes (NAME_MAX)


def check_path(value: Any, field: str = "path") -> Path:
    """``value`` (a ``str`` or ``os.PathLike``) as a :class:`~pathlib.Path`; a
    :class:`ValidationError` naming ``field`` for anything else (None, a number, bytes), an
    empty path, a NUL byte, or a path or name longer than the file system allows."""
    if isinstance(value, (bytes, bytearray)) or not isinstance(value, (str, os.PathLike)):
        raise ValidationError(field, f"must be a path (str or os.PathLike), got {type(value).__name__}")
    try:
        text = os.fspath(value)
    except TypeError as exc:
        raise ValidationError(field, f"must be a path, got {type(value).__name__} ({exc})") from None
    if not isinstance(text, str):
        raise ValidationError(field, f"must be a path given as text, got {type(text).__name__}")
    if not text:
        raise ValidationError(field, "must be a path, got an empty string")
    if "\0" in text:
        raise ValidationError(field, "must not contain a NUL character")
    if len(text) > MAX_PATH_CHARS or any(len(part.encode("utf-8", "surrogateescape")) > 255
                                         for part in text.split(os.sep)):
        raise ValidationError(field, f"a path of {len(text)} characters is longer than the file system allows "
                              f"({MAX_PATH_CHARS} in all, 255 bytes a name): {text[:40]!r}...")
    return Path(text)


def open_regular(path: str | os.PathLike, what: str, max_bytes: int) -> Any:
    """``path`` opened for binary reading, if it is a regular file of at most ``max_bytes``;
    else a :class:`SlungError` (a folder, a FIFO, a device such as ``/dev/zero``, a socket, a
    missing or unreadable file). Opened without blocking (a FIFO would wait for a writer) and
    checked on the open descriptor, so a file swapped after a check is caught too."""
    import stat

    path = check_path(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except (OSError, ValueError) as exc:
        if path.is_dir():
            raise SlungError(f"{path} is a folder, not a {what} file") from None
        raise SlungError(f"{path!s:.200}: cannot read {what} file ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise SlungError(f"{path} is a folder, not a {what} file")
        if not stat.S_ISREG(info.st_mode):
            raise SlungError(f"{path} is not a regular file (a device, FIFO or socket); a {what} file must be one")
        if info.st_size > max_bytes:
            raise SlungError(f"{path}: a {what} file of {info.st_size} bytes is larger than the {max_bytes} allowed")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def save_error(path: Any, what: str, exc: OSError) -> SaveError:
    """The :class:`SaveError` of a failed write of a ``what`` file to ``path``."""
    return SaveError(f"cannot write {what} file {str(path)[:200]}: {exc.strerror or exc}"
                     f"{' (' + str(exc.filename)[:200] + ')' if exc.filename and str(exc.filename) != str(path) else ''}")


class SaveError(SlungError, OSError):
    """A file could not be written (a folder in its place, no permission, a read-only or full
    file system): a :class:`SlungError` for callers of the API, and an ``OSError`` for code
    that already catches those."""


def short_repr(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters, for messages (a huge integer by its size:
    Python refuses to print one of over 4300 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 200:
        return f"an integer of about {int(value.bit_length() * math.log10(2))} digits"
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _check_size(text: str | bytes, where: str) -> None:
    if len(text) > MAX_TEXT_BYTES:
        raise ValidationError(where, f"holds {len(text)} characters, more than the {MAX_TEXT_BYTES} allowed")


class NpzArchive:
    """The members of an ``.npz`` file, each read only after its ``.npy`` header's dtype and shape
    are checked (so a header claiming 10^12 elements allocates nothing), and no member inflated
    past the size its header implies (so a deflate bomb stops at that size).

    Use as a context manager; errors are :class:`ValidationError` naming the member, with
    ``reason`` starting with ``"<path> is not a <what> file"``.
    """

    def __init__(self, path: str | os.PathLike, what: str, *, max_bytes: int) -> None:
        import zipfile

        self.path, self.what = check_path(path), what
        # a zip's directory and members are at most what they claim: the file itself is bounded
        # by the sum of the members' sizes checked below, so cap only the size of the container
        self._file = open_regular(self.path, what, max_bytes=max(max_bytes, MAX_TEXT_BYTES) * 2)
        try:
            self._zip = zipfile.ZipFile(self._file)
        except OSError as exc:
            self._file.close()
            raise SlungError(f"{self.path}: cannot read {what} file ({exc.strerror or exc})") from exc
        except (zipfile.BadZipFile, ValueError, EOFError, NotImplementedError, OverflowError) as exc:
            # NotImplementedError: a damaged header claiming a zip version or method Python lacks
            self._file.close()
            raise ValidationError("file", f"{self._not_one()}: not a zip archive ({exc})") from exc
        self._members = {}
        total = 0
        for info in self._zip.infolist():
            if not info.filename.endswith(".npy") or info.is_dir():
                self.close()
                raise ValidationError(info.filename, f"{self._not_one()}: member {info.filename!r} is not an .npy array")
            self._members[info.filename[:-4]] = info
            total += info.file_size
        if total > max_bytes:
            self.close()
            raise ValidationError("file", f"{self._not_one()}: its arrays would take {total} bytes, more than "
                                  f"the {max_bytes} allowed")

    def _not_one(self) -> str:
        return f"{self.path} is not a slung {self.what} file"

    def __enter__(self) -> NpzArchive:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        self._zip.close()
        self._file.close()

    @property
    def names(self) -> list[str]:
        """Member names without ``.npy``."""
        return list(self._members)

    def shape(self, name: str) -> tuple[int, ...]:
        """The shape the member's header declares (nothing else is read)."""
        return self._header(name)[0]

    def array(self, name: str, kinds: str, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
        """Member ``name`` as an array of a dtype kind in ``kinds`` (numpy's ``dtype.kind``
        letters, e.g. ``"f"``, ``"iu"``, ``"U"``) and of ``shape`` (None entries: any size; None:
        any shape), in native byte order."""
        declared, fortran, dtype = self._header(name)
        if dtype.kind not in kinds or dtype.hasobject or dtype.fields is not None:
            raise ValidationError(name, f"{self._not_one()}: array {name!r} has dtype {dtype}, needs kind "
                                  f"{' or '.join(repr(k) for k in kinds)}")
        if shape is not None and (len(declared) != len(shape)
                                  or any(s is not None and s != d for s, d in zip(shape, declared))):
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise ValidationError(name, f"{self._not_one()}: plan array {name!r} has shape {declared}, needs {want}")
        count = math.prod(declared) * dtype.itemsize
        info = self._members[name]
        if count > info.file_size:
            raise ValidationError(name, f"{self._not_one()}: array {name!r} claims {count} bytes in a member of "
                                  f"{info.file_size}")
        with self._open(name) as fp:
            _read_header(fp)
            data = fp.read(count)
        if len(data) != count:
            raise ValidationError(name, f"{self._not_one()}: array {name!r} is truncated")
        array = np.frombuffer(data, dtype=dtype).reshape(declared, order="F" if fortran else "C")
        return array.astype(dtype.newbyteorder("="), copy=True)

    def _header(self, name: str) -> tuple[tuple[int, ...], bool, Any]:
        if name not in self._members:
            raise ValidationError(name, f"{self._not_one()}: it holds no array {name!r}")
        with self._open(name) as fp:
            return _read_header(fp, where=name, prefix=self._not_one())

    def _open(self, name: str) -> Any:
        import zipfile
        import zlib

        try:
            return _Guarded(self._zip.open(self._members[name]), name, self._not_one())
        except (OSError, zipfile.BadZipFile, zlib.error, ValueError, NotImplementedError, EOFError,
                RuntimeError) as exc:  # RuntimeError: an encrypted member
            raise ValidationError(name, f"{self._not_one()}: member {name!r} is damaged ({exc})") from exc


class _Guarded:
    """A zip member stream whose read errors (CRC, inflate) become :class:`ValidationError`."""

    def __init__(self, stream: Any, name: str, prefix: str) -> None:
        self._stream, self._name, self._prefix = stream, name, prefix

    def read(self, size: int = -1) -> bytes:
        import zipfile
        import zlib

        try:
            return self._stream.read(size)
        except (OSError, zipfile.BadZipFile, zlib.error, EOFError, ValueError, NotImplementedError) as exc:
            raise ValidationError(self._name, f"{self._prefix}: member {self._name!r} is damaged ({exc})") from exc

    def __enter__(self) -> _Guarded:
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stream.close()


def _read_header(fp: Any, where: str = "", prefix: str = "") -> tuple[tuple[int, ...], bool, Any]:
    """(shape, fortran order, dtype) of the ``.npy`` stream ``fp``, positioned at its data."""
    import tokenize

    from numpy.lib import format as npy

    try:
        version = npy.read_magic(fp)
        if version == (1, 0):
            header = npy.read_array_header_1_0(fp)
        elif version == (2, 0):
            header = npy.read_array_header_2_0(fp)
        else:
            raise ValueError(f"format version {version}")
        if any(d < 0 for d in header[0]):
            raise ValueError(f"negative size in shape {header[0]}")
        return header
    except (ValueError, TypeError, SyntaxError, tokenize.TokenError, EOFError, OverflowError,
            RecursionError) as exc:
        raise ValidationError(where, f"{prefix}: member {where!r} has no readable .npy header "
                              f"({type(exc).__name__}: {exc})") from None
