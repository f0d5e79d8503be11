"""Editor latencies (``make bench``): what a user waits for in ``povballoon edit``.

On the default storyboard (specs/puff.yaml), with Debian's chromium under Playwright:

1. time to first picture: page load until the section and the 3-D mesh are drawn;
2. drag -> redrawn spline: pointer move until the server's curve through the moved point is
   drawn, and until the validated edit (loader messages, draft updated) is back;
3. drag -> redrawn 3-D mesh: until the deformed mesh of the current frame is drawn;
4. API alone (HTTP on 127.0.0.1, no browser): an edit with its curves, a mesh at a frame;
5. the render button: a changed frame rendered at preview quality and shown (target: 3 s),
   and the same frame again (cached);
6. a membrane balloon (specs/membrane.yaml, 16 frames, with a burst_stretch it never reaches):
   a late frame's mesh and preview, then again after an edit of the look (the solves carried)
   and after an edit of the gas (solved afresh), and the edit's own answer.

Usage: python bench/editor.py
"""

from __future__ import annotations

import http.client
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from browser_helpers import EditorSession, chromium_missing  # noqa: E402


def ms(values) -> str:
    values = list(values)
    return f"median {statistics.median(values):7.1f} ms  (n={len(values)}, max {max(values):.1f})"


def api_latency(session: EditorSession, token: str) -> dict:
    def call(method, url, body=None):
        conn = http.client.HTTPConnection("127.0.0.1", session.port, timeout=60)
        data = None if body is None else json.dumps(body)
        t0 = time.perf_counter()
        conn.request(method, url, body=data, headers={"X-Povballoon-Token": token,
                                                      "Content-Type": "application/json"})
        r = conn.getresponse()
        r.read()
        conn.close()
        assert r.status == 200, (url, r.status)
        return (time.perf_counter() - t0) * 1000
    path = ["balloons", 0, "keyframes", 4, "points", 1]
    edits = [call("POST", "/api/edit", {"ops": [{"op": "set", "path": path, "value": [0, 0.7 + 0.002 * i]}]})
             for i in range(20)]
    meshes = [call("GET", f"/api/mesh?frame={f}") for f in range(1, 48, 4)]
    return {"edit": edits, "mesh": meshes}


def bench_membrane(frame: int = 16) -> None:
    """Section 6 (no browser: the server's own Editor, as the HTTP handlers call it)."""
    from povballoon.editor import api
    from povballoon.editor.server import Editor

    print(f"\nmembrane balloon in the editor (specs/membrane.yaml at {frame} frames, burst_stretch 4)")
    with tempfile.TemporaryDirectory() as tmp:
        text = (ROOT / "specs" / "membrane.yaml").read_text(encoding="utf-8")
        text = text.replace("frames: 48", f"frames: {frame}").replace("frames: [1, 48]", f"frames: [1, {frame}]")
        text = text.replace("    physics:", "    burst_stretch: 4.0\n    physics:")
        spec = Path(tmp) / "membrane.yaml"
        spec.write_text(text, encoding="utf-8")
        (Path(tmp) / "work").mkdir()
        editor = Editor(spec, spec.name, Path(tmp) / "work")

        def timed(what, fn):
            t = time.perf_counter()
            fn()
            print(f"  {what:<58} {time.perf_counter() - t:7.2f} s")

        def edit(path, value):
            editor.draft = editor.draft.apply([{"op": "set", "path": path, "value": value}])
            editor.state(full=False)

        timed("open (state)", lambda: editor.state())
        timed(f"mesh of frame {frame} (solves 1..{frame})", lambda: api.mesh(editor.builder(), frame))
        timed(f"preview render of frame {frame}", lambda: api.render_preview(
            editor.draft.storyboard, editor.work_dir, frame, editor.render_builder(frame)))
        timed("edit of the colour (answer)", lambda: edit(["balloons", 0, "material", "color"], [0.2, 0.4, 0.9]))
        timed(f"  then mesh of frame {frame}", lambda: api.mesh(editor.builder(), frame))
        timed(f"  then preview render of frame {frame}", lambda: api.render_preview(
            editor.draft.storyboard, editor.work_dir, frame, editor.render_builder(frame)))
        timed("edit of the gas volume (answer)", lambda: edit(["timeline", 0, "volume"], [1, 2.8]))
        timed(f"  then mesh of frame {frame} (solved afresh)", lambda: api.mesh(editor.builder(), frame))


def main() -> int:
    bench_membrane()
    missing = chromium_missing()
    if missing:
        print(f"editor bench skipped: {missing}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "puff.yaml"
        shutil.copy(ROOT / "specs" / "puff.yaml", spec)
        session = EditorSession(spec)
        try:
            t0 = time.perf_counter()
            session.open()
            session.settle()
            first_picture = (time.perf_counter() - t0) * 1000
            page = session.page
            page.click("#keyframes li:nth-child(6)")
            drags = []
            for k in range(6):
                session.drag(session.screen_of(0.8 + 0.02 * (k % 2), 0.0), session.screen_of(0.82 - 0.02 * (k % 2), 0.03), steps=6)
                session.settle()
            stats = page.evaluate("() => window.editorUI.stats")
            # the render button: the draft changed above, so frame 24 is rendered anew
            page.evaluate("() => { const f = document.getElementById('frame'); f.value = 24;"
                          " f.dispatchEvent(new Event('input')); }")
            session.settle()
            renders = []
            for _ in range(2):
                page.click("#render")
                page.wait_for_function("() => /ms/.test(document.getElementById('render-info').textContent)",
                                       timeout=60_000)
                renders.append(page.evaluate("() => window.editorUI.stats.render"))
                info = page.text_content("#render-info")
                page.evaluate("() => { document.getElementById('render-info').textContent = ''; }")
            drags = stats["edits"]
            token = session.url.split("token=")[1]
            api = api_latency(session, token)           # last: it edits behind the page's back
        finally:
            session.close()
    print("povballoon editor latencies (specs/puff.yaml, 96 x 72 mesh, chromium headless)")
    print(f"  time to first picture (load -> section + 3-D mesh drawn): {first_picture:7.1f} ms")
    print(f"  drag -> redrawn spline (curve request, browser):         {ms(stats.get('curves') or [0])}")
    print(f"  drag -> validated edit shown (edit round trip, browser): {ms(drags)}")
    print(f"  drag -> redrawn 3-D mesh (mesh request + draw, browser):  {ms(stats['meshes'])}")
    print(f"  API edit + curves (HTTP, no browser):                     {ms(api['edit'])}")
    print(f"  API mesh at a frame (HTTP, no browser):                   {ms(api['mesh'])}")
    print(f"  render button, changed frame (preview 240x180, shown):    {renders[0]:7.1f} ms  "
          f"[{'ok' if renders[0] <= 3000 else 'over'} against 3000 ms]")
    print(f"  render button, same frame again (cached):                 {renders[1]:7.1f} ms  ({info})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
