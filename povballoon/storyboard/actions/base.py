"""What every action shares: the :class:`Action` object, the base keys of a track, the laws.

Evolution laws (thesis 3.2.2) map a track's progress ``fract`` in [0, 1] to the
fraction of its change that has happened:

    linear        P-fract = fract
    acceleration  P-fract = 1 - cos(pi * fract / 2)
    deceleration  P-fract = sin(pi * fract / 2)

A track over frames [first, last] has fract = (f - first) / (last - first),
held at 0 before ``first`` and at 1 after ``last`` (a one-frame track jumps at
``first``).  Tracks of one action on one balloon form a single channel: at
frame f the most recently started track speaks; before the first one starts,
its start value holds (:func:`speaking`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, get_args

from ...errors import Diagnostic
from ..fields import Choice, Discriminator, Integer, Keys, Pair, String
from ..model import Law, Track

LAWS = {
    "linear": lambda fract: fract,
    "acceleration": lambda fract: 1.0 - math.cos(math.pi * fract / 2.0),
    "deceleration": lambda fract: math.sin(math.pi * fract / 2.0),
}

#: a warning's message starts with this (docs/contract.md#warnings)
WARNING = "warning: "


def progress(track: Track, frame: int) -> float:
    """The law-mapped progress of ``track`` at ``frame``, in [0, 1]."""
    if frame <= track.first:
        fract = 1.0 if (frame == track.first and track.last == track.first) else 0.0
    elif frame >= track.last:
        fract = 1.0
    else:
        fract = (frame - track.first) / (track.last - track.first)
    return LAWS[track.law](fract)


def lerp(pair: tuple[float, float], t: float) -> float:
    """A track's value pair read at progress t in [0, 1]."""
    return pair[0] + (pair[1] - pair[0]) * t


def speaking(tracks: list[Track], frame: int) -> Track | None:
    """The track of a channel that speaks at ``frame`` (see the module docstring)."""
    if not tracks:
        return None
    started = [t for t in tracks if t.first <= frame]
    return max(started, key=lambda t: t.first) if started else min(tracks, key=lambda t: t.first)


def warn(track, key: str, message: str) -> Diagnostic:
    """A warning located at ``track``'s ``key``."""
    return Diagnostic(track.loc_of(key), f"{track.path}.{key}" if track.path else key, WARNING + message)


def tracks_of(lint, kind: type | tuple):
    """(track, its balloon) for every track of ``kind`` in the linted storyboard (a join: once per
    balloon)."""
    balloons = {b.id: b for b in lint.storyboard.balloons}
    for track in lint.storyboard.timeline:
        if isinstance(track, kind):
            yield from ((track, b) for b in balloons.values() if track.acts_on(b.id))


class TrackKeys(Keys):
    balloon = String("`id` of the balloon the track acts on.")
    action = Discriminator("What the track does.")


LAW_NAMES: tuple[str, ...] = get_args(Law)


class RangedTrackKeys(TrackKeys):
    frames = Pair("First and last frame of the track, inclusive. Before it the start value "
                  "holds, after it the end value.",
                  item=Integer(ge=1), names=("first", "last"), order="<=", attrs=("first", "last"))
    law = Choice("How progress through the frames becomes the value: `linear`, "
                 "`acceleration` (1 - cos(pi f / 2), slow start), `deceleration` (sin(pi f / 2), "
                 "slow end).", choices=LAW_NAMES)


@dataclass(frozen=True)
class Said:
    """One field of the timeline's ``BalloonState`` (storyboard/timeline.py), said by one action."""

    name: str
    type: Any
    doc: str


@dataclass(frozen=True)
class Action:
    """One action of the timeline, everything about it in one place.

    name:     its ``action:`` spelling (the track class's ``action``)
    track:    the track's model class (a frozen dataclass; what the stages read)
    keys:     its key declarations (validation, JSON Schema, reference: ``fields.Keys``)
    colour:   its bars' colour in the editor's timeline (``#rrggbb``)
    says:     the fields of the timeline's ``BalloonState`` this action fills (each field is
              said by exactly one action)
    state:    state(tracks, frame) -> {field of ``says``: value}: what this action's tracks on
              one balloon (its channel, possibly empty) say at ``frame``
    moves:    the key of the value pair the track's law moves between (a track whose two
              values are equal changes nothing: a warning), or None
    physics:  True: only for a balloon with membrane physics; False: only for one without;
              None: either (the loader refuses the track on the wrong kind of balloon)
    modelling: True: only for a modelling balloon (``modelling:``; refused on another, as for
              ``physics``)
    dynamics: True: only under ``scene.dynamics`` (a `release`, a `tether`: nothing moves by
              itself without it; the loader refuses the track elsewhere)
    instead:  what to write instead on the wrong kind of balloon ("a puff track"), for
              that refusal's message (storyboard/checks.py; a join, acting on the two
              balloons of its ``balloons``, is refused at them by its own check there)
    once:     at most one such track per balloon (a burst)
    deformer: the deformer stage that applies it (scene/graph.py ``DEFORMERS``), or None
    lint:     its warnings: functions of the lint (scene/lint.py ``Lint``: the storyboard and,
              made when asked, its frame builder) returning located diagnostics
    check:    check(e, track_path, balloon_id, balloon_path): the loader's check of one track
              against its (known) balloon, reported with ``e.error`` (``fields.Entries``; values
              through ``e.ctx.value``, INVALID ones None): the squash's finger against the axis
    starter:  starter(storyboard, balloon) -> the values of the keys a new track on that
              balloon must have and that have no default, beyond its frames (the editor's
              "+ track"); None: the action cannot act on that balloon.  Without one: {} on
              a balloon of the right kind (``physics``)
    """

    name: str
    track: type
    keys: type
    colour: str
    says: tuple[Said, ...] = ()
    state: Callable[[list, int], dict[str, Any]] | None = None
    moves: str | None = None
    physics: bool | None = None
    dynamics: bool = False
    instead: str = ""
    modelling: bool = False
    once: bool = False
    deformer: str | None = None
    lint: tuple[Callable[[Any], list[Diagnostic]], ...] = ()
    check: Callable[[Any, str, str, str], None] | None = None
    starter: Callable[[Any, Any], dict | None] | None = None

    @property
    def doc(self) -> str:
        return self.keys.description()

    @property
    def one_frame(self) -> bool:
        """The track is at one frame (``frame:``), not over ``frames:``."""
        return "frame" in self.keys.options

    def fits(self, balloon) -> bool:
        """The action may act on ``balloon`` (its ``physics`` and ``modelling`` requirements)."""
        return ((self.physics is None or self.physics == (balloon.physics is not None))
                and (not self.modelling or balloon.modelling is not None))

    def start(self, storyboard, balloon) -> dict | None:
        """What a new track of this action on ``balloon`` needs (see ``starter``), or None."""
        if not self.fits(balloon) or (self.dynamics and storyboard.scene.dynamics is None):
            return None
        return {} if self.starter is None else self.starter(storyboard, balloon)
