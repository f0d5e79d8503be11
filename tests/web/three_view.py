"""Show a GLB with three.js' GLTFLoader in headless Chromium (Playwright), offline.

    png, info = view_glb(Path("balloon.glb"), 320, 240, time=1.0)

The page (view.html, view.js) and three.js (node_modules/, installed from the
npm registry by package-lock.json: ``npm ci`` in this folder) are served to the
browser by Playwright's request routing under a made-up origin; every other
request is aborted, so nothing leaves the machine.  ``info`` is what the page
found in the file (window.povballoon): vertex count, morph targets, animation
durations, material.
"""

from __future__ import annotations

import json
import mimetypes
import shutil
from pathlib import Path
from urllib.parse import urlencode, urlparse

HERE = Path(__file__).resolve().parent
ORIGIN = "http://povballoon.invalid"
THREE = HERE / "node_modules" / "three" / "build" / "three.module.js"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]


def chromium_path() -> str | None:
    """Debian's Chromium, if installed."""
    return shutil.which("chromium") or (shutil.which("chromium-browser"))


def missing() -> str | None:
    """Why three.js in Chromium cannot run here, or None."""
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "the playwright Python package is not installed (pip install -e '.[test]')"
    if chromium_path() is None:
        return "Chromium is not installed (apt-get install chromium; `make test` does it as root)"
    if not THREE.is_file():
        return "three.js is not installed (npm ci in tests/web; `make test` does it)"
    return None


def view_glb(glb: Path, width: int, height: int, *, time: float | None = None,
             background: str | None = None, lights: list | None = None) -> tuple[bytes, dict]:
    """Render ``glb`` through its own camera at ``width`` x ``height``: (PNG bytes, page info)."""
    from playwright.sync_api import sync_playwright

    data = Path(glb).read_bytes()
    query = {"file": "/model.glb", "w": width, "h": height}
    if time is not None:
        query["t"] = repr(float(time))
    if background is not None:
        query["bg"] = background
    if lights is not None:
        query["lights"] = json.dumps(lights)

    def serve(route):
        path = urlparse(route.request.url).path
        if route.request.url.startswith(ORIGIN + "/"):
            if path == "/model.glb":
                return route.fulfill(status=200, body=data, content_type="model/gltf-binary")
            local = (HERE / path.lstrip("/")).resolve()
            if local.is_file() and HERE in local.parents:
                kind = "text/javascript" if local.suffix in (".js", ".mjs") else (
                    mimetypes.guess_type(local.name)[0] or "application/octet-stream")
                return route.fulfill(status=200, body=local.read_bytes(), content_type=kind)
            return route.fulfill(status=404, body=b"")
        return route.abort()

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            messages: list[str] = []
            page.on("console", lambda m: messages.append(m.text))
            page.on("pageerror", lambda e: messages.append(str(e)))
            page.route("**/*", serve)
            page.goto(f"{ORIGIN}/view.html?{urlencode(query)}")
            page.wait_for_function("window.povballoon !== undefined", timeout=120_000)
            info = page.evaluate("window.povballoon")
            info["console"] = messages
            png = page.locator("canvas").screenshot() if info.get("ok") else b""
        finally:
            browser.close()
    return png, info
