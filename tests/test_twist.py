"""Twist (thesis fig. 6.4): a ring at fraction s along the axis turns by s * angle."""

from pathlib import Path

import numpy as np
import pytest

from povballoon.deform import principal_stretches, twist
from povballoon.deform.twist import axial_fraction, twist_fraction, twist_vertices
from povballoon.scene.build import FrameBuilder
from povballoon.geometry import checks
from povballoon.geometry.surface import triangulate
from povballoon.storyboard import load
from test_puff import uv_sphere

SPECS = Path(__file__).resolve().parent.parent / "specs"
UP = np.array([0.0, 1.0, 0.0])
BASE = np.array([0.0, -1.0, 0.0])          # uv_sphere's base pole: the axis starts there


def ring_angles(before, after, base, direction):
    """Signed turn of every ring point about the axis, degrees: (R, A)."""
    def radial(p):
        rel = p - base
        return rel - (rel @ direction)[..., None] * direction
    r0, r1 = radial(before.rings), radial(after.rings)
    cross = np.cross(r0, r1) @ direction
    return np.degrees(np.arctan2(cross, np.einsum("...k,...k->...", r0, r1)))


@pytest.mark.parametrize("angle", [90.0, 180.0, -135.0])
def test_rings_turn_by_their_fraction_of_the_angle(angle):
    s = uv_sphere(1.0, rings=41, around=48)
    t = twist(s, angle, BASE, UP)
    turned = ring_angles(s, t, BASE, UP)
    fraction = (s.rings[:, 0, 1] + 1.0) / 2.0                  # height above the base pole / 2
    np.testing.assert_allclose(turned, fraction[:, None] * angle * np.ones((1, 48)), atol=1e-9)
    # base, middle and top rings explicitly
    for ring, s_expected in ((0, fraction[0]), (20, 0.5), (40, fraction[40])):
        np.testing.assert_allclose(turned[ring], s_expected * angle, atol=1e-9)
    assert abs(fraction[20] - 0.5) < 1e-12
    # the poles are on the axis and stay there; the rings keep their height and radius
    np.testing.assert_array_equal(t.poles, s.poles)
    np.testing.assert_allclose(t.rings[..., 1], s.rings[..., 1], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(t.rings[..., [0, 2]], axis=-1),
                               np.linalg.norm(s.rings[..., [0, 2]], axis=-1), atol=1e-12)


def test_twist_turns_like_povray_rotate():
    # POV-Ray's rotate <0, 90, 0> takes +x to -z; a point at the top end turns by the whole angle.
    x = np.array([[1.0, 1.0, 0.0]])
    out = twist_vertices(x, np.array([1.0]), 90.0, np.zeros(3), UP)
    np.testing.assert_allclose(out, [[0.0, 1.0, -1.0]], atol=1e-15)


def test_axial_fraction_runs_from_base_pole_to_top_pole():
    s = uv_sphere(1.0)
    f = axial_fraction(s.vertices, s.poles, BASE, UP)
    assert f[0] == 0.0 and f[-1] == 1.0
    assert np.all(np.diff(f[1:-1].reshape(s.n_rings, -1)[:, 0]) > 0)


def test_zero_twist_is_the_same_skin():
    s = uv_sphere(1.0)
    assert twist(s, 0.0, BASE, UP) is s


def test_twist_keeps_ring_lengths_and_the_volume():
    s = uv_sphere(1.0, rings=60, around=96)
    t = twist(s, 180.0, BASE, UP)
    lam_around, lam_along = principal_stretches(s, t)
    np.testing.assert_allclose(lam_around[1:-1], 1.0, atol=1e-12)   # each ring turns rigidly
    assert lam_along.max() > 1.05                                    # the meridians shear into helices
    v0 = checks.volume(s.vertices, triangulate(s).faces)
    v1 = checks.volume(t.vertices, triangulate(t).faces)
    assert abs(v1 / v0 - 1) < 2e-3


@pytest.mark.parametrize("frame", [12, 30, 50, 60])
def test_twisted_balloon_stays_watertight(frame):
    sb = load(SPECS / "twist.yaml")
    builder = FrameBuilder(sb)
    checks.assert_valid_skin(triangulate(builder.skin(sb.balloons[0], frame)))


def test_twist_spec_turns_its_top_by_the_track_angle():
    sb = load(SPECS / "twist.yaml")
    builder = FrameBuilder(sb)
    balloon = sb.balloons[0]
    before, after = builder.skin(balloon, 12), builder.skin(balloon, 50)   # twist 0 -> 240 degrees
    base = np.asarray(balloon.axis.base, float)
    turned = ring_angles(before, after, base, UP)
    s = twist_fraction(before, base, UP)[1:-1].reshape(turned.shape)
    expected = (s * 240.0 + 180.0) % 360.0 - 180.0                   # arctan2 wraps to (-180, 180]
    np.testing.assert_allclose(turned, expected, atol=1e-6)


# --- open ends: the keyframe sections set the twist's 0 and 1, not the lips (issue 9) ---

ELLIPSE_TUBE = """\
version: 1
output: {width: 32, height: 24, frames: 2, fps: 12}
camera: {location: [0, 1, -8], look_at: [0, 1, 0], angle: 40}
lights: [{location: [4, 6, -6], color: [1, 1, 1], intensity: 1}]
background: {color: [1, 1, 1]}
balloons:
  - id: tube
    resolution: {around: 48, along: 41}
    keyframes:
      - {at: 0.0, points: [[0.6, 0], [0, 0.3], [-0.6, 0], [0, -0.3]], moduli: 2}
      - {at: 1.0, points: [[0.6, 0], [0, 0.3], [-0.6, 0], [0, -0.3]], moduli: 2}
      - {at: 2.0, points: [[0.6, 0], [0, 0.3], [-0.6, 0], [0, -0.3]], moduli: 2}
timeline:
  - {balloon: tube, action: twist, frames: [1, 2], angle: [0, 90]}
"""


def _ring_at(surface, at):
    heights = surface.rings[..., 1].mean(axis=1)
    ring = int(np.argmin(np.abs(heights - at)))
    assert abs(heights[ring] - at) < 1e-9, "the keyframe section is a ring of the mesh"
    return ring


def test_open_ended_twist_turns_the_first_section_0_the_middle_45_the_last_90(tmp_path):
    spec = tmp_path / "tube.yaml"
    spec.write_text(ELLIPSE_TUBE)
    sb = load(spec)
    builder = FrameBuilder(sb)
    tube = sb.balloons[0]
    before, after = builder.skin(tube, 1), builder.skin(tube, 2)
    assert before.lips == (True, True)
    turned = ring_angles(before, after, np.zeros(3), UP)
    first, middle, last = (_ring_at(before, at) for at in (0.0, 1.0, 2.0))
    np.testing.assert_allclose(turned[first], 0.0, atol=1.0)
    np.testing.assert_allclose(turned[middle], 45.0, atol=1.0)
    np.testing.assert_allclose(turned[last], 90.0, atol=1.0)
    # in between, by distance along the axis between the end sections
    quarter = _ring_at(before, 0.5) if np.any(np.isclose(before.rings[..., 1].mean(axis=1), 0.5)) else None
    if quarter is not None:
        np.testing.assert_allclose(turned[quarter], 22.5, atol=1.0)
    # the lips turn rigidly with their end ring, their pole vertices stay on the axis line
    lo, hi = before.body
    np.testing.assert_allclose(turned[:lo], 0.0, atol=1e-9)
    np.testing.assert_allclose(turned[hi + 1:], 90.0, atol=1e-9)
    lip_lengths = np.linalg.norm(np.diff(after.rings[hi:], axis=0), axis=-1)
    np.testing.assert_allclose(lip_lengths, np.linalg.norm(np.diff(before.rings[hi:], axis=0), axis=-1),
                               atol=1e-12)
    checks.assert_valid_skin(triangulate(after))


def test_with_poles_the_fraction_still_runs_from_pole_to_pole():
    import dataclasses
    s = uv_sphere(1.0)
    for body in (None, (0, s.n_rings - 1)):              # no lips: poles at both ends
        skin = dataclasses.replace(s, body=body)
        np.testing.assert_array_equal(twist_fraction(skin, BASE, UP),
                                      axial_fraction(skin.vertices, skin.poles, BASE, UP))
