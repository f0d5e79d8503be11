"""release: under ``scene.dynamics`` the hand lets go of the balloon's neck (physics/motion.py)."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Integer
from ..model import Track
from .base import Action, TrackKeys


@dataclass(frozen=True)
class ReleaseTrack(Track):
    """The hand lets go at ``first`` (== ``last`` == the storyboard's ``frame``): the neck is
    tied, the gas sealed."""

    action = "release"


class ReleaseKeys(TrackKeys, model=ReleaseTrack):
    """Under `scene.dynamics`: the hand lets go of the balloon's neck; the neck is tied and the
    gas sealed (p V^gamma = const from then on). Until then the hand holds the neck where it
    is, and an inflate track may blow the balloon up."""

    model_only = ("law",)                     # instantaneous: no evolution law

    frame = Integer("The frame at which the hand lets go (the balloon is free from the interval "
                    "that ends there).", ge=1, attrs=("first", "last"))


RELEASE = Action("release", ReleaseTrack, ReleaseKeys, colour="#ffb74d", physics=True, dynamics=True,
                 instead="the track on a balloon that has it", once=True)
