"""The exported files in the real clients: the Khronos glTF validator, three.js' GLTFLoader
in Chromium, and (when installed) Blender's OBJ importer.

`make test` installs Chromium and the npm packages of tests/web (package-lock.json), so
under CI=true a missing one is an error, not a skip; Blender is optional (a hand check
that runs where `apt-get install blender` was done).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from povballoon.cli import main

from conftest import FIXTURES, TESTS

sys.path.insert(0, str(TESTS / "web"))
import three_view  # noqa: E402

PRESS = FIXTURES / "good" / "press_front.yaml"
TEXTURED = FIXTURES / "good" / "mission_example.yaml"
VALIDATOR = TESTS / "web" / "node_modules" / "gltf-validator"


def needs(reason: str | None) -> None:
    if reason is None:
        return
    if os.environ.get("CI"):
        pytest.fail(f"CI=true but {reason}")
    pytest.skip(reason)


def export(tmp_path, spec, name, *args):
    out = tmp_path / name
    assert main(["export-mesh", str(spec), *args, "-o", str(out)]) == 0
    return out


# --- the Khronos validator -----------------------------------------------------------------


@pytest.mark.parametrize("spec, balloon, args", [
    (TEXTURED, "red", ["--frame", "2"]),                 # baked picture, transmission
    (PRESS, "ball", ["--all-frames"]),                   # morph targets, STEP animation
])
def test_khronos_validator_finds_no_error_or_warning(tmp_path, spec, balloon, args):
    needs(None if shutil.which("node") and VALIDATOR.is_dir()
          else "the Khronos glTF validator is not installed (npm ci in tests/web; `make test` does it)")
    glb = export(tmp_path, spec, "m.glb", "--balloon", balloon, *args)
    proc = subprocess.run(["node", str(TESTS / "web" / "validate.mjs"), str(glb)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    issues = report["issues"]
    serious = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, serious
    assert report["info"]["drawCallCount"] == 1


# --- three.js in Chromium --------------------------------------------------------------------


def _glb_counts(glb: Path) -> tuple[int, int]:
    """(POSITION count, morph targets) read from the file's JSON chunk."""
    data = glb.read_bytes()
    n = int.from_bytes(data[12:16], "little")
    doc = json.loads(data[20:20 + n])
    prim = doc["meshes"][0]["primitives"][0]
    return doc["accessors"][prim["attributes"]["POSITION"]]["count"], len(prim.get("targets", []))


def _yellow(rgb: np.ndarray) -> np.ndarray:
    """The print's yellow ink: bright and far from blue.  By hue (red and green well above
    blue), not by a dark blue channel: three.js samples the baked picture through its
    mipmaps, so at 160 px thin strokes come out mixed with the blue skin around them
    (median (206, 191, 120) where POV-Ray's point samples give (214, 193, 71))."""
    r, g, b = (rgb[..., k].astype(int) for k in range(3))
    return (r > 150) & (g > 130) & (r - b > 60) & (g - b > 45)


def test_threejs_loads_and_plays_the_animation(tmp_path):
    needs(three_view.missing())
    glb = export(tmp_path, PRESS, "press.glb", "--all-frames", "--balloon", "ball")
    count, targets = _glb_counts(glb)
    png, info = three_view.view_glb(glb, 160, 160, time=3.5 / 8)        # the middle of frame 4
    assert info["ok"], info
    assert info["meshes"] == 1 and info["vertexCount"] == count and info["morphTargets"] == targets == 3
    (anim,) = info["animations"]
    assert anim["duration"] == pytest.approx(4 / 8)                         # frames / fps
    assert [t["interpolation"] for t in anim["tracks"]] == ["STEP"]
    assert info["influences"] == [0, 0, 1]                                  # frame 4 shown
    assert info["cameras"] == 1 and info["material"]["hasMap"]
    picture = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert picture.shape == (160, 160, 3)
    centre = picture[60:100, 60:100].reshape(-1, 3).mean(axis=0)
    assert centre[2] > centre[0] + 40                                       # the blue balloon, in front
    assert _yellow(picture).sum() > 30                                      # its print faces the camera


@pytest.mark.povray
def test_threejs_picture_matches_povray_frame(tmp_path):
    """The GLB in three.js through the file's camera, against POV-Ray's render of the same
    frame: the printed letters fall on the same pixels, not on their mirror image."""
    needs(three_view.missing())
    out = tmp_path / "render"
    assert main(["render", str(PRESS), "-o", str(out), "--frames", "4", "--quiet"]) == 0
    pov = np.asarray(Image.open(out / "frame_0004.png").convert("RGB"))
    glb = export(tmp_path, PRESS, "press.glb", "--frame", "4", "--balloon", "ball")
    png, info = three_view.view_glb(glb, 160, 160)
    assert info["ok"], info
    three = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    a, b = _yellow(pov), _yellow(three)
    assert a.sum() > 30 and b.sum() > 30
    # ink per column over the print: "ABC" has a heavy left stem in B and C, so the profile
    # of a mirrored print (or one on the far side) does not match
    cols = slice(min(np.nonzero(a.any(0))[0].min(), np.nonzero(b.any(0))[0].min()) - 2,
                 max(np.nonzero(a.any(0))[0].max(), np.nonzero(b.any(0))[0].max()) + 3)
    pa, pb = a[:, cols].sum(axis=0).astype(float), b[:, cols].sum(axis=0).astype(float)
    straight, mirrored = np.corrcoef(pa, pb)[0, 1], np.corrcoef(pa, pb[::-1])[0, 1]
    assert straight > 0.6 and straight > mirrored + 0.3, (straight, mirrored)

    def iou(x, y):
        return (x & y).sum() / (x | y).sum()

    # and the balloon's outline is where POV-Ray has it
    bg = np.array([242, 237, 224])
    sa = np.abs(pov.astype(int) - bg).sum(axis=2) > 60
    sb = np.abs(three.astype(int) - bg).sum(axis=2) > 60
    assert iou(sa, sb) > 0.9


# --- Blender (optional) ----------------------------------------------------------------------------


def test_blender_imports_the_obj_the_right_way_round(tmp_path):
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (apt-get install blender); an optional hand check")
    obj = export(tmp_path, PRESS, "press.obj", "--frame", "4", "--balloon", "ball")
    proc = subprocess.run([blender, "-b", "--factory-startup", "--python", str(TESTS / "blender" / "import_obj.py"),
                           "--", str(obj)], capture_output=True, text=True, timeout=300)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("POVBALLOON ")]
    assert lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    info = json.loads(lines[0].split(" ", 1)[1])
    from povballoon.scene.build import FrameBuilder
    from povballoon.storyboard import load

    sb = load(PRESS)
    assert info["vertices"] == len(FrameBuilder(sb).mesh(sb.balloon("ball"), 4).vertices)
    assert info["manifold"] and info["signed_volume"] > 0
    # Blender turns OBJ y-up into z-up: OBJ +z (the dent, facing the mirrored camera) is Blender -y,
    # its front view; the pressed side reaches less far than the round back
    assert -info["min"][1] < info["max"][1] - 0.05
    assert info["material"] == "ball" and info["images"] == ["press_skin.png"]
    assert info["bsdf"]["base_color_linked"]


def test_blender_imports_the_glb_animation():
    """Optional too: needs Blender and Debian's python3-numpy (its glTF importer's numpy)."""
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (apt-get install blender); an optional hand check")
    probe = subprocess.run([blender, "-b", "--factory-startup", "--python-expr", "import numpy"],
                           capture_output=True, text=True, timeout=120)
    if "No module named 'numpy'" in probe.stdout + probe.stderr:
        pytest.skip("Blender's Python has no numpy (apt-get install python3-numpy) for its glTF importer")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        glb = export(Path(tmp), PRESS, "press.glb", "--all-frames", "--balloon", "ball")
        proc = subprocess.run([blender, "-b", "--factory-startup", "--python",
                               str(TESTS / "blender" / "import_glb.py"), "--", str(glb)],
                              capture_output=True, text=True, timeout=300)
        count, targets = _glb_counts(glb)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("POVBALLOON ")]
    assert lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    info = json.loads(lines[0].split(" ", 1)[1])
    assert info["vertices"] == count and info["shape_keys"] == targets + 1       # + Basis
    assert info["interpolation"] == ["CONSTANT"]
    # the importer keeps the scene's fps and converts times: 4 frames at 8 fps last 0.5 s
    assert info["frame_range"][1] - info["frame_range"][0] == pytest.approx(0.5 * info["fps"])
    assert info["manifold"] and info["signed_volume"] > 0 and info["cameras"] and info["material"] == "ball"
