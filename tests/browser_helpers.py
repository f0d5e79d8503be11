"""Start ``povballoon edit`` and Debian's chromium under Playwright (tests and bench).

Playwright's own browser download is not reachable here: the system chromium is
launched by path, with every background service that would phone home turned off.
Every request the page makes is recorded; any to another host is aborted.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

from web.three_view import CHROMIUM_ARGS, chromium_path   # one launch recipe for the test browsers

CHROMIUM = os.environ.get("POVBALLOON_CHROMIUM") or chromium_path() or "/usr/bin/chromium"
URL_LINE = re.compile(r"povballoon editor: (http://127\.0\.0\.1:([0-9]+)/\?token=[A-Za-z0-9_-]+)\n")


def chromium_missing() -> str | None:
    """Why the browser tests cannot run, or None."""
    if not (Path(CHROMIUM).exists() and os.access(CHROMIUM, os.X_OK)):
        return f"no chromium at {CHROMIUM} (`make test` installs Debian's chromium)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (`make venv`)"
    return None


class EditorSession:
    """A running editor on ``spec`` and a page open on it."""

    def __init__(self, spec: Path, viewport=(1280, 760), beside: "EditorSession | None" = None):
        """``beside``: a running session whose browser this one opens its page in (Playwright's
        sync API runs one browser driver per thread)."""
        self.proc = subprocess.Popen([sys.executable, "-m", "povballoon", "edit", str(spec), "--no-browser"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        m = URL_LINE.fullmatch(line)
        if not m:
            self.proc.kill()
            raise RuntimeError(f"unexpected first line {line!r}: {self.proc.stderr.read()}")
        self.url, self.port = m.group(1), int(m.group(2))
        self.origin = f"http://127.0.0.1:{self.port}/"
        from playwright.sync_api import sync_playwright
        self._own = beside is None
        try:
            if beside is None:
                self._pw = sync_playwright().start()
                self.browser = self._pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            else:
                self._pw, self.browser = beside._pw, beside.browser
        except BaseException:
            self.proc.kill()
            self.proc.communicate()
            raise
        self.context = self.browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
        self.requests: list[str] = []
        self.errors: list[str] = []

        def route(r):
            self.requests.append(r.request.url)
            if r.request.url.startswith(self.origin):
                r.continue_()
            else:
                r.abort()
        self.context.route("**/*", route)
        self.page = self.context.new_page()
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))

    def open(self) -> None:
        self.page.goto(self.url)
        self.page.wait_for_function("() => window.editorUI && window.editorUI.ready", timeout=30_000)

    def close(self) -> None:
        try:
            self.context.close()
            if self._own:
                self.browser.close()
                self._pw.stop()
        finally:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.communicate(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.communicate()

    # --- section view helpers -----------------------------------------------------------

    def screen_of(self, x: float, y: float) -> tuple[float, float]:
        """Screen position of section coordinates (x, y) in the cross-section view."""
        return tuple(self.page.evaluate(
            """([x, y]) => { const g = document.getElementById('flip');
                const svg = document.getElementById('section'); const p = svg.createSVGPoint();
                p.x = x; p.y = y; const q = p.matrixTransform(g.getScreenCTM());
                return [q.x, q.y]; }""", [x, y]))

    def drag(self, start: tuple[float, float], end: tuple[float, float], steps: int = 8) -> None:
        m = self.page.mouse
        m.move(*start)
        m.down()
        m.move(*end, steps=steps)
        m.up()

    def curve(self) -> list[tuple[float, float]]:
        """The points of the drawn section path (its ``d``: M x y L x y ... Z)."""
        d = self.page.get_attribute("#curve", "d") or ""
        nums = [float(v) for v in re.findall(r"-?[0-9.]+(?:e-?[0-9]+)?", d)]
        return list(zip(nums[0::2], nums[1::2]))

    def state(self) -> dict:
        return self.page.evaluate("() => window.editorUI.state")

    def settle(self) -> None:
        """Wait until no edit is queued or in flight and the mesh is current."""
        self.page.wait_for_function(
            "() => { const u = window.editorUI; return !window.editorBusy() && u.state && "
            "(u.state.problems.length > 0 || (u.meshVersion || '').startsWith(u.state.version)); }",
            timeout=30_000)
        self.page.wait_for_timeout(150)
