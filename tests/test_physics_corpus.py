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
        # let down to its rest volume the skin is back at rest: no pressure, the rest shape
        last = builder.equilibrium(red, board.output.frames)
        assert last.pressure == pytest.approx(0.0, abs=noise)
        np.testing.assert_allclose(last.x, physics.membrane.rest, atol=1e-4)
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
