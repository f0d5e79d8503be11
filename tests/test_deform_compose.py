"""FrameBuilder.skin composes fill -> puff -> twist -> squash, then burst
(docs/contract.md#the-order-of-deformations);
every deformed skin stays a watertight, outward, genus-0 mesh; the specs do what they say."""

from pathlib import Path

import numpy as np
import pytest

from povballoon.deform import fill, puff, seed_for, squeeze, twist
from povballoon.scene.build import FrameBuilder
from povballoon.geometry import checks
from povballoon.geometry.surface import triangulate
from povballoon.storyboard import load, loads

SPECS = Path(__file__).resolve().parent.parent / "specs"

ALL_AT_ONCE = """
version: 1
output: {width: 32, height: 24, frames: 20, fps: 24, antialias: null}
balloons:
  - id: red
    axis: {base: [0, 0.2, 0], direction: [0, 1, 0]}
    resolution: {around: 32, along: 24}
    keyframes:
      - {at: 0.0, points: [[0.06, 0], [0, 0.06], [-0.06, 0], [0, -0.06]], moduli: 30}
      - {at: 0.5, points: [[0.5, 0], [0, 0.4], [-0.5, 0], [0, -0.4]], moduli: 2}
      - {at: 1.3, points: [[0.7, 0], [0, 0.55], [-0.7, 0], [0, -0.55]], moduli: [1.5, 2, 1.5, 2]}
      - {at: 1.9, pole: true, moduli: 2}
timeline:
  - {balloon: red, action: fill, frames: [1, 12]}
  - {balloon: red, action: puff, frames: [5, 15], pressure: [0, 0.8]}
  - {balloon: red, action: twist, frames: [5, 15], angle: [0, 120]}
  - {balloon: red, action: squash, frames: [8, 15], depth: [0, 0.2],
     indenter: {radius: 0.25, direction: [1, 0, 0], at: 1.2}}
"""


def test_skin_is_fill_then_puff_then_twist_then_squash():
    sb = loads(ALL_AT_ONCE)
    builder = FrameBuilder(sb)
    balloon = sb.balloons[0]
    frame = 11                                    # all four tracks are running
    state = builder.state(balloon, frame)
    assert 0 < state.fill < 1 and state.pressure > 0 and state.twist > 0 and state.squeeze.depth > 0
    base, d = np.array(balloon.axis.base), np.array(balloon.axis.direction)
    s = builder.rest_surface(balloon)
    s = fill(s, state.fill, base, d, seed=seed_for("red"))
    s = puff(s, state.pressure)
    s = twist(s, state.twist, base, d)
    ind = state.squeeze.indenter
    s = squeeze(s, ind.radius, ind.direction, ind.at, state.squeeze.depth, base=base, axis_direction=d)
    assert np.array_equal(builder.skin(balloon, frame).vertices, s.vertices)

    # the order matters: twisting after the squeeze turns the dent away from the finger
    other = squeeze(puff(fill(builder.rest_surface(balloon), state.fill, base, d, seed=seed_for("red")),
                         state.pressure), ind.radius, ind.direction, ind.at, state.squeeze.depth,
                    base=base, axis_direction=d)
    other = twist(other, state.twist, base, d)
    assert not np.allclose(other.vertices, s.vertices)


@pytest.mark.parametrize("frame", [1, 6, 11, 15, 20])
def test_composed_skin_stays_watertight(frame):
    sb = loads(ALL_AT_ONCE)
    builder = FrameBuilder(sb)
    checks.assert_valid_skin(triangulate(builder.skin(sb.balloons[0], frame)))


def test_no_tracks_is_bitwise_the_rest_skin():
    sb = loads(ALL_AT_ONCE.split("timeline:")[0])
    builder = FrameBuilder(sb)
    balloon = sb.balloons[0]
    assert builder.skin(balloon, 7) is builder.rest_surface(balloon)


@pytest.fixture(scope="module")
def life():
    sb = load(SPECS / "life.yaml")
    return FrameBuilder(sb), sb.balloons[0]


@pytest.mark.parametrize("frame", [1, 8, 16, 30, 45, 55, 59])
def test_life_skin_stays_watertight(life, frame):
    builder, balloon = life
    checks.assert_valid_skin(triangulate(builder.skin(balloon, frame)))


def test_life_ends_in_a_burst_and_nothing_is_left(life):
    builder, balloon = life
    burst = builder.burst(balloon)
    assert burst.cause == "stretch"
    assert builder.state(balloon, burst.frame).squeeze.depth > 0     # the finger did it
    assert builder.shreds(balloon, burst.frame) is not None
    assert builder.shreds(balloon, builder.storyboard.output.frames) is None


@pytest.mark.parametrize("name", ["fill", "puff", "squash", "twist", "burst", "life"])
def test_specs_load_and_fit_the_brief(name):
    sb = load(SPECS / f"{name}.yaml")
    out = sb.output
    assert (out.width, out.height, out.fps) == (480, 360, 24)
    assert 1.5 <= out.frames / out.fps <= 3.0
    assert all(b.resolution.around <= 96 and b.resolution.along <= 72 for b in sb.balloons)


def test_burst_spec_bursts_by_its_stretch_limit():
    sb = load(SPECS / "burst.yaml")
    builder = FrameBuilder(sb)
    burst = builder.burst(sb.balloons[0])
    assert (burst.frame, burst.cause) == (37, "stretch")
    assert "inside_vector" not in builder.frame_pov(37)
