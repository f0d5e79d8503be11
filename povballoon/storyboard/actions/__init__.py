"""The timeline's actions: one module per action, and in it, everything about the action.

Each module here declares, in one place:

* its **track** — the frozen dataclass the stages read (a :class:`~..model.Track`);
* its **keys** — the :class:`~..fields.Keys` declaration the loader validates with and the
  JSON Schema and docs/reference.md are made from;
* its :class:`~.base.Action` — its editor colour (served to the page by ``/api/actions``),
  what it says at frame f (``says`` and ``state``: its fields of the timeline's
  ``BalloonState``), the value pair its law moves (a track that moves nothing is a
  warning), whether it needs membrane physics (or none), its place in the deformer list
  (``scene/graph.py``: ``DEFORMERS``), its warnings (``lint``) and what a new track
  needs in the editor (``starter``).

:data:`ACTIONS` lists them; the loader (``keys.TRACKS``), the timeline's ``BalloonState``,
the load-time physics check, the warnings and the editor read this list and nothing else,
so **adding an action** is (docs/actions.md):

1. a module here — its track, its keys and its ``Action`` (``twist.py`` is a short one to
   copy, ``burst.py`` a one-frame one);
2. its line below (the import, and its place in :data:`ACTIONS`);
3. what it does, where that belongs: a deformer of the skin is its stage in
   ``scene/graph.py``, its name in ``DEFORMERS`` and its ``FrameBuilder`` method; an input
   of a physics solve is read from the state by that solve's chain.

Other stages import the tracks from here (``from ..storyboard.actions import JoinTrack``);
the ones of the first actions are also importable from ``storyboard.model``.
"""

from __future__ import annotations

from .base import Action, LAWS, lerp, progress, speaking
from .bubble import BUBBLE, BubbleKeys, BubbleTrack
from .burst import BURST, BurstKeys, BurstTrack
from .fill import FILL, FillKeys, FillTrack
from .inflate import INFLATE, InflateKeys, InflateTrack
from .join import JOIN, JoinKeys, JoinTrack
from .lock import LOCK, LockKeys, LockTrack
from .puff import PUFF, PuffKeys, PuffTrack
from .release import RELEASE, ReleaseKeys, ReleaseTrack
from .squash import SQUASH, Indenter, IndenterKeys, SquashKeys, SquashTrack, Squeeze
from .tether import TETHER, TetherKeys, TetherTrack
from .twist import TWIST, TwistKeys, TwistTrack

#: every action of the timeline, in the order the editor lists them
ACTIONS: tuple[Action, ...] = (FILL, PUFF, INFLATE, SQUASH, TWIST, BURST, JOIN, BUBBLE, LOCK, RELEASE, TETHER)
#: their key declarations: the variants of a timeline entry (by its ``action``)
TRACKS = tuple(a.keys for a in ACTIONS)
BY_NAME = {a.name: a for a in ACTIONS}

__all__ = ["ACTIONS", "TRACKS", "BY_NAME", "Action", "LAWS", "lerp", "progress", "speaking",
           "BubbleTrack", "BurstTrack", "FillTrack", "LockTrack", "InflateTrack", "JoinTrack", "PuffTrack",
           "ReleaseTrack", "SquashTrack", "TetherTrack", "TwistTrack", "Indenter", "Squeeze", "BubbleKeys",
           "BurstKeys", "FillKeys", "LockKeys", "InflateKeys", "JoinKeys", "PuffKeys", "ReleaseKeys", "SquashKeys",
           "TetherKeys", "IndenterKeys", "TwistKeys"]
