"""Camera keys (MISSION 9.3): exact at the keys, C2 between them, in each frame's .pov."""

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
