"""Inverse design (povballoon/design): the rest shape that inflates into a target.

Derivatives first: the rest-position derivative of the membrane force, and the
adjoint and tangent of the volume-controlled equilibrium, against finite
differences of full equilibrium solves.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from povballoon.design.sensitivity import Sensitivity, assemble, rest_force_blocks
from povballoon.geometry.sweep import sweep
from povballoon.physics import Law, Membrane, VolumeSolver
from povballoon.physics.balloon import BalloonPhysics
from povballoon.physics.membrane import SLACK, TAUT, WRINKLED
from povballoon.storyboard import loads

from test_physics import LAWS, _three_regimes, uv_sphere

SMALL_BALLOON = """
version: 1
output: {width: 64, height: 48, frames: 6}
balloons:
  - id: b
    resolution: {around: 12, along: 10}
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:
      - {at: 0.0, points: [[0.07, 0], [0, 0.07], [-0.07, 0], [0, -0.07]]}
      - {at: 0.06, points: [[0.05, 0], [0, 0.05], [-0.05, 0], [0, -0.05]]}
      - {at: 0.3, points: [[0.3, 0], [0, 0.25], [-0.3, 0], [0, -0.3]]}
      - {at: 0.8, points: [[0.6, 0], [0, 0.55], [-0.5, 0], [0, -0.6]]}
      - {at: 1.3, points: [[0.4, 0], [0, 0.4], [-0.45, 0], [0, -0.4]]}
      - {at: 1.6, pole: true}
"""


@pytest.mark.parametrize("relaxed", [False, True], ids=["law", "relaxed"])
@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.model)
def test_rest_force_derivative_matches_finite_differences(law, relaxed):
    """d(force)/d(rest) of the law's energy, and of the tension-field (relaxed) energy in
    all three of its regimes at once (taut, wrinkled, slack: ``physics/laws.py``)."""
    rest, faces = uv_sphere(4, 6)
    rng = np.random.default_rng(3)
    thickness = np.linspace(0.01, 0.02, len(faces))
    if relaxed:
        x = _three_regimes(rest)
    else:
        rest = rest + rng.normal(scale=0.03, size=rest.shape)
        x = rest * 1.3 + rng.normal(scale=0.05, size=rest.shape)
    m = Membrane(rest, faces, thickness, law, relaxed=relaxed)
    if relaxed:
        assert {TAUT, WRINKLED, SLACK} <= set(m.regimes(x).tolist())
    b = assemble(m, rest_force_blocks(m, x)).toarray()
    h = 1e-6
    fd = np.empty_like(b)
    for i in range(b.shape[1]):
        e = np.zeros(b.shape[1])
        e[i] = h
        ahead = Membrane(rest + e.reshape(-1, 3), faces, thickness, law, relaxed=relaxed).energy_gradient(x).ravel()
        behind = Membrane(rest - e.reshape(-1, 3), faces, thickness, law, relaxed=relaxed).energy_gradient(x).ravel()
        fd[:, i] = (ahead - behind) / (2 * h)
    assert np.max(np.abs(b - fd)) <= 1e-8 * np.max(np.abs(b))


@pytest.fixture(scope="module")
def inflated():
    """A small lopsided balloon with an open, pinned neck, inflated to twice its volume."""
    balloon = loads(SMALL_BALLOON).balloons[0]
    physics = BalloonPhysics(balloon, sweep(balloon))
    state = physics.solver.advance(physics.solver.rest_state(), 2.0 * physics.rest_volume)
    # the adjoint is the derivative at an exact equilibrium: polished to the finite-difference
    # solves' tolerance (the default one leaves a residual the 1e-5 comparison would see)
    tight = VolumeSolver(physics.membrane, physics.fixed, force_tol=1e-12)
    state = tight.solve(state.x, state.pressure, state.volume)
    return physics, state


def _solve_with_rest(physics: BalloonPhysics, rest: np.ndarray, start, ratio: float):
    """The equilibrium of the same membrane with rest positions ``rest``, to a tight tolerance."""
    m = physics.membrane
    membrane = Membrane(rest, m.faces, m.weight / m.rest_area, m.law)
    x = start.x.copy()
    x[physics.fixed] = rest[physics.fixed]
    solver = VolumeSolver(membrane, physics.fixed, force_tol=1e-12)
    return solver.solve(x, start.pressure, ratio * membrane.volume(rest))


def test_adjoint_gradient_matches_finite_differences_of_the_equilibrium(inflated):
    physics, state = inflated
    ratio = 2.0
    rng = np.random.default_rng(0)
    y = state.x + rng.normal(scale=0.02, size=state.x.shape)

    def phi(x):
        return 0.5 * float(np.sum((x - y) ** 2))

    sens = Sensitivity(physics.membrane, physics.fixed, state.x, state.pressure, ratio)
    gradient = sens.gradient((state.x - y).ravel())
    rest = physics.membrane.rest
    # a smooth rest change (every vertex, neck included) and a rough one
    smooth = np.column_stack([np.sin(3 * rest[:, 1]), rest[:, 0] * rest[:, 2], np.cos(2 * rest[:, 1])]).ravel()
    rough = rng.normal(size=rest.size)
    h = 1e-6
    for direction in (smooth, rough):
        ahead = _solve_with_rest(physics, rest + h * direction.reshape(-1, 3), state, ratio)
        behind = _solve_with_rest(physics, rest - h * direction.reshape(-1, 3), state, ratio)
        fd = (phi(ahead.x) - phi(behind.x)) / (2 * h)
        assert abs(gradient @ direction - fd) <= 1e-5 * abs(fd)
        # the tangent (forward) map: the same linearisation, column by column
        fd_x = (ahead.x - behind.x).ravel() / (2 * h)
        assert np.max(np.abs(sens.tangent(direction) - fd_x)) <= 1e-5 * np.max(np.abs(fd_x))
        # and the pinned neck follows its rest change exactly
        pinned = np.repeat(physics.fixed, 3)
        np.testing.assert_allclose(sens.tangent(direction)[pinned], direction[pinned], rtol=0, atol=1e-14)


def test_tangent_of_a_scaled_rest_shape_is_the_scaling(inflated):
    """Scaling the rest shape about the pinned pole scales the equilibrium (the law has no
    length scale; thickness fixed, the volume follows the rest volume): dx = x ds."""
    physics, state = inflated
    rest = physics.membrane.rest
    base = rest[0]
    sens = Sensitivity(physics.membrane, physics.fixed, state.x, state.pressure, 2.0)
    dx = sens.tangent((rest - base).ravel())
    np.testing.assert_allclose(dx, (state.x - base).ravel(), atol=1e-6 * np.max(np.abs(state.x)))


def test_closest_points_on_a_mesh_match_brute_force():
    from povballoon.design.target import MeshSurface, closest_on_triangles

    balloon = loads(SMALL_BALLOON).balloons[0]
    skin = sweep(balloon)
    physics = BalloonPhysics(balloon, skin)
    vertices, faces = np.array(skin.vertices), physics.membrane.faces
    mesh = MeshSurface(vertices, faces)
    rng = np.random.default_rng(5)
    queries = vertices[rng.integers(0, len(vertices), 300)] + rng.normal(scale=0.04, size=(300, 3))
    found = mesh.closest(queries)
    best = np.full(len(queries), np.inf)
    for face in faces:
        on, _ = closest_on_triangles(queries, *(np.broadcast_to(vertices[face[k]], queries.shape) for k in range(3)))
        best = np.minimum(best, np.linalg.norm(queries - on, axis=1))
    np.testing.assert_allclose(found.distance, best, rtol=0, atol=1e-12)
    # the reported point is on the reported face, at its barycentric weights
    corners = vertices[faces[found.faces]]
    np.testing.assert_allclose(np.einsum("qk,qki->qi", found.weights, corners), found.points, atol=1e-12)
    assert np.all(found.weights >= -1e-12)


# --- the command --------------------------------------------------------------------


def _cli(*argv):
    from povballoon.cli import main

    return main(list(argv))


def test_design_refuses_a_ratio_that_does_not_blow_up(tmp_path, capsys):
    spec = tmp_path / "target.yaml"
    spec.write_text(SMALL_BALLOON)
    out = tmp_path / "designed.yaml"
    assert _cli("design", str(spec), "--balloon", "b", "--ratio", "0.9", "-o", str(out)) == 2
    assert "--ratio: must be > 1 (got 0.9" in capsys.readouterr().err
    assert not out.exists()


def test_design_names_an_unknown_balloon(tmp_path, capsys):
    spec = tmp_path / "target.yaml"
    spec.write_text(SMALL_BALLOON)
    out = tmp_path / "designed.yaml"
    assert _cli("design", str(spec), "--balloon", "bx", "--ratio", "2", "-o", str(out)) == 2
    assert capsys.readouterr().err.strip() == "povballoon: --balloon: no balloon 'bx' (did you mean 'b'?)"
    assert not out.exists()


def test_design_needs_a_physics_balloon(tmp_path, capsys):
    spec = tmp_path / "target.yaml"
    spec.write_text(SMALL_BALLOON.replace("    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}\n", ""))
    out = tmp_path / "designed.yaml"
    assert _cli("design", str(spec), "--balloon", "b", "--ratio", "2", "-o", str(out)) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{spec}:5:5: balloons[0]: balloon 'b' has no physics: design needs the rubber")
    assert not out.exists()


# --- designing targets the rest shape cannot copy --------------------------------------

#: the test targets' mesh: small, so the suite stays quick (the bench designs them at the
#: default resolution)
TEST_MESH = {"around": 16, "along": 18}


def _two_way_distances(inflated, faces, target_vertices, target_faces):
    """(RMS, max) of the closest-point distances both ways, by trimesh (an independent
    reader of the two meshes), the RMS weighted by the target's vertex areas."""
    import trimesh

    skin = trimesh.Trimesh(inflated, faces, process=False)
    target = trimesh.Trimesh(target_vertices, target_faces, process=False)
    forward = trimesh.proximity.closest_point_naive(target, inflated)[1]
    backward = trimesh.proximity.closest_point_naive(skin, target_vertices)[1]
    area = np.zeros(len(target_vertices))
    np.add.at(area, target_faces.ravel(), np.repeat(target.area_faces / 3.0, 3))
    w = area / area.sum()
    rms = np.sqrt(0.5 * (w @ forward ** 2 + w @ backward ** 2))
    return rms, max(forward.max(), backward.max())


@pytest.mark.parametrize("name", ["egg", "peanut", "pear"])
def test_designed_balloon_inflates_into_its_target(name, tmp_path, capsys):
    """The written storyboard, rendered the usual way (the frame builder's membrane at its
    last frame), matches the target within RMS 1% and max 3% of its diagonal."""
    from design_targets import target_text

    from povballoon.geometry.surface import grid_faces
    from povballoon.scene.build import FrameBuilder
    from povballoon.storyboard import load

    spec = tmp_path / f"{name}.yaml"
    spec.write_text(target_text(name, **TEST_MESH))
    out = tmp_path / f"{name}_designed.yaml"
    assert _cli("design", str(spec), "--balloon", name, "--ratio", "2", "-o", str(out)) == 0
    err = capsys.readouterr().err
    assert "design: iteration 1" in err and "% of the target's size" in err

    target = load(spec).balloons[0]
    designed_board = load(out)
    designed = designed_board.balloons[0]
    # the rest shape is not a copy of the target: it inflates into it
    assert len(designed.keyframes) >= len(target.keyframes)
    assert [t.action for t in designed_board.timeline] == ["inflate"]
    assert designed_board.timeline[0].volume == (1.0, 2.0)
    assert (designed_board.timeline[0].first, designed_board.timeline[0].last) == (1, designed_board.output.frames)
    builder = FrameBuilder(designed_board)
    state = builder.equilibrium(designed, designed_board.output.frames)
    rest_volume = builder.physics(designed).rest_volume
    target_skin = sweep(target)
    faces = grid_faces(target_skin.n_rings, target_skin.n_around)
    target_volume = Membrane(target_skin.vertices, faces, 0.01, Law()).volume(np.array(target_skin.vertices))
    assert state.volume == pytest.approx(2.0 * rest_volume, rel=1e-6)
    assert rest_volume == pytest.approx(target_volume / 2.0, rel=0.03)
    skin = sweep(designed)
    rms, worst = _two_way_distances(state.x, grid_faces(skin.n_rings, skin.n_around),
                                    np.array(target_skin.vertices), faces)
    diagonal = np.linalg.norm(np.ptp(np.array(target_skin.vertices), axis=0))
    assert rms <= 0.01 * diagonal
    assert worst <= 0.03 * diagonal
    # a copy scaled down to the target's volume over 2 would not do (the target is not trivial)
    copy = scaled_copy_misfit(target, 2.0)
    assert copy > 2.0 * rms / diagonal


def scaled_copy_misfit(target, ratio):
    """RMS misfit (share of the diagonal) of the first guess, the target shrunk by ratio^-1/3."""
    from povballoon.design.inverse import target_surface
    from povballoon.design.optimise import Designer
    from povballoon.design.shape import RestShape, neck_keyframes, scaled_copy

    neck = neck_keyframes(target)
    shape = RestShape(target, scaled_copy(target, ratio ** (-1.0 / 3.0), neck), neck)
    return Designer(shape, target_surface(target), ratio).evaluate(np.zeros(shape.n_params)).rms


TWO_BALLOONS = """# a header the design keeps
version: 1
output: {width: 64, height: 48, frames: 12}
camera: {location: [0, 1.5, -9], look_at: [0, 1.3, 0], angle: 38}   # kept as written
balloons:
  - id: a
    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}
    keyframes:             # replaced
      - {at: 0.0, points: [[0.07, 0], [0, 0.07], [-0.07, 0], [0, -0.07]]}
      - {at: 0.5, points: [[0.3, 0], [0, 0.3], [-0.3, 0], [0, -0.3]]}
      - {at: 0.9, pole: true}
    material: {color: [0.2, 0.4, 0.9]}
  - id: b
    keyframes:
      - {at: 0.0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 0.6, pole: true}
timeline:
  - {balloon: b, action: puff, frames: [1, 12], pressure: [0, 1]}    # b's own, kept
  - {balloon: a, action: inflate, frames: [3, 9], volume: [1, 3]}
  - {balloon: b, action: twist, frames: [4, 8], angle: [0, 90]}
"""


def test_designed_text_keeps_everything_but_the_balloon(tmp_path):
    from povballoon.design.write import designed_text
    from povballoon.storyboard.model import Keyframe

    board = loads(TWO_BALLOONS)
    keyframes = (board.balloons[0].keyframes[0],
                 Keyframe(at=0.31, points=np.array([[0.2, 0.0], [0.0, 0.21], [-0.2, 0.0], [0.0, -0.2]]),
                          moduli=np.ones(4), thickness=np.full(4, 0.02)),
                 Keyframe(at=0.777777, points=None, moduli=np.ones(1), pole=True))
    text = designed_text(TWO_BALLOONS, board, 0, keyframes, 2.5, ["made by a test", ""])
    assert text.startswith("# made by a test\n#\n# a header the design keeps\n")
    lines = text.splitlines()
    assert "      - {at: 0.31, points: [[0.2, 0], [0, 0.21], [-0.2, 0], [0, -0.2]], thickness: 0.02}" in lines
    assert "      - {at: 0.77778, pole: true}" in lines
    # everything outside the balloon's keyframes and its tracks is byte for byte the same
    for kept in ("camera: {location: [0, 1.5, -9], look_at: [0, 1.3, 0], angle: 38}   # kept as written",
                 "    material: {color: [0.2, 0.4, 0.9]}",
                 "  - {balloon: b, action: puff, frames: [1, 12], pressure: [0, 1]}    # b's own, kept",
                 "  - {balloon: b, action: twist, frames: [4, 8], angle: [0, 90]}",
                 "      - {at: 0.0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}"):
        assert kept in lines
    assert "inflate, frames: [3, 9]" not in text
    assert lines[-1] == "  - {balloon: a, action: inflate, frames: [1, 12], volume: [1, 2.5], law: linear}"
    designed = loads(text)
    assert [kf.at for kf in designed.balloons[0].keyframes] == [0.0, 0.31, 0.77778]
    np.testing.assert_array_equal(designed.balloons[1].keyframes[0].points, board.balloons[1].keyframes[0].points)
    assert designed.balloons[0].material == board.balloons[0].material
    assert [(t.balloon, t.action) for t in designed.timeline] == [("b", "puff"), ("b", "twist"), ("a", "inflate")]


def test_a_target_with_flat_faces_is_refused_where_it_misses(tmp_path, capsys):
    """A box with a square section: a membrane under pressure cannot hold a flat face; the
    command exits 2 with a message located at a keyframe, and writes nothing."""
    square = "[[0.5, -0.5], [0.5, 0], [0.5, 0.5], [0, 0.5], [-0.5, 0.5], [-0.5, 0], [-0.5, -0.5], [0, -0.5]]"
    text = "\n".join([
        "version: 1",
        "output: {width: 64, height: 48, frames: 6}",
        "balloons:",
        "  - id: box",
        "    resolution: {around: 16, along: 14}",
        "    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}",
        "    keyframes:",
        "      - {at: 0, points: [[0.075, 0], [0, 0.075], [-0.075, 0], [0, -0.075]], thickness: 0.04}",
        "      - {at: 0.05, points: [[0.045, 0], [0, 0.045], [-0.045, 0], [0, -0.045]], thickness: 0.04}",
        "      - {at: 0.2, points: [[0.3, 0], [0, 0.3], [-0.3, 0], [0, -0.3]]}",
        f"      - {{at: 0.4, points: {square}}}",
        f"      - {{at: 1.2, points: {square}}}",
        "      - {at: 1.4, points: [[0.3, 0], [0, 0.3], [-0.3, 0], [0, -0.3]]}",
        "      - {at: 1.5, pole: true}",
    ]) + "\n"
    spec = tmp_path / "box.yaml"
    spec.write_text(text)
    out = tmp_path / "box_designed.yaml"
    assert _cli("design", str(spec), "--balloon", "box", "--ratio", "2", "-o", str(out), "--max-iterations", "4") == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert re.match(rf"{re.escape(str(spec))}:\d+:9: balloons\[0\]\.keyframes\[\d\]: cannot be reached at --ratio 2: "
                    r"the closest design found inflates to within RMS \d+\.\d\d% and at most \d+\.\d\d% of the "
                    r"target's size \(expected at most 1% and 3%\); it misses most near this keyframe", err), err
    assert not out.exists()


def test_the_committed_heart_design_inflates_into_its_target():
    """specs/heart_designed.yaml (the heart section: a notch the membrane rounds out) at its last
    frame, solved as a render solves it, against specs/heart_target.yaml: RMS <= 1% and max <= 3%
    of the target's diagonal.  Designing it again takes minutes (bench/design.py does, at the
    spec's own 32 x 28); this checks the committed design still does what its header says with
    today's solver."""
    from povballoon.geometry.surface import grid_faces
    from povballoon.scene.build import FrameBuilder
    from povballoon.storyboard import load

    from conftest import TESTS

    specs = TESTS.parent / "specs"
    target = load(specs / "heart_target.yaml").balloons[0]
    board = load(specs / "heart_designed.yaml")
    designed = board.balloons[0]
    assert [t.action for t in board.timeline] == ["inflate"] and board.timeline[0].volume == (1.0, 2.0)
    builder = FrameBuilder(board)
    state = builder.equilibrium(designed, board.output.frames)
    assert state.volume == pytest.approx(2.0 * builder.physics(designed).rest_volume, rel=1e-6)
    target_skin, skin = sweep(target), sweep(designed)
    target_vertices = np.array(target_skin.vertices)
    rms, worst = _two_way_distances(state.x, grid_faces(skin.n_rings, skin.n_around), target_vertices,
                                    grid_faces(target_skin.n_rings, target_skin.n_around))
    diagonal = np.linalg.norm(np.ptp(target_vertices, axis=0))
    assert rms <= 0.01 * diagonal and worst <= 0.03 * diagonal, (rms / diagonal, worst / diagonal)
    # the rest shape is not the target scaled: its notch is carved deeper than the target's
    assert scaled_copy_misfit(target, 2.0) > 2.0 * rms / diagonal
