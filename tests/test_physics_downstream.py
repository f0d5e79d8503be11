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
from povballoon.workspace import Workspace
from povballoon.scene.build import FrameBuilder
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
    return Editor(path, "ball.yaml", work, workspace=Workspace(persist=False))   # solves counted here


def _edit(editor, *ops):
    editor.draft = editor.draft.apply(list(ops))
    return editor.builder()


def test_an_edit_of_the_look_keeps_the_solved_frames_and_they_match_a_fresh_solve(editor):
    builder = editor.builder()
    ball = builder.storyboard.balloons[0]
    builder.mesh(ball, 6)
    made = builder.cache.made
    solved = made["equilibria"]
    assert solved == 6
    # a colour, the camera and more frames (holding the last volume): the same solves
    for ops in ([{"op": "set", "path": BALL + ["material", "color"], "value": [0.1, 0.3, 0.9]}],
                [{"op": "set", "path": ["camera", "angle"], "value": 35}],
                [{"op": "set", "path": ["output", "frames"], "value": 8}]):
        builder = _edit(editor, *ops)
        ball = builder.storyboard.balloons[0]
        frames = builder.storyboard.output.frames
        mesh = builder.mesh(ball, frames).vertices
        fresh = FrameBuilder(editor.draft.storyboard)
        # byte-identical to the same draft solved from scratch (continuing the path is exact)
        assert np.array_equal(mesh, fresh.mesh(fresh.storyboard.balloons[0], frames).vertices)
    assert made["equilibria"] == solved + 2                  # only frames 7 and 8 went on


def test_an_edit_of_the_gas_or_the_rubber_solves_again(editor):
    builder = editor.builder()
    builder.equilibrium(builder.storyboard.balloons[0], 4)
    made = builder.cache.made
    # frame 1 holds volume 1 whatever the track's end: an edit of the end keeps it
    for again, ops in ((3, [{"op": "set", "path": ["timeline", 0, "volume"], "value": [1, 5]}]),
                       (4, [{"op": "set", "path": BALL + ["physics", "shear_modulus"], "value": 2.0}]),
                       (4, [{"op": "set", "path": BALL + ["physics", "thickness"], "value": 0.02}]),
                       (4, [{"op": "set", "path": BALL + ["keyframes", 2, "points", 0], "value": [1.1, 0]}])):
        solved = made["equilibria"]
        builder = _edit(editor, *ops)
        ball = builder.storyboard.balloons[0]
        fresh = FrameBuilder(editor.draft.storyboard)
        assert np.array_equal(builder.mesh(ball, 4).vertices, fresh.mesh(fresh.storyboard.balloons[0], 4).vertices)
        assert made["equilibria"] == solved + again          # the frames it changes, solved again


def test_a_balloon_that_was_not_physics_shares_nothing_with_its_physics_self(editor):
    atan = loads(spec().replace("    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}\n", "")
                 .replace("action: inflate, frames: [1, 4], volume: [1, 4]", "action: puff, frames: [1, 4], pressure: [0, 1]"))
    physical = loads(spec())
    workspace = editor.workspace
    for board in (physical, atan, physical):
        workspace.use(board)
        built = workspace.builder
        assert built.frame_pov(3) == FrameBuilder(board).frame_pov(3)
    assert workspace.cache.made["equilibria"] == 3           # the physics balloon's, solved once


def test_the_render_button_uses_the_solved_frames(editor):
    """The preview render goes through the pipeline with the editor's solves: nothing is
    solved again, and the scene is the one `compile` writes."""
    with TestClient(make_app(editor, TOKEN, PORT), base_url=f"http://127.0.0.1:{PORT}") as client:
        client.headers["X-Povballoon-Token"] = TOKEN
        assert client.get("/api/mesh?frame=5").status_code == 200
        made = editor.workspace.cache.made
        solved = made["equilibria"]
        version = client.get("/api/state").json()["version"]
        r = client.post("/api/edit", json={"version": version, "ops": [
            {"op": "set", "path": BALL + ["material", "color"], "value": [0.2, 0.6, 0.2]}]})
        assert r.status_code == 200
        render = FrameBuilder(editor.draft.storyboard)
        expected = render.frame_pov(5)
        builder = editor.render_builder(5)
        assert builder.frame_pov(5) == expected
        assert made["equilibria"] == solved


# --- check: the burst warnings scan only as far as the tracks they check ------------------------

def test_check_of_a_physics_balloon_with_a_burst_stretch_solves_only_what_the_warnings_need():
    from povballoon.scene.lint import lint

    board = loads(spec(frames=6).replace("    physics:", "    burst_stretch: 1.2\n    physics:"))
    found, builder = lint(board)
    assert found == []                                    # the inflate track starts at frame 1
    assert builder.known_frames(board.balloons[0]) == 1
    # a track after the burst (volume 2 at frame 2: stretch 1.26 > 1.2) is warned about, with the full scan's burst
    late = spec(frames=6, more="  - {balloon: ball, action: twist, frames: [5, 6], angle: [0, 90]}\n")
    board = loads(late.replace("    physics:", "    burst_stretch: 1.2\n    physics:"))
    found, builder = lint(board)
    full = FrameBuilder(board).burst(board.balloons[0])
    assert full is not None and full.frame < 5
    assert [d.path for d in found] == ["timeline[1].frames"]
    assert f"bursts at frame {full.frame}," in found[0].message
    assert builder.known_frames(board.balloons[0]) == full.frame
    # a scan that stops short finds no burst it should not: burst_by agrees with burst everywhere
    for frame in range(1, 7):
        by = FrameBuilder(board).burst_by(board.balloons[0], frame)
        assert (by is not None) == (frame >= full.frame) and (by is None or by == full)


# --- thinning: the look follows the membrane's own stretch and its rest thickness ------------------

def test_thinning_agrees_with_the_membranes_principal_stretches():
    """h = H0 / (l1 l2) for incompressible rubber: the appearance's per-vertex thinning (areas
    of the vertex fans) against each element's l1 l2 from the solver, and the sphere's λ^-2."""
    from povballoon.look.appearance import skin_thickness

    builder = FrameBuilder(loads(spec(volume=8)))
    ball = builder.storyboard.balloons[0]
    physics = builder.physics(ball)
    for frame in (2, 4):
        stretches = physics.membrane.principal_stretches(builder.equilibrium(ball, frame).x)
        solver_h = 1.0 / (stretches[:, 0] * stretches[:, 1])
        look_h = skin_thickness(builder.rest_surface(ball), builder.skin(ball, frame))
        per_face = look_h[physics.membrane.faces].mean(axis=1)
        np.testing.assert_allclose(per_face, solver_h, rtol=0.02)            # measured 1.5%
        sphere = builder.state(ball, frame).volume ** (-2 / 3)
        # the mesh's own error, and its rest shape's: 3 sections and 2 poles make a sphere within
        # -3.2%..+0.9% (the caps follow the body's parabola, issue 22); measured 6.3%
        np.testing.assert_allclose(solver_h, sphere, rtol=0.07)
    assert builder.state(ball, 4).volume == 8 and abs(np.median(solver_h) - 0.25) < 0.01


def test_a_thicker_neck_looks_thicker_and_thins_by_its_own_stretch():
    """A keyframe ``thickness`` three times the balloon's: that skin starts at h = 3 (deeper
    colour, less clear) and thins by the membrane's stretch there; the rest of the skin as before."""
    thick = FrameBuilder(loads(spec(neck=", thickness: 0.03").replace(
        "{at: 0.0, pole: true}", "{at: 0.0, pole: true, thickness: 0.03}")))
    plain = FrameBuilder(loads(spec()))
    ball = thick.storyboard.balloons[0]
    rel = thick.rest_thickness(ball)
    assert plain.rest_thickness(plain.storyboard.balloons[0]) is None
    assert rel.max() == pytest.approx(3.0) and rel.min() == pytest.approx(1.0)
    step = (1 - 0.1) / 23                                                  # the default 24 levels
    for frame in (1, 4):
        skin = thick.skin(ball, frame)
        mesh = thick.mesh(ball, frame)
        look = thick.appearance(ball, skin, mesh)
        face_h = np.array([t.h for t in look.textures])[look.corner_textures[:, 0]]
        stretches = thick.physics(ball).membrane.principal_stretches(thick.equilibrium(ball, frame).x)
        areal = np.maximum(stretches[:, 0] * stretches[:, 1], 1.0)
        corners = rel[mesh.faces]
        even = np.ptp(corners, axis=1) < 0.01 * corners.max(axis=1)         # rest thickness even on the face
        assert even.sum() > 0.4 * len(even) and (corners[even] > 2.5).any() and (corners[even] < 1.01).any()
        # a level's rounding (a step, or 1 + step in log above 1) and the fan-against-element error
        np.testing.assert_allclose(face_h[even], corners[even].mean(axis=1) / areal[even], rtol=0.04, atol=step)
        # across the band where it changes: between the thinnest and thickest corner's
        lo, hi = corners[~even].min(axis=1) / areal[~even], corners[~even].max(axis=1) / areal[~even]
        assert np.all((face_h[~even] > lo * (1 - step) - step) & (face_h[~even] < hi * (1 + step)))
        assert face_h.max() > 2.5 if frame == 1 else face_h.max() > 1.5
        neck = rel[mesh.faces].mean(axis=1) > 2.5
        ref = plain.appearance(plain.storyboard.balloons[0], plain.skin(plain.storyboard.balloons[0], frame),
                               plain.mesh(plain.storyboard.balloons[0], frame))
        ref_h = np.array([t.h for t in ref.textures])[ref.corner_textures[:, 0]]
        assert np.all(face_h[neck] > 2.0 * ref_h[neck])
    # deeper colour: every channel of the thick skin's face-on pigment is darker, and less clear
    thick_tex = max(look.textures, key=lambda t: t.h)
    thin_tex = min(look.textures, key=lambda t: t.h)
    assert all(a < b for a, b in zip(thick_tex.pigment[-1][1][:3], thin_tex.pigment[-1][1][:3]))
    assert sum(thick_tex.pigment[-1][1][3:]) < sum(thin_tex.pigment[-1][1][3:])


# --- export: the solved skin, in OBJ and as glTF morph targets -----------------------------------

def _closed(vertices, faces):
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    assert mesh.is_watertight and mesh.is_winding_consistent
    return mesh


def test_exported_physics_balloon_holds_the_gas_of_each_frame(tmp_path, capsys):
    """export-mesh of a physics spec: the OBJ at frame 4 and every frame of the GLB's morph
    targets are the solver's skin, closed, outward, enclosing volume_ratio x the rest volume."""
    import trimesh
    from povballoon.cli import main
    from test_export import accessor_array, check_structure

    path = tmp_path / "ball.yaml"
    path.write_text(spec(volume=4))
    board = loads(path.read_text())
    builder = FrameBuilder(board)
    ball = board.balloons[0]
    rest = builder.physics(ball).rest_volume
    assert main(["export-mesh", str(path), "--balloon", "ball", "--frame", "4", "-o", str(tmp_path / "b.obj")]) == 0
    obj = _closed(*(lambda m: (m.vertices, m.faces))(trimesh.load(tmp_path / "b.obj", force="mesh", process=False)))
    assert obj.volume > 0                                         # outward in the right-handed file
    assert obj.volume / rest == pytest.approx(4.0, rel=1e-4)
    solved = builder.equilibrium(ball, 4).x * [1, 1, -1]
    assert np.abs(obj.vertices[:, None] - solved[None]).max(axis=2).min(axis=1).max() < 1e-5
    assert main(["export-mesh", str(path), "--balloon", "ball", "--all-frames", "-o", str(tmp_path / "b.glb")]) == 0
    assert "4 frames" in capsys.readouterr().out
    doc, blob = check_structure(tmp_path / "b.glb")
    prim = doc["meshes"][0]["primitives"][0]
    base = accessor_array(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
    faces = accessor_array(doc, blob, prim["indices"]).reshape(-1, 3)
    targets = [accessor_array(doc, blob, t["POSITION"]) for t in prim["targets"]]
    for frame, shift in zip(range(1, 5), [0.0] + targets):
        mesh = _closed(base + shift, faces)
        assert mesh.volume / rest == pytest.approx(builder.state(ball, frame).volume, rel=1e-4)


# --- the render cache: everything the membrane depends on is in the key ---------------------------

def test_render_cache_sees_every_physics_value(tmp_path):
    from render_helpers import FakeBackend

    from povballoon.pipeline import render_frames
    from povballoon.render.cache import storyboard_digest

    base = loads(spec())
    backend = FakeBackend()
    render_frames(base, tmp_path, backend=backend)
    assert backend.rendered == [1, 2, 3, 4]
    backend = FakeBackend()
    render_frames(base, tmp_path, backend=backend)
    assert backend.rendered == []
    physics = "physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}"
    edits = {"mooney": physics.replace("neo-hookean", "mooney-rivlin, alpha: 0.3"),
             "gent": physics.replace("neo-hookean", "gent, jm: 3"),
             "neck": physics}                              # with a thicker neck keyframe below
    for name, text in edits.items():
        edited = loads(spec(neck=", thickness: 0.02" if name == "neck" else "").replace(physics, text))
        assert storyboard_digest(edited) != storyboard_digest(base)
        backend = FakeBackend()
        render_frames(edited, tmp_path / name, backend=backend)       # each from the base's render
        render_frames(base, tmp_path / name, backend=FakeBackend())
        backend = FakeBackend()
        render_frames(edited, tmp_path / name, backend=backend)
        # the rest shape (frame 1, the swept keyframes) is the same, and looks the same unless
        # the rubber is thicker somewhere (deeper in colour there); the blown frames differ
        assert backend.rendered == ([1, 2, 3, 4] if name == "neck" else [2, 3, 4]), name
    # a stiffer rubber under a prescribed volume: another pressure (the report's), the same shape
    # -- up to a rigid turn about the held pole (a pole-necked balloon's free rotation: 0.0024
    # degrees here, enough to change the .pov's last digits, so its frames are rendered again)
    stiffer = loads(spec().replace("shear_modulus: 1.0", "shear_modulus: 3.0"))
    assert storyboard_digest(stiffer) != storyboard_digest(base)
    e3 = FrameBuilder(stiffer).equilibrium(stiffer.balloons[0], 4)
    e1 = FrameBuilder(base).equilibrium(base.balloons[0], 4)
    assert e3.pressure == pytest.approx(3 * e1.pressure, rel=1e-6)
    a, b = e1.x - e1.x[0], e3.x - e3.x[0]
    u, _, vt = np.linalg.svd(b.T @ a)
    turn = u @ vt
    assert np.abs(a @ turn.T - b).max() < 1e-9 and np.trace(turn) > 1 + 2 * np.cos(np.radians(0.01))


# --- determinism: a frame solved in another process, alone, is the same scene ----------------------

def test_a_frame_compiled_alone_in_another_process_is_byte_identical(tmp_path):
    """What a farm or a second run relies on: frame 3 compiled by itself in a fresh process
    (solving 1..3 there) is the scene of a full in-process compile."""
    import subprocess
    import sys

    from povballoon.pipeline import compile_frames

    path = tmp_path / "ball.yaml"
    path.write_text(spec(volume=6))
    compile_frames(loads(path.read_text()), tmp_path / "all", range(1, 5))
    subprocess.run([sys.executable, "-m", "povballoon", "compile", str(path), "-o", str(tmp_path / "one"),
                    "--frames", "3"], check=True, capture_output=True)
    assert not (tmp_path / "one" / "frame_0002.pov").exists()
    assert (tmp_path / "one" / "frame_0003.pov").read_bytes() == (tmp_path / "all" / "frame_0003.pov").read_bytes()


# --- decals: printed on the rest skin, stretched with the membrane ---------------------------------

def test_a_decal_on_a_physics_balloon_stretches_and_thins_with_the_skin():
    """The decal's uv is the rest skin's at every frame, so the print covers the same
    rubber: its area grows by the solver's l1 l2 there (the sphere: the volume ratio^(2/3)),
    and its ink fades as that rubber thins."""
    from povballoon.look.appearance import decal_faces

    board = loads(spec(volume=8).replace("    material:", "    decal: {text: 生日快樂, color: [1, 0.85, 0.2], "
                                                      "u: [0.05, 0.45], v: [0.4, 0.7]}\n    material:"))
    builder = FrameBuilder(board)
    ball = board.balloons[0]
    rest = builder.mesh(ball, 1)
    assert any(name.endswith(".png") for name in builder.assets())     # the text's picture
    inked = decal_faces(rest, ball.decal.u, ball.decal.v)
    assert 0 < inked.sum() < len(inked) // 2

    def areas(mesh):
        a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
        return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)

    inks = []
    for frame in (1, 4):
        mesh = builder.mesh(ball, frame)
        np.testing.assert_array_equal(mesh.uv, rest.uv)
        np.testing.assert_array_equal(mesh.uv_faces, rest.uv_faces)
        grown = areas(mesh)[inked].sum() / areas(rest)[inked].sum()
        assert grown == pytest.approx(builder.state(ball, frame).volume ** (2 / 3), rel=0.05)
        look = builder.appearance(ball, builder.skin(ball, frame), mesh)
        inks.append(min(t.ink_opacity for t in look.textures if t.decal))
    assert inks[1] < inks[0] - 0.1                      # 0.97 at rest; about 1 - 0.03^0.25 = 0.58 at 4x area


@pytest.mark.povray
def test_render_watch_keeps_the_solves_across_a_save_of_the_look(tmp_path, monkeypatch, capsys, solves):
    """``render --watch``: a save that changes the colour renders again without solving the
    membrane again; a save of the gas solves the frames it changes (the workspace's stage
    cache is kept across saves)."""
    import povballoon.editor.watch as watch_module
    from povballoon.cli import main

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))       # nothing stored before
    path = tmp_path / "ball.yaml"
    path.write_text(spec())
    solved = solves

    def saves(spec_path, load, render_once, **_):
        render_once(load())
        assert solved == [1, 2, 3, 4]
        path.write_text(spec(color="[0.1, 0.2, 0.9]"))
        render_once(load())
        assert solved == [1, 2, 3, 4]
        path.write_text(spec(color="[0.1, 0.2, 0.9]", volume=3))
        render_once(load())
        assert solved == [1, 2, 3, 4, 2, 3, 4]          # frame 1 holds volume 1 either way
        return 0

    monkeypatch.setattr(watch_module, "watch", saves)
    assert main(["render", str(path), "-o", str(tmp_path / "out"), "--watch", "--quality", "preview",
                 "--jobs", "1", "--quiet"]) == 0


def test_the_page_can_follow_a_long_solve(editor):
    """/api/progress answers while /api/mesh solves (it takes no lock): frames solved so far."""
    import threading

    with TestClient(make_app(editor, TOKEN, PORT), base_url=f"http://127.0.0.1:{PORT}") as client:
        client.headers["X-Povballoon-Token"] = TOKEN
        assert client.get("/api/progress").json()["solved"] == {}
        done = []
        worker = threading.Thread(target=lambda: done.append(client.get("/api/mesh?frame=6").status_code))
        worker.start()
        seen = []
        while worker.is_alive():
            seen.append(client.get("/api/progress").json()["solved"].get("ball", 0))
        worker.join()
        assert done == [200]
        assert seen == sorted(seen) and seen[-1] <= 6
        assert any(0 < n < 6 for n in seen)                     # seen part-way (measured: 1, 2, 3)
        assert client.get("/api/progress").json() == {"version": editor.draft.digest, "solved": {"ball": 6}}


# --- the editor page on a physics balloon: per-point thickness follows the points ----------------

def _chromium_missing():
    from browser_helpers import chromium_missing

    return chromium_missing()


@pytest.mark.browser
def test_the_page_keeps_a_membranes_thickness_with_its_points(tmp_path):
    """Adding or deleting a point keeps a per-point ``thickness`` list as long as the points
    (else the draft would not load); a new keyframe copies its neighbour's; labels show H."""
    missing = _chromium_missing()
    if missing:
        pytest.skip(missing)
    from browser_helpers import EditorSession

    path = tmp_path / "ball.yaml"
    path.write_text(spec(neck=", thickness: [0.02, 0.03, 0.02, 0.03]"))
    session = EditorSession(path)
    try:
        session.open()
        session.page.click("#keyframes li:nth-child(2)")
        session.page.wait_for_selector("#keyframes li.sel:nth-child(2)")
        session.settle()
        kfs = lambda: session.state()["values"]["balloons"][0]["keyframes"]  # noqa: E731
        before = kfs()
        assert "0 H 0.02" in session.page.evaluate("() => document.getElementById('section').textContent")
        sec = session.state()["sections"][0][1]
        x, y = sec["curve"][len(sec["curve"]) // 8]          # half way along span 0 -> 1
        session.page.mouse.click(*session.screen_of(x, y))
        session.settle()
        assert len(kfs()[1]["points"]) == 5 and kfs()[1]["thickness"] == [0.02, 0.025, 0.03, 0.02, 0.03]
        assert session.state()["problems"] == []
        session.page.keyboard.press("Delete")
        session.settle()
        assert kfs() == before
        session.page.click("#kf-add")                        # between at 0.293 and 1.0
        session.settle()
        assert kfs()[2]["thickness"] == [0.02, 0.03, 0.02, 0.03] and session.state()["problems"] == []
        assert session.errors == []
    finally:
        session.close()


def test_keyframe_keys_the_balloons_law_does_not_read_are_warned_about(tmp_path, capsys):
    """`moduli` on a membrane balloon (with no fill track, which still reads them) and
    `thickness` on an atan balloon change nothing: a located warning; --strict refuses."""
    from povballoon.cli import main
    from povballoon.scene.lint import lint

    path = tmp_path / "ball.yaml"
    path.write_text(spec(neck=", moduli: [1, 2, 1, 2]"))
    assert main(["check", str(path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{path}:11:89: balloons[0].keyframes[1].moduli: warning: the keyframe's moduli changes "
                   "nothing: balloon 'ball' has membrane physics, which takes its stiffness from "
                   "physics.shear_modulus, and no fill track (expected a keyframe `thickness` "
                   "to make the rubber stiffer or softer there)"]
    assert main(["check", "--strict", str(path)]) == 2
    filled = spec(neck=", moduli: [1, 2, 1, 2]", more="  - {balloon: ball, action: fill, frames: [1, 2]}\n")
    assert lint(loads(filled))[0] == []
    atan = (spec(neck=", thickness: 0.02").replace("    physics: {model: neo-hookean, shear_modulus: 1.0, "
                                                   "thickness: 0.01}\n", "")
            .replace("action: inflate, frames: [1, 4], volume: [1, 4]", "action: puff, frames: [1, 4], pressure: [0, 1]"))
    (found,), _ = lint(loads(atan))
    assert found.path == "balloons[0].keyframes[1].thickness" and "has no membrane physics" in found.message
    assert lint(loads(spec(neck=", thickness: 0.02")))[0] == []


def test_moduli_on_every_keyframe_of_a_membrane_are_one_warning_gh22():
    """Once per balloon, not once per keyframe: at the first keyframe that gives moduli,
    naming them all."""
    from povballoon.scene.lint import lint

    text = spec().replace("{at: 0.0, pole: true}", "{at: 0.0, pole: true, moduli: 2}")
    text = text.replace("[0, -1]]}", "[0, -1]], moduli: 3}").replace("[0, -0.707]]}", "[0, -0.707]], moduli: 3}")
    board = loads(text)
    assert sum("moduli" in kf.key_locs for kf in board.balloons[0].keyframes) == 4
    (found,), _ = lint(board)
    assert found.path == "balloons[0].keyframes[0].moduli"
    assert found.message.startswith("warning: the keyframes' moduli change nothing (keyframes 0, 1, 2 and 3 "
                                    "give them): balloon 'ball' has membrane physics")


# --- a burst is looked for only as far as a frame needs --------------------------------------------

def _bursting(frames=6):
    return spec(frames=frames).replace("    physics:", "    burst_stretch: 1.35\n    physics:")


def test_a_frame_before_the_burst_solves_no_further_than_itself():
    """frame_pov, mesh and is_burst of frame f scan (and solve) frames 1..f only; asked further,
    the scan goes on and finds the burst a full scan finds (volume 3 at frame 3: stretch 1.44)."""
    board = loads(_bursting())
    full = FrameBuilder(board).burst(board.balloons[0])
    assert full is not None and full.frame == 3 and full.cause == "stretch"
    builder = FrameBuilder(board)
    ball = board.balloons[0]
    builder.frame_pov(1)
    builder.mesh(ball, 2)
    assert builder.known_frames(ball) == 2 and not builder.is_burst(ball, 2)
    assert builder.shreds(ball, 2) is None
    assert builder.is_burst(ball, 4) and builder.burst(ball) == full
    assert builder.known_frames(ball) == 3                       # the scan stopped at the burst
    assert builder.shreds(ball, 4) is not None
    assert builder.frame_pov(4) == FrameBuilder(board).frame_pov(4)


def test_an_edit_of_a_bursting_membrane_answers_without_solving_every_frame(tmp_path):
    path = tmp_path / "ball.yaml"
    path.write_text(_bursting())
    work = tmp_path / "work"
    work.mkdir()
    editor = Editor(path, "ball.yaml", work, workspace=Workspace(persist=False))
    with TestClient(make_app(editor, TOKEN, PORT), base_url=f"http://127.0.0.1:{PORT}") as client:
        client.headers["X-Povballoon-Token"] = TOKEN
        state = client.get("/api/state").json()
        assert state["timeline"]["bursts"] == {"ball": None} and state["timeline"]["scanned"] == {"ball": 0}
        r = client.post("/api/edit", json={"version": state["version"], "ops": [
            {"op": "set", "path": ["timeline", 0, "volume"], "value": [1, 4.5]}]})
        assert r.status_code == 200
        solved = editor.builder().known_frames
        ball = editor.builder().storyboard.balloons[0]
        assert solved(ball) == 0
        mesh = client.get("/api/mesh?frame=1").json()
        assert solved(ball) == 1 and mesh["timeline"]["bursts"] == {"ball": None}
        mesh = client.get("/api/mesh?frame=5").json()
        assert mesh["balloons"][0]["burst"] and mesh["timeline"]["bursts"] == {"ball": 3}
        assert solved(ball) == 3


def test_a_membrane_bursts_where_the_report_says_its_stretch_passes_the_limit():
    """burst_stretch under physics is compared with the membrane's own largest principal stretch
    (the report's max_stretch), not the grid-line vertex stretch of the atan law, which averages
    the stretch over directions and reads lower (here a limit between the two bursts frame 2)."""
    from povballoon.deform.stretch import vertex_stretch
    from povballoon.output.report import report_rows

    board = loads(spec(frames=6))
    builder = FrameBuilder(board)
    ball = board.balloons[0]
    rows = report_rows(board, "ball", builder)
    on_grid = float(vertex_stretch(builder.rest_surface(ball), builder.intact_skin(ball, 2)).max())
    assert rows[1].max_stretch > on_grid * 1.005                           # the premise: they differ
    limit = 0.5 * (rows[1].max_stretch + on_grid)
    bursting = loads(spec(frames=6).replace("    physics:", f"    burst_stretch: {limit:.6f}\n    physics:"))
    burst = FrameBuilder(bursting).burst(bursting.balloons[0])
    assert burst.frame == 2 and burst.stretch == pytest.approx(rows[1].max_stretch, rel=1e-12)
    first_over = next(r.frame for r in rows if r.max_stretch > limit)
    assert first_over == burst.frame
    # the bursting balloon's own report: no balloon from its burst frame on (issue 22)
    burst_rows = report_rows(bursting, "ball")
    assert [r.burst for r in burst_rows] == [r.frame >= burst.frame for r in burst_rows]
    assert burst_rows[0].max_stretch == rows[0].max_stretch
