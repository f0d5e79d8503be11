"""Curved spines (docs/contract.md#curved-spines): the spline by arc length, rotation-minimising frames,
the sweep along them, every deformation on them, and the fold checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from povballoon.deform import fill, puff, twist
from povballoon.geometry import checks
from povballoon.geometry.spine import Spine
from povballoon.geometry.surface import triangulate
from povballoon.geometry.sweep import spine_of, sweep
from povballoon.errors import StoryboardError
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import load, loads

SPECS = Path(__file__).resolve().parent.parent / "specs"


def circle_points(r: float, n: int = 4) -> str:
    a = 2 * np.pi * np.arange(n) / n
    return str([[float(round(r * np.cos(t), 12)), float(round(r * np.sin(t), 12))] for t in a])


def balloon_yaml(points, keyframes: str, resolution="{around: 48, along: 60}", extra="") -> str:
    pts = [[float(c) for c in p] for p in points]
    return f"""
balloons:
  - id: b
    axis: {{points: {pts}}}
    resolution: {resolution}
    keyframes:
{keyframes}
{extra}"""


def arc(radius: float, degrees: float, n: int) -> np.ndarray:
    """n points on a circle of ``radius`` in the xz plane about the origin, from +x."""
    t = np.radians(np.linspace(0.0, degrees, n))
    return np.column_stack([radius * np.cos(t), np.zeros(n), radius * np.sin(t)])


# --- the spine itself -----------------------------------------------------------------


def test_arc_length_of_a_circular_spine():
    spine = Spine(arc(2.0, 270.0, 19))
    assert spine.length == pytest.approx(2.0 * 1.5 * np.pi, rel=1e-4)
    # the point at half the length is the circle's point at 135 degrees
    np.testing.assert_allclose(spine.point(spine.length / 2), [2 * np.cos(np.radians(135)), 0,
                                                              2 * np.sin(np.radians(135))], atol=2e-4)


def test_the_spine_passes_through_its_points_and_is_c2():
    P = np.array([[0, 0, 0], [0, 1, 0.2], [0.5, 1.8, 0.6], [1.2, 2.0, 0.4]], dtype=float)
    spine = Spine(P)
    np.testing.assert_allclose(spine._curve(spine.knots), P, atol=1e-12)
    d2 = spine._curve.derivative(2)
    for k in spine.knots[1:-1]:
        np.testing.assert_allclose(d2(k - 1e-9), d2(k + 1e-9), atol=1e-6)


def test_a_straight_spine_gives_the_v1_frame():
    """Two points: the segment; its frames are axis_frame's (section x from world x)."""
    from povballoon.geometry.sweep import axis_frame

    class Axis:
        base, direction, points = (0.0, 0.0, 0.0), (0.3, 1.0, 0.2), None

    spine = Spine([[0, 0, 0], [0.3, 1.0, 0.2]])
    frame = axis_frame(Axis)
    c, t, n, b = spine.frames(np.array([0.0, 0.5, 1.0]))
    for k in range(3):
        np.testing.assert_allclose(n[k], frame[:3, 0], atol=1e-12)
        np.testing.assert_allclose(b[k], frame[:3, 1], atol=1e-12)
        np.testing.assert_allclose(t[k], frame[:3, 2], atol=1e-12)


def test_frames_run_straight_past_the_ends():
    spine = Spine(arc(1.0, 90.0, 7))
    c, t, n, _ = spine.frames(np.array([-0.5, spine.length + 0.5]))
    c0, t0, n0, _ = spine.frames(np.array([0.0, spine.length]))
    np.testing.assert_allclose(c, c0 + np.array([[-0.5], [0.5]]) * t0, atol=1e-12)
    np.testing.assert_allclose(n, n0, atol=1e-12)


def test_no_spin_along_a_planar_spine():
    """A spine in the plane z = 0: N stays in the plane, B is the plane's normal."""
    t = np.linspace(0, 3, 9)
    P = np.column_stack([t, 0.4 * np.sin(2 * t) + 0.1 * t ** 2, np.zeros_like(t)])
    spine = Spine(P)
    s = np.linspace(0, spine.length, 200)
    _, T, N, B = spine.frames(s)
    np.testing.assert_allclose(N[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.abs(B[:, 2]), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.sum(N * T, axis=1), 0.0, atol=1e-12)


def test_the_first_section_point_stays_in_the_plane_of_a_planar_spine():
    text = balloon_yaml([[0, 0, 0], [0.5, 1, 0], [1.5, 1.5, 0], [2.5, 1.2, 0]],
                        f"""      - {{at: 0.2, points: {circle_points(0.2)}}}
      - {{at: 1.5, points: {circle_points(0.3)}}}
      - {{at: 2.6, points: {circle_points(0.2)}}}""")
    skin = sweep(loads(text).balloons[0])
    first, last = skin.body
    np.testing.assert_allclose(skin.rings[first:last + 1, 0, 2], 0.0, atol=1e-9)


def test_along_a_helix_the_frame_turns_by_minus_the_torsion_integral():
    """Rotation minimising: against the Frenet frame, N turns about T by -integral(tau ds)."""
    a, c = 1.0, 0.4                                   # helix (a cos u, c u, a sin u)
    u = np.linspace(0, 4 * np.pi, 81)
    spine = Spine(np.column_stack([a * np.cos(u), c * u, a * np.sin(u)]))
    tau = c / (a * a + c * c)
    s = np.linspace(0.5, spine.length - 0.5, 40)
    t = spine._t_of_s(s)
    d1, d2 = spine._speed(t), spine._curve.derivative(2)(t)
    T = d1 / np.linalg.norm(d1, axis=1, keepdims=True)
    nf = d2 - np.sum(d2 * T, axis=1, keepdims=True) * T
    nf /= np.linalg.norm(nf, axis=1, keepdims=True)
    bf = np.cross(T, nf)
    _, _, N, _ = spine.frames(s)
    theta = np.unwrap(np.arctan2(np.sum(N * bf, axis=1), np.sum(N * nf, axis=1)))
    turned = theta - theta[0]
    # the spline's own torsion (d1 x d2) . d3 / |d1 x d2|^2: the helix's, with the sign of
    # its handedness in these numbers (y is the helix axis here: (x, z, y) turn the other way)
    d3 = spine._curve.derivative(3)(t)
    cross = np.cross(d1, d2)
    torsion = np.sum(cross * d3, axis=1) / np.sum(cross * cross, axis=1)
    np.testing.assert_allclose(torsion, -tau, rtol=2e-2)
    expected = -np.cumsum(np.concatenate([[0.0], 0.5 * (torsion[1:] + torsion[:-1]) * np.diff(s)]))
    np.testing.assert_allclose(turned, expected, atol=2e-3)
    assert abs(turned[-1]) > 2.0                       # it did turn a lot against Frenet


# --- the sweep along a spine ---------------------------------------------------------------


def test_a_circular_spine_with_circular_sections_is_a_torus_segment():
    R0, r = 2.0, 0.3
    points = arc(R0, 270.0, 19)
    L = Spine(points).length
    text = balloon_yaml(points, f"""      - {{at: 0.5, points: {circle_points(r, 24)}}}
      - {{at: {L / 2:.6f}, points: {circle_points(r, 24)}}}
      - {{at: {L - 0.5:.6f}, points: {circle_points(r, 24)}}}""", "{around: 64, along: 120}")
    skin = sweep(loads(text).balloons[0])
    first, last = skin.body
    body = skin.rings[first:last + 1].reshape(-1, 3)
    tube = np.hypot(np.hypot(body[:, 0], body[:, 2]) - R0, body[:, 1])
    np.testing.assert_allclose(tube, r, rtol=5e-3)
    # and the segment spans the keyframes: from 0.5 to L - 0.5 along the circle
    angle = np.degrees(np.arctan2(body[:, 2], body[:, 0])) % 360
    assert angle.min() == pytest.approx(np.degrees(0.5 / R0), abs=0.2)
    assert angle.max() == pytest.approx(270 - np.degrees(0.5 / R0), abs=0.2)


@pytest.fixture(scope="module")
def curved():
    board = load(SPECS / "curved.yaml")
    return board, board.balloons[0]


def test_a_curved_balloon_is_watertight_outward_euler_2(curved):
    board, balloon = curved
    builder = FrameBuilder(board)
    for frame in (1, 12, 24, 36):                     # rest, puffed, twisted, squashed
        mesh = triangulate(builder.skin(balloon, frame))
        checks.assert_valid_skin(mesh)
        assert checks.euler_characteristic(mesh) == 2
        assert checks.signed_volume(mesh) > 0


def test_keyframe_rings_lie_in_their_section_planes(curved):
    _, balloon = curved
    skin = sweep(balloon)
    spine = spine_of(balloon.axis)
    s = skin.spine_s[1:-1].reshape(skin.n_rings, skin.n_around)
    for kf in balloon.keyframes[:-1]:                 # the last is the pole
        ring = int(np.argmin(np.abs(s[:, 0] - kf.at)))
        np.testing.assert_allclose(s[ring], kf.at, atol=1e-12)
        c, t, _, _ = spine.frames(np.array(kf.at))
        np.testing.assert_allclose((skin.rings[ring] - c) @ t, 0.0, atol=1e-9)


def test_twist_on_a_curved_spine_turns_the_last_keyframe_by_the_angle(curved):
    _, balloon = curved
    skin = sweep(balloon)
    spine = spine_of(balloon.axis)
    first, last = skin.body
    s = skin.spine_s[1:-1].reshape(skin.n_rings, skin.n_around)

    def angles(surface, ring):
        local = spine.from_world(surface.rings[ring], s[ring])
        return np.degrees(np.arctan2(local[:, 1], local[:, 0]))

    for angle in (90.0, -150.0):
        turned = twist(skin, angle, (0, 0, 0), (0, 1, 0), spine=spine)
        last_turn = (angles(turned, last) - angles(skin, last) + 180) % 360 - 180
        np.testing.assert_allclose(np.abs(last_turn), abs(angle), atol=1.0)
        assert np.all(np.sign(last_turn) == np.sign(last_turn[0]))
        first_turn = (angles(turned, first) - angles(skin, first) + 180) % 360 - 180
        np.testing.assert_allclose(first_turn, 0.0, atol=1e-9)
        # a middle keyframe turns by its arc-length fraction
        mid = balloon.keyframes[3]
        ring = int(np.argmin(np.abs(s[:, 0] - mid.at)))
        frac = (mid.at - balloon.keyframes[0].at) / (balloon.keyframes[-1].at - balloon.keyframes[0].at)
        mid_turn = (angles(turned, ring) - angles(skin, ring) + 180) % 360 - 180
        np.testing.assert_allclose(np.abs(mid_turn), abs(frac * angle), atol=1.0)


def test_twist_direction_on_a_straight_spine_matches_v1():
    """The same balloon on base/direction and on a two-point spine twists the same way."""
    kf = f"""      - {{at: 0.0, points: {circle_points(0.2)}}}
      - {{at: 0.5, points: [[0.4, 0], [0, 0.2], [-0.4, 0], [0, -0.2]]}}
      - {{at: 1.0, pole: true}}"""
    curved = loads(balloon_yaml([[0, 0, 0], [0, 2, 0]], kf)).balloons[0]
    straight = loads(balloon_yaml([[0, 0, 0], [0, 2, 0]], kf).replace(
        "axis: {points: [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]]}", "axis: {base: [0, 0, 0], direction: [0, 1, 0]}")
    ).balloons[0]
    a, b = sweep(curved), sweep(straight)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-9)
    ta = twist(a, 60.0, (0, 0, 0), (0, 1, 0), spine=spine_of(curved.axis))
    tb = twist(b, 60.0, (0, 0, 0), (0, 1, 0))
    np.testing.assert_allclose(ta.vertices, tb.vertices, atol=1e-7)


def test_fill_on_a_curved_spine_is_limp_and_whole(curved):
    _, balloon = curved
    skin = sweep(balloon)
    spine = spine_of(balloon.axis)
    limp = fill(skin, 0.0, (0, 0, 0), (0, 1, 0), seed=3, spine=spine)
    assert fill(skin, 1.0, (0, 0, 0), (0, 1, 0), seed=3, spine=spine) is skin
    mesh = triangulate(limp)
    checks.assert_closed_manifold(mesh)
    assert 0.2 < checks.signed_volume(mesh) / checks.signed_volume(triangulate(skin)) < 0.95
    # the sag is along world -y: the top end hangs lower
    assert limp.poles[1][1] < skin.poles[1][1]


def test_squash_on_a_curved_spine_presses_across_the_local_tangent(curved):
    board, balloon = curved
    builder = FrameBuilder(board)
    state = builder.state(balloon, 36)
    skin = builder.unpressed_skin(balloon, 36)
    dent_list = builder.dents_at(balloon, 36)
    assert len(dent_list) == 2                        # mirror
    c, t, _, _ = spine_of(balloon.axis).frames(np.array(state.squeeze.indenter.at))
    for dent in dent_list:
        assert abs(dent.direction @ t) < 1e-9          # across the tangent there
        off = dent.contact - c                        # the contact is on the press line
        np.testing.assert_allclose(off - (off @ dent.direction) * dent.direction, 0.0, atol=1e-9)
    pressed = builder.skin(balloon, 36)
    moved = np.linalg.norm(pressed.vertices - skin.vertices, axis=1)
    assert moved.max() > 0.1


def test_puff_on_a_curved_spine_moves_along_normals(curved):
    _, balloon = curved
    skin = sweep(balloon)
    grown = puff(skin, 0.5)
    assert checks.signed_volume(triangulate(grown)) > checks.signed_volume(triangulate(skin))


# --- located errors ---------------------------------------------------------------------


def _error(text: str) -> str:
    with pytest.raises(StoryboardError) as err:
        loads(text, "s.yaml")
    return str(err.value)


def test_a_bend_tighter_than_the_section_is_a_located_error():
    points = arc(0.3, 180.0, 9)
    L = Spine(points).length
    msg = _error(balloon_yaml(points, f"""      - {{at: 0.1, points: {circle_points(0.4)}}}
      - {{at: {L - 0.1:.4f}, points: {circle_points(0.4)}}}"""))
    assert msg.startswith("s.yaml:4:20: balloons[0].axis.points: the spine bends too tightly")


def test_a_spine_folding_back_onto_itself_is_a_located_error():
    # a long hairpin: out along +x, round a wide bend, back along +x 0.3 away
    out = [[x, 0, 0] for x in np.linspace(0, 3, 7)]
    back = [[x, 0, 0.3] for x in np.linspace(3, 0, 7)]
    points = out + [[3.6, 0, -0.3], [4.0, 0, 0.15], [3.6, 0, 0.6]] + back
    L = Spine(points).length
    msg = _error(balloon_yaml(points, f"""      - {{at: 0.1, points: {circle_points(0.2)}}}
      - {{at: {L - 0.1:.4f}, points: {circle_points(0.2)}}}"""))
    assert "balloons[0].axis.points: the spine folds back onto itself" in msg


def test_keyframes_off_the_spine_and_mixed_axis_keys_are_located_errors():
    msg = _error("""
balloons:
  - id: b
    axis: {base: [0, 0, 0], points: [[0, 0, 0], [0, 1, 0], [0, 1, 0]]}
    keyframes:
      - {at: 0.5, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 3.0, pole: true}
""")
    assert "s.yaml:4:18: balloons[0].axis.base: 'base' cannot be combined with 'points'" in msg
    assert "s.yaml:4:60: balloons[0].axis.points[2]: coincides with point 1" in msg
    msg = _error(balloon_yaml([[0, 0, 0], [0, 1, 0]], f"""      - {{at: 0.5, points: {circle_points(0.1)}}}
      - {{at: 3.0, pole: true}}"""))
    assert "balloons[0].keyframes[1].at: off the spine: 3 (expected an arc length within [0, 1]" in msg


def test_the_specs_with_spines_load_and_the_dog_has_its_pinches():
    dog = load(SPECS / "balloon_dog.yaml")
    assert len(dog.balloons) >= 5
    assert all(b.axis.points is not None for b in dog.balloons)
    pinches = [kf for b in dog.balloons for kf in b.keyframes if kf.pinch is not None]
    assert len(pinches) >= len(dog.balloons)


def test_a_curved_balloon_bursts_into_shreds_and_exports(tmp_path):
    text = (SPECS / "curved.yaml").read_text(encoding="utf-8") + \
        "  - {balloon: snake, action: burst, frame: 30}\n"
    spec = tmp_path / "curved_burst.yaml"
    spec.write_text(text.replace("sections/star.svg", str(SPECS / "sections" / "star.svg")), encoding="utf-8")
    board = load(spec)
    builder = FrameBuilder(board)
    balloon = board.balloons[0]
    assert not builder.is_burst(balloon, 29) and builder.is_burst(balloon, 30)
    shreds = builder.shreds(balloon, 31)
    assert shreds is not None
    pov = builder.frame_pov(31)
    assert "mesh2" in pov and "snake" in pov
    from povballoon.output.export import export_obj
    out = tmp_path / "snake.obj"
    export_obj(board, "snake", 12, out)
    lines = out.read_text().splitlines()
    assert sum(line.startswith("v ") for line in lines) == sweep(balloon).vertices.shape[0]
