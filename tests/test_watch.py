"""``povballoon render --watch``: a save re-renders the frames it changed, and only those."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from povballoon.editor.watch import watch

FIXTURES = Path(__file__).resolve().parent / "fixtures"


def _wait_for(proc: subprocess.Popen, lines: list[str], needle: str, timeout: float = 60.0) -> None:
    """Read proc's stdout lines (into ``lines``) until one contains ``needle``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if needle in line:
            return
    raise AssertionError(f"no {needle!r} in {lines!r}")


@pytest.mark.povray
def test_watch_rerenders_changed_frames_on_save_and_stops_on_sigterm(tmp_path):
    spec = tmp_path / "tiny.yaml"
    shutil.copy(FIXTURES / "good" / "tiny.yaml", spec)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "povballoon", "render", str(spec), "-o", str(out),
                             "--watch", "--quality", "preview", "--jobs", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    try:
        _wait_for(proc, lines, "rendered 3 frame(s), 0 unchanged")
        first = {p.name: p.stat().st_mtime_ns for p in out.glob("frame_*.png")}
        assert sorted(first) == ["frame_0001.png", "frame_0002.png", "frame_0003.png"]
        # frame 1 is at pressure 0 either way; frames 2 and 3 change
        text = spec.read_text()
        spec.write_text(text.replace("pressure: [0, 0.6]", "pressure: [0, 0.3]"))
        _wait_for(proc, lines, "rendered 2 frame(s), 1 unchanged")
        now = {p.name: p.stat().st_mtime_ns for p in out.glob("frame_*.png")}
        assert now["frame_0001.png"] == first["frame_0001.png"]
        assert now["frame_0002.png"] != first["frame_0002.png"]
        # a broken save prints the loader's message and keeps watching
        spec.write_text(text.replace("pressure: [0, 0.6]", "pressure: [0, 7]"))
        time.sleep(1.5)
        spec.write_text(text)
        _wait_for(proc, lines, "rendered 2 frame(s), 1 unchanged")
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            rest, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            rest, err = proc.communicate()
    assert proc.returncode == 0, err
    assert "timeline[0].pressure" in err and "Traceback" not in err
    assert err.rstrip().endswith("povballoon: stopped watching")


def test_watch_calls_again_only_when_the_content_changes(tmp_path):
    spec = tmp_path / "tiny.yaml"
    shutil.copy(FIXTURES / "good" / "tiny.yaml", spec)
    seen = []
    steps = iter(range(1000))

    def stop() -> bool:
        n = next(steps)
        if n == 3:
            spec.write_text(spec.read_text())                  # touched, same bytes: nothing to do
        if n == 6:
            spec.write_text(spec.read_text().replace("title: tiny", "title: tinier"))
        return n >= 9

    import io
    err = io.StringIO()
    from povballoon.storyboard import load
    assert watch(str(spec), lambda: load(spec), lambda sb: seen.append(sb.title), poll=0.01, stop=stop, err=err) == 0
    assert seen == ["tiny", "tinier"]
