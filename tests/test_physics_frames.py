"""Membrane physics in the storyboard: frames, composition, burst, report."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from PIL import Image

from povballoon.cli import main
from povballoon.deform import twist
from povballoon.output.report import HEADER, report_rows
from povballoon.physics import Law
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads

SPHERE = """\
version: 1
output: {{width: 64, height: 48, frames: 6, fps: 6}}
camera: {{location: [0, 0, -5], look_at: [0, 0, 0], angle: 40}}
balloons:
  - id: ball
    axis: {{base: [0, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 24, along: 14}}
    physics: {{model: {model}, shear_modulus: 2.0, thickness: 0.01{extra}}}
    burst_stretch: {burst}
    keyframes:
      - {{at: 0.0, pole: true}}
      - {{at: 0.293, points: [[0.707, 0], [0, 0.707], [-0.707, 0], [0, -0.707]]}}
      - {{at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}}
      - {{at: 1.707, points: [[0.707, 0], [0, 0.707], [-0.707, 0], [0, -0.707]]}}
      - {{at: 2.0, pole: true}}
  - id: atan
    axis: {{base: [2.5, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 24, along: 14}}
    keyframes:
      - {{at: 0.0, pole: true}}
      - {{at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}}
      - {{at: 2.0, pole: true}}
timeline:
  - {{balloon: ball, action: inflate, frames: [1, 6], volume: [1, 8]}}
  - {{balloon: atan, action: puff, frames: [1, 6], pressure: [0, 1]}}
{more}"""


def storyboard(model="neo-hookean", extra="", burst="null", more=""):
    return loads(SPHERE.format(model=model, extra=extra, burst=burst, more=more))


@pytest.fixture(scope="module")
def sphere_board():
    return storyboard()


def test_physics_keys_reach_the_model(sphere_board):
    ball = sphere_board.balloons[0]
    assert ball.physics.model == "neo-hookean" and ball.physics.shear_modulus == 2.0
    assert sphere_board.balloons[1].physics is None
    board = storyboard("gent", ", jm: 12")
    assert board.balloons[0].physics.jm == 12.0


def test_round_balloon_follows_the_sphere_curve_through_the_peak(sphere_board):
    builder = FrameBuilder(sphere_board)
    ball = sphere_board.balloons[0]
    physics = builder.physics(ball)
    radius = (3 * physics.rest_volume / (4 * np.pi)) ** (1 / 3)
    law = Law("neo-hookean", 2.0)
    pressures = []
    for frame in range(1, 7):
        eq = builder.equilibrium(ball, frame)
        ratio = builder.state(ball, frame).volume
        assert eq.volume / physics.rest_volume == pytest.approx(ratio, rel=1e-9)
        pressures.append(eq.pressure)
        if frame > 1:
            assert eq.pressure == pytest.approx(law.sphere_pressure(ratio ** (1 / 3), 0.01 / radius), rel=0.03)
    # the peak (stretch 1.38, volume 2.65) lies between frames 2 and 3: the pressure falls after it
    assert pressures[0] == 0.0 and pressures[1] > pressures[2] > pressures[3] > pressures[5]


def test_frames_are_a_pure_function_of_the_frame(sphere_board):
    in_order = FrameBuilder(sphere_board)
    texts = [in_order.frame_pov(f) for f in range(1, 7)]
    jumped = FrameBuilder(sphere_board)
    assert jumped.frame_pov(5) == texts[4]
    assert jumped.frame_pov(2) == texts[1]
    assert texts[0] != texts[5]


def test_twist_composes_after_the_membrane():
    board = storyboard(more="  - {balloon: ball, action: twist, frames: [1, 6], angle: [0, 90]}\n")
    builder = FrameBuilder(board)
    ball = board.balloons[0]
    membrane_skin = builder.physics(ball).skin(builder.equilibrium(ball, 4))
    expected = twist(membrane_skin, builder.state(ball, 4).twist, ball.axis.base, ball.axis.direction)
    np.testing.assert_allclose(builder.intact_skin(ball, 4).vertices, expected.vertices, atol=1e-12)


def test_stretch_limit_bursts_a_physics_balloon():
    board = storyboard(burst="1.5")
    builder = FrameBuilder(board)
    ball = board.balloons[0]
    # the sphere's stretch is the cube root of the volume ratio: 1.5 is passed at ratio 3.375
    ratios = [builder.state(ball, f).volume for f in range(1, 7)]
    first_over = next(f for f, r in zip(range(1, 7), ratios) if r ** (1 / 3) > 1.5 * 1.01)
    assert builder.burst(ball).frame == first_over
    assert not builder.is_burst(ball, first_over - 1)


def test_thinner_patch_bulges_first():
    """An aneurysm: a tube with a thinner band swells there before anywhere else."""
    text = """\
balloons:
  - id: tube
    resolution: {around: 16, along: 25}
    physics: {model: neo-hookean, thickness: 0.01}
    keyframes:
      - {at: 0.0, pole: true}
      - {at: 0.5, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 1.5, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 2.0, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]], thickness: 0.007}
      - {at: 2.5, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 3.5, points: [[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]}
      - {at: 4.0, pole: true}
output: {frames: 2}
timeline:
  - {balloon: tube, action: inflate, frames: [1, 2], volume: [1, 1.3]}
"""
    board = loads(text)
    builder = FrameBuilder(board)
    tube = board.balloons[0]
    skin = builder.intact_skin(tube, 2)
    rest = builder.rest_surface(tube)

    def ring_radius(surface):
        centre = surface.rings.mean(axis=1, keepdims=True)
        return np.linalg.norm(surface.rings - centre, axis=2).mean(axis=1)

    hoop = ring_radius(skin) / ring_radius(rest)          # hoop stretch of each ring
    height = rest.rings[:, 0, 1]
    assert abs(height[np.argmax(hoop)] - 2.0) < 0.2
    at_one = np.argmin(np.abs(height - 1.0))
    assert hoop.max() > 1.04 * hoop[at_one]


def test_report_csv_and_plot(tmp_path, capsys):
    spec = tmp_path / "ball.yaml"
    spec.write_text(SPHERE.format(model="mooney-rivlin", extra=", alpha: 0.1", burst="null", more=""),
                    encoding="utf-8")
    png = tmp_path / "pv.png"
    assert main(["report", str(spec), "--balloon", "ball", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == HEADER == "frame,volume_ratio,pressure,max_stretch"
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [int(r["frame"]) for r in rows] == list(range(1, 7))
    np.testing.assert_allclose([float(r["volume_ratio"]) for r in rows], 1 + 7 * np.arange(6) / 5, rtol=1e-6)
    # the sphere's stretch is the cube root of the volume ratio (the worst element a little more)
    stretch = np.array([float(r["max_stretch"]) for r in rows])
    cube = np.cbrt([float(r["volume_ratio"]) for r in rows])
    assert np.all(stretch >= cube - 1e-9) and np.all(stretch < cube * 1.05)
    with Image.open(png) as im:
        assert im.size == (600, 400)

    assert main(["report", str(spec), "--balloon", "atan"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    np.testing.assert_allclose([float(r["pressure"]) for r in rows], np.arange(6) / 5, atol=1e-12)
    ratios = [float(r["volume_ratio"]) for r in rows]
    assert ratios[0] == pytest.approx(1.0) and all(b > a for a, b in zip(ratios, ratios[1:]))


def test_report_names_an_unknown_balloon(tmp_path, capsys):
    spec = tmp_path / "ball.yaml"
    spec.write_text(SPHERE.format(model="neo-hookean", extra="", burst="null", more=""), encoding="utf-8")
    assert main(["report", str(spec), "--balloon", "bal"]) != 0
    assert "--balloon: no balloon 'bal' (did you mean 'ball'?)" in capsys.readouterr().err


def test_report_rows_match_the_builder(sphere_board):
    rows = report_rows(sphere_board, "ball")
    builder = FrameBuilder(sphere_board)
    assert rows[3].pressure == builder.equilibrium(sphere_board.balloons[0], 4).pressure


@pytest.mark.povray
def test_rendered_membrane_balloon_grows_by_the_cube_root_of_its_gas(tmp_path):
    """A tiny real render: the round membrane balloon at 3.375 times its volume is 1.5 times
    as wide on the picture (a sphere stays a sphere), and paler (its skin thinned)."""
    from appearance_scenes import balloon, luminance, render_pixels, storyboard as scene

    physics_balloon = balloon(resolution={"around": 32, "along": 20}, material={"filter": 0.0},
                              physics={"model": "neo-hookean", "shear_modulus": 1.0, "thickness": 0.01},
                              axis={"base": [0, 0.2, 0], "direction": [0, 1, 0]})
    sb = scene(tmp_path, balloons=[physics_balloon], output={"width": 160, "height": 120},
               camera={"location": [0, 1, -9], "look_at": [0, 1, 0], "angle": 40},
               timeline=[{"balloon": "red", "action": "inflate", "frames": [1, 4], "volume": [1, 3.375],
                          "law": "linear"}])
    widths, centre = [], []
    for frame in (1, 4):
        px = render_pixels(sb, tmp_path / f"f{frame}", frame)
        background = np.all(np.abs(px - [242, 237, 224]) <= 6, axis=-1)
        widths.append((~background).sum(axis=1).max())
        h, w = background.shape
        centre.append(luminance(px[h // 2 - 3:h // 2 + 3, w // 2 - 3:w // 2 + 3]).mean())
    assert widths[1] / widths[0] == pytest.approx(1.5, rel=0.05)
    assert centre[1] > centre[0] + 5
