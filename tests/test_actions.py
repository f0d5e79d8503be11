"""Actions are objects (storyboard/actions/): each one module declaring its track, its keys,
its editor colour, what it says at frame f, its warnings and its place among the deformers;
the loader, the timeline, the warnings and the editor read the one list ACTIONS."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from povballoon.errors import StoryboardError
from povballoon.scene import graph, lint
from povballoon.storyboard import keys, loads
from povballoon.storyboard.actions import ACTIONS, BY_NAME
from povballoon.storyboard.timeline import BalloonState, balloon_state


def test_each_action_is_one_declaration_the_loader_and_the_editor_read():
    assert keys.TRACKS == tuple(a.keys for a in ACTIONS)             # the loader's timeline variants
    for action in ACTIONS:
        assert action.track.action == action.name and action.keys.model is action.track
        assert action.track.__module__ == action.keys.__module__      # one module holds all of it
        assert re.fullmatch(r"#[0-9a-f]{6}", action.colour), action.name
        assert action.deformer is None or action.deformer in graph.DEFORMERS
        if action.moves is not None:
            assert action.moves in {f.name for f in dataclasses.fields(action.track)}
        assert bool(action.says) == (action.state is not None), action.name
        assert action.one_frame == ("frame" in action.keys.options and "frames" not in action.keys.options)
        if action.physics is not None and "balloon" in action.keys.options:   # (a join, on two balloons,
            assert action.instead, action.name                  # is refused at its `balloons`)
    assert set(BY_NAME) >= {"fill", "puff", "inflate", "squash", "twist", "burst", "join"}   # (and any added)
    assert lint.VALUE_KEYS == {a.name: a.moves for a in ACTIONS if a.moves}
    assert set(lint.CHECKS) >= {check for a in ACTIONS for check in a.lint}


def test_the_timeline_is_what_the_actions_say():
    """BalloonState is the frame and what the actions say (each field declared by one action's
    ``says``), and each action's state() says exactly its fields."""
    board = loads("""
balloons:
  - id: b
    keyframes: [{at: 0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}, {at: 1, pole: true}]
timeline:
  - {balloon: b, action: fill, frames: [1, 4]}
  - {balloon: b, action: puff, frames: [3, 8], pressure: [0, 1]}
  - {balloon: b, action: twist, frames: [2, 6], angle: [0, 90]}
  - {balloon: b, action: squash, frames: [5, 9], depth: [0, 0.2],
     indenter: {radius: 0.3, direction: [1, 0, 0], at: 0.5}}
  - {balloon: b, action: burst, frame: 10}
""")
    said: dict = {}
    for action in ACTIONS:
        if action.state is not None:
            part = action.state([t for t in board.timeline if isinstance(t, action.track)], 6)
            assert set(part) == {f.name for f in action.says}, action.name
            assert not set(part) & set(said), action.name                 # one action per field
            said.update(part)
    assert [f.name for f in dataclasses.fields(BalloonState)] == ["frame", *(f.name for a in ACTIONS for f in a.says)]
    assert set(said) == {f.name for f in dataclasses.fields(BalloonState)} - {"frame"}
    state = balloon_state(board, "b", 6)
    assert (state.fill, state.twist, state.burst_at) == (1.0, 90.0, 10)
    assert state.pressure == 0.6 and 0 < state.squeeze.depth < 0.2


MEMBRANE = """
balloons:
  - id: b
    keyframes: [{at: 0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}, {at: 1, pole: true}]
    PHYSICS
timeline:
  - TRACK
"""


def test_an_action_for_one_kind_of_balloon_is_refused_on_the_other_as_its_declaration_says():
    """``Action.physics`` is what the loader checks and what the editor offers (``Action.start``):
    on the wrong kind of balloon the track is refused at its action, saying what to write
    instead (``Action.instead``); on the right kind it loads."""
    tracks = {"puff": "{balloon: b, action: puff, frames: [1, 4]}",
              "inflate": "{balloon: b, action: inflate, frames: [1, 4], volume: [1, 2]}"}
    physics = "physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}"
    checked = [a for a in ACTIONS if a.physics is not None and a.name in tracks]
    assert {a.name for a in checked} == {"puff", "inflate"}
    for action in checked:
        right, wrong = (physics, "") if action.physics else ("", physics)
        board = loads(MEMBRANE.replace("PHYSICS", right).replace("TRACK", tracks[action.name]))
        assert action.fits(board.balloons[0]) and action.start(board, board.balloons[0]) == {}
        with pytest.raises(StoryboardError) as err:
            loads(MEMBRANE.replace("PHYSICS", wrong).replace("TRACK", tracks[action.name]))
        (problem,) = err.value.diagnostics
        assert problem.path == "timeline[0].action" and problem.message.endswith(f"{action.instead})")


def test_a_second_track_of_a_once_action_is_refused():
    assert BY_NAME["burst"].once
    text = MEMBRANE.replace("PHYSICS", "").replace(
        "TRACK", "{balloon: b, action: burst, frame: 3}\n  - {balloon: b, action: burst, frame: 5}")
    with pytest.raises(StoryboardError) as err:
        loads(text)
    assert [d.message for d in err.value.diagnostics] == [
        "second burst track for balloon 'b' (expected one; the first is timeline[0])"]


def test_the_deformers_compose_in_their_declared_order():
    """``graph.DEFORMERS`` is the one list of deformers: the builder applies each (its method
    of that name) in that order, and the skin after each is the deform stage's own function
    applied to the skin before it (fill → blow → twist → squash)."""
    from povballoon.deform.puff import puff
    from povballoon.deform.twist import twist
    from povballoon.geometry.sweep import spine_of
    from povballoon.scene.build import FrameBuilder

    assert all(callable(getattr(FrameBuilder, "_" + name, None)) for name in graph.DEFORMERS)
    board = loads("""
output: {frames: 10}
balloons:
  - id: b
    resolution: {around: 12, along: 10}
    keyframes: [{at: 0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}, {at: 2, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}]
timeline:
  - {balloon: b, action: fill, frames: [1, 8]}
  - {balloon: b, action: puff, frames: [1, 8], pressure: [0, 1]}
  - {balloon: b, action: twist, frames: [1, 8], angle: [0, 90]}
  - {balloon: b, action: squash, frames: [1, 8], depth: [0, 0.3],
     indenter: {radius: 0.4, direction: [1, 0, 0], at: 1}}
""")
    builder = FrameBuilder(board)
    b = board.balloons[0]
    state = builder.state(b, 5)
    assert 0 < state.fill < 1 and state.pressure > 0 and state.twist > 0 and state.squeeze.depth > 0
    after = {name: builder.skin_after(b, 5, name).vertices for name in graph.DEFORMERS}
    limp = builder.skin_after(b, 5, "fill")
    assert not np.allclose(after["fill"], builder.rest_surface(b).vertices)      # limp, not the rest skin
    blown = puff(limp, state.pressure)
    assert np.array_equal(after["blow"], blown.vertices)
    turned = twist(blown, state.twist, b.axis.base, b.axis.direction, spine=spine_of(b.axis))
    assert np.array_equal(after["twist"], turned.vertices)
    assert np.array_equal(after["twist"], builder.unpressed_skin(b, 5).vertices)
    assert not np.allclose(after["squash"], after["twist"])                       # the finger dents it
    assert np.array_equal(after["squash"], after["burst"])                        # (not burst: intact)
    assert np.array_equal(after["burst"], builder.intact_skin(b, 5).vertices)
    with pytest.raises(ValueError, match="no deformer 'puff'"):
        builder.skin_after(b, 5, "puff")
