"""Burst (thesis 3.2.1): the frame (explicit, or the first over ``burst_stretch``), and the
shreds — deterministic, flying outward, gone within half a second."""

import math

import numpy as np
import pytest

from povballoon.deform.scan import Burst
from povballoon.cli import main
from povballoon.deform import cut_pieces, puff, shreds_at
from povballoon.deform.burst import GONE_AFTER
from povballoon.errors import BurstError
from povballoon.memo import Stage
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads
from test_puff import uv_sphere

R, M = 1.0, 2.0
SPHERE = uv_sphere(R, rings=40, around=64, moduli=M)


STORYBOARD_TEXT = """
version: 1
output: {{width: 32, height: 24, frames: {frames}, fps: {fps}, antialias: null}}
camera: {{location: [0, 0, -6], look_at: [0, 0, 0], angle: 40}}
lights: [{{location: [-4, 6, -6]}}]
balloons:
  - id: ball
    axis: {{base: [0, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 16, along: 10}}
    keyframes:
      - {{at: 0.0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]], moduli: 10}}
      - {{at: 1.0, points: [[0.9, 0], [0, 0.9], [-0.9, 0], [0, -0.9]], moduli: 2}}
      - {{at: 2.0, pole: true, moduli: 2}}
{extra}
timeline:
  - {{balloon: ball, action: puff, frames: [1, 41], pressure: [0, 1], law: linear}}
{tracks}
"""


def storyboard(extra_balloon: str = "", tracks: str = "", frames: int = 48, fps: int = 24):
    return loads(STORYBOARD_TEXT.format(extra=extra_balloon, tracks=tracks, frames=frames, fps=fps))


def SphereBuilder(board) -> FrameBuilder:
    """The storyboard's timeline on the analytic sphere (radius R, modulus M everywhere):
    the graph's rest stage replaced by one of the test's."""
    return FrameBuilder(board, stages={"rest": Stage("analytic sphere", lambda shape: SPHERE)})


def test_automatic_burst_frame_equals_the_hand_computation():
    # Puffed, the sphere's radius is R + atan(P / M) and every edge stretches by
    # (R + atan(P / M)) / R (thesis 3.2.2).  With P = (f - 1) / 40 and the limit 1.2:
    #   1 + atan(P / 2) > 1.2  <=>  P > 2 tan(0.2) = 0.40542  <=>  f - 1 > 16.22  <=>  f = 18.
    limit = 1.2
    p_min = M * math.tan((limit - 1) * R)
    by_hand = math.floor(p_min * 40) + 2
    assert by_hand == 18
    builder = SphereBuilder(storyboard("    burst_stretch: 1.2"))
    burst = builder.burst(builder.storyboard.balloons[0])
    assert burst.frame == by_hand and burst.cause == "stretch"
    assert burst.stretch == pytest.approx(1 + math.atan(17 / 40 / M), rel=1e-12)
    assert not builder.is_burst(builder.storyboard.balloons[0], 17)
    assert builder.is_burst(builder.storyboard.balloons[0], 18)


def test_burst_frame_is_computed_once():
    builder = SphereBuilder(storyboard("    burst_stretch: 1.2"))
    balloon = builder.storyboard.balloons[0]
    first = builder.burst(balloon)
    assert builder.burst(balloon) is first


@pytest.mark.parametrize("explicit, expected, cause", [(10, 10, "track"), (30, 18, "stretch")])
def test_the_earlier_of_track_and_stretch_wins(explicit, expected, cause):
    builder = SphereBuilder(storyboard("    burst_stretch: 1.2",
                                       f"  - {{balloon: ball, action: burst, frame: {explicit}}}"))
    burst = builder.burst(builder.storyboard.balloons[0])
    assert (burst.frame, burst.cause) == (expected, cause)


def test_no_burst_without_track_or_limit():
    builder = SphereBuilder(storyboard())
    balloon = builder.storyboard.balloons[0]
    assert builder.burst(balloon) is None
    assert builder.shreds(balloon, 48) is None


def test_describe():
    assert Burst(7, "track", 1.1, 0).describe(None) == "bursts at frame 7 (its burst track)"
    assert Burst(18, "stretch", 1.2094, 3).describe(1.2) == (
        "bursts at frame 18, where its skin is stretched 1.21 times (over its burst_stretch 1.2)")


@pytest.fixture(scope="module")
def burst_builder():
    tracks = ("  - {balloon: ball, action: burst, frame: 20}\n"
              "  - {balloon: ball, action: twist, frames: [22, 30], angle: [0, 90]}")   # after: no effect
    return SphereBuilder(storyboard(tracks=tracks))


def test_no_intact_balloon_from_the_burst_frame_on(burst_builder):
    balloon = burst_builder.storyboard.balloons[0]
    assert "inside_vector" in burst_builder.frame_pov(19)          # the intact, closed mesh2
    for frame in (20, 21, 25, 40):
        text = burst_builder.frame_pov(frame)
        assert "inside_vector" not in text
        with pytest.raises(BurstError, match="bursts at frame 20"):
            burst_builder.skin(balloon, frame)
    assert "shreds of balloon ball" in burst_builder.frame_pov(20)  # the pop shows at once


def test_shreds_are_gone_within_half_a_second(burst_builder):
    balloon = burst_builder.storyboard.balloons[0]
    fps = burst_builder.storyboard.output.fps
    assert GONE_AFTER < 0.5
    for frame in range(20, 49):
        age = (frame - 20 + 1) / fps
        shreds = burst_builder.shreds(balloon, frame)
        if age >= GONE_AFTER:                                   # the latest any piece may last
            assert shreds is None, frame
        if age >= 0.5:
            assert "shreds" not in burst_builder.frame_pov(frame)
        if age <= 0.25:                                         # but they are seen flying first
            assert shreds is not None and shreds.pieces >= 24, frame


def test_shreds_are_deterministic():
    a = SphereBuilder(storyboard(tracks="  - {balloon: ball, action: burst, frame: 20}"))
    b = SphereBuilder(storyboard(tracks="  - {balloon: ball, action: burst, frame: 20}"))
    balloon = a.storyboard.balloons[0]
    for frame in (20, 23, 27):
        sa, sb = a.shreds(balloon, frame), b.shreds(balloon, frame)
        assert np.array_equal(sa.vertices, sb.vertices) and np.array_equal(sa.faces, sb.faces)
        assert a.frame_pov(frame) == b.frame_pov(frame)


def test_shreds_fly_outward_tumble_and_shrink():
    skin = puff(SPHERE, 0.5)
    pieces = cut_pieces(skin, seed=4)
    # every triangle belongs to exactly one piece
    assert pieces.labels.shape == (2 * 40 * 64,)
    assert set(np.unique(pieces.labels)) == set(range(len(pieces.life)))
    ages = (0.02, 0.1, 0.2, 0.3)
    shreds = [shreds_at(skin, pieces, t) for t in ages]
    spread = [np.linalg.norm(s.vertices, axis=1).mean() for s in shreds]
    assert all(a < b for a, b in zip(spread, spread[1:]))
    assert spread[0] > np.linalg.norm(skin.vertices, axis=1).mean()

    def area(s):
        a, b, c = (s.vertices[s.faces[:, k]] for k in range(3))
        return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    areas = [area(s) for s in shreds]
    assert all(a > b for a, b in zip(areas, areas[1:]))
    np.testing.assert_allclose(np.linalg.norm(shreds[1].normals, axis=1), 1.0, atol=1e-12)
    assert shreds_at(skin, pieces, GONE_AFTER) is None


def test_export_mesh_of_a_burst_balloon_says_so(tmp_path, capsys):
    spec = tmp_path / "b.yaml"
    spec.write_text("""version: 1
output: {width: 32, height: 24, frames: 6, fps: 24, antialias: null}
camera: {location: [0, 0, -6], look_at: [0, 0, 0], angle: 40}
balloons:
  - id: ball
    resolution: {around: 12, along: 8}
    keyframes:
      - {at: 0.0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]], moduli: 10}
      - {at: 1.0, points: [[0.9, 0], [0, 0.9], [-0.9, 0], [0, -0.9]], moduli: 2}
      - {at: 2.0, pole: true, moduli: 2}
timeline:
  - {balloon: ball, action: burst, frame: 4}
""")
    out = tmp_path / "m.obj"
    assert main(["export-mesh", str(spec), "--frame", "3", "--balloon", "ball", "-o", str(out)]) == 0
    assert out.is_file()
    out.unlink()
    code = main(["export-mesh", str(spec), "--frame", "5", "--balloon", "ball", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip() == ("povballoon: --frame 5: balloon 'ball' bursts at frame 4 (its burst track), "
                           "and from then on it is flying shreds, not a skin (expected a frame before 4)")
    assert "Traceback" not in err and not out.exists()


def test_tracks_after_the_burst_change_nothing(burst_builder):
    # burst_builder has a twist over frames 22-30, after its burst at 20
    plain = SphereBuilder(storyboard(tracks="  - {balloon: ball, action: burst, frame: 20}"))
    balloon = plain.storyboard.balloons[0]
    for frame in (22, 26):
        a, b = burst_builder.shreds(balloon, frame), plain.shreds(balloon, frame)
        assert np.array_equal(a.vertices, b.vertices)


def test_report_shows_the_balloon_burst_from_its_burst_frame_gh22(capsys):
    """After the burst there is no balloon: the report's rows say the frame and leave the
    volume, pressure and stretch empty (NaN to numpy and pandas); before, its intact rows."""
    import io

    from povballoon.output.report import report_csv, report_rows

    board = storyboard(tracks="  - {balloon: ball, action: burst, frame: 30}")
    rows = report_rows(board, "ball")
    text = report_csv(rows)
    lines = text.splitlines()
    assert lines[0] == "frame,volume_ratio,pressure,max_stretch"
    assert lines[30] == "30,,," and lines[48] == "48,,,"
    assert all(line.count(",") == 3 and ",," not in line for line in lines[1:30])
    table = np.genfromtxt(io.StringIO(text), delimiter=",", names=True)
    assert np.isnan(table["pressure"][29:]).all() and np.isfinite(table["pressure"][:29]).all()
    assert table["pressure"][28] == pytest.approx(28 / 40)          # P at frame 29, intact


def test_check_and_render_say_at_which_frame_a_balloon_bursts_gh22(tmp_path, capsys):
    """As info on stderr, located at what makes it burst; exit 0, --strict too (nothing is wrong)."""
    from povballoon.render.povray import povray_path

    path = tmp_path / "pop.yaml"
    path.write_text(STORYBOARD_TEXT.format(extra="    burst_stretch: 1.2", frames=48, fps=24,
                                           tracks="  - {balloon: ball, action: burst, frame: 40}"))
    assert main(["check", "--strict", str(path)]) == 0
    out = capsys.readouterr()
    found = FrameBuilder(storyboard("    burst_stretch: 1.2")).burst(storyboard("    burst_stretch: 1.2").balloons[0])
    assert found.cause == "stretch" and found.frame < 40
    assert out.err.splitlines() == [f"{path}:14:20: balloons[0].burst_stretch: info: balloon 'ball' bursts at "
                                    f"frame {found.frame}, where its skin is stretched {found.stretch:.3g} times "
                                    "(over its burst_stretch 1.2)"]
    path.write_text(STORYBOARD_TEXT.format(extra="", frames=48, fps=24,
                                           tracks="  - {balloon: ball, action: burst, frame: 3}"))
    assert main(["check", str(path)]) == 0
    assert capsys.readouterr().err.splitlines() == [
        f"{path}:17:43: timeline[1].frame: info: balloon 'ball' bursts at frame 3 (its burst track)"]
    if povray_path() is not None:
        assert main(["render", str(path), "-o", str(tmp_path / "out"), "--frames", "1"]) == 0
        assert "info: balloon 'ball' bursts at frame 3" in capsys.readouterr().err
        assert main(["render", str(path), "-o", str(tmp_path / "out"), "--frames", "1", "--quiet"]) == 0
        assert capsys.readouterr().err == ""
