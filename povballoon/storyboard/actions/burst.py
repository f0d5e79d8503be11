"""burst: the balloon bursts; from then on no intact balloon is drawn (thesis 3.2.1)."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Integer
from ..model import Track
from .base import Action, Said, TrackKeys


@dataclass(frozen=True)
class BurstTrack(Track):
    """Burst at ``first`` (== ``last`` == the storyboard's ``frame``)."""

    action = "burst"


class BurstKeys(TrackKeys, model=BurstTrack):
    """The balloon bursts; from then on no intact balloon is drawn."""

    model_only = ("law",)                     # a burst is instantaneous: no evolution law

    frame = Integer("The frame at which the balloon bursts.", ge=1, attrs=("first", "last"))


def state(tracks: list[BurstTrack], frame: int) -> dict:
    """burst_at: the burst track's frame, or None (the stretch limit is the burst scan's)."""
    return {"burst_at": min(t.first for t in tracks) if tracks else None}


BURST = Action("burst", BurstTrack, BurstKeys, colour="#e53935", state=state, deformer="burst", once=True,
               says=(Said("burst_at", int | None, "the frame of an explicit burst track, or None"),))
