"""tether: under ``scene.dynamics`` a string from the balloon's neck to a fixed anchor
(physics/energies/tether.py: a barrier on the neck's distance from the anchor)."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Integer, Number, Pair, Vector
from ..model import Track, Vec3
from .base import Action, TrackKeys


@dataclass(frozen=True)
class TetherTrack(Track):
    """A massless, inextensible string from the neck to ``anchor`` (storyboard units),
    ``length`` long, over frames [first, last]."""

    anchor: Vec3 = (0.0, 0.0, 0.0)
    length: float = 1.0
    action = "tether"


class TetherKeys(TrackKeys, model=TetherTrack):
    """Under `scene.dynamics`: a massless string that does not stretch, from the balloon's neck
    to a fixed anchor, over `frames`: taut, it holds the neck at most `length` from the anchor;
    slack, it does nothing."""

    model_only = ("law",)                     # nothing moves along a law: the string is there or not

    frames = Pair("First and last frame the string is tied, inclusive.",
                  item=Integer(ge=1), names=("first", "last"), order="<=", attrs=("first", "last"))
    anchor = Vector("Where the string is tied, storyboard coordinates.", required=True)
    length = Number("Length of the string, storyboard length units.", gt=0, required=True)


def starter(storyboard, balloon) -> dict | None:
    """A new string: tied below the neck, as long as the balloon is tall."""
    if balloon.physics is None:
        return None
    base = balloon.axis.base if balloon.axis is not None else (0.0, 0.0, 0.0)
    return {"anchor": [float(base[0]), float(base[1]) - 1.0, float(base[2])], "length": 1.0}


TETHER = Action("tether", TetherTrack, TetherKeys, colour="#a1887f", physics=True, dynamics=True,
                instead="the track on a balloon that has it", starter=starter)
