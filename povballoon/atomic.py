"""Atomic, durable file writes: a temporary name in the same folder, then a rename.

An interrupted run never leaves a half-written file under a final name, so a
later run cannot take it for finished work.  The rename is made durable too
(:func:`replace_durably`): the file's data is flushed to the disk before the
rename, and the folder's entry after it, so a power loss leaves the old file
or the new one — never a zero-length frame or manifest under the final name.

A run whose work may still fail after it has begun writing (a streamed render,
whose frames are rendered while later physics states are still being solved)
writes into a :class:`Staging` folder instead and commits it into the real
one only when nothing can fail any more, or discards it.
"""

from __future__ import annotations

import contextlib
import fcntl
import fnmatch
import os
import shutil
import tempfile
from pathlib import Path

from .errors import FolderBusy

#: the process umask, read once (mkstemp creates files 0600; finished files get
#: the usual 0666 & ~umask, like any file the user's programs write)
_UMASK = os.umask(0)
os.umask(_UMASK)


def fsync_path(path: Path) -> None:
    """Flush ``path`` (a file or a folder) to the disk."""
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if Path(path).is_dir() else 0)
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def replace_durably(tmp: Path, path: Path) -> None:
    """Rename the finished file ``tmp`` over ``path``: fsync the file, rename, fsync the folder.

    Without the first fsync a crash after the rename can leave ``path``
    naming a file whose data never reached the disk (zero length on ext4
    with delayed allocation); without the second the rename itself may be lost.
    """
    fsync_path(tmp)
    os.replace(tmp, path)
    fsync_path(Path(path).parent)


def temp_path(path: Path, suffix: str = ".tmp") -> Path:
    """A fresh hidden name next to ``path`` (created empty, mode 0666 & ~umask);
    the caller fills it and renames it over ``path``, or deletes it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)
    return Path(tmp)


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, path)
        fsync_path(path.parent)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_if_changed(path: Path, data: bytes) -> bool:
    """Write atomically unless ``path`` already holds exactly ``data``; True if written.

    Leaving identical files alone keeps their modification times, so tools
    that look at times (make, rsync) see nothing changed.
    """
    path = Path(path)
    try:
        if path.stat().st_size == len(data) and path.read_bytes() == data:
            return False
    except OSError:
        pass
    write_atomic(path, data)
    return True


#: hidden names of unfinished work in an output folder: atomic writes
#: (``.NAME.XXXX.tmp``), POV-Ray's partial PNGs and animation-mode batch files
LEFTOVER_PATTERNS = (".*.tmp", ".*.partial.png", ".batch_*")
LOCK_NAME = ".povballoon.lock"


@contextlib.contextmanager
def folder_lock(folder: Path):
    """Hold an exclusive lock on ``folder`` for one povballoon run.

    While it is held, no other run writes there, so what unfinished work a
    killed run left behind (:data:`LEFTOVER_PATTERNS`) is swept on entry.
    Raises :class:`FolderBusy` when another run holds the lock.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOCK_NAME, "a+b") as lock:
        try:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FolderBusy(folder) from None
        try:
            for pattern in LEFTOVER_PATTERNS:
                for leftover in folder.glob(pattern):
                    if leftover.is_file():
                        leftover.unlink(missing_ok=True)
            yield folder
        finally:
            # leave no trace: the lock file goes while it is still held
            (folder / LOCK_NAME).unlink(missing_ok=True)
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)


#: the staging folder of a run inside the folder it will commit into (one run per folder: the lock)
STAGING_NAME = ".povballoon-staging"


class Staging:
    """Writes to ``folder`` made aside in ``folder/.povballoon-staging`` and moved in at once.

    The staging folder starts as ``folder``'s own files, hard-linked (copied where the file
    system has no links), so a run working in it finds what it would find in ``folder`` (its
    manifest, the frames it need not render again).  Every write of a run replaces a file by
    a rename (:func:`write_atomic`, POV-Ray's finished PNGs), so a link is never written
    through: ``folder`` itself stays exactly as it was until :meth:`commit` renames the new
    and changed files in (``last``: names renamed after all the others -- a manifest that
    describes them) and removes the files the run removed; :meth:`discard` leaves it as it
    was.  ``skip``: top-level names of ``folder`` that are not the run's (written in place
    by others meanwhile: the stored physics states).  Call it under the folder's lock.
    """

    def __init__(self, folder: Path, skip: tuple[str, ...] = ()):
        self.folder = Path(folder)
        self.path = self.folder / STAGING_NAME
        shutil.rmtree(self.path, ignore_errors=True)           # a killed run's
        self.path.mkdir(parents=True)
        self._skip = {STAGING_NAME, LOCK_NAME, *skip}
        self._start: dict[Path, tuple[int, int, int]] = {}     # relative path -> (inode, size, mtime)
        for relative in self._files(self.folder):
            source, copy = self.folder / relative, self.path / relative
            copy.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(source, copy)
            except OSError:
                shutil.copy2(source, copy)
            self._start[relative] = _identity(copy)

    def _files(self, root: Path) -> list[Path]:
        out = []
        for top in sorted(root.iterdir()):
            if top.name in self._skip or any(fnmatch.fnmatch(top.name, p) for p in LEFTOVER_PATTERNS):
                continue
            if top.is_dir() and not top.is_symlink():
                out += [p.relative_to(root) for p in sorted(top.rglob("*")) if p.is_file()]
            elif top.is_file():
                out.append(top.relative_to(root))
        return out

    def commit(self, last: tuple[str, ...] = ()) -> list[Path]:
        """Move the run's new and changed files into the folder, remove there the ones it
        removed, drop the staging folder; returns the relative paths moved in."""
        staged = self._files(self.path)
        changed = [r for r in staged if self._start.get(r) != _identity(self.path / r)]
        changed.sort(key=lambda r: str(r) in last)
        for relative in changed:
            target = self.folder / relative
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(self.path / relative, target)
        for relative in set(self._start) - set(staged):
            (self.folder / relative).unlink(missing_ok=True)
        fsync_path(self.folder)
        shutil.rmtree(self.path, ignore_errors=True)
        return changed

    def discard(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)


def _identity(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns
