"""The one atomic writer: whole files only, and the permissions a new file gets from the umask.

``tempfile.mkstemp`` creates ``0600`` files; calibrations, logs and reports written through it
were ``-rw-------``. The tests set the process's umask around each write (restored after).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from flight.atomic_write import atomic_path, atomic_write_bytes, atomic_write_text, current_umask


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077, 0o027])
def test_written_files_get_the_umask_permissions(tmp_path: Path, mask: int) -> None:
    old = os.umask(mask)
    try:
        assert current_umask() == mask
        text = atomic_write_text(tmp_path / "a.json", "{}\n")
        with atomic_path(tmp_path / "b.png", suffix=".png") as tmp:
            tmp.write_bytes(b"png")
        plain = tmp_path / "c.txt"
        plain.write_text("as open() creates it")
    finally:
        os.umask(old)
    expected = 0o666 & ~mask
    for path in (text, tmp_path / "b.png", plain):
        assert stat.S_IMODE(path.stat().st_mode) == expected, (path.name, oct(expected))


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = atomic_write_bytes(tmp_path / "cal.json", b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half a fi")
        raise RuntimeError("disk full")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json"]


def test_the_bench_and_the_calibration_writer_use_it(tmp_path: Path) -> None:
    """Stand calibrations and fixture reports come out with normal permissions, not 0600."""
    import json

    from flight.control.calibration_file import (
        current_calibration,
        read_calibration_file,
        write_calibration,
    )

    doc = json.loads(read_calibration_file().data)
    old = os.umask(0o022)
    try:
        first = write_calibration(doc, tmp_path, "20260101T000000Z")
        second = write_calibration(doc, tmp_path, "20260101T000000Z")
    finally:
        os.umask(old)
    assert stat.S_IMODE(first.stat().st_mode) == 0o644
    # never replaced: a second calibration at the same time gets its own name, and is current
    assert first != second and first.is_file() and second.is_file()
    assert current_calibration(first.parent) == second
