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

Frames are rendered by a backend (:mod:`povballoon.render.backend`): this
machine's POV-Ray processes, or a Dask cluster.
"""

from __future__ import annotations

import contextlib
import gzip
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterable, Iterator

from .atomic import FolderBusy, folder_lock, write_atomic, write_if_changed
from .errors import RenderError
from .progress import Progress
from .render.backend import Backend, FrameJob, LocalBackend, RenderPlan, default_plan
from .render.cache import Manifest, SceneInputs, file_digest, frame_key, source_key, storyboard_digest
from .render.povray import RenderSettings, RenderStats
from .storyboard.model import Storyboard

if TYPE_CHECKING:    # imported where needed: an unchanged re-render builds no frame
    from .scene.build import FrameBuilder

__all__ = ["QUALITIES", "POV_FILES", "frame_name", "write_atomic", "compile_frames", "render_settings",
           "render_frames", "RenderReport"]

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
                  builder: FrameBuilder | None = None, ready: Callable[[int], None] | None = None) -> RenderReport:
    """Compile then render ``frames`` (default: all) into ``out_dir/frame_NNNN.png``.

    jobs: cores to use (default all); plan: override the measured default plan;
    scheduler: a Dask scheduler address — frames go to that cluster instead;
    force: render even frames whose inputs are unchanged;
    progress: a :class:`Progress`, or its mode (``auto``, ``bar``, ``plain``, ``quiet``);
    assemble: write the animation outputs when every frame of the storyboard is
    rendered (with a ``frames`` subset they are skipped: a GIF made of some new
    and some stale frames would mislead); onion: also an onion-skin still of
    that many stages; pov_files: what to keep of each frame's scene once it is rendered
    (:data:`POV_FILES`); builder: the storyboard's frame builder, if one is at hand;
    ready: called with a frame before its scene is made -- a streamed render's wait for the
    frame's physics states, still being solved in another thread (``workspace.py``): it
    returns once they are, or raises where the solve failed.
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
                           pov_files=pov_files, builder=builder, ready=ready)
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
            start: float, pov_files: str = "keep", builder: FrameBuilder | None = None,
            ready: Callable[[int], None] | None = None) -> RenderReport:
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
        if ready is not None:
            ready(frame)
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
