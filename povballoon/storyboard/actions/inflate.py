"""inflate: membrane physics — the gas volume is prescribed, the pressure follows."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Number, Pair
from ..model import Track, Vec2
from .base import Action, RangedTrackKeys, Said, lerp, progress, speaking


@dataclass(frozen=True)
class InflateTrack(Track):
    """Membrane physics: the enclosed gas volume, times the rest shape's volume."""

    volume: Vec2 = (1.0, 8.0)
    action = "inflate"


class InflateKeys(RangedTrackKeys, model=InflateTrack):
    """Membrane physics: gas in or out; the volume is prescribed, the pressure follows."""

    volume = Pair("Enclosed gas volume at the first and last frame, as a multiple of the rest "
                  "shape's volume (1 = the swept shape, unstretched; below 1 the skin would be "
                  "slack: use a fill track).",
                  item=Number(ge=1, le=1e4), names=("v0", "v1"))


def state(tracks: list[InflateTrack], frame: int) -> dict:
    """volume: the gas volume over the rest volume (1 without an inflate track; a join's flow
    is physics/join.py's)."""
    track = speaking(tracks, frame)
    return {"volume": 1.0 if track is None else lerp(track.volume, progress(track, frame))}


INFLATE = Action("inflate", InflateTrack, InflateKeys, colour="#80cbc4", state=state, moves="volume",
                 deformer="blow", physics=True, instead="a puff track",
                 says=(Said("volume", float, "enclosed gas volume / rest volume (membrane physics; 1 with no "
                                             "inflate track)"),))
