"""lock: two twist joints of a modelling balloon brought together and twisted into one."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Integer, Pair
from ..model import Track
from .base import Action, RangedTrackKeys
from .bubble import BubbleTrack, shut_frame

#: frames after a lock of a loop of two bubbles over which the loop is turned across the chain
TURN_FRAMES = 3


@dataclass(frozen=True)
class LockTrack(Track):
    """Two twist joints (counted from the neck, 1 the nearest) brought together and twisted
    into one: the bubbles between them fold into a loop (physics/twisting.py)."""

    joints: tuple[int, int] = (1, 2)
    action = "lock"


class LockKeys(RangedTrackKeys, model=LockTrack):
    """Two twist joints of a modelling balloon brought together over the frames and twisted into
    one (a lock twist): the bubbles between them fold into a loop (the ears of a dog, a pair of
    legs). A loop of two bubbles (joints j = i + 2) is then turned a quarter turn across the chain
    over the 3 frames after the lock, so a pair of legs stands left and right of the body. The
    bubbles press on each other and never pass through each other."""

    joints = Pair("The two joints, counted from the neck (1 the twist nearest the neck), among the "
                  "twists shut when the lock starts.", item=Integer(ge=1), names=("i", "j"), order="<")


def shut_before(lock: LockTrack, bubbles: list[BubbleTrack]) -> list[int]:
    """The bubbles (indices into ``bubbles``, the balloon's bubble tracks) whose twists are shut
    when the lock starts, from the neck: the joints its `joints` count among."""
    shut = [i for i, b in enumerate(bubbles) if (f := shut_frame(b)) is not None and f < lock.first]
    return sorted(shut, key=lambda i: bubbles[i].at)


def turned(lock: LockTrack) -> tuple[int, int] | None:
    """The frames (first, last) over which a lock's loop is turned a quarter turn across the chain
    after it (physics/twisting.py): a loop of two bubbles (joints [i, i + 2]: ears, a pair of legs),
    over the TURN_FRAMES frames after the lock's last; None for any other (a longer chain, a bubble
    folded back on itself: a sword's guard)."""
    i, j = lock.joints
    return (lock.last + 1, lock.last + TURN_FRAMES) if j - i == 2 else None


def starter(storyboard, balloon) -> dict | None:
    """A new lock takes the first and third joints (a loop of two bubbles: a pair of ears)."""
    return None if balloon.modelling is None else {"joints": [1, 3]}


LOCK = Action("lock", LockTrack, LockKeys, colour="#9fa8da", deformer="blow", physics=True, modelling=True,
              instead="a modelling balloon (`modelling:`)", starter=starter)
