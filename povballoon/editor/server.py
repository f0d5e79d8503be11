"""The editor's local server: Starlette on uvicorn, bound to 127.0.0.1 only.

It is a server like any other ("a local server is still a server",
docs/contract.md#editor), guarded as Jupyter's is:

* a random per-run token on every request — ``?token=``, the
  ``X-Povballoon-Token`` header, or the cookie the page gets with the token
  (named after the port);
* the Host header must be ``127.0.0.1:PORT`` or ``localhost:PORT`` and an
  Origin, when sent, ``http://`` one of those (DNS rebinding);
* request bodies are bounded (:data:`MAX_BODY`);
* it reads and writes only the storyboard it was started on and the files it
  renders into its own temporary folder; no path a request names is opened
  (static files are a fixed table, frames are addressed by number).

Anything else gets 403 before it reaches a route.
"""

from __future__ import annotations

import contextlib
import json
import secrets
import signal
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from ..errors import PovballoonError
from ..scene.build import FrameBuilder
from ..workspace import Workspace
from . import api
from .document import Document, EditError, History, InvalidStoryboard, SaveConflict, digest

__all__ = ["Editor", "make_app", "serve", "MAX_BODY", "TOKEN_HEADER", "TOKEN_COOKIE"]

MAX_BODY = 1 << 20                    # 1 MiB: a storyboard edit is a few hundred bytes
TOKEN_HEADER = "x-povballoon-token"
TOKEN_COOKIE = "povballoon_token"   # + "_PORT": cookies are per host, not per port, so two
                                    # editors at once must not overwrite each other's

#: the page: served from this table only (name -> (package file, content type))
STATIC = {
    "editor.js": ("editor.js", "text/javascript; charset=utf-8"),
    "editor.css": ("editor.css", "text/css; charset=utf-8"),
    "view3d.js": ("view3d.js", "text/javascript; charset=utf-8"),
    "timeline.js": ("timeline.js", "text/javascript; charset=utf-8"),
}
#: no request may make the page fetch anything but this server
CSP = ("default-src 'self'; img-src 'self' blob: data:; style-src 'self'; script-src 'self'; "
       "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'")


def _static(name: str) -> bytes:
    return resources.files("povballoon.editor").joinpath("static", name).read_bytes()


@dataclass
class Editor:
    """The editor's state: the storyboard file, the draft being edited, the renders.

    ``loaded`` is the digest of the file as last read or saved: a save is refused
    when the file on disk no longer has it (an outside edit is never overwritten).
    ``history``: undo and redo of the draft (a reload from disk is a step too).
    The drafts are worked on in one :class:`~povballoon.workspace.Workspace`: every
    draft's builder shares its stage cache, so an edit reuses exactly what it leaves
    alone (a membrane's solves when a colour changes), and nothing it does not.
    """

    path: Path
    file: str
    work_dir: Path
    draft: Document = field(init=False)
    loaded: str = field(init=False)
    workspace: Workspace = field(default_factory=Workspace)
    render_lock: threading.Lock = field(default_factory=threading.Lock)
    history: History = field(default_factory=History)
    _version: str | None = None            # the draft the workspace is on

    def __post_init__(self) -> None:
        self.reload()

    @property
    def lock(self) -> threading.RLock:
        return self.workspace.lock

    def reload(self) -> None:
        with self.lock:
            before = getattr(self, "draft", None)
            self.draft = Document.read(self.path, self.file)
            self.loaded = self.draft.digest
            if before is not None:
                self.history.record(before, self.draft, "reload from disk")

    def change(self, draft: Document, label: str, group: str | None = None) -> None:
        """Make ``draft`` the current draft, as one undoable step."""
        with self.lock:
            self.history.record(self.draft, draft, label, group)
            self.draft = draft

    def step(self, back: bool) -> bool:
        """Undo (``back``) or redo one step; False when there is none."""
        with self.lock:
            draft = (self.history.undo if back else self.history.redo)(self.draft)
            if draft is None:
                return False
            self.draft = draft
            return True

    def disk_digest(self) -> str | None:
        try:
            return digest(self.path.read_bytes())
        except OSError:
            return None

    def builder(self) -> FrameBuilder | None:
        """The frame builder of the current draft (None while it does not load)."""
        with self.lock:
            sb = self.draft.storyboard
            if sb is None:
                return None
            if self._version != self.draft.digest:
                self.workspace.use(sb)
                self._version = self.draft.digest
            return self.workspace.builder

    def progress(self) -> dict:
        """How far the current draft's membranes are solved ({balloon id: last frame at hand};
        ``pressing``: the frame a finger's press is being solved for, only while one is): what
        the workspace has heard from the stages, read without the lock (the page asks while a
        late frame's mesh is being solved)."""
        return {"version": self._version, **self.workspace.progress()}

    def render_builder(self, frame: int) -> FrameBuilder | None:
        """A frame builder for rendering ``frame`` of the current draft outside the lock: the
        draft's membranes solved up to ``frame`` (and its bursts found) under the lock; the
        render's own builder shares the cache, so it solves nothing again."""
        with self.lock:
            builder = self.builder()
            if builder is None:
                return None
            for balloon in builder.storyboard.balloons:
                burst = builder.burst_by(balloon, frame)
                if balloon.physics is not None and burst is None:
                    builder.membrane_state(balloon, frame)
            return self.workspace.fresh_builder()

    def state(self, full: bool = True) -> dict:
        with self.lock:
            doc = self.draft
            out = {
                "file": self.file,
                "version": doc.digest,
                "loaded": self.loaded,
                "dirty": doc.digest != self.loaded,
                "undo": self.history.undo_label,
                "redo": self.history.redo_label,
                "problems": [{"where": str(d.loc), "line": d.loc.line, "col": d.loc.col,
                              "path": d.path, "message": d.message, "text": str(d)}
                             for d in doc.problems()],
                "values": doc.values,
                "sections": api.sections(doc.values),
                "design": api.design_origin(doc.text),    # a designed storyboard: its target
            }
            builder = self.builder()
        if full or builder is not None:
            out["timeline"] = None if builder is None else api.timeline(builder.storyboard, builder)
        return out


def _problem(status: int, message: str, **extra) -> JSONResponse:
    return JSONResponse({"error": message, **extra}, status_code=status)


async def _json_body(request: Request) -> dict:
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY:
            raise _TooLarge()
    try:
        value = json.loads(body or b"{}")
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise _BadRequest("the body is not JSON") from None
    if not isinstance(value, dict):
        raise _BadRequest("the body must be a JSON object")
    return value


class _TooLarge(Exception):
    pass


class _BadRequest(Exception):
    pass


def make_app(editor: Editor, token: str, port: int) -> Starlette:
    """The ASGI app: routes wrapped in the token / Host / Origin guard."""
    from starlette.concurrency import run_in_threadpool

    def index(request: Request) -> Response:
        page = _static("index.html")
        response = Response(page, media_type="text/html; charset=utf-8")
        response.set_cookie(f"{TOKEN_COOKIE}_{port}", token, httponly=True, samesite="strict", path="/")
        return response

    def static(request: Request) -> Response:
        entry = STATIC.get(request.path_params["name"])
        if entry is None:
            return _problem(404, "no such file")
        return Response(_static(entry[0]), media_type=entry[1])

    def state(request: Request) -> Response:
        return JSONResponse(editor.state())

    def disk(request: Request) -> Response:
        on_disk = editor.disk_digest()
        return JSONResponse({"digest": on_disk, "loaded": editor.loaded,
                             "changed": on_disk != editor.loaded})

    async def edit(request: Request) -> Response:
        body = await _json_body(request)
        ops = body.get("ops")
        if not isinstance(ops, list) or len(ops) > 1000:
            return _problem(400, "ops must be a list of at most 1000 edits")

        def work():
            with editor.lock:
                if body.get("version") not in (None, editor.draft.digest):
                    return _problem(409, "the draft changed since the page read it; reload",
                                    state=editor.state())
                try:
                    draft = editor.draft.apply(ops)
                except EditError as err:
                    return _problem(400, str(err))
                label, group = body.get("label"), body.get("group")
                editor.change(draft, label if isinstance(label, str) else "edit",
                              group if isinstance(group, str) else None)
                return JSONResponse(editor.state(full=False))
        return await run_in_threadpool(work)

    def stepper(back: bool):
        async def step(request: Request) -> Response:
            body = await _json_body(request)

            def work():
                with editor.lock:
                    if body.get("version") not in (None, editor.draft.digest):
                        return _problem(409, "the draft changed since the page read it; reload",
                                        state=editor.state())
                    if not editor.step(back):
                        return _problem(409, f"nothing to {'undo' if back else 'redo'}",
                                        state=editor.state(full=False))
                    return JSONResponse(editor.state(full=False))
            return await run_in_threadpool(work)
        return step

    async def save(request: Request) -> Response:
        body = await _json_body(request)

        def work():
            with editor.lock:
                if body.get("version") not in (None, editor.draft.digest):
                    return _problem(409, "the draft changed since the page read it; reload")
                try:
                    editor.draft.save(editor.path, editor.loaded)
                except InvalidStoryboard as err:
                    return _problem(422, "the storyboard has errors; not saved",
                                    problems=[str(d) for d in err.diagnostics])
                except SaveConflict as err:
                    return _problem(409, str(err), conflict=True)
                editor.loaded = editor.draft.digest
                return JSONResponse(editor.state(full=False))
        return await run_in_threadpool(work)

    async def reload(request: Request) -> Response:
        await _json_body(request)

        def work():
            try:
                editor.reload()
            except (OSError, UnicodeDecodeError, EditError) as err:
                return _problem(409, f"cannot read {editor.file}: {err}")
            return JSONResponse(editor.state())
        return await run_in_threadpool(work)

    async def curve(request: Request) -> Response:
        """The section spline through the points a drag has reached (no draft change):
        drawn at once, before the validated edit comes back."""
        body = await _json_body(request)
        points = body.get("points")
        if not isinstance(points, list) or len(points) > 10_000:
            return _problem(400, "points must be a list of [x, y]")
        return JSONResponse({"section": api.section_curve(points)})

    def _frame(request: Request, frames: int) -> int:
        text = request.query_params.get("frame", "1")
        if not (text.isdigit() and 1 <= int(text) <= frames):
            raise _BadRequest(f"frame must be 1..{frames}")
        return int(text)

    def actions(request: Request) -> Response:
        return JSONResponse({"actions": api.actions(editor.draft.storyboard)})

    def progress(request: Request) -> Response:
        return JSONResponse(editor.progress())

    def mesh(request: Request) -> Response:
        builder = editor.builder()
        if builder is None:
            return _problem(409, "the storyboard has errors; no mesh", state=editor.state(full=False))
        frame = _frame(request, builder.storyboard.output.frames)
        start = time.perf_counter()
        with editor.lock:                       # the builder caches; one frame at a time
            try:
                out = api.mesh(builder, frame)
                out["timeline"] = api.timeline(builder.storyboard, builder)   # a burst found on the way
            except PovballoonError as err:
                return _problem(422, str(err))
        out["version"] = editor.draft.digest
        out["seconds"] = time.perf_counter() - start
        return JSONResponse(out)

    def target(request: Request) -> Response:
        """The design target beside the designed balloon's last frame (api.design_target), the
        target being the one the storyboard's `povballoon design` header names (never a path
        the page sends)."""
        origin = api.design_origin(editor.draft.text)
        if origin is None:
            return _problem(404, "not a designed storyboard: no '# Designed by `povballoon design TARGET "
                                 "--balloon ID ...`' header on top, so no target to show")
        found = api.find_target(origin["target"], editor.path)
        if found is None:
            return _problem(404, f"the design target {origin['target']!r} is not found beside "
                                 f"{editor.path.name} nor from the folder the editor runs in")
        builder = editor.builder()
        if builder is None:
            return _problem(409, "the storyboard has errors; no designed balloon to compare",
                            state=editor.state(full=False))
        start = time.perf_counter()
        with editor.lock:                       # solves the designed membrane to its last frame
            try:
                out = api.design_target(builder, found, origin["balloon"], shown_as=origin["target"])
            except PovballoonError as err:
                return _problem(422, str(err))
        out["version"] = editor.draft.digest
        out["seconds"] = time.perf_counter() - start
        return JSONResponse(out)

    async def render(request: Request) -> Response:
        body = await _json_body(request)

        def work():
            builder = editor.builder()
            if builder is None:
                return _problem(409, "the storyboard has errors; nothing to render")
            frame = body.get("frame")
            if not isinstance(frame, int) or not 1 <= frame <= builder.storyboard.output.frames:
                return _problem(400, f"frame must be 1..{builder.storyboard.output.frames}")
            with editor.render_lock:
                try:
                    builder = editor.render_builder(frame) or builder
                    done = api.render_preview(builder.storyboard, editor.work_dir, frame, builder)
                except PovballoonError as err:
                    return _problem(422, str(err))
                png = done.pop("png").read_bytes()
            done["url"] = f"/api/frame.png?frame={frame}&v={digest(png)[:16]}"
            return JSONResponse(done)
        return await run_in_threadpool(work)

    def frame_png(request: Request) -> Response:
        text = request.query_params.get("frame", "")
        if not (text.isdigit() and 1 <= int(text) <= 999_999):
            return _problem(400, "frame must be a number")
        png = editor.work_dir / f"frame_{int(text):04d}.png"     # a name we make, never one we are given
        try:
            data = png.read_bytes()
        except OSError:
            return _problem(404, "that frame is not rendered yet")
        return Response(data, media_type="image/png", headers={"Cache-Control": "no-store"})

    routes = [
        Route("/", index),
        Route("/static/{name}", static),
        Route("/api/state", state),
        Route("/api/disk", disk),
        Route("/api/edit", edit, methods=["POST"]),
        Route("/api/curve", curve, methods=["POST"]),
        Route("/api/undo", stepper(True), methods=["POST"]),
        Route("/api/redo", stepper(False), methods=["POST"]),
        Route("/api/save", save, methods=["POST"]),
        Route("/api/reload", reload, methods=["POST"]),
        Route("/api/mesh", mesh),
        Route("/api/progress", progress),
        Route("/api/actions", actions),
        Route("/api/target", target),
        Route("/api/render", render, methods=["POST"]),
        Route("/api/frame.png", frame_png),
    ]
    app = Starlette(routes=routes, exception_handlers={
        _TooLarge: lambda request, err: _problem(413, "request too large"),
        _BadRequest: lambda request, err: _problem(400, str(err)),
    })
    return Guard(app, token, port)


class Guard:
    """ASGI middleware: 403 unless the token, the Host and the Origin are right.

    Applies to every HTTP request and websocket alike (scope types other than
    these two — lifespan — pass).  Bodies larger than MAX_BODY, by their
    Content-Length, get 413 before they are read.
    """

    def __init__(self, app, token: str, port: int):
        self.app = app
        self.token = token
        self.cookie = f"{TOKEN_COOKIE}_{port}"
        self.hosts = {f"127.0.0.1:{port}", f"localhost:{port}"}
        self.origins = {f"http://{h}" for h in self.hosts}

    def allowed(self, scope) -> bool:
        headers = {}
        for k, v in scope.get("headers", []):
            headers.setdefault(k.decode("latin-1").lower(), []).append(v.decode("latin-1"))
        host = headers.get("host", [])
        if len(host) != 1 or host[0] not in self.hosts:
            return False
        origin = headers.get("origin", [])
        if origin and (len(origin) != 1 or origin[0] not in self.origins):
            return False
        offered = []
        from urllib.parse import parse_qs
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        offered += query.get("token", [])
        offered += headers.get(TOKEN_HEADER, [])
        for cookie in headers.get("cookie", []):
            for part in cookie.split(";"):
                name, _, value = part.strip().partition("=")
                if name == self.cookie:
                    offered.append(value)
        return any(secrets.compare_digest(t.encode("latin-1"), self.token.encode("latin-1"))
                   for t in offered)

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        if not self.allowed(scope):
            if scope["type"] == "websocket":
                await receive()
                return await send({"type": "websocket.close", "code": 1008})
            return await _plain(send, 403, "forbidden")
        if scope["type"] == "http":
            for k, v in scope.get("headers", []):
                if k.lower() == b"content-length" and (not v.isdigit() or int(v) > MAX_BODY):
                    return await _plain(send, 413, "request too large")

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                message.setdefault("headers", [])
                message["headers"] = list(message["headers"]) + [
                    (b"content-security-policy", CSP.encode()),
                    (b"x-content-type-options", b"nosniff"),
                    (b"referrer-policy", b"no-referrer"),
                    (b"cache-control", b"no-store"),
                ]
            await send(message)
        await self.app(scope, receive, send_with_headers)


async def _plain(send, status: int, text: str) -> None:
    body = text.encode() + b"\n"
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"text/plain; charset=utf-8"),
                            (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})


# --- running it ----------------------------------------------------------------------


def _uvicorn_server(config):
    import uvicorn

    class Server(uvicorn.Server):
        """uvicorn's server, stopping cleanly on SIGINT/SIGTERM without re-raising them
        afterwards (uvicorn re-raises, which would end the process by the signal)."""

        @contextlib.contextmanager
        def capture_signals(self):
            if threading.current_thread() is not threading.main_thread():
                yield
                return
            previous = {sig: signal.signal(sig, self.handle_exit) for sig in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)

    return Server(config)


def serve(spec: str, port: int = 0, open_browser: bool = True, out=None) -> int:
    """Serve the editor for ``spec`` on 127.0.0.1:``port`` (0 = any free port) until
    Ctrl-C or SIGTERM; print the one URL line first."""
    import uvicorn

    out = sys.stdout if out is None else out
    path = Path(spec)
    if not path.is_file():
        raise EditError(f"{spec}: not a storyboard file (expected an existing YAML file)")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as err:
        sock.close()
        raise EditError(f"--port: cannot listen on 127.0.0.1:{port}: {err.strerror or err}") from None
    sock.listen(64)
    port = sock.getsockname()[1]
    token = secrets.token_urlsafe(24)
    with tempfile.TemporaryDirectory(prefix="povballoon-edit-") as work:
        try:
            editor = Editor(path.resolve(), spec, Path(work))
        except (OSError, UnicodeDecodeError) as err:
            sock.close()
            raise EditError(f"{spec}: cannot read it: {err}") from None
        app = make_app(editor, token, port)
        config = uvicorn.Config(app, log_level="warning", lifespan="off", access_log=False,
                                limit_concurrency=64, timeout_keep_alive=5)
        server = _uvicorn_server(config)

        def stop_early(signum, frame):            # a signal before uvicorn listens for it
            server.should_exit = True
        previous = {sig: signal.signal(sig, stop_early) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            url = f"http://127.0.0.1:{port}/?token={token}"
            print(f"povballoon editor: {url}", file=out, flush=True)
            if open_browser:
                import webbrowser
                threading.Timer(0.3, webbrowser.open, args=(url,)).start()
            server.run(sockets=[sock])
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    sock.close()
    print("povballoon editor: stopped", file=sys.stderr, flush=True)
    return 0
