"""A render streams (issue 20 item 4): each frame is rendered as soon as its physics states
exist, while the later ones are still solved (workspace.py), into a staging folder committed
into the output only once every state is solved; a solve that fails after frames were
rendered leaves the output folder as it was (exit 2), and the scenes are the bytes a render
that solved everything first writes."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import threading

import pytest
from PIL import Image

from povballoon.errors import RenderError, SolveError
from povballoon.pipeline import compile_frames
from povballoon.render.povray import RenderStats
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads
from povballoon.workspace import Workspace

from test_physics_downstream import spec

#: a small round balloon blown over frames 1-4 of six (tests/test_physics_downstream.py's)
BLOWN = spec(frames=6, volume=4)
#: a Gent skin that locks on the way: frame 1 is at rest, a later one cannot be reached (and says so)
LOCKS = spec(frames=6, volume=3).replace("model: neo-hookean", "model: gent, jm: 0.5")


def _png() -> bytes:
    buffer = io.BytesIO()
    Image.new("RGB", (1, 1), (200, 30, 30)).save(buffer, "PNG")
    return buffer.getvalue()


class Recorder:
    """A backend that renders nothing: it writes a 1-pixel PNG for each frame it is handed and
    records the order of events in ``log`` (shared with the solve's listener)."""

    threads = 1
    fail_at: int | None = None          # a frame whose 'POV-Ray' fails

    def __init__(self, log: list, out, rendered: threading.Event):
        self.log, self.out, self.rendered = log, out, rendered

    def povray_version(self, manifest=None) -> str:
        return "recorder 1"

    def describe(self) -> str:
        return "recorder"

    def run(self, jobs, settings, on_done, on_start, expected=None) -> None:
        for job in jobs:
            on_start()
            self.log.append(("render", job.frame, (self.out / job.png.name).exists()))
            self.rendered.set()
            if job.frame == self.fail_at:
                raise RenderError("POV-Ray failed (exit 1)", frame=job.frame, pov_path=job.pov)
            job.png.write_bytes(_png())
            on_done(job, RenderStats(0.0, 0.0, 0.0))


def _streamed(tmp_path, text: str, monkeypatch):
    """A workspace on ``text`` with output folder tmp/out, a Recorder backend, and a listener
    that logs each equilibrium solved -- and holds the solve of the last frame until a frame
    has been handed to the backend (at most a minute: a render that solves everything first
    then logs it late, and the test says so)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    out = tmp_path / "out"
    ws = Workspace(out_dir=out)
    ws.use(loads(text))
    log: list = []
    rendered = threading.Event()
    last = ws.storyboard.output.frames

    def on_event(event) -> None:
        if event.name == "equilibria" and event.kind == "step" and event.index == last:
            rendered.wait(timeout=60.0)
        if event.name == "equilibria" and event.kind == "stepped":
            log.append(("solved", event.index))
    ws.listeners.append(on_event)
    return ws, out, log, Recorder(log, out, rendered)


def test_frames_render_while_later_states_are_solved_and_land_only_at_the_end(tmp_path, monkeypatch):
    ws, out, log, backend = _streamed(tmp_path, BLOWN, monkeypatch)
    report = ws.render(backend=backend, assemble=False)
    assert report.rendered == [1, 2, 3, 4, 5, 6]
    first_render = next(i for i, e in enumerate(log) if e[0] == "render")
    assert log[first_render] == ("render", 1, False)           # handed over, not yet in the output
    assert first_render < log.index(("solved", 6))             # before the last state was solved
    assert [e[1] for e in log if e[0] == "solved"] == [1, 2, 3, 4, 5, 6]
    assert all(not seen for kind, *rest in log if kind == "render" for seen in rest[1:])
    # committed: every frame in the output, none left aside, the report's paths the output's
    names = sorted(p.name for p in out.iterdir())
    assert [n for n in names if n.startswith("frame_")] == [f"frame_{f:04d}{s}" for f in range(1, 7)
                                                           for s in (".png", ".pov")]
    assert not any(n.startswith(".povballoon") for n in names)
    assert report.pngs == [out / f"frame_{f:04d}.png" for f in range(1, 7)]
    # the scenes are the bytes of a compile that solved every frame first
    fresh = tmp_path / "fresh"
    compile_frames(ws.storyboard, fresh, list(range(1, 7)), FrameBuilder(ws.storyboard))
    for f in range(1, 7):
        name = f"frame_{f:04d}.pov"
        assert (out / name).read_bytes() == (fresh / name).read_bytes(), name
    # a second render: everything known, nothing solved or rendered, no staging
    again = ws.render(backend=backend, assemble=False)
    assert again.rendered == [] and again.cached == [1, 2, 3, 4, 5, 6]


def test_a_solve_that_fails_after_frames_were_rendered_writes_nothing(tmp_path, monkeypatch):
    ws, out, log, backend = _streamed(tmp_path, LOCKS, monkeypatch)
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(SolveError) as failed:
        ws.render(backend=backend, assemble=False)
    assert failed.value.path == "timeline[0].volume" and "Gent" in str(failed.value)
    assert ("render", 1, False) in log                          # frames were rendered meanwhile
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]   # and the folder is as it was


def test_a_render_povray_fails_mid_stream_keeps_the_frames_it_finished(tmp_path, monkeypatch):
    """Not a solve's failure: as when the states are solved first, the frames rendered before
    the failing one are kept (committed with their manifest), for the next run to go on from."""
    ws, out, log, backend = _streamed(tmp_path, BLOWN, monkeypatch)
    backend.fail_at = 3
    with pytest.raises(RenderError):
        ws.render(backend=backend, assemble=False)
    names = {p.name for p in out.iterdir()}
    assert {"frame_0001.png", "frame_0002.png", "povballoon-manifest.json"} <= names
    assert "frame_0003.png" not in names and not any(n.startswith(".povballoon") for n in names)
    backend.fail_at = None
    again = ws.render(backend=backend, assemble=False)
    assert again.cached == [1, 2] and again.rendered == [3, 4, 5, 6]


@pytest.mark.povray
def test_render_of_a_membrane_that_fails_late_exits_2_and_writes_nothing(tmp_path):
    spec = tmp_path / "locks.yaml"
    spec.write_text(LOCKS)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "povballoon", "render", str(spec), "-o", str(out), "--quiet"],
                          capture_output=True, text=True, env=dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache")))
    assert proc.returncode == 2, proc.stderr
    [line] = proc.stderr.strip().splitlines()
    assert line.startswith(f"{spec}:") and ": timeline[0].volume: " in line
    assert not out.exists() or not any(out.iterdir())
