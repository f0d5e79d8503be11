"""A squash on a balloon under membrane physics: the fingers press the membrane itself.

The balloon is the default one's shape (a rolled lip, a pinched neck) at a
small resolution, blown to three times its rest volume and pinched."""

from __future__ import annotations

import numpy as np
import pytest

from povballoon.deform import squash
from povballoon.output.report import report_rows
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads

BOARD = """\
version: 1
output: {{width: 64, height: 48, frames: 12, fps: 12}}
camera: {{location: [0, 1.5, -9], look_at: [0, 1.45, 0], angle: 34}}
balloons:
  - id: red
    axis: {{base: [0, 0.15, 0], direction: [0, 1, 0]}}
    resolution: {{around: 32, along: 24}}
    physics: {{model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}}
    burst_stretch: {burst}
    keyframes:
      - {{at: 0.00, points: [[0.075, 0], [0, 0.075], [-0.075, 0], [0, -0.075]], thickness: 0.04}}
      - {{at: 0.05, points: [[0.045, 0], [0, 0.045], [-0.045, 0], [0, -0.045]], thickness: 0.04}}
      - {{at: 0.17, points: [[0.08, 0], [0, 0.08], [-0.08, 0], [0, -0.08]], thickness: 0.02}}
      - {{at: 0.45, points: [[0.33, 0], [0, 0.33], [-0.33, 0], [0, -0.33]]}}
      - {{at: 0.95, points: [[0.70, 0], [0, 0.70], [-0.70, 0], [0, -0.70]]}}
      - {{at: 1.50, points: [[0.80, 0], [0, 0.80], [-0.80, 0], [0, -0.80]]}}
      - {{at: 2.05, points: [[0.62, 0], [0, 0.62], [-0.62, 0], [0, -0.62]]}}
      - {{at: 2.40, pole: true}}
timeline:
  - {{balloon: red, action: inflate, frames: [1, 4], volume: [1, 3]}}
  - {{balloon: red, action: squash, frames: [5, 8], depth: [0, 0.36],
     indenter: {{radius: 0.4, direction: [1, 0, -0.7], at: 1.35}}, mirror: true}}
  - {{balloon: red, action: squash, frames: [9, 12], depth: [0.36, 0],
     indenter: {{radius: 0.4, direction: [1, 0, -0.7], at: 1.35}}, mirror: true}}
{more}"""


def board(burst="null", more=""):
    return loads(BOARD.format(burst=burst, more=more))


@pytest.fixture(scope="module")
def pinched():
    b = board()
    return b, FrameBuilder(b)


def test_the_pinch_raises_the_pressure_and_letting_go_gives_it_back(pinched):
    """The gas keeps its amount while the fingers press; the pressure rises with every frame
    in, falls with every frame out, and is back where it was once they have let go."""
    b, builder = pinched
    rows = report_rows(b, "red", builder)
    pressure = np.array([row.pressure for row in rows])
    volume = np.array([row.volume_ratio for row in rows])
    np.testing.assert_allclose(volume[4:], 3.0, rtol=1e-6)
    assert np.all(np.diff(pressure[4:8]) > 0)                  # frames 5..8: in (5 only touches)
    assert pressure[7] > 1.04 * pressure[3]
    assert np.all(np.diff(pressure[8:]) < 0)                   # frames 9..12: out
    assert pressure[11] == pytest.approx(pressure[3], rel=1e-6)
    np.testing.assert_allclose(builder.skin(b.balloons[0], 12).vertices,
                               builder.skin(b.balloons[0], 4).vertices, atol=1e-5)


def test_the_skin_lies_on_the_fingers_it_touches_and_never_inside(pinched):
    b, builder = pinched
    red = b.balloons[0]
    for frame in (6, 8, 10):
        x = builder.skin(red, frame).vertices
        fingers = builder.fingers(frame)
        assert len(fingers) == 2
        for _, dent in fingers:
            distance = np.linalg.norm(x - dent.centre, axis=1)
            assert distance.min() >= dent.radius * (1.0 - 1e-9)
            assert np.sum(distance < dent.radius * (1.0 + 1e-9)) >= 3       # and some on it


def test_the_membrane_is_pressed_not_dented_kinematically(pinched):
    """The pressed membrane is not the thesis' kinematic dent of the unpressed membrane: the
    skin away from the fingers moves too (the pressure rose), and the dent is the solve's."""
    b, builder = pinched
    red = b.balloons[0]
    state = builder.state(red, 8)
    unpressed = builder.unpressed_skin(red, 8)
    kinematic = squash(unpressed, builder.dents_at(red, 8))
    pressed = builder.skin(red, 8)
    top = pressed.vertices[-1] - unpressed.vertices[-1]          # the top pole, far from the fingers
    assert np.linalg.norm(top) > 1e-3
    assert not np.allclose(pressed.vertices, kinematic.vertices, atol=1e-3)
    assert state.squeeze.depth == pytest.approx(0.36)


def test_pressed_frames_are_a_pure_function_of_the_frame(pinched):
    b, in_order = pinched
    texts = {f: in_order.frame_pov(f) for f in (7, 10)}
    jumped = FrameBuilder(b)
    assert jumped.frame_pov(10) == texts[10]
    assert jumped.frame_pov(7) == texts[7]


def test_a_twist_turns_the_pressed_skin_and_its_fingers():
    """A twist turns the pressed membrane; each finger drawn turns with the skin at its
    contact (the twist shears the dent a little: the angle changes across it)."""
    b = board(more="  - {balloon: red, action: twist, frames: [5, 8], angle: [0, 20]}\n")
    builder = FrameBuilder(b)
    red = b.balloons[0]
    x = builder.skin(red, 8).vertices
    for (_, drawn), dent in zip(builder.fingers(8), builder.dents_at(red, 8)):
        assert np.linalg.norm(drawn.centre - dent.centre) > 0.05          # it turned
        distance = np.linalg.norm(x - drawn.centre, axis=1)
        assert distance.min() == pytest.approx(dent.radius, rel=0.05)     # and still touches


def test_a_pinch_pops_the_balloon_past_its_stretch_limit(pinched):
    """The stretch the fingers add bursts the balloon while they press."""
    _, builder = pinched
    red = builder.storyboard.balloons[0]
    stretch = builder.physics(red).max_stretch                 # what a membrane bursts by
    peak = max(stretch(builder.membrane_state(red, f)) for f in range(5, 9))
    blown = max(stretch(builder.membrane_state(red, f)) for f in range(1, 5))
    assert peak > 1.02 * blown
    limit = 0.5 * (peak + blown)
    popping = FrameBuilder(board(burst=f"{limit:.6f}"))
    assert popping.burst(popping.storyboard.balloons[0]).frame in range(5, 9)


def test_an_edited_squash_presses_the_kept_membrane_anew(pinched):
    """A draft sharing the stage cache (the editor's) keeps the unpressed frames a squash edit
    leaves alone and presses them anew, exactly as a fresh builder would."""
    b, builder = pinched
    builder.membrane_state(b.balloons[0], 8)
    edited = loads(BOARD.format(burst="null", more="").replace("depth: [0, 0.36]", "depth: [0, 0.3]")
                   .replace("depth: [0.36, 0]", "depth: [0.3, 0]"))
    solved, pressed = builder.cache.made["equilibria"], builder.cache.made["pressed"]
    draft = FrameBuilder(edited, cache=builder.cache)
    fresh = FrameBuilder(edited)
    assert draft.frame_pov(8) == fresh.frame_pov(8)
    assert draft.frame_pov(8) != builder.frame_pov(8)
    assert builder.cache.made["equilibria"] == solved                # the unpressed chain: kept
    assert builder.cache.made["pressed"] > pressed                   # the pressed frames: anew


def test_the_frame_being_pressed_is_told_while_it_is_pressed():
    """The stages report each pressed frame as its press starts and ends (the editor's
    progress line listens): frame 5 only touches, 6 and 7 are pressed."""
    b = board()
    builder = FrameBuilder(b)
    events = []
    builder.cache.listeners.append(events.append)
    builder.membrane_state(b.balloons[0], 7)
    pressed = [(e.kind, e.index) for e in events if e.name == "pressed"]
    assert pressed == [("step", 6), ("stepped", 6), ("step", 7), ("stepped", 7)]
    assert all(e.label == "red" for e in events)


def test_a_press_resumed_from_a_stored_state_has_the_same_bits(tmp_path):
    """The press goes on from the factorisation the last frame's press ended with (modified
    Newton across pressed frames); a run read back from the disk after frame 6 rebuilds it from
    the state's warm data, so frames 7-8 come out with the bits of a run that never stopped."""
    from povballoon.memo import StageCache, Store

    b = board()
    red = b.balloons[0]
    straight = FrameBuilder(b)
    expected = [straight.membrane_state(red, f) for f in range(5, 9)]
    assert expected[-1].held is not None and (expected[-1].held >= 0).any()
    store = Store(tmp_path / "states", salt="test")
    first = FrameBuilder(b, StageCache((store,)))
    first.membrane_state(red, 6)
    second = FrameBuilder(b, StageCache((store,)))             # another process: only the disk
    got = [second.membrane_state(red, f) for f in range(5, 9)]
    assert second.cache.made["pressed"] == 2                  # 5, 6 read back; 7, 8 pressed on
    for f, (a, c) in enumerate(zip(expected, got), start=5):
        assert np.array_equal(a.x, c.x) and a.pressure == c.pressure, f"frame {f}"


def owing_board():
    """``board()`` at 40 x 24 (the smallest mesh with a coarse twin, balloon.py's COARSE_SHARE),
    blown from rest to 3 times its rest volume in one frame (frame 2: a solve from the coarse
    twin's start, which owes its refresh, ``Equilibrium.refresh``; past the pressure peak, K
    indefinite there: ``Refresh.indefinite``), pressed at frames 3-6 (frame 3 only touches: the
    press's run starts at frame 4, from the unpressed chain's state there, frame 2's, owing
    still) and let go at frames 7-10 (frame 10 unpressed again), blown on at frames 11-12
    (frame 11's solve makes the refresh frame 2 owes)."""
    more = "  - {balloon: red, action: inflate, frames: [10, 12], volume: [3, 3.3]}\n"
    text = (BOARD.format(burst="null", more=more).replace("around: 32, along: 24", "around: 40, along: 24")
            .replace("frames: [1, 4], volume: [1, 3]", "frames: [1, 2], volume: [1, 3]")
            .replace("frames: [5, 8], depth: [0, 0.36]", "frames: [3, 6], depth: [0, 0.36]")
            .replace("frames: [9, 12], depth: [0.36, 0]", "frames: [7, 10], depth: [0.36, 0]"))
    return loads(text)


@pytest.mark.parametrize("stored", [2, 4])
def test_a_press_from_a_state_that_owes_its_refresh_has_the_same_bits_resumed_from_the_store(tmp_path, stored):
    """The press's first frame (4) starts from the unpressed equilibrium that still owes the
    factorisation at it (frame 2's, from rest by the coarse twin's start, past the peak: its
    refresh on the factoriser's L D L^T path).  Stored at frame 2 (the unpressed chain only)
    or 4 (the press's first frame too) and read back by a fresh builder, frames 1-12 (pressed
    in, held, let go of, unpressed, blown on) come out with the bits of frames 1-12 solved in
    one go.  Against main before the owed refresh (b54209e, checked by hand on 2026-12-18):
    frames 1-12's x and pressure bit-identical (``start_from`` sees the pressure rise from
    the rest state, the newest of the start's past, so the press reads no tangent from it: a
    press past the peak from an owing state is the next test's)."""
    from povballoon.memo import StageCache, Store

    b = owing_board()
    red = b.balloons[0]
    straight = FrameBuilder(b)
    expected = [straight.membrane_state(red, f) for f in range(1, 13)]
    owed = straight.equilibrium(red, 4).refresh
    assert straight.equilibrium(red, 2).refresh is not None and owed is not None and owed.indefinite
    assert expected[2].held is None and (expected[3].held >= 0).any() and expected[9].held is None
    assert straight.equilibrium(red, 10).refresh is not None and straight.equilibrium(red, 11).refresh is None
    store = Store(tmp_path / "states", salt="test")
    first = FrameBuilder(b, StageCache((store,)))
    (first.equilibrium if stored == 2 else first.membrane_state)(red, stored)
    second = FrameBuilder(b, StageCache((store,)))             # another process: only the disk
    got = [second.membrane_state(red, f) for f in range(1, 13)]
    assert second.cache.made["pressed"] == 6 - (stored == 4)       # frames 4-9
    for f, (a, c) in enumerate(zip(expected, got), start=1):
        assert np.array_equal(a.x, c.x) and a.pressure == c.pressure, f"frame {f}"


def test_a_press_past_the_peak_from_a_state_that_owes_its_refresh_starts_as_from_the_made_one():
    """Past the pressure peak a press starts on the Schur path held where the start's tangent
    moves most (``VolumeSolver.start_from``); a start that still owes its refresh (a solve
    from a far start: here the neo-Hookean sphere at 5 times its rest volume from its own
    state at 4, past the peak at 2.65) has its tangent made by a solver of the unpressed
    chain (``start_from(state, chain)``).  As it is, read back from the store's codec, or
    made first by the solver that owes it (main before the owed refresh made it so, in the
    solve): the same tangent to the bit (the start's own, from the far start, is another),
    so the same Schur dofs, and the same pressed bits.  Against main before the owed refresh
    (b54209e, checked by hand on 2026-12-18): the pressed x and pressure bit-identical."""
    from dataclasses import replace

    from povballoon.physics.balloon import PressState
    from povballoon.physics.solver import Finger
    from povballoon.scene.graph import _eq_decode, _eq_encode
    from test_physics_join import two

    b = loads(two())
    physics = FrameBuilder(b).physics(b.balloons[0])
    chain = physics.solver
    four = chain.advance(physics.rest_state().eq, 4 * physics.rest_volume)
    five = chain.advance(four, 5 * physics.rest_volume, start=(four.x, four.pressure))
    assert five.refresh is not None and (five.pressure - four.pressure) / (five.volume - four.volume) < 0.0
    k = int(np.argmax(five.x[:, 0]))
    touch = Finger(five.x[k] + np.array([0.3, 0.0, 0.0]), 0.3)
    inward = Finger(touch.centre - np.array([0.15, 0.0, 0.0]), 0.3)

    factoriser = physics.press_solver.factoriser

    def pressed(start):
        """The direction the press's start held the Schur path along, and the pressed state."""
        seen = []

        def expect_indefinite(direction):
            seen.append(direction.copy())
            type(factoriser).expect_indefinite(factoriser, direction)

        factoriser.expect_indefinite = expect_indefinite
        try:
            eq = physics.press(PressState(start, (touch,)), (inward,), five.volume, 3).eq
        finally:
            del factoriser.expect_indefinite
        assert len(seen) == 1
        return seen[0], eq

    starts = (five, _eq_decode(_eq_encode(five)), replace(five, refresh=None))
    owing, decoded, unmade = (pressed(s) for s in starts)
    made = pressed(chain.refreshed(five))                      # the owner's, as main made it
    assert not np.array_equal(unmade[0], made[0]) and (made[1].held >= 0).any()
    for direction, eq in (owing, decoded):
        assert np.array_equal(direction, made[0])
        assert np.array_equal(eq.x, made[1].x) and eq.pressure == made[1].pressure
