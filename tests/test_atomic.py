"""Atomic writes are durable: the data reaches the disk before the rename, the
folder's entry after it (a power loss leaves the old file or the new one)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from povballoon import atomic


@pytest.fixture
def syscalls(monkeypatch):
    """Record fsync (of what: file or folder, and its name) and rename, in order."""
    log: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        mode = os.fstat(fd).st_mode
        target = os.readlink(f"/proc/self/fd/{fd}")
        log.append(("fsync-dir" if stat.S_ISDIR(mode) else "fsync-file", Path(target).name))
        real_fsync(fd)

    def replace(src, dst):
        log.append(("rename", Path(dst).name))
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    return log


def test_write_atomic_flushes_the_file_then_renames_then_flushes_the_folder(tmp_path, syscalls):
    target = tmp_path / "frame_0001.pov"
    atomic.write_atomic(target, "camera {}\n")
    assert target.read_text() == "camera {}\n"
    kinds = [kind for kind, _ in syscalls]
    assert kinds == ["fsync-file", "rename", "fsync-dir"]
    assert syscalls[1] == ("rename", "frame_0001.pov")
    assert syscalls[0][1].startswith(".frame_0001.pov.")         # the temporary, before the rename
    assert syscalls[2][1] == tmp_path.name


def test_replace_durably_orders_the_same_way(tmp_path, syscalls):
    tmp = atomic.temp_path(tmp_path / "animation.gif", ".gif")
    tmp.write_bytes(b"GIF89a")
    atomic.replace_durably(tmp, tmp_path / "animation.gif")
    assert [kind for kind, _ in syscalls] == ["fsync-file", "rename", "fsync-dir"]
    assert (tmp_path / "animation.gif").read_bytes() == b"GIF89a"
    assert not tmp.exists()


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "povballoon-manifest.json"
    target.write_text("old")

    def broken(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(atomic.os, "fsync", broken)
    with pytest.raises(OSError):
        atomic.write_atomic(target, "new")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["povballoon-manifest.json"]


def test_the_renderer_and_the_animation_writers_rename_durably():
    """Every rename of finished output in the package goes through replace_durably."""
    package = Path(atomic.__file__).parent
    offenders = []
    for path in package.rglob("*.py"):
        if path.name == "atomic.py":
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if "os.replace(" in line or "os.rename(" in line or ".rename(" in line:
                offenders.append(f"{path.relative_to(package)}:{n}: {line.strip()}")
    assert not offenders, "\n".join(offenders)
