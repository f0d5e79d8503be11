"""Invariants of the sweep (povballoon.geometry.sweep) and the mesh self-checks.

Balloons are built directly from the model (as the loader will: read-only
float64 arrays), not from YAML.
"""

from __future__ import annotations

import numpy as np
import pytest

from povballoon.geometry import checks
from povballoon.geometry.splines import control_arc_fractions, resample_equal_arc
from povballoon.geometry.surface import triangulate
from povballoon.geometry.sweep import (
    NECK_CAP_RINGS,
    axis_frame,
    ring_budget,
    sweep,
    to_world,
)
from povballoon.storyboard.model import Axis, Balloon, Keyframe, Resolution


def frozen(values) -> np.ndarray:
    a = np.array(values, dtype=np.float64)
    a.setflags(write=False)
    return a


def section(at: float, points, moduli) -> Keyframe:
    points = frozen(points)
    return Keyframe(at=at, points=points, moduli=frozen(np.broadcast_to(moduli, len(points))))


def pole(at: float, modulus: float) -> Keyframe:
    return Keyframe(at=at, points=None, moduli=frozen([modulus]), pole=True)


def circle(radius: float, n: int = 8, center=(0.0, 0.0)) -> np.ndarray:
    angle = 2 * np.pi * np.arange(n) / n
    return np.column_stack([radius * np.cos(angle) + center[0], radius * np.sin(angle) + center[1]])


def diamond(r: float) -> list[list[float]]:
    return [[r, 0], [0, r], [-r, 0], [0, -r]]


def sphere(around=96, along=72, axis=Axis(), n_latitudes=7, points=8) -> Balloon:
    """A radius-1 sphere: circle sections at n latitudes, poles at both ends."""
    theta = np.pi * np.arange(1, n_latitudes + 1) / (n_latitudes + 1)
    keyframes = [pole(0.0, 1.0)]
    keyframes += [section(1 - np.cos(t), circle(np.sin(t), points), 1.0) for t in theta]
    keyframes += [pole(2.0, 1.0)]
    return Balloon(id="sphere", keyframes=tuple(keyframes), axis=axis,
                   resolution=Resolution(around=around, along=along))


def mission_example(around=96, along=72) -> Balloon:
    """The balloon of docs/contract.md#storyboard-contract-v1: an open neck at 0.0, a pole at 2.3."""
    keyframes = (
        section(0.0, diamond(0.06), 4.0),
        section(0.3, diamond(0.15), 3.0),
        section(1.1, diamond(0.8), [1, 1.3, 1, 1.3]),
        section(1.9, diamond(0.65), 1.5),
        pole(2.3, 2.0),
    )
    return Balloon(id="red", keyframes=keyframes, axis=Axis(base=(0, 0, 0), direction=(0, 1, 0)),
                   resolution=Resolution(around=around, along=along))


def asymmetric(around=64, along=40) -> Balloon:
    """Different point counts per keyframe, off-centre and non-convex-ish sections,
    per-point moduli, a tilted axis, a pole at the base and an open top."""
    rng = np.random.default_rng(7)
    star5 = circle(0.5, 5) * (1 + 0.2 * rng.uniform(-1, 1, (5, 1)))
    keyframes = (
        pole(-0.2, 0.8),
        section(0.3, [[0.4, 0.0], [0.1, 0.3], [-0.3, 0.05]], [1.0, 2.0, 3.0]),
        section(0.9, star5 + [0.1, 0.05], np.linspace(1, 2, 5)),
        section(1.5, circle(0.35, 7) * [1.3, 0.8], 2.5),
        section(2.0, circle(0.15, 11, center=(0.05, 0.0)), np.linspace(0.5, 5, 11)),
    )
    return Balloon(id="odd", keyframes=keyframes,
                   axis=Axis(base=(1.0, -2.0, 0.5), direction=(1.0, 2.0, 3.0)),
                   resolution=Resolution(around=around, along=along))


def two_necks() -> Balloon:
    """Open at both ends (two lips), axis along world x (the (0, 0, 1) reference)."""
    keyframes = (section(0.0, circle(0.2, 6), 1.0), section(1.0, diamond(0.5), 2.0),
                 section(1.6, circle(0.2, 5), 1.0))
    return Balloon(id="tube", keyframes=keyframes, axis=Axis(direction=(3.0, 0.1, 0.0)),
                   resolution=Resolution(around=48, along=30))


def one_section() -> Balloon:
    return Balloon(id="disc", keyframes=(section(0.5, circle(0.3, 5), 1.0),),
                   resolution=Resolution(around=24, along=10))


def pole_and_section() -> Balloon:
    return Balloon(id="cup", keyframes=(pole(0.0, 1.0), section(0.4, circle(0.3, 6), 2.0)),
                   resolution=Resolution(around=32, along=12))


BALLOONS = {
    "sphere": sphere,
    "mission": mission_example,
    "mission_fine": lambda: mission_example(256, 200),
    "asymmetric": asymmetric,
    "two_necks": two_necks,
    "one_section": one_section,
    "pole_and_section": pole_and_section,
    "coarse": lambda: mission_example(around=3, along=2),
}


def axial(balloon: Balloon, points: np.ndarray) -> np.ndarray:
    """Distance along the balloon's axis of world points (..., 3)."""
    d = np.asarray(balloon.axis.direction, float)
    return (points - np.asarray(balloon.axis.base)) @ (d / np.linalg.norm(d))


# --- the section frame -------------------------------------------------------


@pytest.mark.parametrize("direction", [(0, 1, 0), (1, 2, 3), (1, 0.1, 0), (-1, 0, 0), (0, 0, -2)])
def test_axis_frame_is_a_right_handed_orthonormal_frame_on_the_axis(direction):
    base = (0.5, -1.0, 2.0)
    world_from_section = axis_frame(Axis(base=base, direction=direction))
    rotation = world_from_section[:3, :3]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-15)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    np.testing.assert_allclose(rotation[:, 2], d, atol=1e-15)
    np.testing.assert_allclose(rotation[:, 1], np.cross(d, rotation[:, 0]), atol=1e-15)  # y = axis x x
    np.testing.assert_allclose(world_from_section[:3, 3], base)
    np.testing.assert_allclose(to_world(world_from_section, np.array([0.0, 0.0, 2.0])), np.add(base, 2 * d))


def test_axis_frame_reference_is_world_x_or_world_z_near_x():
    up = axis_frame(Axis(direction=(0, 5, 0)))
    np.testing.assert_allclose(up[:3, 0], [1, 0, 0])
    np.testing.assert_allclose(up[:3, 1], [0, 0, -1])
    tilted = axis_frame(Axis(direction=(0, 1, 1)))
    np.testing.assert_allclose(tilted[:3, 0], [1, 0, 0], atol=1e-15)
    near_x = axis_frame(Axis(direction=(1, 0.1, 0)))
    np.testing.assert_allclose(near_x[:3, 0], [0, 0, 1], atol=1e-15)


# --- every mesh is a valid skin -----------------------------------------------


@pytest.mark.parametrize("name", list(BALLOONS))
def test_every_swept_mesh_is_a_closed_outward_skin(name):
    surface = sweep(BALLOONS[name]())
    mesh = triangulate(surface)
    checks.assert_closed_manifold(mesh)
    assert checks.euler_characteristic(mesh) == 2
    assert checks.signed_volume(mesh) > 0
    checks.assert_unit_normals(mesh)
    checks.assert_outward_normals(mesh)
    checks.assert_no_degenerate_triangles(mesh)
    checks.assert_valid_skin(mesh)
    assert np.isfinite(mesh.vertices).all()


@pytest.mark.parametrize("name", list(BALLOONS))
def test_uv_run_around_from_the_first_control_point_and_along_from_base_to_top(name):
    surface = sweep(BALLOONS[name]())
    A = surface.n_around
    np.testing.assert_array_equal(surface.u, np.arange(A) / A)
    assert surface.u[0] == 0 and surface.u[-1] < 1
    assert surface.v.shape == (surface.n_rings,)
    assert 0 < surface.v[0] and surface.v[-1] < 1 and np.all(np.diff(surface.v) > 0)
    balloon = BALLOONS[name]()
    d_axial = axial(balloon, surface.rings).mean(axis=1)
    if name not in ("one_section",):                       # rings climb the axis base -> top
        assert axial(balloon, surface.poles[0]) < d_axial[0] and d_axial[-1] < axial(balloon, surface.poles[1])


@pytest.mark.parametrize("name", list(BALLOONS))
def test_moduli_are_positive_and_within_the_data_range(name):
    balloon = BALLOONS[name]()
    surface = sweep(balloon)
    data = np.concatenate([kf.moduli for kf in balloon.keyframes])
    moduli = surface.vertex_moduli
    assert moduli.shape == (surface.n_rings * surface.n_around + 2,)
    assert moduli.min() > 0
    assert data.min() - 1e-12 <= moduli.min() and moduli.max() <= data.max() + 1e-12


@pytest.mark.parametrize("name", list(BALLOONS))
def test_columns_climb_the_axis_without_folding(name):
    balloon = BALLOONS[name]()
    surface = sweep(balloon)
    A = surface.n_around
    chain = np.concatenate([np.repeat(surface.poles[:1, None], A, axis=1), surface.rings,
                            np.repeat(surface.poles[1:, None], A, axis=1)])
    assert np.diff(axial(balloon, chain), axis=0).min() > 0


# --- the sphere ---------------------------------------------------------------


@pytest.mark.parametrize("axis", [Axis(), Axis(base=(1.0, -2.0, 0.5), direction=(1.0, 2.0, 3.0))])
@pytest.mark.parametrize("resolution", [(96, 72), (40, 24)])
def test_sphere_from_circle_sections_is_reproduced(axis, resolution):
    balloon = sphere(*resolution, axis=axis)
    surface = sweep(balloon)
    assert surface.n_rings == resolution[1]                # two poles: no lips
    d = np.asarray(axis.direction, float) / np.linalg.norm(axis.direction)
    center = np.asarray(axis.base) + d
    radius = np.linalg.norm(surface.vertices - center, axis=1)
    assert np.abs(radius - 1).max() < 0.005
    np.testing.assert_allclose(surface.poles, [axis.base, np.asarray(axis.base) + 2 * d], atol=1e-14)


def test_sphere_poles_meet_the_axis_at_a_right_angle():
    balloon = sphere()
    surface = sweep(balloon)
    mesh = triangulate(surface)
    for ring, pole_point, sign, normal in [(surface.rings[0], surface.poles[0], 1, mesh.normals[0]),
                                           (surface.rings[-1], surface.poles[1], -1, mesh.normals[-1])]:
        gap = sign * (axial(balloon, ring) - axial(balloon, pole_point))   # (A,) axial gap to the pole
        r = np.linalg.norm(ring[:, [0, 2]], axis=1)
        assert np.ptp(gap) < 1e-3 * gap.mean()             # the nearest ring lies in a plane ⟂ the axis
        # round like a sphere: gap = R - sqrt(R^2 - r^2) ~ r^2 / 2R; a cone tip would give gap ~ r
        np.testing.assert_allclose(gap / (r**2 / 2), 1.0, atol=0.1)
        assert 0 < r.mean() < 0.1
        np.testing.assert_allclose(normal, [0, -sign, 0], atol=1e-9)        # pole normal along the axis


def test_pole_of_the_mission_example_is_round_not_a_cone():
    balloon = mission_example()
    surface = sweep(balloon)
    mesh = triangulate(surface)
    np.testing.assert_allclose(mesh.normals[-1], [0, 1, 0], atol=1e-9)
    top = surface.poles[1]
    # moving toward the pole the axial gap shrinks like r^2 (slope -> 0), not like r
    r = np.linalg.norm(surface.rings[-4:, :, [0, 2]], axis=2).mean(axis=1)
    gap = axial(balloon, top) - axial(balloon, surface.rings[-4:]).mean(axis=1)
    slope = gap / r
    assert np.all(np.diff(slope) < 0) and slope[-1] < 0.2 * slope[0] + 0.05
    # ring normals next to the pole are within a few degrees of the pole normal
    A = surface.n_around
    last = mesh.normals[1 + (surface.n_rings - 1) * A: 1 + surface.n_rings * A]
    assert np.degrees(np.arccos(last @ [0, 1, 0])).max() < 10


# --- keyframes stay where the user put them -----------------------------------


@pytest.mark.parametrize("name", ["mission", "asymmetric", "sphere", "two_necks"])
def test_keyframe_rings_are_exactly_in_the_mesh_at_their_at(name):
    balloon = BALLOONS[name]()
    surface = sweep(balloon)
    world_from_section = axis_frame(balloon.axis)
    A = surface.n_around
    found = []
    for kf in balloon.keyframes:
        if kf.pole:
            continue
        ring = resample_equal_arc(kf.points, A)
        if np.dot(ring[:, 0], np.roll(ring[:, 1], -1)) < np.dot(np.roll(ring[:, 0], -1), ring[:, 1]):
            ring = np.concatenate([ring[:1], ring[:0:-1]])  # clockwise input is read backwards
        expected = to_world(world_from_section, np.column_stack([ring, np.full(A, kf.at)]))
        match = [i for i in range(surface.n_rings) if np.allclose(surface.rings[i], expected, rtol=0, atol=1e-14)]
        assert len(match) == 1, f"keyframe at {kf.at} not a ring of the mesh"
        np.testing.assert_allclose(axial(balloon, surface.rings[match[0]]), kf.at, atol=1e-13)
        np.testing.assert_array_equal(surface.rings[match[0]][0], to_world(world_from_section, np.append(kf.points[0], kf.at)))
        found.append(match[0])
    assert found == sorted(found)


def test_moduli_equal_the_given_values_at_the_keyframes_control_points():
    balloon = mission_example()
    surface = sweep(balloon)
    A = surface.n_around
    rings = {}
    for kf in balloon.keyframes:
        if not kf.pole:
            i = int(np.argmin(np.abs(axial(balloon, surface.rings).mean(axis=1) - kf.at)))
            rings[kf.at] = i
    np.testing.assert_allclose(surface.moduli[rings[0.0]], 4.0)
    np.testing.assert_allclose(surface.moduli[rings[0.3]], 3.0)
    np.testing.assert_allclose(surface.moduli[rings[1.9]], 1.5)
    control = np.round(control_arc_fractions(balloon.keyframes[2].points) * A).astype(int)
    np.testing.assert_array_equal(control, [0, 24, 48, 72])
    np.testing.assert_allclose(surface.moduli[rings[1.1]][control], [1, 1.3, 1, 1.3], atol=1e-12)
    assert surface.pole_moduli[1] == 2.0                   # the pole keyframe's modulus
    assert surface.pole_moduli[0] == 4.0                   # the lip's pole: the neck's modulus
    between = surface.moduli[rings[1.1]]
    assert between.min() >= 1.0 and between.max() <= 1.3   # around: shape-preserving


def test_per_point_moduli_are_interpolated_around_then_along():
    # 12 evenly spaced control points, 96 around: control point j is ring point 8 j
    moduli = np.array([0.5, 5, 1, 4, 2, 3, 0.7, 2.2, 4.4, 1.1, 3.3, 0.9])
    keyframes = (pole(0.0, 1.0), section(0.5, circle(0.4, 12), moduli),
                 section(1.0, circle(0.5, 12), 2.0), pole(1.4, 3.0))
    balloon = Balloon(id="m", keyframes=keyframes, resolution=Resolution(around=96, along=40))
    surface = sweep(balloon)
    s = axial(balloon, surface.rings).mean(axis=1)
    i = int(np.argmin(np.abs(s - 0.5)))
    np.testing.assert_allclose(surface.moduli[i, ::8], moduli, atol=1e-12)
    for a, b in zip(range(0, 96, 8), range(8, 104, 8)):    # between control points: between their values
        lo, hi = sorted((moduli[a // 8], moduli[(b // 8) % 12]))
        assert lo - 1e-12 <= surface.moduli[i, a:b].min() and surface.moduli[i, a:b].max() <= hi + 1e-12
    j = int(np.argmin(np.abs(s - 1.0)))
    np.testing.assert_allclose(surface.moduli[j], 2.0, atol=1e-12)
    np.testing.assert_array_equal(surface.pole_moduli, [1.0, 3.0])
    # along: every column is monotone between keyframes where its data are (PCHIP)
    col = surface.moduli[j:, 0]                            # from the 2.0 ring toward the 3.0 pole
    assert np.all(np.diff(col) >= -1e-12) and col.max() <= 3.0


def test_a_clockwise_section_gives_the_same_skin():
    ccw = mission_example()
    keyframes = tuple(
        kf if kf.pole else section(kf.at, np.concatenate([kf.points[:1], kf.points[:0:-1]]),
                                   np.concatenate([kf.moduli[:1], kf.moduli[:0:-1]]))
        for kf in ccw.keyframes)
    cw = Balloon(id="red", keyframes=keyframes, resolution=ccw.resolution)
    a, b = sweep(ccw), sweep(cw)
    np.testing.assert_allclose(a.rings, b.rings, atol=1e-12)
    np.testing.assert_allclose(a.moduli, b.moduli, atol=1e-12)
    assert checks.signed_volume(triangulate(b)) > 0


# --- ring budget, lips -------------------------------------------------------


def test_ring_count_is_along_plus_the_lips():
    assert sweep(mission_example(96, 72)).n_rings == 72 + NECK_CAP_RINGS      # one open end
    assert sweep(sphere(32, 30)).n_rings == 30                               # two poles
    assert sweep(two_necks()).n_rings == 30 + 2 * NECK_CAP_RINGS             # two open ends
    # along below the keyframe rings: the keyframe rings only
    assert sweep(mission_example(16, 2)).n_rings == 4 + NECK_CAP_RINGS
    assert sweep(sphere(16, 3)).n_rings == 7


def test_ring_budget_gives_every_interval_a_ring_then_spreads_by_length():
    counts = ring_budget(np.array([0.3, 0.8, 0.8, 0.5]), 68)
    assert counts.sum() == 68 and counts.min() >= 1
    spacing = np.array([0.3, 0.8, 0.8, 0.5]) / (counts + 1)
    assert np.ptp(spacing) < 0.8 / 20                       # near-equal spacing everywhere
    np.testing.assert_array_equal(ring_budget(np.array([1.0, 1.0, 1.0]), 7), [3, 2, 2])   # ties: earlier first
    np.testing.assert_array_equal(ring_budget(np.array([0.1, 2.0, 1.0]), 2), [0, 1, 1])   # short budget
    np.testing.assert_array_equal(ring_budget(np.array([1.0, 2.0]), 0), [0, 0])
    np.testing.assert_array_equal(ring_budget(np.array([1.0, 2.0]), -3), [0, 0])


def test_every_keyframe_interval_gets_in_between_rings():
    balloon = mission_example(96, 72)
    surface = sweep(balloon)
    s = axial(balloon, surface.rings).mean(axis=1)
    ats = [kf.at for kf in balloon.keyframes]
    for lo, hi in zip(ats[:-1], ats[1:]):
        assert np.sum((s > lo + 1e-9) & (s < hi - 1e-9)) >= 1


def test_open_neck_is_closed_by_a_rounded_lip_beyond_the_end_section():
    balloon = mission_example()
    surface = sweep(balloon)
    mesh = triangulate(surface)
    lip = surface.rings[:NECK_CAP_RINGS]                   # rings before the neck section
    assert np.all(axial(balloon, lip) < 0) and axial(balloon, surface.poles[0]) < axial(balloon, lip).min()
    np.testing.assert_allclose(axial(balloon, surface.rings[NECK_CAP_RINGS]), 0.0, atol=1e-15)
    r = np.linalg.norm(lip[:, :, [0, 2]], axis=2).mean(axis=1)
    assert np.all(np.diff(r) > 0) and r[-1] <= 0.06 + 1e-12   # curling into the axis
    np.testing.assert_allclose(mesh.normals[0], [0, -1, 0], atol=1e-9)   # round, not a tip
    # smooth: neighbouring vertex normals differ by little, along and around, lip included
    R, A = surface.n_rings, surface.n_around
    n = mesh.normals[1:-1].reshape(R, A, 3)
    along = np.degrees(np.arccos(np.clip(np.sum(n[1:] * n[:-1], axis=2), -1, 1)))
    around = np.degrees(np.arccos(np.clip(np.sum(n * np.roll(n, -1, axis=1), axis=2), -1, 1)))
    assert along.max() < 15 and around.max() < 10


def test_sweep_is_deterministic_and_leaves_the_balloon_untouched():
    balloon = asymmetric()
    before = [None if kf.points is None else kf.points.copy() for kf in balloon.keyframes]
    a, b = sweep(balloon), sweep(balloon)
    np.testing.assert_array_equal(a.rings, b.rings)
    np.testing.assert_array_equal(a.moduli, b.moduli)
    for kf, p in zip(balloon.keyframes, before):
        if p is not None:
            np.testing.assert_array_equal(kf.points, p)


def test_sweep_rejects_a_pole_in_the_middle():
    keyframes = (section(0.0, diamond(0.1), 1.0), pole(1.0, 1.0), section(2.0, diamond(0.1), 1.0))
    with pytest.raises(ValueError, match="poles only at the ends"):
        sweep(Balloon(id="bad", keyframes=keyframes))


# --- the checks catch broken meshes -------------------------------------------


def test_checks_catch_holes_flips_and_degenerate_triangles():
    mesh = triangulate(sweep(sphere(16, 10)))
    vertices, faces = mesh.vertices, mesh.faces
    with pytest.raises(AssertionError, match="boundary edges"):
        checks.assert_closed_manifold((vertices, faces[1:]))
    flipped = faces.copy()
    flipped[5] = flipped[5, ::-1]
    with pytest.raises(AssertionError, match="twice"):
        checks.assert_closed_manifold((vertices, flipped))
    with pytest.raises(AssertionError, match="inward"):
        checks.assert_outward((vertices, faces[:, ::-1]))
    squashed = vertices.copy()
    squashed[faces[7, 2]] = squashed[faces[7, 0]]
    with pytest.raises(AssertionError, match="degenerate"):
        checks.assert_no_degenerate_triangles((squashed, faces))
    assert checks.volume(vertices, faces) == pytest.approx(4 / 3 * np.pi, rel=0.1)
    assert checks.edge_lengths(vertices, faces).shape == (3 * len(faces) // 2,)
    assert checks.euler_characteristic((vertices, faces)) == 2


def test_vertex_normals_are_the_normalised_sum_of_face_cross_products_gh14():
    from povballoon.geometry.surface import grid_faces, vertex_normals

    rng = np.random.default_rng(14)
    vertices = rng.standard_normal((6 * 9 + 2, 3))
    faces = grid_faces(6, 9)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    face_n = np.cross(b - a, c - a)
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], face_n)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(vertex_normals(vertices, faces), n, atol=1e-12)
    # the memo of read-only arrays answers for the same arrays only
    vertices.flags.writeable = False
    first = vertex_normals(vertices, faces)
    moved = vertices + 1.0
    moved.flags.writeable = False
    np.testing.assert_allclose(vertex_normals(moved, faces), first, atol=1e-12)    # translation
    scaled = np.array(vertices * [1.0, 2.0, 1.0])
    scaled.flags.writeable = False
    assert not np.allclose(vertex_normals(scaled, faces), first)


# --- a tube between poles comes out as drawn (issue 22) ----------------------------------------


def sausage(ats=(0.3, 1.0, 1.7, 2.4), poles=(0.0, 2.7), radius=0.3, axis=Axis(), around=48, along=60):
    """A modelling balloon as a user draws it: equal round sections, a pole at each end."""
    keyframes = ((pole(poles[0], 1.0),) + tuple(section(a, circle(radius, 8), 1.0) for a in ats)
                 + (pole(poles[1], 1.0),))
    return Balloon(id="sausage", keyframes=keyframes, axis=axis,
                   resolution=Resolution(around=around, along=along))


def ring_radii(balloon: Balloon, surface) -> tuple[np.ndarray, np.ndarray]:
    """(s, radius) of every ring point: its arc length along the axis or spine, and its
    distance from the axis or spine there; (R, A) each."""
    from povballoon.geometry.sweep import spine_of

    spine = spine_of(balloon.axis)
    R, A = surface.n_rings, surface.n_around
    if spine is None:
        s = axial(balloon, surface.rings)
        d = np.asarray(balloon.axis.direction, float) / np.linalg.norm(balloon.axis.direction)
        foot = np.asarray(balloon.axis.base, float) + s[..., None] * d
    else:
        s = surface.spine_s[1:-1].reshape(R, A)
        foot = spine.point(s.ravel()).reshape(R, A, 3)
    return s, np.linalg.norm(surface.rings - foot, axis=2)


@pytest.mark.parametrize("ats", [(0.3, 1.0, 1.7, 2.4), (0.3, 2.4), tuple(np.linspace(0.3, 2.4, 8))],
                         ids=["4 sections", "2 sections", "8 sections"])
@pytest.mark.parametrize("axis", [Axis(direction=(1.0, 0.0, 0.0)),
                                  Axis(points=((0.0, 0.0, 0.0), (1.2, 0.5, 0.3), (2.0, 1.6, 0.2),
                                               (2.2, 2.8, -0.4)))],
                         ids=["straight", "curved"])
def test_a_sausage_stays_within_1_percent_of_its_drawn_radius_gh22(ats, axis):
    """Equal round sections between two poles: every ring between the end sections has
    the drawn radius (to the 8-point section spline's own 0.2%), and the caps never pass
    it.  Before: the pole was a knot of the body's C2 spline, and the tube bulged by 15%
    beside each pole (89% with two sections), rippling by 4% beyond."""
    balloon = sausage(ats, axis=axis)
    surface = sweep(balloon)
    s, radius = ring_radii(balloon, surface)
    body = (s >= ats[0] - 1e-9) & (s <= ats[-1] + 1e-9)
    assert body.sum() > 0.6 * body.size
    assert np.abs(radius[body] / 0.3 - 1.0).max() < 0.01
    assert np.abs(radius[body] / 0.3 - 1.0).max() < 0.003          # the section spline's own error
    assert radius.max() < 0.3 * 1.003                              # caps included
    # the caps close round: the radius falls steadily to the poles
    ring_r = radius.mean(axis=1)
    caps = ~body.all(axis=1)
    first, last = np.flatnonzero(~caps)[[0, -1]]
    assert np.all(np.diff(ring_r[:first + 1]) > 0) and np.all(np.diff(ring_r[last:]) < 0)


def test_one_section_between_two_poles_is_an_ellipsoid():
    """The caps of a lone section are quarter ellipses: semi-axes the section's radius and
    the distances to the poles (a body with no length ends straight, axially)."""
    balloon = Balloon(id="egg", keyframes=(pole(0.0, 1.0), section(0.6, circle(0.5, 12), 1.0),
                                           pole(1.0, 1.0)),
                      resolution=Resolution(around=48, along=40))
    surface = sweep(balloon)
    p = surface.vertices
    axial_half = np.where(p[:, 1] < 0.6, 0.6, 0.4)
    level = np.hypot(np.linalg.norm(p[:, [0, 2]], axis=1) / 0.5, (p[:, 1] - 0.6) / axial_half)
    assert np.abs(level - 1.0).max() < 0.003        # the cubic's quarter ellipse: 2.7e-4 off, and the section's


def test_the_cap_continues_the_body_smoothly_gh22():
    """G1 across the end section: the vertex normals of the rings either side of it
    differ by no more than those within the body do."""
    balloon = sausage(around=32, along=80)
    surface = sweep(balloon)
    mesh = triangulate(surface)
    R, A = surface.n_rings, surface.n_around
    n = mesh.normals[1:-1].reshape(R, A, 3)
    turn = np.degrees(np.arccos(np.clip(np.sum(n[1:] * n[:-1], axis=2), -1, 1))).max(axis=1)
    assert turn.max() < 12                        # a cap's 90 degrees over its rings, no kink
    s, _ = ring_radii(balloon, surface)
    k = int(np.argmin(np.abs(s.mean(axis=1) - 0.3)))                 # the first section's ring
    assert turn[k] < 0.5 * turn[:k].max()         # no step in the normal at the joint
