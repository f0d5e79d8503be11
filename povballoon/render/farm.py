"""Rendering on a Dask distributed cluster (``povballoon render --scheduler ADDRESS``).

No shared filesystem: each task carries one frame's scene as bytes — the
``frame_NNNN.pov`` text and the files of the output folder it reads
(``scene.inc``, textures; found by :class:`povballoon.render.cache.SceneInputs`) —
and returns the PNG's bytes, which the client writes atomically into the
output folder.  Shared files are scattered to the cluster once, by content
hash, not sent with every frame.  The cache works exactly as locally: keys are
made on the client, from the same bytes, with the workers' POV-Ray version.

Workers need POV-Ray and povballoon installed (the task function is
:func:`render_scene`); see ``docs/farm.md``.  Dask is optional: without it,
``--scheduler`` says how to install it.
"""

from __future__ import annotations

import tempfile
from pathlib import Path, PurePosixPath
from typing import Callable, Iterator

from ..atomic import write_atomic
from ..errors import FarmError, RenderError
from .povray import RenderSettings, RenderStats, povray_version, render_frame

INSTALL_HINT = "pip install 'povballoon[dask]'  (or: pip install dask distributed)"
#: tasks in flight per worker thread: enough to hide the round trip, few enough
#: that the client holds only a handful of scenes in memory
TASKS_PER_THREAD = 2


def require_dask():
    """The ``distributed`` module, or a FarmError saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise FarmError(f"--scheduler needs Dask distributed, which is not installed; "
                        f"install it with: {INSTALL_HINT}") from None
    return distributed


def _safe_relative(name: str) -> PurePosixPath:
    path = PurePosixPath(name)
    if path.is_absolute() or ".." in path.parts or not path.parts:
        raise ValueError(f"scene file name outside the scene folder: {name!r}")
    return path


def render_scene(pov_name: str, pov_text: bytes, inputs: dict[str, bytes],
                 settings: RenderSettings) -> tuple[bytes | None, RenderStats | None, str, tuple[str, ...]]:
    """Worker side: render one scene given as bytes; returns (PNG bytes, stats, error, POV-Ray lines).

    The files are laid out in a fresh temporary folder exactly as in the
    client's output folder, so the scene's relative names resolve the same.
    A POV-Ray failure comes back as an error message (not an exception), so
    the client can name its own ``.pov`` path in the report.
    """
    with tempfile.TemporaryDirectory(prefix="povballoon-") as tmp:
        folder = Path(tmp)
        for name, data in inputs.items():
            path = folder / _safe_relative(name)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        pov = folder / _safe_relative(pov_name)
        pov.write_bytes(pov_text)
        png = pov.with_suffix(".png")
        try:
            stats = render_frame(pov, png, settings)
        except RenderError as err:
            message = str(err).split("\n")[0].removeprefix(f"{pov}: ")
            return None, None, message, err.povray_lines
        return png.read_bytes(), stats, "", ()


def _worker_povray_version() -> str:
    try:
        return povray_version()
    except RenderError as err:
        return f"missing: {err}"


class DaskBackend:
    """Frames rendered by the workers of a Dask cluster."""

    threads = 1                 # one render thread per task; the workers' --nthreads sets the parallelism

    def __init__(self, address: str | None = None, *, client=None):
        distributed = require_dask()
        if client is None:
            try:
                client = distributed.Client(address, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise FarmError(f"--scheduler: cannot reach the Dask scheduler at {address} ({exc})") from None
            self._own_client = True
        else:
            self._own_client = False
        self.client = client
        self._version: str | None = None

    def describe(self) -> str:
        info = self.client.scheduler_info()
        workers = info.get("workers", {})
        threads = sum(w.get("nthreads", 1) for w in workers.values())
        return f"Dask cluster {self.client.scheduler.address}: {len(workers)} worker(s), {threads} thread(s)"

    def povray_version(self, manifest=None) -> str:
        """The workers' POV-Ray version (one for all, or a FarmError)."""
        if self._version is None:
            versions = self.client.run(_worker_povray_version)
            if not versions:
                raise FarmError("--scheduler: the Dask cluster has no workers")
            distinct = sorted(set(versions.values()))
            missing = [w for w, v in versions.items() if v.startswith("missing")]
            if missing:
                raise FarmError(f"--scheduler: POV-Ray is not installed on worker(s) {', '.join(sorted(missing))}")
            if len(distinct) > 1:
                raise FarmError("--scheduler: the workers run different POV-Ray versions "
                                f"({'; '.join(distinct)}); frames would not match")
            self._version = distinct[0]
        return self._version

    def _threads(self) -> int:
        workers = self.client.scheduler_info().get("workers", {})
        return max(1, sum(w.get("nthreads", 1) for w in workers.values()))

    def run(self, jobs: Iterator, settings: RenderSettings,
            on_done: Callable[[object, RenderStats], None], on_start: Callable[[], None],
            expected: int | None = None) -> None:
        """Send ``jobs`` to the cluster, a bounded number at a time; write PNGs as they return."""
        distributed = require_dask()
        client = self.client
        limit = TASKS_PER_THREAD * self._threads()
        shared: dict[tuple[str, str], object] = {}          # (name, digest) -> scattered future
        pending = distributed.as_completed(loop=client.loop)     # (a client given may not be the default one)
        by_key: dict[str, object] = {}
        exhausted = False
        from .cache import file_digest

        def submit(job) -> None:
            folder = job.pov.parent
            inputs = {}
            for name in job.inputs:
                ident = (name, file_digest(folder / name))
                if ident not in shared:
                    shared[ident] = client.scatter((folder / name).read_bytes(), hash=True, broadcast=False)
                inputs[name] = shared[ident]
            future = client.submit(render_scene, job.pov.name, job.pov.read_bytes(), inputs, settings,
                                   pure=False, key=f"povballoon-{job.frame:04d}-{job.key[:16]}-{id(job):x}")
            by_key[future.key] = job
            pending.add(future)

        try:
            while True:
                while not exhausted and pending.count() < limit:
                    job = next(jobs, None)
                    if job is None:
                        exhausted = True
                        break
                    on_start()
                    submit(job)
                if pending.is_empty():
                    break
                future = next(pending)
                job = by_key.pop(future.key)
                try:
                    png, stats, error, lines = future.result()
                except Exception as exc:        # the task itself broke (worker lost, ...)
                    raise RenderError(f"Dask task failed: {exc}", frame=job.frame, pov_path=job.pov) from None
                if error:
                    raise RenderError(error, frame=job.frame, pov_path=job.pov, povray_lines=tuple(lines))
                write_atomic(job.png, png)
                on_done(job, stats)
        finally:
            for future in list(pending.futures):
                future.cancel()

    def close(self) -> None:
        """Disconnect (only from a client this backend opened itself)."""
        if self._own_client:
            self.client.close()
