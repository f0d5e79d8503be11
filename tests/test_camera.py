"""Camera keys (docs/contract.md#camera-keys): exact at the keys, C2 between them, in each frame's .pov."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from povballoon.errors import StoryboardError
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import load, loads
from povballoon.storyboard.timeline import camera_at, camera_spline

SPECS = Path(__file__).resolve().parent.parent / "specs"
_CAMERA = re.compile(r"camera \{\s*perspective\s*location <([^>]*)>\s*look_at <([^>]*)>\s*"
                     r"right x\*[^\n]*\s*angle ([^\s]+)\s*\}")


def pov_camera(text: str):
    m = _CAMERA.search(text)
    assert m, "no camera block"
    vec = lambda s: np.array([float(x) for x in s.split(",")])
    return vec(m.group(1)), vec(m.group(2)), float(m.group(3))


@pytest.fixture(scope="module")
def orbit():
    return load(SPECS / "orbit.yaml")


def test_the_pov_camera_at_each_key_is_the_key(orbit):
    builder = FrameBuilder(orbit)
    assert "camera {" not in builder.scene_include()          # it moves: it is in the frames
    for key in orbit.camera.keys:
        location, look_at, angle = pov_camera(builder.frame_pov(key.frame))
        np.testing.assert_array_equal(location, key.location)
        np.testing.assert_array_equal(look_at, key.look_at)
        assert angle == key.angle


def test_between_keys_the_camera_is_c2(orbit):
    keys = orbit.camera.keys
    spline = camera_spline(keys)
    d2 = spline.derivative(2)
    for k in keys[1:-1]:                                       # second derivative continuous at the keys
        np.testing.assert_allclose(d2(k.frame - 1e-7), d2(k.frame + 1e-7), atol=1e-5)
    # finite differences of the emitted positions, frame by frame: the second
    # differences change by a bounded step (no kink at a key, where a C1 path jumps)
    frames = range(keys[0].frame, keys[-1].frame + 1)
    loc = np.array([camera_at(orbit, f).location for f in frames])
    second = np.diff(loc, 2, axis=0)
    third = np.diff(loc, 3, axis=0)
    span = np.ptp(second, axis=0).max()
    assert np.abs(third).max() < 0.25 * span
    # and the path really goes round: the camera passes all four sides
    assert loc[:, 0].max() > 8 and loc[:, 0].min() < -8 and loc[:, 2].max() > 8


def test_before_the_first_key_and_after_the_last_the_camera_holds():
    board = loads("""
output: {frames: 30}
camera: {keys: [{frame: 5, location: [0, 1, -9], look_at: [0, 1, 0], angle: 30},
                {frame: 20, location: [3, 1, -9], look_at: [0, 1, 0], angle: 40}]}
balloons:
  - id: b
    keyframes:
      - {at: 0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 1, pole: true}
""")
    assert camera_at(board, 1).location == (0.0, 1.0, -9.0)
    assert camera_at(board, 30).angle == 40.0
    mid = camera_at(board, 12)                                # two keys: a straight move
    assert mid.location[0] == pytest.approx(3 * 7 / 15)
    assert mid.angle == pytest.approx(30 + 10 * 7 / 15)


def test_a_still_camera_stays_in_scene_inc(orbit):
    board = load(SPECS / "puff.yaml")
    builder = FrameBuilder(board)
    assert "camera {" in builder.scene_include()
    assert "camera {" not in builder.frame_pov(1)


def test_camera_key_errors_are_located():
    with pytest.raises(StoryboardError) as err:
        loads("""camera:
  location: [0, 1, -9]
  keys:
    - {frame: 5, location: [0, 1, -9], look_at: [0, 1, 0]}
    - {frame: 5, location: [0, 1, -9], look_at: [0, 1, -9]}
balloons:
  - id: b
    keyframes:
      - {at: 0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 1, pole: true}
""", "c.yaml")
    msg = str(err.value)
    assert "c.yaml:2:13: camera.location: 'location' cannot be combined with 'keys'" in msg
    assert "c.yaml:5:49: camera.keys[1].look_at: must differ from location" in msg
    with pytest.raises(StoryboardError) as err:
        loads("""camera:
  keys:
    - {frame: 5, location: [0, 1, -9], look_at: [0, 1, 0]}
    - {frame: 4, location: [0, 1, -9], look_at: [0, 1, 1]}
balloons:
  - id: b
    keyframes:
      - {at: 0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 1, pole: true}
""", "c.yaml")
    assert str(err.value) == "c.yaml:4:15: camera.keys[1].frame: must increase (previous 5, got 4)"


def test_a_key_law_eases_the_move_along_the_same_path():
    def board(law):
        return loads(f"""
output: {{frames: 30}}
camera: {{keys: [{{frame: 1, location: [0, 1, -9], look_at: [0, 1, 0], law: {law}}},
                {{frame: 11, location: [5, 2, -9], look_at: [0, 1, 0]}},
                {{frame: 21, location: [9, 1, 0], look_at: [0, 1, 0]}}]}}
balloons:
  - id: b
    keyframes:
      - {{at: 0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}}
      - {{at: 1, pole: true}}
""")
    linear, eased = board("linear"), board("acceleration")
    spline = camera_spline(linear.camera.keys)
    # at frame 6 the eased camera is where the linear one was at 1 + 10 (1 - cos(pi/4))
    np.testing.assert_allclose(camera_at(eased, 6).location,
                               spline(1 + 10 * (1 - np.cos(np.pi / 4)))[:3], atol=1e-12)
    np.testing.assert_allclose(camera_at(linear, 6).location, spline(6.0)[:3], atol=1e-12)
    assert camera_at(eased, 16) == camera_at(linear, 16)       # the next move is not eased
    assert camera_at(eased, 11) == camera_at(linear, 11)


def test_a_camera_key_past_the_last_frame_is_a_warning():
    from povballoon.scene.lint import storyboard_warnings

    board = loads("""output: {frames: 10}
camera: {keys: [{frame: 1, location: [0, 1, -9], look_at: [0, 1, 0]},
                {frame: 20, location: [5, 2, -9], look_at: [0, 1, 0]}]}
balloons:
  - id: b
    keyframes:
      - {at: 0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 1, pole: true}
""", "w.yaml")
    assert [str(w) for w in storyboard_warnings(FrameBuilder(board))] == [
        "w.yaml:3:25: camera.keys[1].frame: warning: camera key at frame 20, after the last frame (10): "
        "the camera only heads for it (expected a frame within 1-10)"]


def test_a_moving_camera_carries_its_backdrop_into_each_frame(tmp_path):
    board = loads("""output: {frames: 10, width: 64, height: 48}
background: {text: {content: 氣球}}
camera: {keys: [{frame: 1, location: [0, 1, -9], look_at: [0, 1, 0]},
                {frame: 10, location: [9, 1, 0], look_at: [0, 1, 0]}]}
balloons:
  - id: b
    keyframes:
      - {at: 0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 1, pole: true}
""")
    builder = FrameBuilder(board)
    assert "polygon {" not in builder.scene_include()
    first, last = builder.frame_pov(1), builder.frame_pov(10)
    assert "// the background image" in first and "// the background image" in last
    matrix = lambda text: text.split("matrix <")[1].split(">")[0]
    assert matrix(first) != matrix(last)                   # it turned with the camera


def test_gltf_export_takes_the_moving_camera_at_the_first_exported_frame(orbit, tmp_path):
    import json
    import struct

    from povballoon.output.gltf import glb_bytes

    data = glb_bytes(orbit, "red", [13])
    length = struct.unpack_from("<I", data, 12)[0]
    gltf = json.loads(data[20:20 + length])
    node = next(n for n in gltf["nodes"] if n.get("camera") == 0)
    key = orbit.camera.keys[1]                       # frame 13
    np.testing.assert_allclose(node["translation"], [key.location[0], key.location[1], -key.location[2]],
                               atol=1e-6)
