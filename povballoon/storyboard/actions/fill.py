"""fill: blowing, phase 1 — from deflated (limp, wrinkled) to the smooth inflated shape."""

from __future__ import annotations

from dataclasses import dataclass

from ..fields import Integer, Nullable
from ..model import Track
from .base import Action, RangedTrackKeys, Said, progress, speaking


@dataclass(frozen=True)
class FillTrack(Track):
    seed: int | None = None              # creases' random phases; None = derived from the balloon id
    creases: int = 6                     # about how many folds around the limp balloon
    action = "fill"


class FillKeys(RangedTrackKeys, model=FillTrack):
    """Blowing, phase 1: from deflated (limp, wrinkled) to the smooth inflated shape."""

    seed = Nullable(Integer(ge=0, le=2**32 - 1),
                    "Seed of the limp balloon's folds (the same seed, the same creases); "
                    "null derives one from the balloon's id.")
    creases = Integer("About how many folds run around the limp balloon.", ge=2, le=32)


def state(tracks: list[FillTrack], frame: int) -> dict:
    """fill: 0 limp, 1 smooth (1 from frame 1 without a fill track); the track speaking."""
    track = speaking(tracks, frame)
    return {"fill": 1.0 if track is None else progress(track, frame), "fill_track": track}


FILL = Action("fill", FillTrack, FillKeys, colour="#aed581", state=state, deformer="fill", says=(
    Said("fill", float, "0 = limp and deflated, 1 = smooth inflated shape"),
    Said("fill_track", FillTrack | None, "the fill track speaking now (its seed and creases), or None")))
