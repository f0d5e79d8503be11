"""Thinning, view-dependent transparency, palette quantisation and regions."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from appearance_scenes import balloon, storyboard
from povballoon.look import appearance as A
from povballoon.look.color import linear_from_srgb, scene_color, srgb_from_linear
from povballoon.scene.build import FrameBuilder
from povballoon.geometry.surface import Surface, triangulate


def sphere(radius: float = 1.0, rings: int = 12, around: int = 16) -> Surface:
    """A UV sphere about the y axis in the Surface conventions (u around, v base -> top)."""
    th = np.linspace(0.0, np.pi, rings + 2)[1:-1]
    ph = np.arange(around) / around * 2.0 * np.pi
    x = np.sin(th)[:, None] * np.cos(ph)
    z = -np.sin(th)[:, None] * np.sin(ph)
    y = -np.cos(th)[:, None] * np.ones(around)
    ringpts = radius * np.stack([x, y, z], axis=-1)
    poles = radius * np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    return Surface(ringpts, poles, ph / (2 * np.pi), np.linspace(0, 1, rings + 2)[1:-1],
                   np.ones((rings, around)), np.ones(2))


def scaled(surface: Surface, k: float) -> Surface:
    return surface.with_vertices(surface.vertices * k)


# --- thickness ------------------------------------------------------------------


def test_unstretched_skin_keeps_its_rest_thickness():
    s = sphere()
    np.testing.assert_allclose(A.skin_thickness(s, s), 1.0)
    np.testing.assert_allclose(A.skin_thickness(s, s.with_vertices(s.vertices.copy())), 1.0)


def test_thickness_is_one_over_the_product_of_the_principal_stretches():
    # doubling every length multiplies the area by 4: rubber of constant volume is 1/4 as thick
    s = sphere()
    np.testing.assert_allclose(A.areal_stretch(s, scaled(s, 2.0)), 4.0, rtol=1e-9)
    np.testing.assert_allclose(A.skin_thickness(s, scaled(s, 2.0)), 0.25, rtol=1e-9)
    np.testing.assert_allclose(A.skin_thickness(s, scaled(s, 2.0), strength=0.5), 0.5, rtol=1e-9)
    np.testing.assert_allclose(A.skin_thickness(s, scaled(s, 2.0), strength=0.0), 1.0)


def test_areal_stretch_agrees_with_the_principal_stretches_without_shear():
    from povballoon.deform.stretch import principal_stretches

    s = sphere(rings=24, around=32)
    stretched = s.with_vertices(s.vertices * np.array([1.5, 1.0, 1.5]))
    lam_around, lam_along = principal_stretches(s, stretched)
    ring = slice(1, -1)
    np.testing.assert_allclose(A.areal_stretch(s, stretched)[ring], (lam_around * lam_along)[ring], rtol=0.05)


def test_twist_shears_the_skin_without_thinning_it():
    # turning rings rigidly (a twist) keeps every area: no paling, though the
    # meridians lengthen
    from povballoon.deform.stretch import principal_stretches

    s = sphere(rings=24, around=32)
    y = s.vertices[:, 1]
    phi = 1.2 * (y + 1.0)                                   # radians, growing along the axis
    x, z = s.vertices[:, 0], s.vertices[:, 2]
    twisted = s.with_vertices(np.stack([x * np.cos(phi) - z * np.sin(phi), y,
                                        x * np.sin(phi) + z * np.cos(phi)], axis=1))
    ring = slice(1, -1)
    np.testing.assert_allclose(A.areal_stretch(s, twisted)[ring], 1.0, atol=0.02)
    lam_around, lam_along = principal_stretches(s, twisted)
    assert (lam_around * lam_along)[ring].max() > 1.3


def test_slack_skin_is_not_thicker_than_at_rest_and_thinness_is_bounded():
    s = sphere()
    np.testing.assert_allclose(A.skin_thickness(s, scaled(s, 0.5)), 1.0)
    assert A.skin_thickness(s, scaled(s, 100.0)).min() == A.H_MIN


def test_puffed_balloon_thins_most_where_the_modulus_is_lowest(tmp_path):
    # moduli per control point: soft at +-x (points 0, 2), stiff at +-y (points 1, 3)
    kfs = [
        {"at": 0.0, "pole": True, "moduli": 3.0},
        {"at": 0.8, "points": [[0.8, 0], [0, 0.8], [-0.8, 0], [0, -0.8]], "moduli": [0.5, 4, 0.5, 4]},
        {"at": 1.6, "pole": True, "moduli": 3.0},
    ]
    sb = storyboard(tmp_path, balloons=[balloon(keyframes=kfs, resolution={"around": 16, "along": 9})])
    fb = FrameBuilder(sb)
    b = sb.balloons[0]
    rest, puffed = fb.rest_surface(b), fb.skin(b, 4)
    h = A.skin_thickness(rest, puffed)[1:-1].reshape(rest.moduli.shape)
    middle = rest.n_rings // 2
    soft, stiff = h[middle, 0], h[middle, 4]                 # u = 0 (x), u = 1/4 (y)
    assert soft < stiff < 1.0


# --- quantisation ---------------------------------------------------------------------


def test_quantise_maps_rest_to_level_zero_and_thinnest_to_the_last_level():
    k, h_of = A.quantise(np.array([1.0, A.H_MIN, 0.55, 0.0]), 10)
    assert k.tolist()[:2] == [0, 9] and k[3] == 9
    assert h_of[0] == 1.0 and h_of[-1] == pytest.approx(A.H_MIN)
    assert np.all(np.diff(h_of) < 0)
    assert abs(h_of[k[2]] - 0.55) <= (1 - A.H_MIN) / 9 / 2 + 1e-12


def test_quantise_gives_thicker_skin_geometric_levels_above_the_thin_ones():
    """A membrane's thick neck (h > 1 at rest): levels after the thin ones, h = 1.1^j
    (10 levels: step 0.1), within half a step in log; none added when nothing is thick."""
    h = np.array([1.0, 0.5, 2.0, 1.04, 4.0, 100.0])
    k, h_of = A.quantise(h, 10)
    assert np.all(np.diff(h_of) < 0)                  # thicker first: a face's mean level is between
    assert h_of[k[0]] == 1.0 and k[3] == k[0]        # 1.04 is nearer 1 than 1.1
    assert k[4] < k[2] < k[0] < k[1] and h_of[k[1]] == pytest.approx(0.5)
    for i in (2, 4):
        assert abs(np.log(h_of[k[i]] / h[i])) <= 0.5 * np.log(1.1) + 1e-12
    assert h_of[k[5]] == pytest.approx(1.1 ** round(np.log(A.H_MAX) / np.log(1.1)))     # capped at H_MAX
    assert len(A.quantise(np.array([1.0, 0.3]), 10)[1]) == 10


# --- the look: Kay–Greenberg ---------------------------------------------------------------


def test_thin_skin_is_lighter_and_clearer():
    c = scene_color((0.85, 0.05, 0.1))
    thick = A.skin_rgbft(c, 0.3, 0.0, 1.0, 1.0)
    thin = A.skin_rgbft(c, 0.3, 0.0, 0.4, 1.0)
    assert thick[:3] == pytest.approx(c) and thick[3] == pytest.approx(0.3)
    assert all(a > b for a, b in zip(thin[:3], thick[:3]))
    assert thin[3] == pytest.approx(0.3 ** 0.4)                   # t = T^d (thesis 3.3.1)


def test_skin_is_clearest_face_on_and_opaque_at_the_silhouette():
    c = scene_color((0.85, 0.05, 0.1))
    entries = A.skin_pigment(c, 0.85, 0.0, 1.0, silhouette=1.0)
    values = [v for v, _ in entries]
    assert values == sorted(values) and values[0] == 0.0 and values[-1] == 1.0
    by_value = dict(entries)
    assert by_value[1.0][3] == pytest.approx(0.85)                 # face-on: the material's filter
    assert by_value[0.5][3] < 0.05                                 # edge-on: nearly opaque
    # at 60 degrees the path is twice as long: f^(h / cos 60) = f^2
    assert by_value[round(1 - 60 / 180, 6)][3] == pytest.approx(0.85 ** 2, abs=1e-6)
    # the far wall seen from inside mirrors the front about 0.5
    for v, rgbft in entries:
        assert by_value[round(1 - v, 6)] == rgbft


def test_no_view_dependence_gives_a_plain_colour():
    c = scene_color((0.2, 0.4, 0.9))
    assert len(A.skin_pigment(c, 0.5, 0.0, 1.0, silhouette=0.0)) == 1
    assert len(A.skin_pigment(c, 0.0, 0.0, 0.5, silhouette=1.0)) == 1   # opaque: nothing to see through


def test_filter_plus_transmit_stays_below_one():
    rgbft = A.skin_rgbft((0.5, 0.5, 0.5), 0.5, 0.5, 0.2, 1.0)
    assert rgbft[3] + rgbft[4] <= A.MAX_CLEAR + 1e-9


def test_ink_fades_as_the_skin_thins():
    assert A.ink_opacity(1.0) == pytest.approx(A.INK_OPACITY)
    assert A.ink_opacity(0.3) < A.ink_opacity(0.6) < A.ink_opacity(1.0)
    assert A.ink_opacity(0.5) == pytest.approx(1 - (1 - A.INK_OPACITY) ** 0.5)


# --- regions and the palette ----------------------------------------------------------------


def region(color=(0.1, 0.2, 0.9), u=None, v=None, polygon=None, filter=None):
    return SimpleNamespace(color=color, u=u, v=v, polygon=polygon, filter=filter, transmit=None)


def test_regions_paint_faces_by_their_uv_centroid_later_ones_on_top():
    mesh = triangulate(sphere(rings=12, around=16))
    stripe = region(u=(0.0, 0.25))
    band = region(v=(0.4, 0.6))
    wrap = region(u=(0.9, 0.1), v=(0.0, 0.2))                     # across the seam
    tri = region(polygon=((0.5, 0.7), (0.8, 0.7), (0.65, 0.95)))
    r = A.face_regions([stripe, band, wrap, tri], mesh)
    centroid = mesh.uv[mesh.uv_faces].mean(axis=1)
    u, v = centroid[:, 0], centroid[:, 1]
    assert np.all(r[(u < 0.25) & ((v < 0.4) | (v > 0.6)) & (v > 0.2)] == 1)
    assert np.all(r[(v > 0.4) & (v < 0.6)] == 2)
    assert np.all(r[((u > 0.9) | (u < 0.1)) & (v < 0.2)] == 3)
    assert np.all(r[(u > 0.3) & (u < 0.88) & ((v < 0.4) | (v > 0.6)) & (v < 0.69)] == 0)
    inside_tri = A._in_polygon(centroid, np.array(tri.polygon))
    assert inside_tri.any() and np.all(r[inside_tri] == 4)


def test_blended_palette_holds_only_used_textures_and_corners_index_it():
    s = sphere()
    mesh = triangulate(s)
    thickness = np.linspace(1.0, 0.3, len(s.vertices))
    material = SimpleNamespace(color=(0.85, 0.05, 0.1), filter=0.3, transmit=0.0)
    params = A.ThinningParams(levels=8, blend=True)   # per-corner textures
    app = A.skin_appearance(material, [region(v=(0.0, 0.5))], mesh, thickness, params)
    assert app.corner_textures.shape == mesh.faces.shape
    assert app.corner_textures.min() == 0 and app.corner_textures.max() == len(app.textures) - 1
    keys = [(t.region, t.decal, t.level) for t in app.textures]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    # a corner's texture has the level of its vertex, and all corners of a face share a region
    level, _ = A.quantise(thickness, 8)
    tex = np.array([t.level for t in app.textures])[app.corner_textures]
    np.testing.assert_array_equal(tex, level[mesh.faces])
    reg = np.array([t.region for t in app.textures])[app.corner_textures]
    assert np.all(reg == reg[:, :1])


def test_decal_layer_only_on_faces_near_the_decal():
    mesh = triangulate(sphere())
    material = SimpleNamespace(color=(0.85, 0.05, 0.1), filter=0.3, transmit=0.0)
    decal = SimpleNamespace(u=(0.1, 0.3), v=(0.4, 0.6))
    app = A.skin_appearance(material, (), mesh, np.ones(len(mesh.vertices)), A.ThinningParams(),
                            decal=decal)
    with_decal = np.array([t.decal for t in app.textures])[app.corner_textures[:, 0]]
    corners = mesh.uv[mesh.uv_faces]
    centre_in = ((corners[..., 0].mean(1) > 0.1) & (corners[..., 0].mean(1) < 0.3)
                 & (corners[..., 1].mean(1) > 0.4) & (corners[..., 1].mean(1) < 0.6))
    assert with_decal[centre_in].all()
    assert 0 < with_decal.mean() < 0.3


def test_decal_aspect_on_a_sphere():
    # u 0..0.5 around the equator band v 0.4..0.6 of a unit sphere:
    # width ~ half the circumference, height ~ 0.2 of the meridian (pi)
    s = sphere(rings=40, around=64)
    aspect = A.decal_aspect(s, (0.0, 0.5), (0.4, 0.6))
    expected = (0.5 * 2 * np.pi * 0.98) / (0.2 * np.pi)
    assert aspect == pytest.approx(expected, rel=0.05)


def test_by_default_each_face_wears_the_texture_of_its_corners_mean_level_gh14():
    s = sphere()
    mesh = triangulate(s)
    thickness = np.linspace(1.0, 0.3, len(s.vertices))
    material = SimpleNamespace(color=(0.85, 0.05, 0.1), filter=0.3, transmit=0.0)
    app = A.skin_appearance(material, [], mesh, thickness, A.ThinningParams(levels=8))
    assert np.all(app.corner_textures == app.corner_textures[:, :1])          # one texture per face
    level, _ = A.quantise(thickness, 8)
    tex = np.array([t.level for t in app.textures])[app.corner_textures[:, 0]]
    np.testing.assert_array_equal(tex, np.rint(level[mesh.faces].mean(axis=1)))
    assert len({(t.region, t.level) for t in app.textures}) == len(app.textures)


def test_vertex_areas_sum_to_the_surface_area_of_a_sphere():
    s = sphere()
    faces = triangulate(s).faces
    a, b, c = (s.vertices[faces[:, k]] for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    np.testing.assert_allclose(A.skin_areas(s).sum(), area.sum(), rtol=1e-12)
    # each vertex gets a third of every triangle around it
    expected = sum(np.bincount(faces[:, k], area / 3, len(s.vertices)) for k in range(3))
    np.testing.assert_allclose(A.skin_areas(s), expected, rtol=1e-12)


def test_the_colour_transform_is_srgb_both_ways():
    srgb = np.linspace(0, 1, 101)
    linear = linear_from_srgb(srgb)
    assert linear[0] == 0 and linear[-1] == pytest.approx(1) and np.all(np.diff(linear) > 0)
    assert linear_from_srgb(0.5) == pytest.approx(0.214041, abs=1e-6)      # IEC 61966-2-1
    assert linear_from_srgb(0.04) == pytest.approx(0.04 / 12.92)            # the linear toe
    np.testing.assert_allclose(srgb_from_linear(linear), srgb, atol=1e-12)
    assert scene_color((1, 0.5, 0)) == (1.0, 0.214041, 0.0)
