"""When a balloon bursts: an explicit ``burst`` track, or the stretch limit (thesis 3.2.1).

docs/contract.md#burst: "at ``frame`` (or on its own, in the first frame where the
local linear stretch — current over rest length of the skin around a point,
rest being the smooth unpressurised shape — exceeds ``burst_stretch``) the
balloon bursts; from then on no intact balloon is drawn."

The automatic frame is found by a deterministic scan of the frames in order,
1, 2, ... up to the explicit burst (if any) or the last frame, stopping at the
first frame whose largest vertex stretch is strictly above the limit; the
earlier of the two wins.  The scan needs the intact skin of every frame up to
the burst, so :class:`~povballoon.scene.build.FrameBuilder` runs it once per balloon
and caches the answer; it depends on nothing but the storyboard, so a frame
stays a pure function of (storyboard, frame).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from .stretch import vertex_stretch
from ..geometry.surface import Surface


@dataclass(frozen=True)
class Burst:
    """A balloon's burst.

    frame:   the first frame with no intact balloon
    cause:   "track" (an explicit burst track) or "stretch" (burst_stretch exceeded)
    stretch: the largest vertex stretch at ``frame`` (of the skin as it would have been)
    vertex:  the vertex of largest stretch, where the skin tears first
    """

    frame: int
    cause: str
    stretch: float
    vertex: int

    def describe(self, limit: float | None) -> str:
        if self.cause == "track":
            return f"bursts at frame {self.frame} (its burst track)"
        return (f"bursts at frame {self.frame}, where its skin is stretched {self.stretch:.3g} times "
                f"(over its burst_stretch {limit:g})")


def peak_stretch(rest: Surface, current: Surface) -> tuple[float, int]:
    """The largest vertex stretch of ``current`` over ``rest``, and its vertex."""
    lam = vertex_stretch(rest, current)
    k = int(np.argmax(lam))
    return float(lam[k]), k


def first_overstretched(frames: Iterable[int], stretch_at: Callable[[int], tuple[float, int]],
                        limit: float) -> tuple[int, float, int] | None:
    """The first of ``frames`` (in the given order) whose peak stretch exceeds ``limit``.

    stretch_at(frame) -> (peak stretch, vertex).  Returns (frame, stretch, vertex) or None.
    """
    for frame in frames:
        value, vertex = stretch_at(frame)
        if value > limit:
            return frame, value, vertex
    return None


def find_burst(explicit: int | None, limit: float | None, last_frame: int,
               skin_at: Callable[[int], Surface], rest: Surface, first: int = 1,
               peak: Callable[[Surface], tuple[float, int]] | None = None) -> Burst | None:
    """The balloon's burst, if it has one.

    explicit: the frame of its burst track, or None; limit: its burst_stretch or
    None; skin_at(frame): its intact skin at a frame (fill, puff, twist, squash).
    first: the scan goes on from this frame (the frames before it are known to be
    within the limit: a scan continued, as far as ``last_frame`` this time).
    peak(skin): (largest stretch, its vertex); default :func:`peak_stretch` against
    ``rest`` (a membrane measures its own principal stretches instead).
    """
    peak = peak or (lambda skin: peak_stretch(rest, skin))
    if limit is not None:
        stop = last_frame if explicit is None else min(explicit - 1, last_frame)
        found = first_overstretched(range(first, stop + 1), lambda f: peak(skin_at(f)), limit)
        if found is not None:
            frame, value, vertex = found
            return Burst(frame, "stretch", value, vertex)
    if explicit is not None and explicit <= last_frame:
        value, vertex = peak(skin_at(explicit))
        return Burst(explicit, "track", value, vertex)
    return None
