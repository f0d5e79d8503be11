"""compile and render: storyboard in, files in an output folder out.

    compile_frames(storyboard, DIR, frames)      DIR/frame_NNNN.pov, scene.inc, textures
    render_frames(storyboard, DIR, frames, ...)  + DIR/frame_NNNN.png, and when the whole
                                                 storyboard is rendered, the animation
                                                 outputs of :mod:`povballoon.output.animate`

Rendering streams: each frame is generated, written, handed to POV-Ray and
forgotten (a few frames ahead at most), so memory stays flat however many
frames there are.  A frame whose scene inputs are unchanged is not rendered
again (:mod:`povballoon.render.cache`).  Files are written under a temporary name and
renamed when complete, so an interrupted run never leaves a half-written file
that looks finished.

Local rendering keeps every core busy while hiding POV-Ray's idle time (each
process waits ~0.7 s doing nothing around its work): two POV-Ray processes per
core, each with one render thread, each rendering a few frames in POV-Ray's
animation mode — see :data:`PROCESSES_PER_CORE` for the measurements behind
the default.
"""

from __future__ import annotations

import contextlib
import gzip
import math
import os
import queue
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Iterator, Protocol

from .atomic import FolderBusy, folder_lock, write_atomic, write_if_changed
from .render.cache import Manifest, SceneInputs, file_digest, frame_key, source_key, storyboard_digest
from .errors import RenderError
from .progress import Progress
from .render.povray import (BatchJob, ProcessSet, RenderSettings, RenderStats, povray_executable, povray_version,
                     render_batch)
from .storyboard.model import Storyboard

if TYPE_CHECKING:    # imported where needed: an unchanged re-render builds no frame
    from .scene.build import FrameBuilder

__all__ = ["QUALITIES", "POV_FILES", "frame_name", "write_atomic", "compile_frames", "render_settings",
           "RenderPlan", "default_plan", "render_frames", "RenderReport"]

QUALITIES = ("preview", "final")
#: what ``render`` leaves of each frame's ``.pov`` once the frame is rendered: ``keep``
#: it, ``gzip`` it to ``frame_NNNN.pov.gz`` (about a quarter of the size; ``zcat``
#: reads it back), or ``drop`` it.  The cache keys on the text's digest kept in the
#: manifest, so unchanged frames stay cached either way; a frame rendered again gets
#: its text back from the ``.gz``, or generates it.  ``compile`` always writes ``.pov``.
POV_FILES = ("keep", "gzip", "drop")
#: gzip level of ``--pov-files gzip``: level 1 packs the default storyboard's scenes to 26%
#: in 12 ms a frame; level 6 to 21% in 86 ms (6% of the frame's POV-Ray time)
GZIP_LEVEL = 1
SCENE_INCLUDE = "scene.inc"


def frame_name(frame: int, suffix: str) -> str:
    return f"frame_{frame:04d}{suffix}"


def _write_scene(builder: FrameBuilder, out_dir: Path) -> dict[str, bytes]:
    """The files shared by every frame: textures and ``scene.inc`` (left alone when unchanged)."""
    files = dict(sorted(builder.assets().items()))
    files[SCENE_INCLUDE] = builder.scene_include().encode("utf-8")
    for name, data in files.items():
        write_if_changed(out_dir / name, data)
    return files


def _frame_texts(builder: FrameBuilder, out_dir: Path, frames: Iterable[int]) -> Iterator[tuple[int, Path, bytes]]:
    """(frame, .pov path, text) for each frame, the file written (if changed) before it is yielded."""
    for frame in frames:
        path = out_dir / frame_name(frame, ".pov")
        text = builder.frame_pov(frame).encode("utf-8")
        write_if_changed(path, text)
        yield frame, path, text


def compile_frames(storyboard: Storyboard, out_dir: Path, frames: Iterable[int],
                   builder: FrameBuilder | None = None) -> list[Path]:
    """Write ``scene.inc``, textures and ``frame_NNNN.pov`` for ``frames``; return the .pov paths.

    builder: the storyboard's frame builder if one is at hand (what it has built — a burst
    scan, a membrane's solves — is then not built again).
    """
    from .scene.build import FrameBuilder

    builder = builder or FrameBuilder(storyboard)
    out_dir = Path(out_dir)
    with _exclusive(out_dir):
        _write_scene(builder, out_dir)
        return [path for _frame, path, _text in _frame_texts(builder, out_dir, frames)]


@contextlib.contextmanager
def _exclusive(out_dir: Path):
    """One povballoon run per output folder; a killed run's leftovers are swept."""
    try:
        with folder_lock(out_dir):
            yield
    except FolderBusy:
        raise RenderError(f"another povballoon run is writing to {out_dir} "
                          "(wait for it to finish, or choose another -o folder)") from None


def render_settings(storyboard: Storyboard, quality: str) -> RenderSettings:
    out = storyboard.output
    if quality == "preview":
        # +Q8 keeps what makes a balloon look like one (texture patterns such as
        # the aoi maps, transparency, reflection); only antialias and size go
        return RenderSettings(max(1, out.width // 2), max(1, out.height // 2), None, quality=8)
    return RenderSettings(out.width, out.height, out.antialias)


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


# --- backends ---------------------------------------------------------------------------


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


# --- the render command -------------------------------------------------------------------


@dataclass(frozen=True)
class FrameStats:
    frame: int
    stats: RenderStats


@dataclass
class RenderReport:
    """What a render did.  ``pngs`` are the PNGs of the frames asked for."""

    pngs: list[Path]
    rendered: list[int] = field(default_factory=list)
    cached: list[int] = field(default_factory=list)
    stats: list[FrameStats] = field(default_factory=list)
    outputs: list[Path] = field(default_factory=list)     # animation files written this run
    outputs_cached: list[Path] = field(default_factory=list)
    assembled: bool = False                               # False: --frames subset
    backend: str = ""
    wall: float = 0.0                                     # seconds, compile + render (no assembly)
    assembly_wall: float = 0.0

    @property
    def povray_cpu(self) -> float:
        return sum(s.stats.cpu for s in self.stats)


def render_frames(storyboard: Storyboard, out_dir: Path, frames: list[int] | None = None, *,
                  jobs: int | None = None, quality: str = "final", force: bool = False,
                  progress: Progress | str = "quiet", scheduler: str | None = None,
                  plan: RenderPlan | None = None, backend: Backend | None = None,
                  assemble: bool = True, onion: int | None = None, pov_files: str = "keep",
                  builder: FrameBuilder | None = None) -> RenderReport:
    """Compile then render ``frames`` (default: all) into ``out_dir/frame_NNNN.png``.

    jobs: cores to use (default all); plan: override the measured default plan;
    scheduler: a Dask scheduler address — frames go to that cluster instead;
    force: render even frames whose inputs are unchanged;
    progress: a :class:`Progress`, or its mode (``auto``, ``bar``, ``plain``, ``quiet``);
    assemble: write the animation outputs when every frame of the storyboard is
    rendered (with a ``frames`` subset they are skipped: a GIF made of some new
    and some stale frames would mislead); onion: also an onion-skin still of
    that many stages; pov_files: what to keep of each frame's scene once it is rendered
    (:data:`POV_FILES`); builder: the storyboard's frame builder, if one is at hand.
    """
    if pov_files not in POV_FILES:
        raise ValueError(f"pov_files: one of {', '.join(POV_FILES)} (got {pov_files!r})")
    out_dir = Path(out_dir)
    total = storyboard.output.frames
    frames = list(range(1, total + 1)) if frames is None else sorted(set(frames))
    start = time.perf_counter()

    own_backend = backend is None
    if backend is None:
        if scheduler is not None:
            from .render.farm import DaskBackend
            backend = DaskBackend(scheduler)
        else:
            backend = LocalBackend(plan or default_plan(jobs))
    try:
        with _exclusive(out_dir):
            return _render(storyboard, out_dir, frames, backend, quality=quality, force=force,
                           progress=progress, assemble=assemble, onion=onion, start=start,
                           pov_files=pov_files, builder=builder)
    finally:
        if own_backend and hasattr(backend, "close"):
            backend.close()


class _LazyBuilder:
    """A FrameBuilder made on first use: a render whose frames are all known builds none
    (and so imports neither the deformation nor the emission stage)."""

    def __init__(self, storyboard: Storyboard, builder: FrameBuilder | None = None):
        self.storyboard = storyboard
        self._builder = builder

    def __getattr__(self, name: str):
        if self._builder is None:
            from .scene.build import FrameBuilder

            self._builder = FrameBuilder(self.storyboard)
        return getattr(self._builder, name)


def _gzipped(pov: Path) -> Path:
    return pov.with_name(pov.name + ".gz")


def _restore_pov(pov: Path, expected: str) -> bool:
    """Make sure ``pov`` holds the text of digest ``expected`` (from its ``.gz`` if need be);
    False when neither file has it (the caller generates it again)."""
    from .render.cache import digest

    try:
        if pov.stat().st_size > 0 and file_digest(pov) == expected:
            return True
    except OSError:
        pass
    try:
        text = gzip.decompress(_gzipped(pov).read_bytes())
    except (OSError, EOFError, gzip.BadGzipFile):
        return False
    if digest(text) != expected:
        return False
    write_atomic(pov, text)
    return True


def _store_pov(pov: Path, expected: str, pov_files: str, manifest: Manifest) -> bool:
    """Leave a rendered frame's scene on disk as ``pov_files`` says (see POV_FILES).

    Cheap when it already is: a kept ``.pov`` whose size and modification time
    are those the manifest noted when it last held the expected text is not
    read again (one edited by hand changes them, and is made again).  False
    when the text must be generated again (a ``.pov`` that is missing or not
    the expected text, and no good ``.gz``).
    """
    gz = _gzipped(pov)
    if pov_files == "drop":
        pov.unlink(missing_ok=True)
        gz.unlink(missing_ok=True)
        return True
    if pov_files == "keep":
        if not gz.exists() and manifest.same_stat(pov):
            return True
        if not _restore_pov(pov, expected):
            return False
        gz.unlink(missing_ok=True)
        manifest.note_stat(pov)
        return True
    # gzip: deterministic bytes (no time stamp, no name), so the same text gives the same file
    if gz.is_file() and not pov.exists():
        return True
    if not _restore_pov(pov, expected):
        return False
    write_atomic(gz, gzip.compress(pov.read_bytes(), compresslevel=GZIP_LEVEL, mtime=0))
    pov.unlink()
    return True


def _render(storyboard: Storyboard, out_dir: Path, frames: list[int], backend: Backend, *,
            quality: str, force: bool, progress: Progress | str, assemble: bool, onion: int | None,
            start: float, pov_files: str = "keep", builder: FrameBuilder | None = None) -> RenderReport:
    total = storyboard.output.frames
    settings = replace(render_settings(storyboard, quality), threads=backend.threads)
    options = settings.image_options()
    manifest = Manifest.load(out_dir)
    version = backend.povray_version(manifest)          # no POV-Ray: fails before writing anything
    out_dir.mkdir(parents=True, exist_ok=True)
    builder = _LazyBuilder(storyboard, builder)
    board = storyboard_digest(storyboard)
    scene_source = source_key(board, 0)               # "frame 0": what all frames share
    if manifest.known_files("scene", scene_source, out_dir) is None:
        manifest.record_files("scene", scene_source, _write_scene(builder, out_dir))
    inputs = SceneInputs(out_dir)
    report = RenderReport(pngs=[out_dir / frame_name(f, ".png") for f in frames], backend=backend.describe())
    own_progress = not isinstance(progress, Progress)
    bar = Progress(len(frames), mode=progress) if own_progress else progress
    last_save = [time.monotonic()]

    def generate(frame: int, pov: Path, source: str) -> bytes:
        text = builder.frame_pov(frame).encode("utf-8")
        write_if_changed(pov, text)
        _gzipped(pov).unlink(missing_ok=True)          # a stale compressed copy
        manifest.record_files(pov.stem, source, {pov.name: text}, inputs.of(text))
        return text

    def jobs_to_render() -> Iterator[FrameJob]:
        """Frames to render.  A frame made from the same source before is decided on the
        digest and inputs the manifest remembers, without reading (or having) its .pov;
        its text is only needed when it is rendered again."""
        for frame in frames:
            pov = out_dir / frame_name(frame, ".pov")
            source = source_key(board, frame)
            known = manifest.made_from(pov.stem, source)
            if known is None:
                generate(frame, pov, source)
                known = manifest.made_from(pov.stem, source)
            files, names = known
            key = frame_key(files[pov.name], inputs.digests(names), options, version)
            png = pov.with_suffix(".png")
            if not force and manifest.is_current(frame, key, png):
                report.cached.append(frame)
                bar.add_cached()
                continue
            if not _restore_pov(pov, files[pov.name]):
                generate(frame, pov, source)
            yield FrameJob(frame, pov, png, key, tuple(names))

    def on_done(job: FrameJob, stats: RenderStats) -> None:
        manifest.record(job.frame, job.key, file_digest(job.png))
        report.rendered.append(job.frame)
        report.stats.append(FrameStats(job.frame, stats))
        bar.add_rendered()
        if time.monotonic() - last_save[0] > 2.0:     # a crash loses at most ~2 s of frames
            manifest.save()
            last_save[0] = time.monotonic()

    try:
        backend.run(jobs_to_render(), settings, on_done, bar.started, expected=len(frames))
        for frame in frames:
            pov = out_dir / frame_name(frame, ".pov")
            files = manifest.made_from(pov.stem, source_key(board, frame))[0]
            if not _store_pov(pov, files[pov.name], pov_files, manifest):
                generate(frame, pov, source_key(board, frame))
                _store_pov(pov, files[pov.name], pov_files, manifest)
    finally:
        manifest.save()
        if own_progress:
            bar.close()
    report.rendered.sort()
    report.wall = time.perf_counter() - start

    if assemble:
        t0 = time.perf_counter()
        if frames == list(range(1, total + 1)):
            _assemble(storyboard, out_dir, manifest, report, onion, bar)
        else:
            bar.message("povballoon: --frames renders a subset: animation.gif, animation.mp4 and "
                        "contact_sheet.png are made only when every frame is rendered")
        report.assembly_wall = time.perf_counter() - t0
    return report


def _assemble(storyboard: Storyboard, out_dir: Path, manifest: Manifest, report: RenderReport,
              onion: int | None, bar: Progress) -> None:
    """The animation outputs, each skipped when its key (frame PNGs + options) is unchanged."""
    from .output import animate

    total = storyboard.output.frames
    pngs = [out_dir / frame_name(f, ".png") for f in range(1, total + 1)]
    digests = [manifest.frames[f].png for f in range(1, total + 1)]
    for output in animate.outputs(storyboard.output.fps, onion=onion):
        path = out_dir / output.name
        key = output.key(digests)
        if manifest.output_current(output.name, key, path):
            report.outputs_cached.append(path)
            continue
        bar.message(f"povballoon: writing {output.name} ({total} frames)")
        output.write(pngs, path)
        manifest.record_output(output.name, key)
        manifest.save()
        report.outputs.append(path)
    report.assembled = True
