"""Shared by the render-pipeline tests: a stand-in for POV-Ray, fixture paths."""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import numpy as np
from PIL import Image

from povballoon.atomic import write_atomic
from povballoon.render.povray import RenderStats

STRIP = Path(__file__).parent / "fixtures" / "render" / "strip.yaml"


class FakeBackend:
    """Renders a frame as a flat colour taken from its scene's hash (no POV-Ray).

    ``rendered`` lists the frames rendered, in order; ``max_ahead`` is the most
    frames ever handed out and not yet finished (streaming check).
    """

    threads = 1

    def __init__(self, version: str = "POV-Ray fake 1.0", size=(32, 24), ahead: int = 2):
        self.version = version
        self.size = size
        self.ahead = ahead
        self.rendered: list[int] = []
        self.max_ahead = 0

    def describe(self) -> str:
        return "fake"

    def povray_version(self, manifest=None) -> str:
        return self.version

    def run(self, jobs, settings, on_done, on_start, expected=None) -> None:
        waiting = []
        for job in jobs:
            on_start()
            waiting.append(job)
            self.max_ahead = max(self.max_ahead, len(waiting))
            if len(waiting) >= self.ahead:
                self._render(waiting.pop(0), on_done)
        while waiting:
            self._render(waiting.pop(0), on_done)

    def _render(self, job, on_done) -> None:
        seed = hashlib.sha256(job.pov.read_bytes()).digest()
        pixels = np.broadcast_to(np.frombuffer(seed[:3], np.uint8), self.size[::-1] + (3,))
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(pixels), "RGB").save(buf, format="PNG")
        write_atomic(job.png, buf.getvalue())
        self.rendered.append(job.frame)
        on_done(job, RenderStats(0.01, 0.02, 0.03))
