"""puff: blowing, phase 2 — the thesis' atan law (thesis 3.2.2)."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Number, Pair
from ..model import Track, Vec2
from .base import Action, RangedTrackKeys, Said, lerp, progress, speaking


@dataclass(frozen=True)
class PuffTrack(Track):
    pressure: Vec2 = (0.0, 1.0)
    action = "puff"


class PuffKeys(RangedTrackKeys, model=PuffTrack):
    """Blowing, phase 2: the pressure rises, the skin stretches, thins, lightens and clears."""

    pressure = Pair("Pressure at the first and at the last frame: 0 just inflated, 1 maximum.",
                    item=Number(ge=0, le=1), names=("p0", "p1"))


def state(tracks: list[PuffTrack], frame: int) -> dict:
    """pressure: P in [0, 1] (0 without a puff track)."""
    track = speaking(tracks, frame)
    return {"pressure": 0.0 if track is None else lerp(track.pressure, progress(track, frame))}


PUFF = Action("puff", PuffTrack, PuffKeys, colour="#ef9a9a", state=state, moves="pressure", deformer="blow",
              physics=False, instead="an inflate track, which sets its gas volume",
              says=(Said("pressure", float, "P in [0, 1] (the thesis' normalised pressure)"),))
