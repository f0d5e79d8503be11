"""Squash (thesis 3.2.2, inverse dynamics): the dent takes the sphere's shape, no skin inside it,
depth measured along the press line, a smooth rim, a mirrored dent, and the volume kept."""

from pathlib import Path

import numpy as np
import pytest

from povballoon.deform import dents, puff, squash, squeeze
from povballoon.deform._mesh import faces_of, surface_volume
from povballoon.deform.squash import press_direction, press_hit, push_out, reproject
from povballoon.scene.build import FrameBuilder
from povballoon.geometry import checks
from povballoon.geometry.surface import triangulate
from povballoon.storyboard import load, loads
from test_fill import mean_dihedral
from test_puff import uv_sphere

SPECS = Path(__file__).resolve().parent.parent / "specs"
UP = np.array([0.0, 1.0, 0.0])
BASE = np.array([0.0, -1.0, 0.0])
X = np.array([1.0, 0.0, 0.0])
#: "inside" means deeper than this (rounding of the projection onto the sphere)
INSIDE_TOL = 1e-9


@pytest.fixture(scope="module")
def sphere():
    return uv_sphere(1.0, rings=72, around=96, moduli=1.5)


def max_dihedral(surface) -> float:
    """Largest angle between the normals of two faces sharing an edge, degrees."""
    x, faces = surface.vertices, faces_of(surface)
    n = checks.face_normals(x, faces)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    face_of = np.tile(np.arange(len(faces)), 3)[np.lexsort((edges[:, 1], edges[:, 0]))]
    cos = np.einsum("ij,ij->i", n[face_of[0::2]], n[face_of[1::2]])
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())


def sagitta_bound(surface, radius) -> float:
    """How far a flat triangle between points on a sphere can lie inside it:
    e^2 / (8 r) for the longest edge e."""
    e = checks.edge_lengths(surface.vertices, faces_of(surface)).max()
    return e * e / (8.0 * radius)


def dent_depths(before, after, point, u):
    """Depth of the dent along the press line on the +u side and on the -u side."""
    f = faces_of(before)
    return tuple(press_hit(before.vertices, f, point, side) - press_hit(after.vertices, f, point, side)
                 for side in (u, -u))


@pytest.mark.parametrize("depth", [0.05, 0.2, 0.4])
def test_dent_depth_along_the_press_line_mirrored(sphere, depth):
    out = squeeze(sphere, 0.35, X, 1.0, depth, base=BASE, axis_direction=UP, mirror=True)
    tol = sagitta_bound(sphere, 0.35)
    near, far = dent_depths(sphere, out, np.zeros(3), X)
    assert abs(near - depth) <= tol and abs(far - depth) <= tol  # at 0.2: 0.19934 both (tol 0.0022)


def test_dent_depth_one_side_without_mirror(sphere):
    out = squeeze(sphere, 0.35, X, 1.0, 0.3, base=BASE, axis_direction=UP, mirror=False,
                  conserve_volume=False)
    near, far = dent_depths(sphere, out, np.zeros(3), X)
    assert abs(near - 0.3) <= sagitta_bound(sphere, 0.35)
    assert abs(far) < 1e-12                                            # the far side is untouched:
    back = sphere.vertices[:, 0] < 0
    assert np.array_equal(out.vertices[back], sphere.vertices[back])   # bitwise


def test_no_vertex_inside_the_indenter(sphere):
    for depth in np.linspace(0.0, 0.5, 11):
        ds = dents(sphere, 0.35, (1, 0, 0.4), 0.9, depth, True, BASE, UP)
        out = squash(sphere, ds)
        for dent in ds:
            assert push_out(out.vertices, dent).max() <= INSIDE_TOL


def test_volume_kept_within_2_percent_by_the_bulge(sphere):
    ds = dents(sphere, 0.35, X, 1.0, 0.3, True, BASE, UP)
    v0 = surface_volume(sphere)
    kept = surface_volume(squash(sphere, ds)) / v0
    lost = surface_volume(squash(sphere, ds, conserve_volume=False)) / v0
    assert abs(kept - 1) < 0.02 and abs(kept - 1) < 1e-3                # measured: 0.99998
    assert lost < 0.97                                                  # measured: 0.946


def test_the_rim_is_smooth_not_a_crease(sphere):
    ds = dents(sphere, 0.35, X, 1.0, 0.3, True, BASE, UP)
    projected = sphere.with_vertices(reproject(sphere.vertices, ds))    # the bare sphere imprint
    assert max_dihedral(projected) > 60                                 # measured: 83.5 degrees
    assert max_dihedral(squash(sphere, ds)) < 15                        # measured: 11.6 degrees


def test_the_dent_takes_the_sphere_shape(sphere):
    ds = dents(sphere, 0.35, X, 1.0, 0.3, False, BASE, UP)
    out = squash(sphere, ds, conserve_volume=False)
    dent = ds[0]
    d = np.linalg.norm(out.vertices - dent.centre, axis=1)
    # the skin near the press line lies on the sphere
    core = np.linalg.norm(sphere.vertices[:, 1:], axis=1) < 0.15
    core &= sphere.vertices[:, 0] > 0
    assert core.sum() > 10
    np.testing.assert_allclose(d[core], dent.radius, atol=1e-12)


def test_no_contact_is_no_change(sphere):
    assert squash(sphere, []) is sphere
    far_away = squeeze(sphere, 0.35, X, 5.0, 0.3, base=BASE, axis_direction=UP)   # misses the skin
    assert far_away is sphere


def test_press_direction_is_made_perpendicular_to_the_axis():
    np.testing.assert_allclose(press_direction((1, 1, 0), UP), X)
    with pytest.raises(ValueError, match="parallel"):
        press_direction((0, 2, 0), UP)


@pytest.fixture(scope="module")
def squash_spec():
    sb = load(SPECS / "squash.yaml")
    return FrameBuilder(sb), sb.balloons[0]


def test_squash_spec_no_vertex_inside_at_any_frame(squash_spec):
    builder, balloon = squash_spec
    base = np.asarray(balloon.axis.base, float)
    direction = np.asarray(balloon.axis.direction, float)
    pressed = 0
    for frame in range(1, builder.storyboard.output.frames + 1):
        state = builder.state(balloon, frame)
        sq = state.squeeze
        before = puff(builder.rest_surface(balloon), state.pressure)   # the skin before the squeeze
        ds = dents(before, sq.indenter.radius, sq.indenter.direction, sq.indenter.at, sq.depth,
                   sq.mirror, base, direction)
        skin = builder.skin(balloon, frame)
        for dent in ds:
            assert push_out(skin.vertices, dent).max() <= INSIDE_TOL, frame
        pressed += sq.depth > 0
    assert pressed > 30


@pytest.mark.parametrize("frame", [24, 36, 40])
def test_squash_spec_depth_volume_and_watertight(squash_spec, frame):
    builder, balloon = squash_spec
    state = builder.state(balloon, frame)
    sq = state.squeeze
    before = builder.skin(balloon, 12)              # the squeeze starts after the puff (frame 12)
    after = builder.skin(balloon, frame)
    point = np.asarray(balloon.axis.base) + sq.indenter.at * UP
    u = press_direction(sq.indenter.direction, UP)
    near, far = dent_depths(before, after, point, u)
    tol = sagitta_bound(before, sq.indenter.radius)
    assert abs(near - sq.depth) <= tol and abs(far - sq.depth) <= tol
    assert abs(surface_volume(after) / surface_volume(before) - 1) < 0.02
    checks.assert_valid_skin(triangulate(after))


def test_squash_spec_dent_is_visible_in_the_crease_measure(squash_spec):
    builder, balloon = squash_spec
    assert mean_dihedral(builder.skin(balloon, 36)) > mean_dihedral(builder.skin(balloon, 12))


def test_conserve_volume_key_turns_the_bulge_off():
    text = (SPECS / "squash.yaml").read_text(encoding="utf-8")
    off = loads(text.replace("mirror: true}", "mirror: true, conserve_volume: false}"))
    on = load(SPECS / "squash.yaml")
    assert on.timeline[1].conserve_volume is True and off.timeline[1].conserve_volume is False
    ratios = []
    for sb in (on, off):
        builder = FrameBuilder(sb)
        b = sb.balloons[0]
        ratios.append(surface_volume(builder.skin(b, 36)) / surface_volume(builder.skin(b, 12)))
    assert abs(ratios[0] - 1) < 1e-3                                   # measured: 0.99998
    assert ratios[1] < 0.98                                            # measured: 0.941


def _finger_spheres(pov_text: str) -> list[tuple[np.ndarray, float]]:
    import re

    found = re.findall(r"// the finger pressing balloon \w+\nsphere \{\n  <([^>]*)>, ([0-9.]+)", pov_text)
    return [(np.array([float(c) for c in centre.split(",")]), float(r)) for centre, r in found]


def test_the_finger_is_drawn_where_it_presses_and_only_once_it_has_arrived(squash_spec):
    builder, balloon = squash_spec
    first = builder.state(balloon, 20).squeeze.track.first            # 13 in specs/squash.yaml
    assert _finger_spheres(builder.frame_pov(first - 1)) == []
    fingers = _finger_spheres(builder.frame_pov(36))
    state = builder.state(balloon, 36)
    expected = builder.dents_at(balloon, 36)                          # this frame's dents
    assert len(fingers) == 2 == len(expected)                         # mirror: thumb and finger
    for (centre, radius), dent in zip(fingers, expected):
        np.testing.assert_allclose(centre, dent.centre, atol=1e-6)
        assert radius == pytest.approx(dent.radius)
        # the finger's nearest point is `depth` past where the skin was
        assert np.linalg.norm(dent.contact - centre) == pytest.approx(abs(radius - state.squeeze.depth), abs=1e-5)


def test_show_false_presses_with_an_invisible_finger():
    text = (SPECS / "squash.yaml").read_text(encoding="utf-8")
    hidden = loads(text.replace("at: 1.35}", "at: 1.35, show: false}"))
    assert all(t.indenter.show is False for t in hidden.timeline if t.action == "squash")
    builder = FrameBuilder(hidden)
    assert _finger_spheres(builder.frame_pov(36)) == []
    assert mean_dihedral(builder.skin(hidden.balloons[0], 36)) > mean_dihedral(builder.skin(hidden.balloons[0], 12))


def test_the_finger_goes_when_its_balloon_bursts_gh22():
    """From the burst frame on there is no skin to press: no finger is drawn (before, it
    stayed in the air over the shreds)."""
    text = (SPECS / "squash.yaml").read_text(encoding="utf-8")
    frames = load(SPECS / "squash.yaml").output.frames
    board = loads(text.rstrip("\n") + "\n  - {balloon: " + load(SPECS / "squash.yaml").balloons[0].id
                  + ", action: burst, frame: 30}\n")
    builder = FrameBuilder(board)
    assert len(_finger_spheres(builder.frame_pov(29))) == 2
    assert all(_finger_spheres(builder.frame_pov(f)) == [] for f in (30, 31, frames))
    assert builder.fingers(30) == []
