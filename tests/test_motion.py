"""Dynamics in the storyboard (physics/motion.py through the stage graph): the keys and
actions, frames that are the same bytes in any order and from the disk, report's columns."""

from __future__ import annotations

import csv
import io

import pytest

from povballoon.errors import StoryboardError
from povballoon.memo import StageCache, Store
from povballoon.output.report import MOTION_HEADER, report_csv, report_rows
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads

BOARD = """\
version: 1
output: {{width: 32, height: 24, frames: 5, fps: 24}}
camera: {{location: [0, 1, -12], look_at: [0, 1, 0], angle: 40}}
scene:
  floor: {{height: 0}}
{dynamics}
balloons:
  - id: b
    axis: {{base: [0, 1.2, 0], direction: [0, 1, 0]}}
    resolution: {{around: 8, along: 6}}
    physics: {{model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002, drag: 0.47}}
    keyframes:
      - {{at: 0.0, points: [[0.06, 0], [0, 0.06], [-0.06, 0], [0, -0.06]]}}
      - {{at: 0.3, points: [[0.45, 0], [0, 0.45], [-0.45, 0], [0, -0.45]]}}
      - {{at: 0.9, points: [[0.6, 0], [0, 0.6], [-0.6, 0], [0, -0.6]]}}
      - {{at: 1.4, pole: true}}
timeline:
  - {{balloon: b, action: inflate, frames: [1, 2], volume: [1, 2]}}
{tracks}
"""
DYNAMICS = "  dynamics: {gravity: [0, -9.81, 0], unit: 0.1, air_density: 1.2, air_pressure: 101325}"
TRACKS = "  - {balloon: b, action: release, frame: 3}"


def board(dynamics=DYNAMICS, tracks=TRACKS):
    return loads(BOARD.format(dynamics=dynamics, tracks=tracks))


def test_the_dynamics_keys_reach_the_model():
    sb = board(dynamics="  dynamics: {unit: 0.1, air_density: 0}",
               tracks=TRACKS + "\n  - {balloon: b, action: tether, frames: [1, 5], anchor: [0, 0, 0], length: 1.5}")
    assert sb.scene.dynamics.unit == 0.1 and sb.scene.dynamics.air_density == 0.0
    assert sb.scene.dynamics.gravity == (0.0, -9.81, 0.0) and sb.scene.dynamics.air_pressure == 101325.0
    physics = sb.balloons[0].physics
    assert (physics.density, physics.drag, physics.gas, physics.gamma) == (950.0, 0.47, "air", None)
    release, tether = sb.timeline[1:]
    assert (release.action, release.first, release.last) == ("release", 3, 3)
    assert (tether.anchor, tether.length, tether.first, tether.last) == ((0.0, 0.0, 0.0), 1.5, 1, 5)


@pytest.mark.parametrize("dynamics, tracks, where, says", [
    ("", TRACKS, "timeline[1].action", "a release track needs `scene.dynamics`"),
    (DYNAMICS, "  - {balloon: b, action: tether, frames: [1, 5], anchor: [0, 0, 0]}", "timeline[1]",
     "missing required key 'length'"),
    (DYNAMICS, TRACKS + "\n  - {balloon: b, action: release, frame: 4}", "timeline[2]", "second release track"),
    (DYNAMICS.replace("unit: 0.1", "unit: 0"), TRACKS, "scene.dynamics.unit", "must be in (0, 1000]"),
])
def test_a_dynamics_track_out_of_place_is_a_located_error(dynamics, tracks, where, says):
    with pytest.raises(StoryboardError) as info:
        board(dynamics=dynamics, tracks=tracks)
    assert any(d.path == where and says in d.message for d in info.value.diagnostics), str(info.value)


def test_a_frame_is_the_same_bytes_in_any_order_and_from_the_disk(tmp_path):
    sb = board()
    in_order = FrameBuilder(sb)
    frames = [in_order.frame_pov(f) for f in range(1, 6)]
    assert frames[2] != frames[3] != frames[4]                       # it moves after the release
    store = Store(tmp_path / "states", salt="test")
    backwards = FrameBuilder(sb, StageCache((store,)))
    assert [backwards.frame_pov(f) for f in (5, 2, 4, 1, 3)] == [frames[i - 1] for i in (5, 2, 4, 1, 3)]
    again = FrameBuilder(sb, StageCache((store,)))                  # another process: only the disk
    assert again.frame_pov(4) == frames[3]
    assert again.cache.made["dynamics"] == 0


def test_report_adds_the_centroid_and_its_speed_and_the_released_balloon_falls():
    text = BOARD.format(dynamics=DYNAMICS, tracks="  - {balloon: b, action: release, frame: 4}")
    sb = loads(text.replace("frames: 5", "frames: 6"))
    rows = list(csv.DictReader(io.StringIO(report_csv(report_rows(sb, "b")))))
    assert list(rows[0]) == MOTION_HEADER.split(",") == ["frame", "volume_ratio", "pressure", "max_stretch",
                                                           "cx", "cy", "cz", "speed"]
    cy = [float(r["cy"]) for r in rows]
    speed = [float(r["speed"]) for r in rows]
    assert float(rows[1]["volume_ratio"]) == pytest.approx(2.0, rel=1e-5)
    assert cy[5] < cy[4] < cy[3]                                   # let go at frame 4: it falls
    # falling, it gains about g per second (storyboard units: 0.1 m) over frames 4 -> 6 (the vertices'
    # mean still rings from the inflate that ended two frames before: test_dynamics times the fall)
    assert 0.6 < (speed[5] - speed[3]) / (9.81 * 2 / 24 / 0.1) < 1.1


SECOND = """\
  - id: c
    axis: {{base: [{x}, 1.2, 0], direction: [0, 1, 0]}}
    resolution: {{around: 8, along: 6}}
    physics: {{model: neo-hookean, shear_modulus: 3.0e+5, thickness: 0.002}}
    keyframes:
      - {{at: 0.0, points: [[0.06, 0], [0, 0.06], [-0.06, 0], [0, -0.06]]}}
      - {{at: 0.9, points: [[0.6, 0], [0, 0.6], [-0.6, 0], [0, -0.6]]}}
      - {{at: 1.4, pole: true}}
"""


def two_balloons(x: float, dynamics: str) -> str:
    text = BOARD.format(dynamics=dynamics, tracks=TRACKS if dynamics else "")
    return text.replace("timeline:\n", SECOND.format(x=x) + "timeline:\n")


def test_balloons_through_each_other_warn_without_dynamics_and_are_an_error_under_it():
    from povballoon.scene.lint import storyboard_warnings

    apart, through = two_balloons(1.5, ""), two_balloons(0.5, "")
    assert not [w for w in storyboard_warnings(loads(apart)) if "passes through" in w.message]
    (warning,) = [w for w in storyboard_warnings(loads(through)) if "passes through" in w.message]
    assert warning.path == "balloons[1].axis" and warning.message.startswith("warning: balloon 'c' passes "
                                                                             "through balloon 'b' at frame 1")
    with pytest.raises(StoryboardError) as info:
        FrameBuilder(loads(two_balloons(0.5, DYNAMICS))).frame_pov(1)
    (error,) = info.value.diagnostics
    assert error.path == "balloons[1].axis" and "passes through balloon 'b' at frame 1" in error.message
    assert error.loc.line == BOARD.count("\n", 0, BOARD.index("timeline:")) + 2      # the second's axis


def test_a_balloon_that_falls_out_of_the_view_for_good_is_a_warning():
    from povballoon.scene.lint import storyboard_warnings

    text = BOARD.format(dynamics=DYNAMICS.replace("air_density: 1.2", "air_density: 0"),
                        tracks="  - {balloon: b, action: release, frame: 2}")
    text = text.replace("  floor: {height: 0}\n", "").replace("fps: 24", "fps: 12")
    narrow = loads(text.replace("look_at: [0, 1, 0], angle: 40", "look_at: [0, 2, 0], angle: 10"))
    builder = FrameBuilder(narrow)
    assert not [w for w in storyboard_warnings(builder) if "leaves" in w.message]   # nothing integrated yet
    for f in range(1, 6):
        builder.motion_at(f)
    (warning,) = [w for w in storyboard_warnings(builder) if "leaves" in w.message]
    assert warning.path == "balloons[0].id" and "leaves the camera's view at frame" in warning.message
    wide = FrameBuilder(loads(text.replace("angle: 40", "angle: 120")))
    for f in range(1, 6):
        wide.motion_at(f)
    assert not [w for w in storyboard_warnings(wide) if "leaves" in w.message]
