"""Membrane physics downstream (issue 12, item 3): the editor, thinning, decals, export,
the render cache, the Dask farm and ``check`` on a balloon whose skin comes from the solver."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

with warnings.catch_warnings():              # Starlette 1.x would rather have httpx2; httpx works
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient

from povballoon.editor.server import Editor, make_app
from povballoon.scene.build import FrameBuilder
from povballoon.scene.carry import carry_physics
from povballoon.storyboard import loads

#: a small round physics balloon (the sphere of tests/test_physics_frames.py, coarser)
SPEC = """\
version: 1
output: {{width: 48, height: 36, frames: {frames}, fps: 6}}
camera: {{location: [0, 0, -6], look_at: [0, 0, 0], angle: 40}}
balloons:
  - id: ball
    axis: {{base: [0, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 16, along: 10}}
    physics: {{model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}}
    keyframes:
      - {{at: 0.0, pole: true}}
      - {{at: 0.293, points: [[0.707, 0], [0, 0.707], [-0.707, 0], [0, -0.707]]{neck}}}
      - {{at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}}
      - {{at: 1.707, points: [[0.707, 0], [0, 0.707], [-0.707, 0], [0, -0.707]]}}
      - {{at: 2.0, pole: true}}
    material: {{color: {color}, filter: 0.3}}
timeline:
  - {{balloon: ball, action: inflate, frames: [1, 4], volume: [1, {volume}]}}
{more}"""


def spec(frames=4, volume=4, color="[0.8, 0.1, 0.1]", neck="", more="") -> str:
    return SPEC.format(frames=frames, volume=volume, color=color, neck=neck, more=more)


# --- the editor: solves carried across edits that leave the membrane alone -------------------

TOKEN = "test-token-0123456789"
PORT = 48152
BALL = ["balloons", 0]


@pytest.fixture
def editor(tmp_path):
    path = tmp_path / "ball.yaml"
    path.write_text(spec(frames=6))
    work = tmp_path / "work"
    work.mkdir()
    return Editor(path, "ball.yaml", work)


def _edit(editor, *ops):
    editor.draft = editor.draft.apply(list(ops))
    return editor.builder()


def test_an_edit_of_the_look_keeps_the_solved_frames_and_they_match_a_fresh_solve(editor):
    builder = editor.builder()
    ball = builder.storyboard.balloons[0]
    builder.mesh(ball, 6)
    physics = builder.physics(ball)
    solved = physics.solver.factorisations
    # a colour, the camera and more frames (holding the last volume): the same solves
    for ops in ([{"op": "set", "path": BALL + ["material", "color"], "value": [0.1, 0.3, 0.9]}],
                [{"op": "set", "path": ["camera", "angle"], "value": 35}],
                [{"op": "set", "path": ["output", "frames"], "value": 8}]):
        builder = _edit(editor, *ops)
        ball = builder.storyboard.balloons[0]
        assert builder.physics(ball) is physics
        frames = builder.storyboard.output.frames
        mesh = builder.mesh(ball, frames).vertices
        fresh = FrameBuilder(editor.draft.storyboard)
        # byte-identical to the same draft solved from scratch (continuing the path is exact)
        assert np.array_equal(mesh, fresh.mesh(fresh.storyboard.balloons[0], frames).vertices)
    assert physics.solved == 8                               # and went on to frames 7, 8
    assert physics.solver.factorisations == solved          # (which hold frame 6's volume)


def test_an_edit_of_the_gas_or_the_rubber_solves_again(editor):
    builder = editor.builder()
    physics = builder.physics(builder.storyboard.balloons[0])
    builder.equilibrium(builder.storyboard.balloons[0], 4)
    for ops in ([{"op": "set", "path": ["timeline", 0, "volume"], "value": [1, 5]}],
                [{"op": "set", "path": BALL + ["physics", "shear_modulus"], "value": 2.0}],
                [{"op": "set", "path": BALL + ["physics", "thickness"], "value": 0.02}],
                [{"op": "set", "path": BALL + ["keyframes", 2, "points", 0], "value": [1.1, 0]}]):
        builder = _edit(editor, *ops)
        ball = builder.storyboard.balloons[0]
        assert builder.physics(ball) is not physics
        physics = builder.physics(ball)
        fresh = FrameBuilder(editor.draft.storyboard)
        assert np.array_equal(builder.mesh(ball, 4).vertices, fresh.mesh(fresh.storyboard.balloons[0], 4).vertices)


def test_a_balloon_that_was_not_physics_is_not_carried():
    atan = loads(spec().replace("    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}\n", "")
                 .replace("action: inflate, frames: [1, 4], volume: [1, 4]", "action: puff, frames: [1, 4], pressure: [0, 1]"))
    old = FrameBuilder(loads(spec()))
    old.equilibrium(old.storyboard.balloons[0], 2)
    assert carry_physics(old, FrameBuilder(atan)) == []
    assert carry_physics(FrameBuilder(atan), FrameBuilder(loads(spec()))) == []
    assert carry_physics(old, FrameBuilder(loads(spec()))) == ["ball"]


def test_the_render_button_uses_the_solved_frames(editor):
    """The preview render goes through the pipeline with the editor's solves: nothing is
    solved again, and the scene is the one `compile` writes."""
    with TestClient(make_app(editor, TOKEN, PORT), base_url=f"http://127.0.0.1:{PORT}") as client:
        client.headers["X-Povballoon-Token"] = TOKEN
        assert client.get("/api/mesh?frame=5").status_code == 200
        physics = editor.builder().physics(editor.builder().storyboard.balloons[0])
        solved = physics.solver.factorisations
        version = client.get("/api/state").json()["version"]
        r = client.post("/api/edit", json={"version": version, "ops": [
            {"op": "set", "path": BALL + ["material", "color"], "value": [0.2, 0.6, 0.2]}]})
        assert r.status_code == 200
        render = FrameBuilder(editor.draft.storyboard)
        expected = render.frame_pov(5)
        builder = editor.render_builder(5)
        assert builder.physics(builder.storyboard.balloons[0]) is physics
        assert builder.frame_pov(5) == expected
        assert physics.solver.factorisations == solved


# --- check: the burst warnings scan only as far as the tracks they check ------------------------

def test_check_of_a_physics_balloon_with_a_burst_stretch_solves_only_what_the_warnings_need():
    from povballoon.scene.lint import lint

    board = loads(spec(frames=6).replace("    physics:", "    burst_stretch: 1.2\n    physics:"))
    found, builder = lint(board)
    assert found == []                                    # the inflate track starts at frame 1
    assert builder.physics(board.balloons[0]).solved == 1
    # a track after the burst (volume 2 at frame 2: stretch 1.26 > 1.2) is warned about, with the full scan's burst
    late = spec(frames=6, more="  - {balloon: ball, action: twist, frames: [5, 6], angle: [0, 90]}\n")
    board = loads(late.replace("    physics:", "    burst_stretch: 1.2\n    physics:"))
    found, builder = lint(board)
    full = FrameBuilder(board).burst(board.balloons[0])
    assert full is not None and full.frame < 5
    assert [d.path for d in found] == ["timeline[1].frames"]
    assert f"bursts at frame {full.frame}," in found[0].message
    assert builder.physics(board.balloons[0]).solved == full.frame
    # a scan that stops short finds no burst it should not: burst_by agrees with burst everywhere
    for frame in range(1, 7):
        by = FrameBuilder(board).burst_by(board.balloons[0], frame)
        assert (by is not None) == (frame >= full.frame) and (by is None or by == full)
