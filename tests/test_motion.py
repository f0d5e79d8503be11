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


# --- a squash's fingers under dynamics ------------------------------------------------------------

VACUUM = "  dynamics: {gravity: [0, 0, 0], unit: 0.1, air_density: 0}"
SQUASH = """  - {{balloon: b, action: squash, frames: [4, 9], depth: [0, {depth}], mirror: {mirror},
     indenter: {{radius: 0.2, direction: [1, 0, 0], at: 0.7}}}}"""


def poke(frames=12, release=True, mirror=False, depth=0.6) -> FrameBuilder:
    """The balloon of BOARD blown up to 2.5 times its volume in the hand over frames 1-3, in
    vacuum without gravity or floor, a finger of radius 2 cm pushing 6 cm into its middle from +x
    over frames 4-9 (0.29 m/s); let go at frame 4, or held."""
    tracks = ("  - {balloon: b, action: release, frame: 4}\n" if release else "") + \
        SQUASH.format(depth=depth, mirror="true" if mirror else "false")
    text = BOARD.format(dynamics=VACUUM, tracks=tracks).replace("  floor: {height: 0}\n", "")
    text = text.replace("frames: 5,", f"frames: {frames},").replace("frames: [1, 2], volume: [1, 2]",
                                                                     "frames: [1, 3], volume: [1, 2.5]")
    return FrameBuilder(loads(text))


def poked(builder: FrameBuilder):
    """Per frame: (the skin, the finger's centre as drawn or None, the finger's polyhedron's
    centre in the state, whether any skin triangle passes through it or the skin: exact)."""
    import numpy as np

    system, balloon = builder.motion_system(), builder.storyboard.balloons[0]
    d, points = system.dynamics, system.finger_points[0]
    out = []
    for f in range(1, builder.storyboard.output.frames + 1):
        state = builder.motion_at(f).state
        skin = builder.intact_skin(balloon, f).vertices
        assert np.array_equal(skin, system.positions(builder.motion_at(f), "b"))   # no kinematic dent
        drawn = builder.fingers(f)
        finger = state.obstacles[len(d.still):len(d.still) + len(points)]
        d.contact.place_obstacles(state.obstacles)
        out.append((skin, drawn[0][1].centre if drawn else None, (finger - points).mean(axis=0) / system.unit,
                    d.contact.intersects(state.x)))
    return out


def test_a_squash_finger_under_dynamics_pushes_a_let_go_balloon_away_and_is_drawn_where_it_is():
    """The track's finger is placed at frame 4 on the press line a hair off the skin, moves
    0.6 along -x by frame 9 and stands there after; the balloon is not dented kinematically but
    pushed: it flies off along -x faster than the finger came, and no triangle of its skin ever
    passes through the finger's polyhedron (an exact test)."""
    import numpy as np

    builder = poke()
    frames = poked(builder)
    assert not any(f[3] for f in frames), [i + 1 for i, f in enumerate(frames) if f[3]]
    assert all(f[1] is None for f in frames[:3])                  # not drawn before its track
    for skin, drawn, centre, _ in frames[3:]:
        assert np.allclose(drawn, centre, atol=1e-9)              # drawn where the obstacle is
    skin4, at4 = frames[3][0], frames[3][1]
    assert at4[1] == pytest.approx(1.2 + 0.7, abs=0.15) and abs(at4[2]) < 1e-9   # on the press line
    clearance = float(np.min(np.linalg.norm(skin4 - at4, axis=1))) - 0.2
    assert 0.0 < clearance < 0.1                                   # touching, just off the skin
    assert at4[0] - frames[8][1][0] == pytest.approx(0.6, abs=1e-9)        # its track's travel
    assert all(np.array_equal(f[1], frames[8][1]) for f in frames[9:])      # then it stands
    system = builder.motion_system()
    _, v = system.centroid(builder.motion_at(12), "b")
    assert v[0] < -2.88 and abs(v[2]) < 0.5 * abs(v[0])          # off faster than the finger's 2.88 /s
    assert frames[-1][0][:, 0].max() < frames[-1][1][0] - 0.2 - 0.5      # well clear of it


def test_a_squash_finger_under_dynamics_swings_a_held_balloon_aside_about_its_neck():
    import numpy as np

    builder = poke(frames=9, release=False)
    frames = poked(builder)
    assert not any(f[3] for f in frames), [i + 1 for i, f in enumerate(frames) if f[3]]
    held = builder.motion_system().dynamics.bodies[0].held
    assert all(np.array_equal(f[0][held], frames[0][0][held]) for f in frames)   # the hand holds the neck
    shift = [f[0].mean(axis=0)[0] - frames[2][0].mean(axis=0)[0] for f in frames]
    assert shift[-1] < -0.1                                        # pushed aside along -x
    free = poked(poke(frames=9))
    assert free[-1][0].mean(axis=0)[0] < frames[-1][0].mean(axis=0)[0] - 0.3   # less than a free one


def test_a_mirrored_squash_under_dynamics_places_two_fingers_from_both_sides():
    import numpy as np

    builder = poke(frames=9, mirror=True, depth=0.4)
    (a, da), (b, db) = builder.fingers(4)
    assert np.allclose(da.direction, [1, 0, 0]) and np.allclose(db.direction, [-1, 0, 0])
    assert da.centre[0] > 0.2 and db.centre[0] < -0.2 and da.centre[1] == pytest.approx(db.centre[1])
    skin = builder.intact_skin(builder.storyboard.balloons[0], 4).vertices
    for dent in (da, db):
        assert 0.0 < float(np.min(np.linalg.norm(skin - dent.centre, axis=1))) - 0.2 < 0.1
