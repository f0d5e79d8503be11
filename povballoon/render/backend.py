"""Where frames are rendered: the :class:`Backend` protocol and :class:`LocalBackend`.

A backend takes a stream of :class:`FrameJob` (a written scene, its PNG target and
cache key) and renders them, reporting each as it finishes: this machine's
POV-Ray processes (:class:`LocalBackend`), or a Dask cluster
(:class:`povballoon.render.farm.DaskBackend`).

Local rendering keeps every core busy while hiding POV-Ray's idle time (each
process waits ~0.7 s doing nothing around its work): two POV-Ray processes per
core, each with one render thread, each rendering a few frames in POV-Ray's
animation mode — see :data:`PROCESSES_PER_CORE` for the measurements behind
the default.
"""

from __future__ import annotations

import math
import os
import queue
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Protocol

from .cache import Manifest
from .povray import BatchJob, ProcessSet, RenderSettings, RenderStats, povray_executable, povray_version, render_batch

__all__ = ["Backend", "LocalBackend", "FrameJob", "RenderPlan", "default_plan", "available_cores",
           "PROCESSES_PER_CORE", "DEFAULT_BATCH"]


# --- how frames are spread over POV-Ray processes ------------------------------------


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                       # not Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class RenderPlan:
    """How local rendering uses the machine.

    cores:     cores kept busy (``--jobs``); POV-Ray runs only on these when
               fewer than the machine has (Linux CPU affinity)
    processes: POV-Ray processes at once
    threads:   render threads per process (``+WT``)
    batch:     most frames one process renders in POV-Ray's animation mode
               (1 = one process per frame)
    """

    cores: int
    processes: int
    threads: int = 1
    batch: int = 1

    def describe(self) -> str:
        mode = "one frame per process" if self.batch == 1 else f"batches of up to {self.batch} frames"
        return (f"{self.processes} POV-Ray process(es) x {self.threads} thread(s) on {self.cores} core(s), "
                f"{mode}")


#: POV-Ray processes per core, and most frames per process, measured by
#: ``make bench`` (bench/run.py) on the default storyboard at final quality,
#: 48 frames, 2 cores, as wall / (POV-Ray CPU / cores) — 1.0 is every core busy:
#:
#:   1 process, POV-Ray's own 2 threads             2.02   (its threads scale poorly)
#:   2 processes x 1 thread, one frame each          1.47   (~0.7 s idle per process)
#:   4 processes x 1 thread, one frame each          1.13-1.15
#:   2 processes x 1 thread, animation-mode batches  1.27   (~0.25 s idle per frame)
#:   4 processes x 1 thread, batches of <= 3         1.09-1.10   <- the default
#:
#: Oversubscribing hides the idle time (while one process waits, another
#: works); batches cut it down in the first place.
PROCESSES_PER_CORE = 2
DEFAULT_BATCH = 3


def default_plan(jobs: int | None = None) -> RenderPlan:
    """The measured-best plan for ``jobs`` cores (default: all available).

    More cores than the machine has would only oversubscribe it further (the
    plan already runs two processes per core), so ``jobs`` is capped there.
    """
    cores = available_cores() if jobs is None else max(1, min(jobs, available_cores()))
    return RenderPlan(cores=cores, processes=PROCESSES_PER_CORE * cores, threads=1, batch=DEFAULT_BATCH)


@dataclass(frozen=True)
class FrameJob:
    """A frame to render: its scene (already written), PNG target and cache key."""

    frame: int
    pov: Path
    png: Path
    key: str
    inputs: tuple[str, ...]          # files of the output folder the scene reads


class Backend(Protocol):
    """Where frames are rendered: this machine (:class:`LocalBackend`) or a Dask
    cluster (:class:`povballoon.render.farm.DaskBackend`)."""

    threads: int

    def povray_version(self, manifest: Manifest | None = None) -> str: ...

    def run(self, jobs: Iterator[FrameJob], settings: RenderSettings,
            on_done: Callable[[FrameJob, RenderStats], None],
            on_start: Callable[[], None], expected: int | None = None) -> None:
        """Render every job; call ``on_done`` in the calling thread as each
        finishes and ``on_start`` as each is handed to a renderer; ``expected``
        is an upper bound of the jobs to come (for batch sizing)."""

    def describe(self) -> str: ...


def _pin_thread(cores: frozenset[int] | None) -> None:
    """Run this thread (and the POV-Ray processes it starts) on ``cores`` only."""
    if cores is not None:
        os.sched_setaffinity(0, cores)          # Linux: applies to the calling thread


class LocalBackend:
    """POV-Ray processes on this machine, fed from the frame stream."""

    def __init__(self, plan: RenderPlan):
        self.plan = plan
        self.threads = plan.threads

    def describe(self) -> str:
        return self.plan.describe()

    def povray_version(self, manifest: Manifest | None = None) -> str:
        if manifest is None:
            return povray_version()
        return manifest.povray_version(povray_executable(), povray_version)

    def _cores(self) -> frozenset[int] | None:
        try:
            allowed = sorted(os.sched_getaffinity(0))
        except AttributeError:
            return None
        if self.plan.cores >= len(allowed):
            return None
        return frozenset(allowed[:self.plan.cores])

    def run(self, jobs: Iterator[FrameJob], settings: RenderSettings,
            on_done: Callable[[FrameJob, RenderStats], None],
            on_start: Callable[[], None], expected: int | None = None) -> None:
        """Render every job of ``jobs``; ``on_done`` runs in this (the calling) thread.

        Jobs are pulled only as processes free up (a couple of batches ahead),
        so frame generation interleaves with rendering.  Batches shrink toward
        the end (guided scheduling) so the processes finish together.
        ``expected`` (frames still to come, an upper bound) sizes the batches.
        """
        plan = self.plan
        events: queue.Queue = queue.Queue()
        processes = ProcessSet()
        by_pov: dict[Path, FrameJob] = {}

        def work(batch: list[FrameJob]) -> None:
            try:
                render_batch([BatchJob(j.frame, j.pov, j.png) for j in batch], settings,
                             lambda bj, stats: events.put(("done", by_pov[bj.pov], stats)), processes)
            except BaseException as exc:             # reported to the main thread
                events.put(("failed", batch, exc))
            finally:
                events.put(("batch-end", batch, None))

        remaining = expected
        batches_in_flight = 0
        exhausted = False
        failure: BaseException | None = None
        pool = ThreadPoolExecutor(plan.processes, thread_name_prefix="povray",
                                  initializer=_pin_thread, initargs=(self._cores(),))
        try:
            while True:
                # keep every process busy plus one batch queued behind each
                while not exhausted and failure is None and batches_in_flight < 2 * plan.processes:
                    size = plan.batch
                    if remaining is not None and plan.batch > 1:
                        size = max(1, min(plan.batch, math.ceil(remaining / (2 * plan.processes))))
                    batch = []
                    for job in jobs:
                        batch.append(job)
                        if len(batch) >= size:
                            break
                    else:
                        exhausted = True
                    if remaining is not None:
                        remaining = max(0, remaining - len(batch))
                    if not batch:
                        break
                    for job in batch:
                        by_pov[job.pov] = job
                    on_start()
                    pool.submit(work, batch)
                    batches_in_flight += 1
                if batches_in_flight == 0:
                    break
                try:
                    kind, item, extra = events.get(timeout=0.5)
                except queue.Empty:
                    continue
                if kind == "done":
                    by_pov.pop(item.pov, None)
                    on_done(item, extra)
                elif kind == "failed":
                    if failure is None:
                        failure = extra
                        processes.terminate_all()
                else:
                    batches_in_flight -= 1
        except BaseException:
            processes.terminate_all()
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if failure is not None:
            raise failure
