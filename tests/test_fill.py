"""Fill (thesis 3.2.1, phase 1 of blowing): limp, smaller, creased, sagging at 0; exactly smooth at 1."""

from pathlib import Path

import numpy as np
import pytest

from povballoon.deform import fill, seed_for
from povballoon.deform._mesh import faces_of, surface_volume
from povballoon.scene.build import FrameBuilder
from povballoon.geometry import checks
from povballoon.geometry.surface import triangulate
from povballoon.storyboard import load, loads
from test_puff import uv_sphere

SPECS = Path(__file__).resolve().parent.parent / "specs"
UP = np.array([0.0, 1.0, 0.0])


def mean_dihedral(surface) -> float:
    """Crease measure: mean angle (radians) between the normals of faces sharing an edge."""
    faces = faces_of(surface)
    x = surface.vertices
    n = checks.face_normals(x, faces)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    face_of = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    f1, f2 = face_of[order][0::2], face_of[order][1::2]     # closed mesh: every edge in two faces
    return float(np.mean(np.arccos(np.clip(np.einsum("ij,ij->i", n[f1], n[f2]), -1, 1))))


@pytest.fixture(scope="module")
def balloon_fill():
    sb = load(SPECS / "fill.yaml")
    return FrameBuilder(sb), sb.balloons[0]


def test_fill_one_is_bitwise_the_smooth_shape():
    s = uv_sphere(1.0)
    assert fill(s, 1.0, (0, -1, 0), UP, seed=3) is s


def test_filled_frames_are_bitwise_the_rest_skin(balloon_fill):
    builder, balloon = balloon_fill
    rest = builder.rest_surface(balloon)
    for frame in (36, 37, 48):                      # the fill track ends at 36
        skin = builder.skin(balloon, frame)
        assert np.array_equal(skin.vertices, rest.vertices)


def test_limp_balloon_is_at_most_60_percent_of_its_volume(balloon_fill):
    builder, balloon = balloon_fill
    v_rest = surface_volume(builder.rest_surface(balloon))
    v = [surface_volume(builder.skin(balloon, f)) / v_rest for f in (1, 8, 18, 36)]
    assert v[0] <= 0.6                              # measured: 0.236
    assert v[0] < v[1] < v[2] < v[3] == 1.0         # it fills steadily


def test_limp_balloon_is_creased(balloon_fill):
    builder, balloon = balloon_fill
    limp = mean_dihedral(builder.skin(balloon, 1))
    smooth = mean_dihedral(builder.rest_surface(balloon))
    assert limp > 2.5 * smooth                      # measured: 0.108 vs 0.037 rad


def test_limp_sphere_is_smaller_creased_and_sags():
    s = uv_sphere(1.0, rings=72, around=96)
    limp = fill(s, 0.0, (0, -1, 0), UP, seed=1)
    assert surface_volume(limp) / surface_volume(s) <= 0.6          # measured: 0.237
    assert mean_dihedral(limp) > 3 * mean_dihedral(s)               # measured: 0.123 vs 0.028
    # the base pole (the neck, where it is held) stays; the top falls
    np.testing.assert_array_equal(limp.poles[0], s.poles[0])
    assert limp.poles[1][1] < s.poles[1][1] - 0.3


def test_fill_is_deterministic_and_seeded():
    s = uv_sphere(1.0)
    a = fill(s, 0.2, (0, -1, 0), UP, seed=11).vertices
    b = fill(s, 0.2, (0, -1, 0), UP, seed=11).vertices
    c = fill(s, 0.2, (0, -1, 0), UP, seed=12).vertices
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


@pytest.mark.parametrize("frame", [1, 5, 12, 24])
def test_filling_skin_stays_watertight(balloon_fill, frame):
    builder, balloon = balloon_fill
    checks.assert_valid_skin(triangulate(builder.skin(balloon, frame)))


def limp_skin_of(track_keys: str):
    text = (SPECS / "fill.yaml").read_text(encoding="utf-8")
    text = text.replace("law: deceleration, seed: 2, creases: 6}", f"law: deceleration{track_keys}}}")
    sb = loads(text)
    return FrameBuilder(sb).skin(sb.balloons[0], 1)


def test_fill_keys_seed_and_creases():
    spec = limp_skin_of(", seed: 2, creases: 6").vertices
    assert np.array_equal(limp_skin_of(", seed: 2").vertices, spec)         # creases: 6 is the default
    assert not np.allclose(limp_skin_of(", seed: 3").vertices, spec)
    assert not np.allclose(limp_skin_of(", seed: 2, creases: 12").vertices, spec)
    # no seed (or null): one derived from the balloon's id, the same on every run
    sb = load(SPECS / "fill.yaml")
    rest = FrameBuilder(sb).rest_surface(sb.balloons[0])
    balloon = sb.balloons[0]
    derived = fill(rest, 0.0, balloon.axis.base, balloon.axis.direction, seed=seed_for("red"))
    assert seed_for("red") == 4200685455                                   # zlib.crc32(b"red")
    assert np.array_equal(limp_skin_of("").vertices, derived.vertices)
    assert np.array_equal(limp_skin_of(", seed: null").vertices, derived.vertices)
