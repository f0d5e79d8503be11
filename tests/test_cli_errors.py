"""Every mistake on the command line ends in one clear message (issue 6, part 1).

Storyboard problems print ``FILE:LINE:COL: key.path: message (expected ...)``;
problems with the command's own arguments (which have no line in a file) print
``povballoon: --option: message (expected ...)``.  Both exit with status 2,
print no traceback and write nothing.  A write the machine refuses half way
(disk full) is a one-line message with status 1.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from povballoon import cli

TINY = Path(__file__).parent / "fixtures" / "good" / "tiny.yaml"


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def run(capsys, *argv: str) -> tuple[int, str]:
    code = cli.main(list(argv))
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return code, captured.err


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(TINY.read_text(encoding="utf-8"), encoding="utf-8")
    return path


# --- the storyboard file itself -------------------------------------------------------


def test_a_missing_spec_file(tmp_path, capsys):
    code, err = run(capsys, "check", str(tmp_path / "nope.yaml"))
    assert code == 2 and err == f"{tmp_path / 'nope.yaml'}: cannot read the storyboard: No such file or directory\n"


def test_a_folder_as_spec(tmp_path, capsys):
    code, err = run(capsys, "compile", str(tmp_path), "-o", str(tmp_path / "out"))
    assert code == 2 and err == f"{tmp_path}: cannot read the storyboard: is a folder (expected a YAML file)\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "/dev/null"])
def test_a_device_or_pipe_as_spec_is_refused_without_reading_it(tmp_path, capsys, special):
    path = tmp_path / "pipe.yaml"
    if special == "fifo":
        os.mkfifo(path)                   # opening it for reading would wait for a writer
    else:
        path = Path(special)              # /dev/zero would never end
    code, err = run(capsys, "check", str(path))
    assert code == 2
    assert err == f"{path}: cannot read the storyboard: not a regular file (expected a YAML file)\n"


def test_an_unreadable_spec(spec, capsys, monkeypatch):
    real_open = os.open

    def refuse(path, *args, **kw):
        if Path(path) == spec:
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, *args, **kw)

    monkeypatch.setattr(os, "open", refuse)       # root reads everything: pretend
    code, err = run(capsys, "check", str(spec))
    assert code == 2 and err == f"{spec}: cannot read the storyboard: Permission denied\n"


def test_a_bad_storyboard_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.read_text(encoding="utf-8").replace("frames: 3", "frames: 0"), encoding="utf-8")
    for command in ("compile", "render"):
        code, err = run(capsys, command, str(bad), "-o", str(tmp_path / "out"))
        assert code == 2 and err.startswith(f"{bad}:4:")
        assert "output.frames: must be in [1, 100000] (got 0)" in err
    code, err = run(capsys, "export-mesh", str(bad), "--frame", "1", "--balloon", "ball", "-o", str(tmp_path / "m.obj"))
    assert code == 2
    assert listing(tmp_path) == ["bad.yaml"]


# --- --frames, --frame, --balloon, --jobs ----------------------------------------------------


@pytest.mark.parametrize("frames, message", [
    ("x", "--frames: cannot read 'x' (expected frame numbers, e.g. 1-10,20)"),
    ("", "--frames: cannot read '' (expected frame numbers, e.g. 1-10,20)"),
    ("1,,2", "--frames: cannot read '' (expected frame numbers, e.g. 1-10,20)"),
    ("-3", "--frames: cannot read '-3' (expected frame numbers, e.g. 1-10,20)"),
    ("1.5", "--frames: cannot read '1.5' (expected frame numbers, e.g. 1-10,20)"),
    ("1-2-3", "--frames: cannot read '1-2-3' (expected frame numbers, e.g. 1-10,20)"),
    ("99999999999999999999", "--frames: cannot read '99999999999999999999' (expected frame numbers, e.g. 1-10,20)"),
    ("0", "--frames: '0' is outside the storyboard's frames (expected frames within 1-3)"),
    ("2-9", "--frames: '2-9' is outside the storyboard's frames (expected frames within 1-3)"),
    ("3-1", "--frames: reversed range '3-1' (expected first <= last)"),
])
def test_bad_frames(spec, tmp_path, capsys, frames, message):
    for command in ("compile", "render"):
        code, err = run(capsys, command, str(spec), "-o", str(tmp_path / "out"), "--frames", frames)
        assert code == 2 and err == f"povballoon: {message}\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("frame", ["0", "4", "-1", "1000000"])
def test_export_mesh_frame_out_of_range(spec, tmp_path, capsys, frame):
    code, err = run(capsys, "export-mesh", str(spec), "--frame", frame, "--balloon", "ball", "-o", str(tmp_path / "m.obj"))
    assert code == 2
    assert err == f"povballoon: --frame: {frame} is outside the storyboard's frames (expected 1-3)\n"
    assert not (tmp_path / "m.obj").exists()


def test_export_mesh_frame_not_a_number(spec, tmp_path, capsys):
    with pytest.raises(SystemExit) as info:                  # argparse: usage and status 2
        cli.main(["export-mesh", str(spec), "--frame", "one", "--balloon", "ball", "-o", str(tmp_path / "m.obj")])
    assert info.value.code == 2
    assert "--frame: invalid int value: 'one'" in capsys.readouterr().err


@pytest.mark.parametrize("name, hint", [("bal", "(did you mean 'ball'?)"), ("zzz", "(expected one of: ball)")])
def test_export_mesh_unknown_balloon(spec, tmp_path, capsys, name, hint):
    code, err = run(capsys, "export-mesh", str(spec), "--frame", "1", "--balloon", name, "-o", str(tmp_path / "m.obj"))
    assert code == 2 and err == f"povballoon: --balloon: no balloon '{name}' {hint}\n"
    assert not (tmp_path / "m.obj").exists()


def test_jobs_must_be_positive(spec, tmp_path, capsys):
    code, err = run(capsys, "render", str(spec), "-o", str(tmp_path / "out"), "--jobs", "0")
    assert code == 2 and err == "povballoon: --jobs: must be >= 1\n"


# --- the output path ----------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["compile", "render"])
def test_output_folder_that_is_a_file(spec, tmp_path, capsys, command):
    target = tmp_path / "taken"
    target.write_text("mine")
    code, err = run(capsys, command, str(spec), "-o", str(target))
    assert code == 2
    assert err == (f"povballoon: -o: '{target}' is a file (expected a folder for the frames; "
                   "it is created if missing)\n")
    assert target.read_text() == "mine" and listing(tmp_path) == ["spec.yaml", "taken"]


def test_output_folder_below_a_file(spec, tmp_path, capsys):
    (tmp_path / "taken").write_text("mine")
    code, err = run(capsys, "compile", str(spec), "-o", str(tmp_path / "taken" / "out"))
    assert code == 2
    assert err == (f"povballoon: -o: cannot create '{tmp_path / 'taken' / 'out'}': "
                   f"'{tmp_path / 'taken'}' is a file (expected a folder)\n")


def test_output_folder_where_nothing_can_be_created(spec, capsys):
    code, err = run(capsys, "compile", str(spec), "-o", "/proc/povballoon-out")
    assert code == 2 and err.startswith("povballoon: -o: cannot write in '/proc': ")
    assert err.endswith("(expected a folder you can write in)\n")


def test_output_folder_without_write_permission(spec, tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()

    def refuse(*args, dir=None, **kw):
        raise PermissionError(errno.EACCES, "Permission denied", str(dir))

    monkeypatch.setattr(cli.tempfile, "TemporaryFile", refuse)   # root may write anywhere: pretend
    code, err = run(capsys, "render", str(spec), "-o", str(locked / "out"))
    assert code == 2
    assert err == (f"povballoon: -o: cannot write in '{locked}': Permission denied "
                   "(expected a folder you can write in)\n")
    assert listing(locked) == []


def test_export_mesh_output_that_is_a_folder(spec, tmp_path, capsys):
    code, err = run(capsys, "export-mesh", str(spec), "--frame", "1", "--balloon", "ball", "-o", str(tmp_path))
    assert code == 2 and err == f"povballoon: -o: '{tmp_path}' is a folder (expected a file name, e.g. balloon.obj)\n"


def test_export_mesh_output_below_a_file(spec, tmp_path, capsys):
    code, err = run(capsys, "export-mesh", str(spec), "--frame", "1", "--balloon", "ball",
                    "-o", str(spec / "m.obj"))
    assert code == 2 and err == f"povballoon: -o: cannot create '{spec / 'm.obj'}': '{spec}' is a file (expected a folder)\n"


def test_a_write_refused_half_way_is_one_line_and_status_1(spec, tmp_path, capsys, monkeypatch):
    import povballoon.pipeline as pipeline

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(pipeline, "write_if_changed", full)
    code, err = run(capsys, "compile", str(spec), "-o", str(tmp_path / "out"))
    assert code == 1 and err == f"povballoon: {tmp_path / 'out' / 'scene.inc'}: No space left on device\n"


def test_the_real_command_prints_no_traceback(tmp_path):
    """The same answers from the installed command, as a user sees them."""
    for argv in (["check", str(tmp_path)], ["compile", str(TINY), "-o", str(TINY)],
                 ["export-mesh", str(TINY), "--frame", "9", "--balloon", "ball", "-o", str(tmp_path / "m.obj")]):
        proc = subprocess.run([sys.executable, "-m", "povballoon", *argv], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2, (argv, proc.stderr)
        assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
