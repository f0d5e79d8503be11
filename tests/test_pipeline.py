"""The render pipeline: streaming, assembly rules, local POV-Ray backends, progress, CLI."""

from __future__ import annotations

import io
import shutil
import sys
from pathlib import Path

import pytest

from povballoon import pipeline
from povballoon.cli import main
from povballoon.errors import RenderError
from povballoon.pipeline import render_frames
from povballoon.render import backend as backends
from povballoon.render.backend import LocalBackend, RenderPlan, default_plan
from povballoon.progress import Progress
from povballoon.render.povray import BatchJob, RenderSettings, render_batch, render_frame, strip_png_metadata
from povballoon.storyboard import load

from render_helpers import STRIP, FakeBackend


# --- streaming and assembly (no POV-Ray) -------------------------------------------------


def test_frames_stream_through_generation_and_rendering(tmp_path, monkeypatch):
    generated = []
    from povballoon.scene.build import FrameBuilder

    real = FrameBuilder.frame_pov

    def spy(self, frame):
        generated.append(frame)
        return real(self, frame)

    monkeypatch.setattr(FrameBuilder, "frame_pov", spy)
    backend = FakeBackend(ahead=2)
    render_frames(load(STRIP), tmp_path, backend=backend)
    assert generated == [1, 2, 3, 4, 5, 6]
    assert backend.max_ahead == 2                     # the backend pulls frames as it goes


def test_frames_subset_renders_them_but_makes_no_animation(tmp_path):
    messages = io.StringIO()
    backend = FakeBackend()
    report = render_frames(load(STRIP), tmp_path, [2, 5], backend=backend,
                           progress=Progress(2, mode="plain", stream=messages))
    assert backend.rendered == [2, 5] and not report.assembled
    assert sorted(p.name for p in tmp_path.glob("frame_*.png")) == ["frame_0002.png", "frame_0005.png"]
    assert not (tmp_path / "animation.gif").exists()
    assert "every frame is rendered" in messages.getvalue()
    # the whole storyboard later: the two are cached, the rest rendered, animations made
    backend = FakeBackend()
    report = render_frames(load(STRIP), tmp_path, backend=backend, onion=3)
    assert backend.rendered == [1, 3, 4, 6] and report.cached == [2, 5]
    assert {p.name for p in report.outputs} == {"animation.gif", "animation.mp4", "contact_sheet.png",
                                                "onion_skin.png"}


def test_default_plan_oversubscribes_one_thread_processes(monkeypatch):
    monkeypatch.setattr(backends, "available_cores", lambda: 8)
    plan = default_plan(3)
    assert (plan.cores, plan.processes, plan.threads) == (3, 3 * backends.PROCESSES_PER_CORE, 1)
    assert plan.batch == backends.DEFAULT_BATCH > 1                 # animation-mode batches
    assert default_plan().cores == 8
    assert default_plan(1000).cores == 8                           # never more cores than there are


# --- progress ---------------------------------------------------------------------------


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_progress_plain_prints_periodic_lines_and_a_last_one():
    out, clock = io.StringIO(), _Clock()
    progress = Progress(10, mode="plain", stream=out, interval=5.0, clock=clock)
    progress.add_cached(2)
    progress.started()
    for _ in range(4):
        clock.t += 2.0
        progress.add_rendered()
    progress.close()
    lines = out.getvalue().splitlines()
    # the first line once 5 s have passed; the ETA counts rendered frames only
    assert lines == ["povballoon: 5/10 frames (2 cached), 00:06 elapsed, ETA 00:10",
                     "povballoon: 6/10 frames (2 cached), 00:08 elapsed, ETA 00:08"]


def test_progress_quiet_prints_nothing_and_auto_picks_plain_off_a_terminal():
    out = io.StringIO()
    with Progress(3, mode="quiet", stream=out) as progress:
        progress.add_rendered(3)
        progress.message("hello")
    assert out.getvalue() == ""
    assert Progress(1, mode="auto", stream=io.StringIO()).mode == "plain"


def test_progress_bar_on_a_terminal_shows_cached_frames():
    class Tty(io.StringIO):
        def isatty(self):
            return True

    out = Tty()
    with Progress(4, mode="auto", stream=out) as progress:
        assert progress.mode == "bar"
        progress.add_cached(1)
        progress.started()
        progress.add_rendered(3)
    assert "4/4" in out.getvalue() and "1 cached" in out.getvalue()


def test_render_quiet_prints_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(pipeline, "LocalBackend", lambda plan: FakeBackend())
    assert main(["render", str(STRIP), "-o", str(tmp_path), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")
    assert (tmp_path / "animation.gif").is_file()


def test_render_without_dask_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)          # import fails
    assert main(["render", str(STRIP), "-o", str(tmp_path), "--scheduler", "tcp://localhost:1"]) == 2
    err = capsys.readouterr().err
    assert "pip install" in err and "dask" in err and "Traceback" not in err
    assert not list(tmp_path.iterdir())


# --- POV-Ray itself -------------------------------------------------------------------------


def test_png_metadata_stripping_keeps_pixels_drops_dates():
    import zlib

    def chunk(kind, data):
        return (len(data).to_bytes(4, "big") + kind + data
                + zlib.crc32(kind + data).to_bytes(4, "big"))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", bytes(13)) + chunk(b"tIME", bytes(7))
           + chunk(b"tEXt", b"Comment\0Render Date: today") + chunk(b"IDAT", b"xx") + chunk(b"IEND", b""))
    stripped = strip_png_metadata(png)
    assert b"tIME" not in stripped and b"Render Date" not in stripped
    assert stripped.endswith(chunk(b"IDAT", b"xx") + chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def strip_scenes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scenes")
    pipeline.compile_frames(load(STRIP), folder, [1, 2, 3])
    return folder


@pytest.mark.povray
def test_batch_mode_and_one_process_per_frame_give_the_same_bytes(strip_scenes, tmp_path):
    for name in ("scene.inc", "frame_0001.pov", "frame_0002.pov", "frame_0003.pov"):
        shutil.copy(strip_scenes / name, tmp_path / name)
    settings = RenderSettings(32, 24, 0.3, threads=1)
    singles = []
    for f in (1, 2, 3):
        render_frame(tmp_path / f"frame_{f:04d}.pov", tmp_path / f"one_{f}.png", settings, f)
        singles.append((tmp_path / f"one_{f}.png").read_bytes())
    done = []
    render_batch([BatchJob(f, tmp_path / f"frame_{f:04d}.pov", tmp_path / f"batch_{f}.png") for f in (1, 2, 3)],
                 RenderSettings(32, 24, 0.3, threads=2), lambda job, stats: done.append((job.frame, stats)))
    assert [f for f, _ in done] == [1, 2, 3]
    assert all(stats.parse_cpu > 0 for _, stats in done)
    assert [(tmp_path / f"batch_{f}.png").read_bytes() for f in (1, 2, 3)] == singles
    assert sorted(p.name for p in tmp_path.glob(".*")) == []                 # no master, no partials


@pytest.mark.povray
def test_batch_failure_names_the_frame_and_keeps_the_frames_before(strip_scenes, tmp_path):
    for name in ("scene.inc", "frame_0001.pov", "frame_0002.pov"):
        shutil.copy(strip_scenes / name, tmp_path / name)
    (tmp_path / "frame_0003.pov").write_text('#include "scene.inc"\nsphere { 0, 1 pigment { rgb 1 }\n')
    done = []
    with pytest.raises(RenderError) as info:
        render_batch([BatchJob(f, tmp_path / f"frame_{f:04d}.pov", tmp_path / f"frame_{f:04d}.png")
                      for f in (1, 2, 3)], RenderSettings(32, 24, None, threads=1),
                     lambda job, stats: done.append(job.frame))
    assert info.value.frame == 3 and "frame_0003.pov" in str(info.value)
    assert any("Parse Error" in line for line in info.value.povray_lines)
    assert done == [1, 2]
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["frame_0001.png", "frame_0002.png"]
    assert sorted(p.name for p in tmp_path.glob(".*")) == []


@pytest.mark.povray
@pytest.mark.parametrize("plan", [RenderPlan(cores=1, processes=2), RenderPlan(cores=2, processes=2, batch=3)],
                         ids=["processes", "batches"])
def test_local_backend_renders_and_caches(tmp_path, plan):
    board = load(STRIP)
    report = render_frames(board, tmp_path, backend=LocalBackend(plan))
    assert report.rendered == [1, 2, 3, 4, 5, 6] and report.assembled
    assert report.povray_cpu > 0 and all(s.stats.wall > 0 for s in report.stats)
    assert not list(tmp_path.glob(".*partial*")) and not list(tmp_path.glob(".batch_*"))
    again = render_frames(board, tmp_path, backend=LocalBackend(plan))
    assert again.rendered == [] and again.cached == [1, 2, 3, 4, 5, 6]


@pytest.mark.povray
def test_cli_render_jobs_one(tmp_path, capsys):
    assert main(["render", str(STRIP), "-o", str(tmp_path), "--jobs", "1", "--frames", "1-2"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("rendered 2 frame(s), 0 unchanged")
    assert "2/2 frames" in err                                         # plain progress off a terminal


def test_a_killed_runs_leftovers_are_swept_and_a_busy_folder_is_refused(tmp_path):
    from povballoon.atomic import folder_lock
    from povballoon.errors import RenderError
    from povballoon.pipeline import compile_frames
    from povballoon.storyboard import load

    sb = load(Path(__file__).parent / "fixtures" / "good" / "tiny.yaml")
    leftovers = [tmp_path / ".frame_0001.pov.abc123.tmp", tmp_path / ".frame_0002.partial.png",
                 tmp_path / ".batch_1a2b_0001.inc"]
    for path in leftovers:
        path.write_bytes(b"half")
    keep = tmp_path / "notes.txt"
    keep.write_text("mine")
    compile_frames(sb, tmp_path, [1])
    assert not any(p.exists() for p in leftovers)
    assert keep.read_text() == "mine" and (tmp_path / "frame_0001.pov").is_file()

    with folder_lock(tmp_path):
        with pytest.raises(RenderError, match="another povballoon run is writing to"):
            compile_frames(sb, tmp_path, [1])
