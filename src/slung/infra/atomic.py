"""Atomic file writes: a temporary file in the target's folder, fsync, then a rename.

A reader (or a rerun after a crash) sees either the old file or the complete new one, never a
half-written one. Used for scenarios, plans, figures, datasets' manifests and model files.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(handle)`` on a temporary binary file, then rename it onto ``path``.

    Raises:
        OSError: naming ``path`` (or the folder in its way) when it cannot be written: a folder
        stands at ``path``, a file where a folder of its path should be, no permission.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder; cannot write a file in its place", str(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:  # mkdir met a file on the way
        blocking = next((p for p in (path.parent, *path.parent.parents) if p.exists() and not p.is_dir()), path.parent)
        raise NotADirectoryError(errno.ENOTDIR, "is a file, not a folder to write into", str(blocking)) from None
    try:
        fd, tmp = temporary_beside(path)
    except OSError as exc:  # name the file asked for, not the temporary one
        raise type(exc)(exc.errno, f"cannot create a file in {path.parent} ({exc.strerror})", str(path)) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def temporary_beside(path: Path) -> tuple[int, str]:
    """A new temporary file (descriptor, name) in ``path``'s folder, for a rename onto ``path``.

    mkstemp makes it private (0600); it gets the mode ``open()`` would give (0666 less the
    umask), so that a shared dataset folder or a policy file stays readable to others."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    if hasattr(os, "fchmod"):
        try:
            os.fchmod(fd, 0o666 & ~_UMASK)
        except OSError:  # a file system without modes (vfat, some network mounts): keep mkstemp's
            pass
    return fd, tmp


def _read_umask() -> int:
    mask = os.umask(0)  # the only way to read it is to set it: done once, at import, not per write
    os.umask(mask)      # (another thread creating a file in between would get mode 0666)
    return mask


_UMASK = _read_umask()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda handle: handle.write(data))


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))
