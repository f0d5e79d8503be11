"""Hard but reasonable physics storyboards (tests/fixtures/physics/: a coarse mesh, one finger,
a deep pinch, a deflation back to rest, a Gent skin near its lock, two balloons joined at
their pressure peaks): the ones that can be solved are solved, every frame, as a render
would; the ones that cannot get a located error from ``check`` that names the cause
(issue 20), and nothing is written for them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from povballoon.physics.diagnose import gent_lock_stretch, gent_reachable, rehearse
from povballoon.physics.solver import FORCE_TOL
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import load

CORPUS = Path(__file__).resolve().parent / "fixtures" / "physics"
SOLVABLE = sorted(p.stem for p in CORPUS.glob("*.yaml") if not p.stem.startswith("bad_"))


def solve_all(name: str):
    board = load(CORPUS / f"{name}.yaml")
    builder = FrameBuilder(board)
    ids = [b.id for b in board.balloons]
    done = rehearse(ids, lambda i, f: builder.membrane_state(board.balloon(i), f),
                    list(range(1, board.output.frames + 1)))
    assert not done.stopped and done.solved == {i: board.output.frames for i in ids}
    return board, builder, board.balloons[0]


def back_at_rest(last, physics, noise):
    """Let down to its rest volume the skin is back at rest: what the physics fixes there, to
    what the solve's tolerances fix it.

    The gas at the rest volume, the pressure within the solve's noise of 0, the energy and the
    shape to the force tolerance tol = FORCE_TOL * force scale (the solve's |r_x|_inf; its
    2-norm at most sqrt(N) tol over the N free dofs).  Near the rest shape the residual is
    K u for the displacement u = x - rest, K the stiffness at rest on the volume surface's
    tangent space (every element there at zero strain, where the relaxed and the plain law
    agree).  K is far from uniform: a stress-free skin resists a move across itself only
    through its curvature, and the softest modes (the lip and neck swaying, the sides
    rippling) are 1e-5 of the vertex stiffness D = mu H A / L^2 (this mesh: 1.2e-5 D, 8 modes
    below 1e-3 D, 26 below 1e-2 D of 1155).  So a tolerance on the positions alone is no
    physics: the force tolerance fixes the softest mode only to tol / (1.2e-5 D), ~1e-3 m
    here, and the stiffest (116 D) to 1e-10 m.  Mode by mode, then: u's part along K's eigenvector
    v_i is (v_i . r) / k_i, at most sqrt(N) tol / k_i; and the energy, (1/2) u . K u =
    (1/2) r . K^-1 r, at most N tol^2 / (2 k_min).  Where the deflate goes wrong -- a
    crumpled skin, a solve stopped short, the wrong gas -- the stiff modes (the skin's
    stretching) move by far more than their bound."""
    m, solver = physics.membrane, physics.solver
    assert last.volume == pytest.approx(m.volume(m.rest), rel=1e-8)
    assert last.pressure == pytest.approx(0.0, abs=noise)
    free = np.flatnonzero(solver.free)
    k = m.newton_matrix(m.rest, 0.0, solver.free, np.zeros(len(solver.free)), natural=True).toarray()
    k = k[np.ix_(free, free)]
    g = m.volume_gradient(m.rest).ravel()[free]
    w = g / np.linalg.norm(g)
    w[0] -= 1.0                                   # the reflection taking g to the first axis: its
    reflection = np.eye(len(free)) - 2.0 * np.outer(w, w) / np.dot(w, w)
    tangent = reflection[:, 1:]                   # other columns span the tangent space (orthonormal)
    stiffness, modes = np.linalg.eigh(tangent.T @ k @ tangent)
    assert stiffness[0] > 0.0                                # K positive on the tangent space
    tol = FORCE_TOL * solver.force_scale
    u = (last.x - m.rest).ravel()[free]
    assert np.all(np.abs(modes.T @ (tangent.T @ u)) <= np.sqrt(len(free)) * tol / stiffness)
    assert m.energy(last.x) <= len(free) * tol ** 2 / (2.0 * stiffness[0])


@pytest.mark.parametrize("name", SOLVABLE)
def test_the_corpus_solves(name):
    board, builder, red = solve_all(name)
    physics = builder.physics(red)
    # a pressure within the solve's tolerance of 0: a pressure error dp leaves a force of about
    # dp L^2 on a vertex (L the mesh spacing), which the solve lets be up to FORCE_TOL * force scale
    solver = physics.solver
    noise = 10.0 * FORCE_TOL * solver.force_scale / solver.length ** 2
    for frame in range(1, board.output.frames + 1):
        state = builder.membrane_state(red, frame)
        # the gas is what the timeline says (a press keeps the amount it is given)
        assert state.volume == pytest.approx(builder.equilibrium(red, frame).volume, rel=1e-6)
        assert np.all(np.isfinite(state.x)) and state.pressure >= -noise
        for _, dent in builder.fingers(frame):
            distance = np.linalg.norm(state.x - dent.centre, axis=1)
            assert distance.min() >= dent.radius * (1.0 - 1e-9)             # never inside a finger
    if name == "deflate":
        back_at_rest(builder.equilibrium(red, board.output.frames), physics, noise)
    if name == "joined_peaks":
        # joined, the gas only moves between them, from the higher pressure to the lower,
        # and both end near the pressure peak (a sphere's: 7^(1/2) times its rest volume)
        blue = board.balloons[1]
        join = board.timeline[2]
        total = [builder.equilibrium(red, f).volume + builder.equilibrium(blue, f).volume
                 for f in range(join.first, board.output.frames + 1)]
        np.testing.assert_allclose(total, total[0], rtol=1e-8)
        before = [builder.equilibrium(b, join.first - 1) for b in (red, blue)]
        after = [builder.equilibrium(b, board.output.frames) for b in (red, blue)]
        high = int(before[1].pressure > before[0].pressure)         # the gas leaves the higher pressure
        assert after[high].volume < before[high].volume and after[1 - high].volume > before[1 - high].volume
        assert abs(after[0].pressure - after[1].pressure) < 0.1 * abs(before[0].pressure - before[1].pressure)
        rest = physics.rest_volume
        for eq in after:
            assert eq.volume / rest == pytest.approx(7 ** 0.5, rel=0.05)
    if name == "one_finger":
        # the one finger pressed the skin in: the pressure rose at a fixed gas amount
        first, last = board.timeline[1].first, board.output.frames
        assert builder.membrane_state(red, last).pressure > builder.membrane_state(red, first).pressure


@pytest.mark.parametrize("name, path, words", [
    ("bad_gent_past_lock", "timeline[0].volume", ["a Gent skin (jm: 0.5) locks before it holds",
                                                  "it holds at most about"]),
    ("bad_finger_through", "timeline[1].depth", ["pushes through balloon 'red'"]),
])
def test_what_cannot_be_solved_is_a_located_error_from_check(name, path, words, tmp_path):
    spec = CORPUS / f"{name}.yaml"
    proc = subprocess.run([sys.executable, "-m", "povballoon", "check", str(spec)], capture_output=True, text=True)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    [line] = proc.stderr.strip().splitlines()                 # one line, no traceback
    assert line.startswith(f"{spec}:") and f": {path}: " in line
    for w in words:
        assert w in line
    # and render writes nothing: it stops at the same place before any frame
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "povballoon", "compile", str(spec), "-o", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.strip() == line
    assert not out.exists() or not any(out.iterdir())


def test_the_gent_lock_stretch_and_the_reachable_volume():
    """l* solves 2 l^2 + l^-4 - 3 = jm; V ~ V_max - a/p is recovered from two points of it."""
    for jm in (0.5, 3.0, 40.0):
        l = gent_lock_stretch(jm)
        assert 2 * l * l + l ** -4 - 3 == pytest.approx(jm, rel=1e-12)
    v_max, a = 2.0, 0.3
    assert gent_reachable([(v_max - a / p, p) for p in (5.0, 9.0)]) == pytest.approx(v_max, rel=1e-12)
    assert gent_reachable([(1.0, 0.2)]) is None
