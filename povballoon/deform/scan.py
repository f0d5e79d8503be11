"""When a balloon bursts: an explicit ``burst`` track, or the stretch limit (thesis 3.2.1).

docs/contract.md#burst: "at ``frame`` (or on its own, in the first frame where the
local linear stretch — current over rest length of the skin around a point,
rest being the smooth unpressurised shape — exceeds ``burst_stretch``) the
balloon bursts; from then on no intact balloon is drawn."

The automatic frame is found by a deterministic scan of the frames in order,
1, 2, ... up to the explicit burst (if any) or the last frame, stopping at the
first frame whose largest vertex stretch is strictly above the limit; the
earlier of the two wins.  The scan needs the intact skin of every frame up to
the burst; it is a chain of the stage graph (``scene/graph.py``: the burst
scan), so each frame is measured once, and it depends on nothing but the
storyboard, so a frame stays a pure function of (storyboard, frame).
"""

from __future__ import annotations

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
