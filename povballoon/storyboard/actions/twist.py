"""twist: the balloon wrung about its axis (thesis fig. 6.4)."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Pair
from ..model import Track, Vec2
from .base import Action, RangedTrackKeys, Said, lerp, progress, speaking


@dataclass(frozen=True)
class TwistTrack(Track):
    angle: Vec2 = (0.0, 90.0)            # degrees, top relative to base
    action = "twist"


class TwistKeys(RangedTrackKeys, model=TwistTrack):
    """The balloon twists about its axis; a ring at fraction s of the length turns by s × angle."""

    angle = Pair("Rotation of the top relative to the base in degrees, at the first and last frame.",
                 names=("a0", "a1"))


def state(tracks: list[TwistTrack], frame: int) -> dict:
    """twist: degrees, the top relative to the base (0 without a twist track)."""
    track = speaking(tracks, frame)
    return {"twist": 0.0 if track is None else lerp(track.angle, progress(track, frame))}


TWIST = Action("twist", TwistTrack, TwistKeys, colour="#ce93d8", state=state, moves="angle", deformer="twist",
               says=(Said("twist", float, "degrees, rotation of the top relative to the base"),))
