"""Nothing lost (issue 6, part 4): a render killed mid-frame leaves nothing a later
run takes as done, and the next run produces byte-identical PNGs; a failing
POV-Ray names the frame, the ``.pov`` and its own error lines, exits non-zero
and keeps the good frames.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from povballoon.render.povray import png_complete

TINY = Path(__file__).parent / "fixtures" / "good" / "tiny.yaml"
PNGS = [f"frame_{i:04d}.png" for i in (1, 2, 3, 4)]


def slow_storyboard(tmp_path: Path) -> Path:
    """tiny.yaml, 4 frames of about a second each (antialiased, finer mesh)."""
    text = TINY.read_text(encoding="utf-8")
    text = text.replace("output: {width: 32, height: 24, frames: 3, fps: 12, antialias: null}",
                        "output: {width: 160, height: 120, frames: 4, fps: 12, antialias: 0.05}")
    text = text.replace("around: 12, along: 8", "around: 48, along: 32").replace("frames: [1, 3]", "frames: [1, 4]")
    assert "frames: 4" in text and "around: 48" in text
    spec = tmp_path / "slow.yaml"
    spec.write_text(text, encoding="utf-8")
    return spec


@pytest.fixture(scope="module")
def slow_clean(tmp_path_factory) -> tuple[Path, Path]:
    """The slow storyboard and a clean, uninterrupted render of it (shared)."""
    folder = tmp_path_factory.mktemp("slow")
    spec = slow_storyboard(folder)
    clean = folder / "clean"
    assert povballoon("render", str(spec), "-o", str(clean), "--jobs", "1", "--quiet").returncode == 0
    return spec, clean


@pytest.fixture(scope="module")
def tiny_rendered(tmp_path_factory) -> Path:
    """tiny.yaml rendered once (copied by the tests that change it)."""
    out = tmp_path_factory.mktemp("tiny") / "out"
    assert povballoon("render", str(TINY), "-o", str(out), "--jobs", "1", "--quiet").returncode == 0
    return out


def povballoon(*args: str, env: dict | None = None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "povballoon", *args], capture_output=True, text=True,
                          env=env, timeout=300, **kw)


def children(pid: int) -> list[int]:
    """Direct child processes of ``pid`` (any thread)."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def png_bytes(folder: Path) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in PNGS}


@pytest.mark.povray
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_a_render_killed_mid_frame_resumes_to_byte_identical_pngs(tmp_path, slow_clean, sig):
    spec, clean = slow_clean
    killed = tmp_path / "killed"

    # a test run started in the background by a shell inherits SIGINT ignored, and Python
    # keeps an inherited SIG_IGN: give the render the default disposition, as a terminal would
    proc = subprocess.Popen([sys.executable, "-m", "povballoon", "render", str(spec), "-o", str(killed),
                             "--jobs", "1", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    povrays: set[int] = set()
    deadline = time.monotonic() + 120
    try:
        # kill once the first frame is finished and the next one's POV-Ray is mid-frame (on a
        # loaded machine a poll may fall between one POV-Ray's exit and the next one's start)
        running: list[int] = []
        while not (running and any((killed / name).exists() for name in PNGS)):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no frame finished in 120 s"
            povrays.update(children(proc.pid))
            running = [p for p in povrays if alive(p)]
            time.sleep(0.01)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert running, "no POV-Ray was running when the render was stopped"
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    else:
        assert proc.returncode == -signal.SIGKILL

    # POV-Ray does not outlive povballoon (the sandbox launcher's PR_SET_PDEATHSIG)
    stop = time.monotonic() + 10
    while any(alive(p) for p in povrays) and time.monotonic() < stop:
        time.sleep(0.05)
    leftover = [p for p in povrays if alive(p)]
    for p in leftover:                               # ours: clean up before failing
        os.kill(p, signal.SIGKILL)
    assert not leftover, "POV-Ray processes outlived the killed render"

    done = [name for name in PNGS if (killed / name).exists()]
    assert 1 <= len(done) < len(PNGS), done          # stopped part way
    for name in done:                                # whatever has a final name is complete
        assert png_complete((killed / name).read_bytes()), name
    assert not (killed / "animation.gif").exists() and not (killed / "animation.mp4").exists()

    again = povballoon("render", str(spec), "-o", str(killed), "--jobs", "1")
    assert again.returncode == 0, again.stderr
    assert png_bytes(killed) == png_bytes(clean)
    unchanged = int(re.search(r"(\d+) unchanged", again.stdout).group(1))
    assert unchanged <= len(done)                    # nothing is taken as done that was not
    # (a frame finished after the last manifest save -- after a SIGKILL, or just before
    # an interrupt -- has no record yet and is simply rendered again)
    hidden = sorted(p.name for p in killed.iterdir() if p.name.startswith("."))
    assert hidden == [], hidden                       # no partial files left behind
    for name in ("animation.gif", "animation.mp4", "contact_sheet.png"):
        assert (killed / name).read_bytes() == (clean / name).read_bytes(), name


@pytest.mark.povray
def test_a_half_written_png_left_under_a_final_name_is_rendered_again(tmp_path, tiny_rendered):
    """Belt and braces: even a truncated frame_NNNN.png (not made by povballoon: our writes
    go through a temporary name) and a stale partial are not taken as done."""
    out = tmp_path / "out"
    shutil.copytree(tiny_rendered, out)
    good = (out / "frame_0002.png").read_bytes()
    (out / "frame_0002.png").write_bytes(good[: len(good) // 2])
    (out / ".frame_0003.partial.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    again = povballoon("render", str(TINY), "-o", str(out), "--jobs", "1")
    assert again.returncode == 0, again.stderr
    assert (out / "frame_0002.png").read_bytes() == good
    assert "rendered 1 frame(s), 2 unchanged" in again.stdout


# --- a failing POV-Ray -------------------------------------------------------------------

FAKE = """\
#!/bin/sh
# povballoon test: POV-Ray that fails on frame_0002.pov, and is the real one otherwise
for arg in "$@"; do
  case "$arg" in
    +Iframe_0002.pov) {mode} ;;
  esac
done
exec {real} "$@"
"""

MODES = {
    "parse error": ('echo "File \'frame_0002.pov\' line 7: Parse Error: Expected \'object\', } found instead"; '
                    'echo "Fatal error in parser: Cannot parse input."; echo "Render failed"; exit 1'),
    "crash": 'echo "POV-Ray: segmentation fault in the trace"; exit 139',
    "signal": "kill -SEGV $$",
}


def fake_povray(tmp_path: Path, mode: str) -> Path:
    from povballoon.render.povray import povray_path
    real = povray_path()
    script = tmp_path / "bin" / "povray"
    script.parent.mkdir()
    script.write_text(FAKE.format(mode=MODES[mode], real=real))
    script.chmod(0o755)
    return script


@pytest.mark.povray
@pytest.mark.parametrize("mode", sorted(MODES))
def test_a_failing_povray_names_the_frame_pov_and_its_lines_and_keeps_good_frames(tmp_path, tiny_rendered, mode):
    out = tmp_path / "out"
    shutil.copytree(tiny_rendered, out)
    before = png_bytes_of(out)
    # the storyboard changes (so every frame must be rendered again); POV-Ray fails on frame 2
    spec = tmp_path / "tiny2.yaml"
    spec.write_text(TINY.read_text(encoding="utf-8").replace("color: [0.2, 0.6, 0.9]", "color: [0.3, 0.6, 0.9]"),
                    encoding="utf-8")
    env = dict(os.environ, POVBALLOON_POVRAY=str(fake_povray(tmp_path, mode)))
    proc = povballoon("render", str(spec), "-o", str(out), "--jobs", "1", env=env)
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    err = proc.stderr
    assert "Traceback" not in err
    head = next(line for line in err.splitlines() if line.startswith("povballoon: frame 2: "))
    assert str(out / "frame_0002.pov") in head and "POV-Ray failed (exit status" in head
    if mode == "parse error":
        assert "povray: File 'frame_0002.pov' line 7: Parse Error: Expected 'object', } found instead" in err
    elif mode == "crash":
        assert "exit status 139" in head and "povray: POV-Ray: segmentation fault in the trace" in err
    else:
        assert "exit status -11" in head
    # the good frames are all there: the old frame 2, and frames 1 and 3 old or new but whole
    assert (out / "frame_0002.png").read_bytes() == before["frame_0002.png"]
    for name in ("frame_0001.png", "frame_0003.png"):
        assert png_complete((out / name).read_bytes())
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    if mode == "crash":             # and with a working POV-Ray the same command finishes
        assert povballoon("render", str(spec), "-o", str(out), "--jobs", "1", "--quiet").returncode == 0


def png_bytes_of(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.glob("frame_*.png")}


def test_a_missing_povray_is_one_clear_message_and_nothing_rendered(tmp_path):
    env = dict(os.environ, POVBALLOON_POVRAY=str(tmp_path / "no-such-povray"))
    proc = povballoon("render", str(TINY), "-o", str(tmp_path / "out"), "--jobs", "1", env=env)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "POV-Ray is not installed" in proc.stderr and "apt-get install povray" in proc.stderr
    assert not list((tmp_path / "out").glob("*.png")) if (tmp_path / "out").exists() else True
