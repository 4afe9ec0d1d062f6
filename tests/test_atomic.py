"""Atomic writes: the new file appears whole, with the mode open() would give, or not at all."""

from __future__ import annotations

import os
import stat

import pytest

from slung.infra.atomic import atomic_write, atomic_write_text


@pytest.mark.skipif(not hasattr(os, "fchmod"), reason="file modes are POSIX")
def test_written_file_has_the_umask_mode_not_mkstemps_private_one(tmp_path):
    path = atomic_write_text(tmp_path / "a.txt", "hello")
    plain = tmp_path / "plain.txt"
    plain.write_text("hello")  # what open() gives under this process's umask
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)
    assert path.read_text() == "hello"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = atomic_write_text(tmp_path / "a.txt", "old")

    def fail(handle):
        handle.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(path, fail)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]
