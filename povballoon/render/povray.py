"""The POV-Ray wrapper: argv lists, captured output, POV-Ray's own error lines.

``povray_path()`` tells whether POV-Ray is installed (tests use it to say why
they skip).  Two ways to run it:

* :func:`render_frame` renders one ``.pov`` to a PNG in one POV-Ray process;
* :func:`render_batch` renders several frames in one POV-Ray process, using
  its animation mode (``+KFI1 +KFFn``) on a small master scene that includes
  the n frame files in turn — POV-Ray's start-up and shut-down idle time
  (about 0.7 s of wall time per process) is then paid once per batch.

Either way a PNG is written under a hidden partial name, stripped of the
chunks that change from run to run (POV-Ray writes a ``tIME`` chunk and a
"Render Date" comment; without them the same scene gives the same bytes, so
PNGs can be compared and cached), and renamed when complete: an interrupted
render never leaves a file a later run would take as a finished frame.

:class:`ProcessSet` keeps the POV-Ray processes started by one render so they
can all be stopped when the user interrupts it.
"""

from __future__ import annotations

import functools
import os
import re
import secrets
import shutil
import struct
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from . import sandbox
from ..atomic import replace_durably
from ..errors import RenderError

#: POV-Ray's own CPU accounting, printed with +V after each frame
_CPU = re.compile(r"(Parse|Trace) Time:.*?\(([\d.]+) seconds\)\s*\n\s*using (\d+) thread\(s\) with ([\d.]+) CPU-seconds")
#: animation mode announces each frame with this line (the index counts from 1)
_FRAME_START = re.compile(r"^Rendering frame (\d+) of (\d+)")
#: names a batch master may include (our own frame files; never storyboard text)
_SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\Z")

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG chunks that differ between two renders of the same scene
_VOLATILE_CHUNKS = {b"tIME", b"tEXt", b"zTXt", b"iTXt"}


def povray_path() -> str | None:
    """The povray binary on PATH (``POVBALLOON_POVRAY`` overrides), or None."""
    override = os.environ.get("POVBALLOON_POVRAY")
    if override:
        return override if shutil.which(override) else None
    return shutil.which("povray")


@functools.lru_cache(maxsize=4)
def _version_of(exe: str) -> str:
    proc = subprocess.run([exe, "--version"], capture_output=True, text=True, env=_env())
    for line in (proc.stdout + proc.stderr).splitlines():
        if line.startswith("POV-Ray"):
            return line.strip()
    return "POV-Ray (unknown version)"


def povray_executable() -> str:
    """The povray binary, or a RenderError saying how to install it."""
    return _require()


def povray_version() -> str:
    """POV-Ray's version line (part of the render cache key)."""
    return _version_of(_require())


@dataclass(frozen=True)
class RenderSettings:
    width: int
    height: int
    antialias: float | None
    threads: int | None = None          # None: POV-Ray's default (all cores)
    quality: int = 9

    def image_options(self) -> list[str]:
        """The options that decide the picture (everything but file names and threads)."""
        opts = [f"+W{self.width}", f"+H{self.height}", "+FN8", "-D", "-P", "+V", f"+Q{self.quality}",
                "Output_Alpha=off", "-GP"]
        if self.antialias is None:
            opts.append("-A")
        else:
            opts += [f"+A{self.antialias:g}", "+AM2", "+R3"]
        return opts

    def thread_options(self) -> list[str]:
        return [f"+WT{self.threads}"] if self.threads else []


@dataclass(frozen=True)
class RenderStats:
    """What POV-Ray reported for one frame (CPU seconds) and the wall time it took."""

    parse_cpu: float
    trace_cpu: float
    wall: float

    @property
    def cpu(self) -> float:
        return self.parse_cpu + self.trace_cpu


def _require() -> str:
    exe = povray_path()
    if exe is None:
        raise RenderError(
            "POV-Ray is not installed (looked for 'povray' on PATH); "
            "install it with: sudo apt-get install povray"
        )
    return exe


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("HOME", "/nonexistent")
    return env


def povray_argv(exe: str, pov: Path, png: Path, settings: RenderSettings) -> list[str]:
    return [exe, f"+I{pov.name}", f"+O{png.name}", *settings.image_options(), *settings.thread_options()]


def batch_argv(exe: str, master: Path, prefix: str, n: int, settings: RenderSettings) -> list[str]:
    """Animation mode over frames 1..n of ``master``; outputs ``prefix<k>.png``."""
    return [exe, f"+I{master.name}", f"+O{prefix}", *settings.image_options(),
            *settings.thread_options(), "+KFI1", f"+KFF{n}"]


def povray_error_lines(output: str) -> tuple[str, ...]:
    """The lines of POV-Ray's output that say what went wrong."""
    lines = output.splitlines()
    for i, line in enumerate(lines):
        if "Parse Error" in line or "Fatal error" in line or "Error:" in line:
            return tuple(x.strip() for x in lines[i:i + 6] if x.strip())
    tail = [x.strip() for x in lines[-8:] if x.strip()]
    return tuple(tail)


def parse_stats(output: str, wall: float) -> RenderStats:
    parse = trace = 0.0
    for kind, _secs, _threads, cpu in _CPU.findall(output):
        if kind == "Parse":
            parse = float(cpu)
        else:
            trace = float(cpu)
    return RenderStats(parse, trace, wall)


# --- PNG finishing ------------------------------------------------------------


def png_complete(data: bytes) -> bool:
    return data.startswith(_PNG_SIGNATURE) and data[-12:-8] == b"\0\0\0\0" and data[-8:-4] == b"IEND"


def strip_png_metadata(data: bytes) -> bytes:
    """``data`` without its time and text chunks (render date, platform, compiler).

    Only whole chunks are dropped; the pixels (IDAT) are untouched.
    """
    if not data.startswith(_PNG_SIGNATURE):
        raise ValueError("not a PNG file")
    out = [_PNG_SIGNATURE]
    i = len(_PNG_SIGNATURE)
    while i + 12 <= len(data):
        (length,) = struct.unpack(">I", data[i:i + 4])
        kind = data[i + 4:i + 8]
        end = i + 12 + length
        if kind not in _VOLATILE_CHUNKS:
            out.append(data[i:end])
        i = end
    return b"".join(out)


def finish_png(partial: Path, png: Path) -> None:
    """Strip ``partial`` of volatile chunks and rename it to ``png``."""
    data = partial.read_bytes()
    partial.write_bytes(strip_png_metadata(data))
    replace_durably(partial, png)


# --- processes ------------------------------------------------------------------


class ProcessSet:
    """The POV-Ray processes of one render, so an interrupt can stop them all."""

    def __init__(self) -> None:
        self._live: set[subprocess.Popen] = set()
        self._lock = threading.Lock()
        self.cancelled = False

    def start(self, argv: list[str], cwd: Path) -> subprocess.Popen:
        with self._lock:
            if self.cancelled:
                raise RenderError("render cancelled")
            argv, env = sandbox.wrap(argv, cwd, _env())     # file I/O only in cwd (povballoon/sandbox.py)
            try:
                proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, text=True, errors="replace", env=env)
            except OSError as exc:
                raise RenderError(f"could not run POV-Ray: {exc}") from None
            self._live.add(proc)
            return proc

    def done(self, proc: subprocess.Popen) -> None:
        with self._lock:
            self._live.discard(proc)

    def terminate_all(self) -> None:
        """Stop every running POV-Ray process of this set (and refuse new ones)."""
        with self._lock:
            self.cancelled = True
            live = list(self._live)
        for proc in live:
            if proc.poll() is None:
                proc.terminate()
        for proc in live:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()


def _run(argv: list[str], cwd: Path, processes: ProcessSet | None,
         on_line: Callable[[str], None] | None = None) -> tuple[int, str]:
    """Run POV-Ray, feeding each output line to ``on_line``; (exit status, output)."""
    processes = processes if processes is not None else ProcessSet()
    proc = processes.start(argv, cwd)
    lines: list[str] = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if on_line is not None:
                on_line(line)
        returncode = proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        processes.done(proc)
    return returncode, "".join(lines)


def render_frame(pov: Path, png: Path, settings: RenderSettings, frame: int | None = None,
                 processes: ProcessSet | None = None) -> RenderStats:
    """Render ``pov`` to ``png`` (same folder) in one POV-Ray process; atomic; raises RenderError."""
    exe = _require()
    pov = Path(pov)
    png = Path(png)
    partial = png.with_name(f".{png.stem}.partial.png")
    argv = povray_argv(exe, pov, partial, settings)
    start = time.perf_counter()
    try:
        returncode, output = _run(argv, pov.parent, processes)
    except RenderError as err:
        partial.unlink(missing_ok=True)
        raise RenderError(str(err), frame=frame, pov_path=pov) from None
    wall = time.perf_counter() - start
    if returncode != 0 or not partial.is_file():
        partial.unlink(missing_ok=True)
        if processes is not None and processes.cancelled:
            raise RenderError("render cancelled", frame=frame, pov_path=pov)
        raise RenderError(f"POV-Ray failed (exit status {returncode})", frame=frame,
                          pov_path=pov, povray_lines=povray_error_lines(output))
    finish_png(partial, png)
    return parse_stats(output, wall)


@dataclass(frozen=True)
class BatchJob:
    """One frame of a batch: its number, scene and PNG (all in one folder)."""

    frame: int
    pov: Path
    png: Path


def _master_text(jobs: Sequence[BatchJob]) -> str:
    names = [job.pov.name for job in jobs]
    for name in names:
        if not _SAFE_NAME.match(name):
            raise ValueError(f"unsafe scene file name for a batch: {name!r}")
    listing = ",\n  ".join(f'"{name}"' for name in names)
    return ("// povballoon render batch: animation frame k renders scene k of this list.\n"
            "// Generated; deleted when the batch ends.\n"
            f"#declare Povballoon_Scenes = array[{len(names)}] {{\n  {listing}\n}};\n"
            "#include Povballoon_Scenes[frame_number - 1]\n")


def render_batch(jobs: Sequence[BatchJob], settings: RenderSettings,
                 on_frame: Callable[[BatchJob, RenderStats], None],
                 processes: ProcessSet | None = None) -> None:
    """Render ``jobs`` in one POV-Ray process (animation mode).

    ``on_frame(job, stats)`` is called, from this thread, as soon as each frame's
    PNG is in place — frames finished before a failure are kept.  Raises
    RenderError naming the frame that failed.
    """
    if not jobs:
        return
    if len(jobs) == 1:
        job = jobs[0]
        on_frame(job, render_frame(job.pov, job.png, settings, job.frame, processes))
        return
    exe = _require()
    folder = jobs[0].pov.parent
    if any(job.pov.parent != folder or job.png.parent != folder for job in jobs):
        raise ValueError("a batch renders scenes of one folder into that folder")
    token = secrets.token_hex(4)
    master = folder / f".batch_{token}.pov"
    prefix = f".batch_{token}_"
    master.write_text(_master_text(jobs), encoding="ascii")

    def partial_of(k: int) -> Path | None:
        # POV-Ray pads the frame number to the digits of the final frame
        for path in folder.glob(f"{prefix}*.png"):
            suffix = path.stem[len(prefix):]
            if suffix.isdigit() and int(suffix) == k:
                return path
        return None

    state = {"current": 0, "start": time.perf_counter(), "chunk": []}
    finished: set[int] = set()

    def finish(k: int, text: str) -> None:
        partial = partial_of(k)
        if partial is None or not png_complete(partial.read_bytes()):
            return                                   # retried when the process has ended
        job = jobs[k - 1]
        now = time.perf_counter()
        stats = parse_stats(text, now - state["start"])
        state["start"] = now
        finish_png(partial, job.png)
        finished.add(k)
        on_frame(job, stats)

    def on_line(line: str) -> None:
        m = _FRAME_START.match(line)
        if m:
            k = int(m.group(1))
            if k != state["current"]:
                if state["current"]:
                    finish(state["current"], "".join(state["chunk"]))
                state["current"], state["chunk"] = k, []
        state["chunk"].append(line)

    argv = batch_argv(exe, master, prefix, len(jobs), settings)
    try:
        returncode, output = _run(argv, folder, processes, on_line)
        if returncode == 0 and state["current"] and state["current"] not in finished:
            finish(state["current"], "".join(state["chunk"]))
        missing = [k for k in range(1, len(jobs) + 1) if k not in finished]
        if missing:
            k = missing[0]
            job = jobs[k - 1]
            if processes is not None and processes.cancelled:
                raise RenderError("render cancelled", frame=job.frame, pov_path=job.pov)
            lines = povray_error_lines("".join(state["chunk"]) if state["current"] == k else output)
            raise RenderError(f"POV-Ray failed (exit status {returncode})", frame=job.frame,
                              pov_path=job.pov, povray_lines=lines)
    finally:
        master.unlink(missing_ok=True)
        for path in folder.glob(f"{prefix}*.png"):
            path.unlink(missing_ok=True)
