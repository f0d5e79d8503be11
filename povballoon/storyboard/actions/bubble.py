"""bubble: a modelling balloon twisted into bubbles; each twist seals its bubble's gas."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Number, fmt
from ..model import Track
from .base import Action, RangedTrackKeys, progress, tracks_of, warn

#: a twist of at least this many turns holds (balloon artists' rule; docs/twisting.md)
HOLDING_TURNS = 2.0
#: frames in which the gas pushes a twist of too few turns open again
UNWIND_FRAMES = 4
#: share of a bubble's frames the fingers spend pinching the ring (the rest: winding it)
PINCH_SHARE = 0.5


@dataclass(frozen=True)
class BubbleTrack(Track):
    """A modelling balloon twisted at arc length ``at`` from the neck: the rubber winds shut
    over the frames and seals the gas either side into separate bubbles (physics/twisting.py)."""

    at: float = 0.1
    turns: float = 2.0
    action = "bubble"


class BubbleKeys(RangedTrackKeys, model=BubbleTrack):
    """A modelling balloon twisted into a bubble: at arc length `at` from the neck (along the
    balloon as it stands when the track starts) the rubber is pinched shut and wound `turns`
    times over the frames; from then on the gas either side is sealed in separate bubbles, each
    with its own pressure (`povballoon report`). A twist of fewer than 2 turns does not hold: the
    pressure undoes it after its frames (balloon artists' rule; docs/twisting.md)."""

    at = Number("Where the twist goes: the arc length from the neck along the balloon's centre line "
                "(storyboard units), as the balloon stands at the track's first frame.", gt=0)
    turns = Number("Times the bubble is wound round (2 or more holds).", gt=0, le=20)


def shut_frame(track: BubbleTrack) -> int | None:
    """The frame whose solve twists the bubble's ring shut (its pinch done: physics/twisting.py),
    None for a twist of too few turns to hold (pinched, then pushed open)."""
    if track.turns < HOLDING_TURNS:
        return None
    return next(f for f in range(track.first, track.last + 1) if progress(track, f) >= PINCH_SHARE)


def loose_twists(lint) -> list:
    """A bubble of fewer turns than hold: the pressure pushes it open after its frames."""
    return [warn(track, "turns", f"a twist of {fmt(track.turns)} turns does not hold: the gas pushes it "
                                 f"open over the {UNWIND_FRAMES} frames after frame {track.last} "
                                 f"(expected turns >= {fmt(HOLDING_TURNS)})")
            for track, _ in tracks_of(lint, BubbleTrack) if track.turns < HOLDING_TURNS]


BUBBLE = Action("bubble", BubbleTrack, BubbleKeys, colour="#f48fb1", deformer="blow", physics=True,
                modelling=True, instead="a modelling balloon (`modelling:`)", lint=(loose_twists,))
