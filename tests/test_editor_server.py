"""The editor's server: the guard (token, Host, Origin, sizes) and the API round trips."""

from __future__ import annotations

import http.client
import json
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import warnings

import numpy as np
import pytest

with warnings.catch_warnings():              # Starlette 1.x would rather have httpx2; httpx works
    warnings.simplefilter("ignore")
    from starlette.testclient import TestClient

from povballoon.editor import api
from povballoon.editor.server import MAX_BODY, TOKEN_COOKIE, Editor, make_app
from povballoon.scene.build import FrameBuilder
from povballoon.geometry.splines import closed_section
from povballoon.storyboard import load

SPECS = Path(__file__).resolve().parent.parent / "specs"
PORT = 48151
TOKEN = "test-token-0123456789"
KF = ["balloons", 0, "keyframes"]


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "puff.yaml"
    shutil.copy(SPECS / "puff.yaml", path)
    return path


@pytest.fixture
def client(spec, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    editor = Editor(spec, "puff.yaml", work)
    with TestClient(make_app(editor, TOKEN, PORT), base_url=f"http://127.0.0.1:{PORT}") as c:
        c.headers["X-Povballoon-Token"] = TOKEN
        yield c


# --- the guard -----------------------------------------------------------------------


@pytest.mark.parametrize("url", ["/", "/api/state", "/static/editor.js", "/api/mesh?frame=1",
                                 "/api/frame.png?frame=1", "/nonexistent"])
def test_no_token_is_403_everywhere(client, url):
    del client.headers["X-Povballoon-Token"]
    assert client.get(url).status_code == 403
    assert client.get(url, headers={"X-Povballoon-Token": "wrong"}).status_code == 403
    assert client.get(url + ("&" if "?" in url else "?") + "token=" + TOKEN[:-1]).status_code == 403


def test_token_by_query_header_or_cookie(client):
    del client.headers["X-Povballoon-Token"]
    page = client.get(f"/?token={TOKEN}")
    assert page.status_code == 200 and "<title>povballoon editor</title>" in page.text
    assert page.cookies.get(f"{TOKEN_COOKIE}_{PORT}") == TOKEN      # the page's own later requests
    assert "httponly" in page.headers["set-cookie"].lower()
    assert "samesite=strict" in page.headers["set-cookie"].lower()
    assert client.get("/static/editor.js").status_code == 200       # by the cookie now
    client.cookies.clear()
    assert client.get("/static/editor.js").status_code == 403
    # another editor's cookie (another port) is not this one's
    other = {"Cookie": f"{TOKEN_COOKIE}_{PORT + 1}={TOKEN}"}
    assert client.get("/static/editor.js", headers=other).status_code == 403
    assert client.get("/api/state", headers={"X-Povballoon-Token": TOKEN}).status_code == 200


@pytest.mark.parametrize("host", ["evil.example:48151", "127.0.0.1", "localhost", "127.0.0.1:1",
                                  "127.0.0.2:48151", "localhost.evil.example:48151"])
def test_foreign_host_is_403_even_with_the_token(client, host):
    assert client.get(f"/?token={TOKEN}", headers={"Host": host}).status_code == 403
    assert client.get("/api/state", headers={"Host": host}).status_code == 403


def test_websockets_are_guarded_too(client):
    from starlette.websockets import WebSocketDisconnect
    del client.headers["X-Povballoon-Token"]
    with pytest.raises(WebSocketDisconnect) as closed:
        with client.websocket_connect("/api/ws") as ws:
            ws.receive_text()
    assert closed.value.code == 1008


def test_localhost_name_is_accepted(client):
    assert client.get("/api/state", headers={"Host": f"localhost:{PORT}"}).status_code == 200


@pytest.mark.parametrize("origin", ["http://evil.example", f"http://127.0.0.1:{PORT + 1}",
                                    f"https://127.0.0.1:{PORT}", "null"])
def test_foreign_origin_is_403(client, origin):
    r = client.post("/api/edit", headers={"Origin": origin},
                    json={"ops": [{"op": "set", "path": KF + [4, "at"], "value": 1.0}]})
    assert r.status_code == 403
    assert client.get("/api/state").json()["dirty"] is False


def test_own_origin_is_accepted(client):
    r = client.get("/api/state", headers={"Origin": f"http://localhost:{PORT}"})
    assert r.status_code == 200


def test_request_size_is_bounded(client):
    big = json.dumps({"ops": [], "pad": "x" * (MAX_BODY + 10)})
    assert client.post("/api/edit", content=big, headers={"Content-Type": "application/json"}).status_code == 413

    def chunks():                             # no Content-Length: counted while read
        for _ in range(MAX_BODY // 65536 + 2):
            yield b" " * 65536
    assert client.post("/api/edit", content=chunks()).status_code == 413


def test_responses_forbid_outside_loads(client):
    csp = client.get("/").headers["content-security-policy"]
    assert "default-src 'self'" in csp and "connect-src 'self'" in csp


def test_static_files_are_a_fixed_table(client):
    assert client.get("/static/..%2f..%2fdocument.py").status_code == 404
    assert client.get("/static/index.html").status_code == 404       # served only at /
    assert client.get("/api/frame.png?frame=../../etc/passwd").status_code == 400


def test_page_loads_nothing_from_outside(client):
    """Every src/href of the page is this server's (a CDN would break offline use)."""
    page = client.get("/").text
    refs = re.findall(r'(?:src|href)="([^"]*)"', page)
    assert refs and all(r.startswith("/static/") or r.startswith("data:") for r in refs), refs
    for name in ("editor.js", "view3d.js", "timeline.js", "editor.css"):
        text = client.get(f"/static/{name}").text
        assert not re.search(r"https?://(?!www\.w3\.org/2000/svg)", text), name


# --- the API ---------------------------------------------------------------------------


def test_state_curves_are_the_geometry_stage_splines(client):
    state = client.get("/api/state").json()
    assert state["problems"] == [] and state["dirty"] is False
    sb = load(SPECS / "puff.yaml")
    for k, kf in enumerate(sb.balloons[0].keyframes):
        drawn = state["sections"][0][k]
        if kf.pole:
            assert drawn is None
            continue
        spline = closed_section(kf.points)
        t = api.section_parameters(spline.x)
        np.testing.assert_allclose(np.array(drawn["curve"]), spline(t), rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(drawn["curve"])[:: api.SAMPLES_PER_SPAN][:-1], kf.points, atol=1e-12)
    tl = state["timeline"]
    assert tl["frames"] == 48 and tl["tracks"] == [{"balloon": "red", "action": "puff", "first": 1, "last": 48}]


def test_edit_then_curve_then_mesh_then_save_round_trip(client, spec):
    before = spec.read_text()
    r = client.post("/api/edit", json={"ops": [{"op": "set", "path": KF + [5, "points", 0], "value": [0.95, 0.05]}]})
    assert r.status_code == 200
    state = r.json()
    assert state["dirty"] is True and state["problems"] == []
    pts = np.array(state["values"]["balloons"][0]["keyframes"][5]["points"], dtype=float)
    spline = closed_section(pts)
    np.testing.assert_allclose(state["sections"][0][5]["curve"], spline(api.section_parameters(spline.x)), atol=1e-12)
    assert spec.read_text() == before                          # a draft until saved

    mesh = client.get("/api/mesh?frame=30").json()
    draft = load(spec)                                        # the file, not the draft...
    assert draft.balloons[0].keyframes[5].points[0].tolist() == [0.8, 0.0]
    from povballoon.storyboard import loads
    edited = loads(before.replace("[[0.80, 0], [0, 0.80]", "[[0.95, 0.05], [0, 0.80]"), str(spec))
    tri = FrameBuilder(edited).mesh(edited.balloons[0], 30)   # ...the mesh is the draft's
    np.testing.assert_allclose(np.array(mesh["balloons"][0]["vertices"]).reshape(-1, 3), tri.vertices, atol=6e-6)
    assert mesh["balloons"][0]["faces"] == tri.faces.ravel().tolist()

    saved = client.post("/api/save", json={"version": state["version"]})
    assert saved.status_code == 200 and saved.json()["dirty"] is False
    after = spec.read_text()
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(before.splitlines()) == len(after.splitlines())
    assert changed == [(
        "      - {at: 1.50, points: [[0.80, 0], [0, 0.80], [-0.80, 0], [0, -0.80]], moduli: [2.0, 2.2, 2.0, 2.2]}",
        "      - {at: 1.50, points: [[0.95, 0.05], [0, 0.80], [-0.80, 0], [0, -0.80]], moduli: [2.0, 2.2, 2.0, 2.2]}")]


def test_the_mesh_changes_with_the_frame(client):
    a = np.array(client.get("/api/mesh?frame=1").json()["balloons"][0]["vertices"])
    b = np.array(client.get("/api/mesh?frame=48").json()["balloons"][0]["vertices"])
    assert a.shape == b.shape and np.abs(a - b).max() > 0.05   # puffed up
    assert client.get("/api/mesh?frame=49").status_code == 400
    assert client.get("/api/mesh?frame=x").status_code == 400


def test_invalid_draft_is_shown_and_not_saved(client, spec):
    before = spec.read_bytes()
    r = client.post("/api/edit", json={"ops": [{"op": "set", "path": KF + [4, "points", 1], "value": [-0.3, -1.0]}]})
    state = r.json()
    assert r.status_code == 200
    assert [p["text"] for p in state["problems"]] == [
        "puff.yaml:26:28: balloons[0].keyframes[4].points: cross-section crosses itself near (0.57, -0.23)"]
    assert state["sections"][0][4]["curve"]                # still drawn, to see the crossing
    assert client.get("/api/mesh?frame=1").status_code == 409
    refused = client.post("/api/save", json={})
    assert refused.status_code == 422
    assert "crosses itself" in refused.json()["problems"][0]
    assert spec.read_bytes() == before


def test_outside_edit_is_seen_and_never_overwritten(client, spec):
    client.post("/api/edit", json={"ops": [{"op": "set", "path": KF + [4, "at"], "value": 0.96}]})
    assert client.get("/api/disk").json()["changed"] is False
    outside = spec.read_text().replace("title: 紅氣球", "title: 藍氣球")
    spec.write_text(outside)
    assert client.get("/api/disk").json()["changed"] is True
    r = client.post("/api/save", json={})
    assert r.status_code == 409 and r.json()["conflict"] is True
    assert spec.read_text() == outside
    state = client.post("/api/reload", json={}).json()
    assert state["values"]["title"] == "藍氣球" and state["dirty"] is False
    assert state["values"]["balloons"][0]["keyframes"][4]["at"] == 0.95
    assert client.get("/api/disk").json()["changed"] is False


def test_undo_and_redo_are_steps_of_the_draft_and_a_reload_is_one_too(client, spec):
    original = spec.read_text()
    at = {"op": "set", "path": KF + [4, "at"], "value": 0.96}
    for x in (0.9, 1.0, 1.1):                                   # one gesture: one step
        state = client.post("/api/edit", json={"ops": [{"op": "set", "path": KF + [5, "points", 0],
                                                        "value": [x, 0]}], "label": "move point 0",
                                               "group": "g7"}).json()
    state = client.post("/api/edit", json={"ops": [at], "label": "keyframe at"}).json()
    assert (state["undo"], state["redo"]) == ("keyframe at", None)
    state = client.post("/api/undo", json={"version": state["version"]}).json()
    assert (state["undo"], state["redo"]) == ("move point 0", "keyframe at")
    assert state["values"]["balloons"][0]["keyframes"][5]["points"][0] == [1.1, 0]
    state = client.post("/api/undo", json={}).json()
    assert state["dirty"] is False and state["undo"] is None
    nothing = client.post("/api/undo", json={})
    assert nothing.status_code == 409 and nothing.json()["error"] == "nothing to undo"
    client.post("/api/redo", json={})
    state = client.post("/api/redo", json={}).json()
    assert state["values"]["balloons"][0]["keyframes"][4]["at"] == 0.96 and state["redo"] is None
    assert client.post("/api/redo", json={"version": "0" * 64}).status_code == 409
    client.post("/api/save", json={})
    spec.write_text(spec.read_text().replace("title: 紅氣球", "title: 藍氣球"))   # an outside edit
    state = client.post("/api/reload", json={}).json()
    assert state["undo"] == "reload from disk" and state["dirty"] is False
    state = client.post("/api/undo", json={}).json()           # back to the draft before the reload
    assert state["values"]["title"] == "紅氣球" and state["dirty"] is True
    for _ in range(2):
        client.post("/api/undo", json={})
    client.post("/api/save", json={})                          # saved over the outside edit, knowingly
    assert spec.read_text() == original


def test_stale_version_is_refused(client):
    r = client.post("/api/edit", json={"version": "0" * 64,
                                       "ops": [{"op": "set", "path": KF + [4, "at"], "value": 0.96}]})
    assert r.status_code == 409


def test_bad_bodies(client):
    assert client.post("/api/edit", content=b"not json").status_code == 400
    assert client.post("/api/edit", json=[1, 2]).status_code == 400
    assert client.post("/api/edit", json={"ops": [{"op": "set", "path": ["nope", 3], "value": 1}]}).status_code == 400
    assert client.post("/api/render", json={"frame": 0}).status_code == 400


@pytest.mark.povray
def test_render_button_renders_the_frame_through_the_pipeline(client, tmp_path):
    r = client.post("/api/render", json={"frame": 24})
    assert r.status_code == 200, r.text
    done = r.json()
    assert done["cached"] is False
    png = client.get(done["url"])
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image
    import io
    img = Image.open(io.BytesIO(png.content)).convert("RGB")
    assert img.size == (240, 180)                             # preview: half of 480x360
    r, g, b = img.getpixel((120, 80))                         # the red balloon in the middle
    assert r > 120 and g < 90 and b < 90, (r, g, b)
    again = client.post("/api/render", json={"frame": 24}).json()
    assert again["cached"] is True                            # the manifest cache


# --- the command ------------------------------------------------------------------------


def _start(spec: Path, *extra: str) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([sys.executable, "-m", "povballoon", "edit", str(spec), "--no-browser", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    return proc, line


def test_edit_prints_one_url_line_and_stops_cleanly_on_sigterm(spec):
    proc, line = _start(spec)
    try:
        m = re.fullmatch(r"povballoon editor: http://127\.0\.0\.1:([0-9]+)/\?token=([A-Za-z0-9_-]{20,})\n", line)
        assert m, line
        port, token = int(m.group(1)), m.group(2)
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", f"/api/state?token={token}")
        assert conn.getresponse().status == 200
        conn.close()
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", f"/api/state?token={token}", headers={"Host": f"attacker.example:{port}"})
        assert conn.getresponse().status == 403
        conn.close()
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/api/state")
        assert conn.getresponse().status == 403
        conn.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            out, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
    assert proc.returncode == 0, err
    assert out == ""                                          # the URL line was the only one
    assert "Traceback" not in err


def test_edit_stops_cleanly_on_ctrl_c(spec):
    proc, line = _start(spec)
    try:
        assert line.startswith("povballoon editor: http://127.0.0.1:")
        proc.send_signal(signal.SIGINT)            # at once: before uvicorn listens for it
        _out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0 and "Traceback" not in err


def test_edit_port_in_use_is_a_message(spec):
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        proc = subprocess.run([sys.executable, "-m", "povballoon", "edit", str(spec), "--no-browser",
                               "--port", str(port)], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"povballoon: --port: cannot listen on 127.0.0.1:{port}")
    assert proc.stdout == ""


def test_edit_missing_file_is_a_message(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "povballoon", "edit", str(tmp_path / "none.yaml"),
                           "--no-browser"], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and "not a storyboard file" in proc.stderr and "Traceback" not in proc.stderr


def test_timeline_marks_the_burst_frame_and_the_mesh_is_gone_after_it(tmp_path):
    spec = tmp_path / "burst.yaml"
    shutil.copy(SPECS / "burst.yaml", spec)
    work = tmp_path / "work"
    work.mkdir()
    sb = load(spec)
    burst_frame = FrameBuilder(sb).burst(sb.balloons[0]).frame
    with TestClient(make_app(Editor(spec, "burst.yaml", work), TOKEN, PORT),
                    base_url=f"http://127.0.0.1:{PORT}", headers={"X-Povballoon-Token": TOKEN}) as c:
        tl = c.get("/api/state").json()["timeline"]
        assert tl["bursts"] == {"red": burst_frame}
        before = c.get(f"/api/mesh?frame={burst_frame - 1}").json()["balloons"][0]
        after = c.get(f"/api/mesh?frame={burst_frame}").json()["balloons"][0]
    assert before["burst"] is False and len(before["faces"]) > 0
    assert after["burst"] is True                                  # the shreds fly
    builder = FrameBuilder(sb)
    shreds = builder.shreds(sb.balloons[0], burst_frame)
    np.testing.assert_allclose(np.reshape(after["vertices"], (-1, 3)), shreds.vertices, atol=6e-6)
    assert after["faces"] == shreds.faces.ravel().tolist()


def test_curve_of_dragged_points_leaves_the_draft_alone(client):
    version = client.get("/api/state").json()["version"]
    pts = [[0.8, 0.1], [0, 0.8], [-0.8, 0], [0, -0.8]]
    section = client.post("/api/curve", json={"points": pts}).json()["section"]
    spline = closed_section(np.array(pts))
    np.testing.assert_allclose(section["curve"], spline(api.section_parameters(spline.x)), atol=1e-12)
    assert section["span"][:api.SAMPLES_PER_SPAN] == [0] * api.SAMPLES_PER_SPAN
    assert client.post("/api/curve", json={"points": [[0, 0], [0, 0], [1, 1]]}).json()["section"] is None
    assert client.post("/api/curve", json={"points": [[0, 0], [1, 0]]}).json()["section"] is None
    assert client.post("/api/curve", json={"points": "no"}).status_code == 400
    assert client.get("/api/state").json()["version"] == version


@pytest.mark.parametrize("name", sorted(p.name for p in SPECS.glob("*.yaml")))
def test_the_editor_opens_every_shipped_spec(name, tmp_path):
    """Curved spines, SVG and pinch keyframes, several balloons: state, curves and a mesh."""
    spec = tmp_path / name
    shutil.copy(SPECS / name, spec)
    for extra in SPECS.iterdir():                      # the files a spec names (SVG sections, images)
        if extra.is_dir():
            shutil.copytree(extra, tmp_path / extra.name, dirs_exist_ok=True)
    work = tmp_path / "work"
    work.mkdir()
    with TestClient(make_app(Editor(spec, name, work), TOKEN, PORT),
                    base_url=f"http://127.0.0.1:{PORT}", headers={"X-Povballoon-Token": TOKEN}) as c:
        state = c.get("/api/state").json()
        assert state["problems"] == [], state["problems"]
        sb = load(spec)
        for b, balloon in enumerate(sb.balloons):
            raw = state["values"]["balloons"][b].get("keyframes", [])    # none: a modelling balloon
            for k, kf in enumerate(raw):
                drawn = state["sections"][b][k]
                assert (drawn is not None) == isinstance(kf.get("points"), list)
        mesh = c.get("/api/mesh?frame=1")
        assert mesh.status_code == 200
        assert [m["id"] for m in mesh.json()["balloons"]] == [b.id for b in sb.balloons]


def test_the_action_catalogue_is_the_storyboards_declarations_and_its_starters_load(client):
    from povballoon.storyboard.actions import ACTIONS
    from povballoon.storyboard.keys import TRACKS
    catalogue = client.get("/api/actions").json()["actions"]
    assert [a["action"] for a in catalogue] == [k.model.action for k in TRACKS] == [a.name for a in ACTIONS]
    for entry, action in zip(catalogue, ACTIONS):
        assert entry["schema"] == action.keys.json_object({})        # keys, bounds, defaults, docs
        assert re.fullmatch(r"#[0-9a-f]{6}", entry["colour"])
        assert entry["colour"] == action.colour                      # its own declaration's
    assert len({a["colour"] for a in catalogue}) == len(catalogue)  # one colour per action
    by_action = {a["action"]: a for a in catalogue}
    assert by_action["inflate"]["starters"] == {} and by_action["join"]["starters"] == {}   # no physics
    assert by_action["squash"]["schema"]["properties"]["indenter"] == {"$ref": "#/$defs/Indenter",
                                                                        "description": "The finger."}
    finger = by_action["squash"]["starters"]["red"]["indenter"]
    offered = [a for a in by_action if "red" in by_action[a]["starters"]]
    assert offered == [a.name for a in ACTIONS if a.physics is not True]   # what a balloon without physics takes
    assert {"fill", "puff", "squash", "twist", "burst"} <= set(offered) and "inflate" not in offered
    for action in [a for a in offered if a != "puff"]:               # a new track of each loads (red's
        # own puff track covers every frame: a second one would overlap it)
        track = {"balloon": "red", "action": action, **by_action[action]["starters"]["red"]}
        track.update({"frame": 30} if "frame" in by_action[action]["schema"]["properties"] else {"frames": [30, 40]})
        state = client.post("/api/edit", json={"ops": [{"op": "insert", "path": ["timeline", 1],
                                                         "value": track}]}).json()
        assert state["problems"] == [], (action, state["problems"])
        client.post("/api/undo", json={})
    # the finger comes from the camera's side (-z), across the axis (y), inside the balloon's length
    assert finger["direction"] == [0.0, 0.0, -1.0] and 0 < finger["at"] < 2.4 and finger["radius"] > 0


def test_a_join_starter_joins_two_membrane_balloons(tmp_path):
    from povballoon.storyboard.actions import join
    spec = tmp_path / "two_balloons.yaml"
    shutil.copy(SPECS / "two_balloons.yaml", spec)
    editor = Editor(spec, "two_balloons.yaml", tmp_path)
    entry = next(a for a in api.actions(editor.draft.storyboard) if a["action"] == "join")
    assert entry["starters"]["small"] == {"balloons": ["small", "big"], "conductance": join.CONDUCTANCE}
    by_action = {a["action"]: set(a["starters"]) for a in api.actions(editor.draft.storyboard)}
    assert by_action["inflate"] == {"small", "big"} and by_action["puff"] == set()   # membrane balloons
    assert next(a for a in api.actions(None) if a["action"] == "join")["starters"] == {}


PINCH = Path(__file__).resolve().parent / "fixtures" / "good" / "editor_pinch.yaml"


def test_the_mesh_has_the_frames_fingers_floor_props_and_a_membranes_gas():
    """What the 3-D view draws around the skin is the builder's own: its fingers of the frame
    (as the .pov draws them), the floor and props, and the gas as `report` gives it."""
    from povballoon.output.report import report_rows
    board = load(PINCH)
    builder = FrameBuilder(board)
    rows = report_rows(board, "red", builder)
    for frame in (3, 6):
        answer = api.mesh(builder, frame)
        drawn = builder.fingers(frame)
        assert len(answer["fingers"]) == len(drawn) == (0 if frame < 4 else 2)   # mirrored from frame 4
        for finger, (balloon_id, dent) in zip(answer["fingers"], drawn):
            assert finger["balloon"] == balloon_id == "red" and finger["radius"] == 0.4
            np.testing.assert_allclose(finger["centre"], dent.centre, atol=1e-5)
        gas = answer["balloons"][0]["gas"]
        row = rows[frame - 1]
        assert gas["volume_ratio"] == pytest.approx(row.volume_ratio, rel=1e-12)
        assert gas["pressure"] == pytest.approx(row.pressure, rel=1e-12) and gas["pressure"] > 0
        assert gas["volume"] == pytest.approx(row.volume_ratio * builder.physics(board.balloons[0]).rest_volume)
    assert answer["scene"] == {
        "floor": {"height": 0.0, "color": [0.55, 0.62, 0.7]},
        "props": [{"sphere": {"center": [1.4, 0.3, 0.2], "radius": 0.3}, "color": [0.2, 0.5, 0.3]},
                  {"box": {"corner1": [-1.8, 0.0, -0.3], "corner2": [-1.2, 0.6, 0.3]}, "color": [0.8, 0.8, 0.8]}]}
    # the fingers press where the finger comes from: the side of direction (1, 0, -0.7) and opposite
    a, b = (np.array(f["centre"]) for f in answer["fingers"])
    assert a[0] > 0.5 and b[0] < -0.5 and a[1] == pytest.approx(1.5, abs=1e-9)
    assert api.mesh(FrameBuilder(load(SPECS / "puff.yaml")), 1)["balloons"][0]["gas"] is None   # no membrane


def test_the_tube_strip_has_the_dogs_joints_and_the_pairs_each_lock_brings_together():
    """The timeline's schedule of a modelling balloon's twists (no solve): the joints from the neck,
    when each is shut, and the two each lock means by its numbers (counted among those shut when it
    starts: tests/test_twisting.py checks the rule against the solve)."""
    board = load(SPECS / "balloon_dog_twisted.yaml")
    (dog,) = api.twists(board)
    assert dog["balloon"] == "dog" and (dog["length"], dog["diameter"]) == (1.5, 0.05)
    ats = [j["at"] for j in dog["joints"]]
    assert ats == sorted(ats) and len(ats) == 9
    for j in dog["joints"]:
        track = board.timeline[j["track"]]
        assert (track.action, track.at, track.first, track.last) == ("bubble", j["at"], j["first"], j["last"])
        assert j["first"] < j["shut"] <= j["last"] and j["open"] is None          # two turns: it holds
    # the ears are the loop between the nose's joint and the second ear's; then the legs' pairs
    assert [lock["pair"] for lock in dog["locks"]] == [[0, 2], [3, 5], [6, 8]]
    assert [lock["shut"] for lock in dog["locks"]] == [3, 6, 9]
    # each pair (a loop of two bubbles) is turned across the body over the 3 frames after its lock
    assert [lock["turned"] for lock in dog["locks"]] == [[lock["last"] + 1, lock["last"] + 3] for lock in dog["locks"]]
    assert api.timeline(board, FrameBuilder(board))["modelling"] == [dog]
    # a lock that counts past the twists shut when it starts has no pair (the solve's located error);
    # a twist of one turn never shuts (pushed open UNWIND_FRAMES after its frames)
    from dataclasses import replace
    from povballoon.storyboard.actions import BubbleTrack, LockTrack
    from povballoon.storyboard.actions.bubble import UNWIND_FRAMES
    ears = next(t for t in board.timeline if isinstance(t, LockTrack))
    ear = sorted((t for t in board.timeline if isinstance(t, BubbleTrack)), key=lambda t: t.at)[1]
    early = replace(board, timeline=tuple(replace(t, joints=(1, 4)) if t is ears else t for t in board.timeline))
    (dog,) = api.twists(early)
    assert dog["locks"][0]["pair"] is None and dog["locks"][0]["shut"] == 3
    loose = replace(board, timeline=tuple(replace(t, turns=1.0) if t is ear else t for t in board.timeline))
    (dog,) = api.twists(loose)
    assert (dog["joints"][1]["shut"], dog["joints"][1]["open"]) == (None, ear.last + UNWIND_FRAMES)
    assert [lock["shut"] for lock in dog["locks"]] == [2, 5, 8]                  # one fewer at each lock
    assert dog["locks"][0]["pair"] is None                                       # [1, 3] of two shut


# --- inverse design: the target beside the designed balloon ---------------------------------


def test_the_design_target_is_shown_beside_the_designed_balloons_last_frame(tmp_path):
    """/api/target: the target the design header names (found beside the storyboard), its
    swept skin, where it stands beside the designed balloon as the camera sees the last frame,
    and the two-way misfit of that frame, checked here by trimesh (an independent reader)."""
    import trimesh

    from design_targets import designed_first_guess

    from povballoon.geometry.sweep import sweep
    from povballoon.storyboard.timeline import camera_at

    target_file, designed = designed_first_guess(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    editor = Editor(designed, designed.name, work)
    with TestClient(make_app(editor, TOKEN, PORT), base_url=f"http://127.0.0.1:{PORT}") as c:
        c.headers["X-Povballoon-Token"] = TOKEN
        state = c.get("/api/state").json()
        assert state["problems"] == []
        assert state["design"] == {"target": "targets/egg.yaml", "balloon": "egg", "ratio": 2.0}
        answer = c.get("/api/target").json()
        mesh = c.get("/api/mesh?frame=3").json()

    assert (answer["target"], answer["balloon"], answer["frame"]) == ("targets/egg.yaml", "egg", 3)
    skin = sweep(load(target_file).balloons[0])
    target_v = np.asarray(answer["vertices"]).reshape(-1, 3)
    target_f = np.asarray(answer["faces"]).reshape(-1, 3)
    np.testing.assert_allclose(target_v, skin.vertices, atol=1e-5)        # the target as drawn
    # the designed balloon's last frame, as the builder solves it
    board = load(designed)
    builder = FrameBuilder(board)
    balloon = board.balloons[0]
    x = builder.equilibrium(balloon, 3).x
    faces = builder.physics(balloon).membrane.faces
    ours = trimesh.Trimesh(x, faces, process=False)
    theirs = trimesh.Trimesh(target_v, target_f, process=False)
    assert theirs.is_watertight and theirs.volume > 0                       # closed, wound outward
    forward = trimesh.proximity.closest_point_naive(theirs, x)[1]
    backward = trimesh.proximity.closest_point_naive(ours, target_v)[1]
    area = np.zeros(len(target_v))
    np.add.at(area, target_f.ravel(), np.repeat(theirs.area_faces / 3.0, 3))
    w = area / area.sum()
    diagonal = np.linalg.norm(np.ptp(target_v, axis=0))
    rms = np.sqrt(0.5 * (w @ forward ** 2 + w @ backward ** 2)) / diagonal
    worst = max(forward.max(), backward.max()) / diagonal
    match = answer["match"]
    assert match["rms"] == pytest.approx(rms, rel=1e-3, abs=1e-6)
    assert match["max"] == pytest.approx(worst, rel=1e-3, abs=1e-6)
    assert match["limits"] == [0.01, 0.03] and match["within"] == (rms <= 0.01 and worst <= 0.03)
    assert match["max"] > 0.01                       # a first guess, not a design: it misses
    # beside: moved along the camera's right (the camera looks down +z: +x), clear of the
    # balloon drawn at that frame by a gap, nothing else moved
    drawn = np.asarray(mesh["balloons"][0]["vertices"]).reshape(-1, 3)
    offset = np.asarray(answer["beside"])
    camera = camera_at(board, 3)
    assert answer["camera"] == {"location": list(camera.location), "look_at": list(camera.look_at)}
    assert camera.look_at[2] > camera.location[2] and camera.look_at[0] == camera.location[0]   # looks down +z
    assert offset[1] == 0 and offset[2] == pytest.approx(0, abs=1e-9) and offset[0] > 0
    gap = (target_v[:, 0] + offset[0]).min() - drawn[:, 0].max()
    assert gap == pytest.approx(0.15 * max(np.ptp(drawn[:, 0]), np.ptp(target_v[:, 0])), rel=1e-3)


def test_a_storyboard_without_a_design_header_has_no_target(client, tmp_path):
    assert client.get("/api/state").json()["design"] is None
    answer = client.get("/api/target")
    assert answer.status_code == 404 and "not a designed storyboard" in answer.json()["error"]
    # a header whose target is not there says where it looked
    assert api.design_origin("# a comment\n\n# Designed by `povballoon design 'my egg.yaml' --balloon egg "
                             "--ratio 1.5 -o out.yaml`:\nversion: 1\n") == {
        "target": "my egg.yaml", "balloon": "egg", "ratio": 1.5}
    assert api.design_origin("version: 1\n# Designed by `povballoon design a.yaml --balloon b`:\n") is None
    assert api.find_target("my egg.yaml", tmp_path / "designed.yaml") is None
    (tmp_path / "my egg.yaml").write_text("version: 1\n")
    assert api.find_target("elsewhere/my egg.yaml", tmp_path / "designed.yaml") == (tmp_path / "my egg.yaml").resolve()
