"""No injection (issue 6, part 3): storyboard strings never become POV-Ray syntax,
and POV-Ray cannot write outside the output folder even if a scene tried.

* hostile titles, texts and file names are accepted as data and never appear in
  a generated ``.pov`` / ``.inc``; hostile ids and balloon references are refused
  with located messages;
* POV-Ray 3.7 as Debian builds it ignores ``povray.conf``'s file I/O
  restrictions (``test_without_the_sandbox_povray_writes_anywhere`` shows it),
  so POV-Ray runs in a sandbox (:mod:`povballoon.render.sandbox`): a scene that opens
  a file outside the output folder for writing fails, inside it works;
* a ``povray.ini`` left in the output folder is not read; the private HOME's
  ``povray.conf`` forbids shell-outs.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import pytest

from povballoon.render import sandbox
from povballoon.cli import main
from povballoon.errors import RenderError, StoryboardError
from povballoon.pipeline import compile_frames
from povballoon.render.povray import RenderSettings, render_frame
from povballoon.storyboard import load, loads

GOOD = Path(__file__).parent / "fixtures" / "good"
LOCATED = re.compile(r"^[^:\n]+:\d+:\d+: ")

#: a marker no generated file contains, and the syntax an attacker would try
HOSTILE = ('PWNMARK" } #end #fopen F "/tmp/pwned.txt" write #write(F, "x") #fclose F '
           '#system("touch /tmp/pwned") #declare X = 1; // /* ../../etc/passwd\n#include "/etc/passwd"\r\u202e')

TINY_BALLOON = """\
balloons:
  - id: ball
    resolution: {around: 8, along: 6}
    keyframes:
      - {at: 0, points: [[0.3, 0], [0, 0.3], [-0.3, 0], [0, -0.3]]}
      - {at: 0.8, points: [[0.7, 0], [0, 0.7], [-0.7, 0], [0, -0.7]]}
      - {at: 1.4, pole: true}
"""


def yaml_str(s: str) -> str:
    """``s`` as a YAML double-quoted scalar."""
    out = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\r", "\\r")
    return '"' + out.replace("\u202e", "\\u202E") + '"'


def scene_text(folder: Path) -> str:
    return "\n".join(p.read_text(encoding="utf-8", errors="replace")
                     for p in sorted(folder.iterdir()) if p.suffix in (".pov", ".inc"))


def hostile_storyboard(tmp_path: Path) -> Path:
    """Hostile strings everywhere a storyboard holds free text or a file name."""
    assets = tmp_path / "assets"
    assets.mkdir()
    evil_image = assets / 'sky" } #fopen F "x" write PWNMARK.png'
    shutil.copy(GOOD / "assets" / "sky.png", evil_image)
    spec = tmp_path / "hostile.yaml"
    spec.write_text(
        f"version: 1\ntitle: {yaml_str(HOSTILE)}\n"
        "output: {width: 16, height: 12, frames: 2, antialias: null}\n"
        f"background: {{text: {{content: {yaml_str(HOSTILE)}}}}}\n"
        + TINY_BALLOON
        + f"    decal: {{text: {yaml_str(HOSTILE)}, u: [0.1, 0.5], v: [0.3, 0.7]}}\n"
        + TINY_BALLOON.replace("balloons:\n", "").replace("id: ball", "id: ball2")
        + f"    decal: {{image: {yaml_str('assets/' + evil_image.name)}, u: [0.1, 0.5], v: [0.3, 0.7]}}\n"
        + "timeline:\n  - {balloon: ball, action: puff, frames: [1, 2], pressure: [0, 0.5]}\n",
        encoding="utf-8")
    return spec


def test_hostile_text_and_file_names_are_data_never_scene_code(tmp_path):
    spec = hostile_storyboard(tmp_path)
    board = load(spec)                                   # free text and odd file names are allowed...
    assert board.title == HOSTILE
    assert board.balloons[0].decal.text == HOSTILE.replace("\r", "\n")     # line breaks normalised
    out = tmp_path / "out"
    compile_frames(board, out, [1, 2])
    text = scene_text(out)
    assert "frame_0001.pov" in os.listdir(out) and "#version 3.7;" in text
    for needle in ("PWNMARK", "#fopen", "#system", "#write", "pwned", "passwd", "\u202e", "\r", "../"):
        assert needle not in text, needle               # ...and none of it reaches the scene
    # the scene names only files povballoon generated, inside the output folder
    for name in re.findall(r'"([^"]*)"', text):
        assert re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name), name
        assert (out / name).is_file(), name
    assert sorted(p.name for p in out.iterdir() if p.suffix == ".png") == \
        sorted({"tex_background.png", "tex_ball_decal.png", "tex_ball2_decal.png"})


@pytest.mark.parametrize("where, snippet, message", [
    ("balloon id", "id: " + yaml_str(HOSTILE), "balloons[0].id: too long: 164 characters (limit 64)"),
    ("short hostile id", "id: " + yaml_str(HOSTILE[7:40]), "balloons[0].id: invalid id '\" } #end #fopen"),
    ("id with a newline", 'id: "ball\\n#fopen"', "balloons[0].id: invalid id 'ball\\n#fopen'"),
    ("id with a quote", "id: 'ball\"'", "balloons[0].id: invalid id 'ball\"'"),
    ("id, non-ASCII letters", "id: bäll", "balloons[0].id: invalid id 'bäll'"),
])
def test_hostile_ids_are_refused_with_a_located_one_line_message(where, snippet, message):
    text = TINY_BALLOON.replace("id: ball", snippet)
    with pytest.raises(StoryboardError) as info:
        loads(text, "s.yaml")
    lines = str(info.value).split("\n")
    assert all(LOCATED.match(line) for line in lines)
    assert any(message in line for line in lines), lines


def test_a_hostile_track_reference_is_refused_on_one_line():
    text = TINY_BALLOON + f"timeline:\n  - {{balloon: {yaml_str(HOSTILE)}, action: puff, frames: [1, 2]}}\n"
    with pytest.raises(StoryboardError) as info:
        loads(text, "s.yaml")
    (line,) = str(info.value).split("\n")
    assert line.startswith("s.yaml:9:15: timeline[0].balloon: unknown balloon ")
    assert "\\n#include" in line and "\\r\\u202e" in line         # shown escaped, on one line


def test_cli_prints_a_hostile_usage_error_on_one_line(tmp_path, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text(TINY_BALLOON, encoding="utf-8")
    code = main(["export-mesh", str(spec), "--frame", "1", "--balloon", "x\n\x1b[2Jevil", "-o", str(tmp_path / "m.obj")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "\x1b" not in err
    assert "--balloon: no balloon 'x\\n\\x1b[2Jevil'" in err


# --- POV-Ray itself: the sandbox ---------------------------------------------------------

EVIL_SCENE = """\
#version 3.7;
#fopen Out "{target}" write
#write (Out, "written by a scene\\n")
#fclose Out
background {{ color rgb <0, 0, 1> }}
"""

INSIDE_SCENE = """\
#version 3.7;
#fopen Out "inside.txt" write
#write (Out, "ok\\n")
#fclose Out
background { color rgb <0, 1, 0> }
"""


def _mechanisms() -> list[str]:
    return [m for m in ("landlock", "bwrap") if sandbox.available(m)]


def _render(out: Path, scene: str) -> None:
    pov = out / "frame_0001.pov"
    pov.write_text(scene, encoding="utf-8")
    render_frame(pov, out / "frame_0001.png", RenderSettings(8, 6, None), frame=1)


@pytest.mark.povray
def test_a_sandbox_mechanism_works_here():
    """At least one mechanism must work on the test machine (Linux >= 5.13: Landlock)."""
    assert _mechanisms(), "neither Landlock nor bubblewrap works here"


@pytest.mark.povray
@pytest.mark.parametrize("mechanism", ["landlock", "bwrap"])
def test_a_scene_cannot_write_outside_the_output_folder(tmp_path, monkeypatch, mechanism):
    if not sandbox.available(mechanism):
        pytest.skip(f"{mechanism} is not available here")
    monkeypatch.setenv(sandbox.ENV, mechanism)
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "outside.txt"
    for target in (outside, Path("..") / "outside_rel.txt", Path("/tmp") / f"pb_sandbox_{os.getpid()}.txt"):
        shown = str(target)
        with pytest.raises(RenderError) if mechanism == "landlock" else _no_raise():
            _render(out, EVIL_SCENE.format(target=shown))
        real = target if target.is_absolute() else out / target
        assert not real.exists(), f"{mechanism}: a scene wrote {real}"
    assert not (tmp_path / "outside_rel.txt").exists()
    _render(out, INSIDE_SCENE)                          # inside the output folder it may write
    assert (out / "inside.txt").read_text() == "ok\n" and (out / "frame_0001.png").is_file()


@pytest.mark.povray
def test_landlock_also_refuses_reading_outside_and_says_where(tmp_path, monkeypatch):
    if not sandbox.available("landlock"):
        pytest.skip("Landlock is not available here")
    monkeypatch.setenv(sandbox.ENV, "landlock")
    secret = tmp_path / "secret.inc"
    secret.write_text("#declare Secret = 42;\n")
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(RenderError) as info:
        _render(out, f'#version 3.7;\n#include "{secret}"\nbackground {{ color rgb 1 }}\n')
    assert "frame 1" in str(info.value) and "secret.inc" in str(info.value)


@pytest.mark.povray
def test_without_the_sandbox_povray_writes_anywhere(tmp_path, monkeypatch):
    """The finding the sandbox answers: POV-Ray's own povray.conf (restricted, only the
    output folder read+write -- povballoon's private HOME gives it one) is not enforced."""
    monkeypatch.setenv(sandbox.ENV, "off")
    out = tmp_path / "out"
    out.mkdir()
    outside = tmp_path / "outside.txt"
    _render(out, EVIL_SCENE.format(target=outside))
    if not outside.exists():
        pytest.skip("this POV-Ray enforces povray.conf itself")
    assert outside.read_text() == "written by a scene\n"


@pytest.mark.povray
def test_a_povray_ini_in_the_output_folder_is_not_read(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "povray.ini").write_text("Declare=Planted=1\n")
    _render(out, '#version 3.7;\n#ifdef (Planted)\n#fopen F "planted.txt" write\n#fclose F\n#end\n'
                 "background { color rgb 1 }\n")
    assert (out / "frame_0001.png").is_file() and not (out / "planted.txt").exists()


@pytest.mark.povray
def test_a_hostile_storyboard_renders_and_writes_only_in_its_output_folder(tmp_path):
    spec = hostile_storyboard(tmp_path)
    before = {p for p in tmp_path.rglob("*")}
    out = tmp_path / "out"
    assert main(["render", str(spec), "-o", str(out), "--frames", "1", "--jobs", "1", "--quiet"]) == 0
    assert (out / "frame_0001.png").is_file()
    new = {p for p in tmp_path.rglob("*")} - before
    assert all(out in p.parents or p == out for p in new), sorted(map(str, new))
    assert not Path("/tmp/pwned.txt").exists() and not Path("/tmp/pwned").exists()


# --- wrap(): what it passes, how it degrades ------------------------------------------------


def test_wrap_gives_povray_a_private_home_with_restrictions_and_an_empty_ini(tmp_path, monkeypatch):
    monkeypatch.setenv(sandbox.ENV, "off")
    argv, env = sandbox.wrap(["/usr/bin/povray", "+Ia.pov"], tmp_path,
                             {"HOME": "/root", "POVINI": "/x.ini", sandbox.ENV: "off"})
    assert argv == ["/usr/bin/povray", "+Ia.pov"]
    home = Path(env["HOME"])
    assert home != Path("/root") and tmp_path not in home.parents      # not writable by a scene
    conf = (home / ".povray" / "3.7" / "povray.conf").read_text()
    assert "[File I/O Security]\nrestricted" in conf and "[Shellout Security]\nforbidden" in conf
    assert "read+write = ." in conf
    assert env["POVINI"] == str(home / "povray.ini") and "=" not in Path(env["POVINI"]).read_text()


def test_landlock_wrap_runs_povray_through_the_launcher(tmp_path, monkeypatch):
    if not sandbox.available("landlock"):
        pytest.skip("Landlock is not available here")
    monkeypatch.setenv(sandbox.ENV, "landlock")
    argv, env = sandbox.wrap(["/usr/bin/povray", "+Ia.pov"], tmp_path)
    assert argv[:4] == [sys.executable, "-I", "-S", sandbox.__file__]
    assert argv[argv.index("--write") + 1] == str(tmp_path.resolve())
    assert argv.count("--write") == 1 and argv[-3:] == ["--", "/usr/bin/povray", "+Ia.pov"]


def test_without_any_mechanism_it_warns_once_and_still_renders(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sandbox, "_available", {"landlock": False, "bwrap": None})
    monkeypatch.setattr(sandbox, "_warned", False)
    monkeypatch.delenv(sandbox.ENV, raising=False)
    for _ in range(3):
        argv, env = sandbox.wrap(["/usr/bin/povray", "+Ia.pov"], tmp_path)
        assert argv == ["/usr/bin/povray", "+Ia.pov"] and "povray.ini" in env["POVINI"]
    err = capsys.readouterr().err
    assert err.count("warning: no sandbox for POV-Ray") == 1 and "POVBALLOON_SANDBOX=strict" in err


@pytest.mark.parametrize("mode", ["strict", "landlock", "bwrap"])
def test_asking_for_a_sandbox_that_is_missing_is_an_error(tmp_path, monkeypatch, mode):
    monkeypatch.setattr(sandbox, "_available", {"landlock": False, "bwrap": None})
    monkeypatch.setenv(sandbox.ENV, mode)
    with pytest.raises(RenderError, match="no sandbox for POV-Ray"):
        sandbox.wrap(["/usr/bin/povray"], tmp_path)


def test_an_unknown_sandbox_mode_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setenv(sandbox.ENV, "maybe")
    with pytest.raises(RenderError, match="POVBALLOON_SANDBOX='maybe' is not a sandbox mode"):
        sandbox.wrap(["/usr/bin/povray"], tmp_path)


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
