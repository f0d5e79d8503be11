"""``povballoon render --watch``: render, then re-render whenever the storyboard is saved.

The file is polled (its size, modification time and, when those move, its
digest — an editor that rewrites identical bytes triggers nothing).  Each save
goes through the normal render: the content-hash manifest re-renders only the
frames whose scene changed.  A save that does not load prints the loader's
messages and waits for the next one.  Ctrl-C or SIGTERM stops it (exit 0).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path
from typing import Callable

from ..digests import file_digest
from ..errors import StoryboardError

__all__ = ["watch"]

#: seconds between two looks at the file
POLL = 0.3


def _fingerprint(path: Path) -> tuple | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_size, st.st_mtime_ns, st.st_ino)


def _digest(path: Path) -> str | None:
    try:
        return file_digest(path)
    except OSError:
        return None


class _Stop(Exception):
    pass


def watch(spec: str, load: Callable[[], object], render_once: Callable[[object], None], *,
          poll: float = POLL, stop: Callable[[], bool] = lambda: False, err=None) -> int:
    """``render_once(load())`` now and again after every change of the file ``spec``.

    ``load`` reads and validates it (the CLI's, with its warnings); ``render_once``
    renders and prints its own summary.  Returns 0 when stopped by SIGINT / SIGTERM
    (or when ``stop()`` says so, for tests).
    """
    err = sys.stderr if err is None else err
    path = Path(spec)

    def on_signal(signum, frame):
        raise _Stop()

    previous = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, on_signal)
    except ValueError:                     # not the main thread (tests): no handlers
        previous = {}
    try:
        seen, content = None, None
        while not stop():
            now = _fingerprint(path)
            if now != seen:
                seen = now
                data = _digest(path)
                if data is not None and data != content:
                    content = data
                    try:
                        render_once(load())
                    except StoryboardError as error:
                        print(error, file=err, flush=True)
                    print(f"povballoon: watching {spec} (Ctrl-C to stop)", file=err, flush=True)
            time.sleep(poll)
    except _Stop:
        pass
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print("povballoon: stopped watching", file=err, flush=True)
    return 0
