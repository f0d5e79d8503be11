"""squash: a finger (a sphere) presses the balloon — the thesis' "inverse dynamics" (3.2.2).

Kinematic on the atan law (deform/squash.py); on a balloon with membrane physics the finger
presses the membrane itself (physics/solver.py: it grips the rubber, the gas keeps its amount);
under ``scene.dynamics`` it is an obstacle moving on its track (physics/motion.py): it pushes
the balloon away unless the hand holds it (docs/dynamics.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fields import Boolean, Entries, Keys, Number, Pair, Section, Vector, fmt, index_path, key_path
from ..model import Node, Track, Vec2, Vec3
from ..yamlloc import YSeq
from .base import Action, RangedTrackKeys, Said, lerp, progress, speaking, tracks_of, warn


@dataclass(frozen=True)
class Indenter(Node):
    radius: float
    direction: Vec3                      # perpendicular to the axis (checked)
    at: float                            # distance along the axis
    show: bool = True                    # draw the finger from the track's first frame on


@dataclass(frozen=True)
class SquashTrack(Track):
    indenter: Indenter | None = None
    depth: Vec2 = (0.0, 0.3)
    mirror: bool = True
    conserve_volume: bool = True         # the rest of the balloon bulges to keep the air's volume
    action = "squash"


class IndenterKeys(Keys, model=Indenter):
    """The finger: a sphere pressing the skin."""

    radius = Number("Radius of the sphere: the extent of the dent.", gt=0)
    direction = Vector("Side the finger comes from, across the axis.", nonzero=True)
    at = Number("Distance along the balloon's axis where the finger presses.")
    show = Boolean("Draw the finger (a matte, skin-coloured sphere; two with `mirror`) from the "
                   "track's first frame on; false presses with an invisible one.")


class SquashKeys(RangedTrackKeys, model=SquashTrack):
    """A finger presses the balloon; the dent spreads and, with `mirror`, is matched opposite.
    On a balloon with `physics` the finger presses the membrane itself (it grips the rubber;
    the gas keeps its amount and the pressure rises); under `scene.dynamics` it moves on its
    track from where it meets the skin at the first frame and pushes the balloon away, unless
    the hand holds it (docs/dynamics.md)."""

    indenter = Section(IndenterKeys, "The finger.", required=True)
    depth = Pair("How far the finger has pushed past the undeformed skin, at the first and "
                 "last frame (0 is just touching).", item=Number(ge=0), names=("d0", "d1"))
    mirror = Boolean("Press an equal dent on the opposite side (force balance).")
    conserve_volume = Boolean("The rest of the balloon bulges so the air inside keeps its volume "
                              "(within 2%); false leaves the dents' volume lost, as in the thesis. "
                              "Under `physics` the gas always keeps its amount.")


@dataclass(frozen=True)
class Squeeze:
    """A finger pressing at one frame: the indenter and how deep it is."""

    indenter: Indenter
    depth: float
    mirror: bool
    track: SquashTrack


def state(tracks: list[SquashTrack], frame: int) -> dict:
    """squeeze: the finger pressing now (a :class:`Squeeze`), or None."""
    track = speaking(tracks, frame)
    if track is None or track.indenter is None:
        return {"squeeze": None}
    return {"squeeze": Squeeze(track.indenter, lerp(track.depth, progress(track, frame)), track.mirror, track)}


def press_misses(lint) -> list:
    """Squash tracks whose finger finds no skin on its press line at the track's first frame
    (the builder's own dents of that frame: no dent, no press)."""
    out = []
    for track, balloon in tracks_of(lint, SquashTrack):
        builder = lint.builder
        if builder.burst_by(balloon, track.first) is not None:
            continue                                # the burst warning says it already
        if builder.moves(balloon) and builder.known_frames(balloon) < track.first:
            continue                                # under dynamics: told from frames integrated, never integrated to tell
        if builder.dents_at(balloon, track.first):
            continue
        ind = track.indenter
        out.append(warn(track, "indenter", (
            f"the finger's press line misses the skin of balloon '{balloon.id}' at frame {track.first} "
            f"(the line from [{', '.join(fmt(x) for x in ind.direction)}] through the axis point at "
            f"{fmt(ind.at)}), so nothing is pressed (expected a line that crosses the balloon)")))
    return out


def volume_kept_anyway(lint) -> list:
    """``conserve_volume: false`` on a squash of a balloon under membrane physics, whose gas
    keeps its amount whatever the track says."""
    return [warn(track, "conserve_volume", (
        f"balloon '{balloon.id}' has membrane physics: its gas keeps its amount under the finger "
        "whatever this says, so `conserve_volume: false` changes nothing (expected it left out)"))
        for track, balloon in tracks_of(lint, SquashTrack)
        if balloon.physics is not None and not track.conserve_volume]


#: an indenter direction within asin(PARALLEL_SIN) ~ 2.9 degrees of the axis is "parallel"
PARALLEL_SIN = 0.05


def check(e: Entries, track_path: str, balloon: str, balloon_path: str) -> None:
    """The loader's check of a squash against its balloon (storyboard/checks.py): the finger
    must come from across the axis and press where the balloon is."""
    ctx = e.ctx
    path = key_path(track_path, "indenter")
    direction = ctx.value(path, "direction")
    axis = ctx.value(key_path(balloon_path, "axis"), "direction")
    spine_points = ctx.value(key_path(balloon_path, "axis"), "points")
    if spine_points is not None:             # a curved spine: across its tangent at ``at``
        from ...geometry.spine import Spine
        at = ctx.value(path, "at")
        try:
            axis = None if at is None else Spine(spine_points).frames(float(at))[1]
        except ValueError:                   # coincident points: reported at the axis
            axis = None
    if direction is not None and axis is not None:
        a, d = np.asarray(axis, dtype=float), np.asarray(direction, dtype=float)
        sin = np.linalg.norm(np.cross(a, d)) / (np.linalg.norm(a) * np.linalg.norm(d))
        if sin < PARALLEL_SIN:
            e.error(None, f"nearly parallel to the axis of balloon '{balloon}' "
                          "(expected a direction across the axis)",
                    loc=ctx.entries[path].loc("direction"), path=key_path(path, "direction"))
    at = ctx.value(path, "at")
    keyframes = ctx.entries[balloon_path].nodes.get("keyframes") if balloon_path in ctx.entries else None
    if at is None or not isinstance(keyframes, YSeq) or not keyframes.items:
        return
    kf = key_path(balloon_path, "keyframes")
    lo = ctx.value(index_path(kf, 0), "at")
    hi = ctx.value(index_path(kf, len(keyframes.items) - 1), "at")
    if lo is not None and hi is not None and lo < hi and not lo <= at <= hi:
        e.error(None, f"outside balloon '{balloon}' (expected within [{fmt(lo)}, {fmt(hi)}] "
                      "along its axis)",
                loc=ctx.entries[path].loc("at"), path=key_path(path, "at"))


def starter(storyboard, balloon) -> dict:
    """A finger for a new squash (the editor's "+ track"): at the middle of the balloon's
    keyframes, a third of its widest section's radius, coming from the camera's side across
    the axis there."""
    from ...geometry.sweep import axis_frame, spine_of

    ats = [k.at for k in balloon.keyframes]
    at = ats[0] + 0.5 * (ats[-1] - ats[0])
    reach = max((float(np.max(np.hypot(k.points[:, 0], k.points[:, 1])))
                 for k in balloon.keyframes if k.points is not None), default=0.3)
    spine = spine_of(balloon.axis)
    if spine is None:
        frame = axis_frame(balloon.axis)
        tangent, centre = frame[:3, 2], frame[:3, 3] + at * frame[:3, 2]
    else:
        centre, tangent = (v.reshape(3) for v in spine.frames(at)[:2])
    towards = np.asarray(storyboard.camera.location, dtype=np.float64) - centre
    across = towards - np.dot(towards, tangent) * tangent
    if np.linalg.norm(across) < 1e-6 * max(1.0, np.linalg.norm(towards)):   # the camera on the axis
        across = np.cross(tangent, [0.0, 0.0, 1.0] if abs(tangent[2]) < 0.9 else [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    return {"indenter": {"radius": _round(reach / 3), "direction": [_round(c) for c in across], "at": _round(at)}}


def _round(x: float) -> float:
    return float(f"{float(x):.3g}")


SQUASH = Action("squash", SquashTrack, SquashKeys, colour="#90caf9", state=state, moves="depth",
                deformer="squash", lint=(press_misses, volume_kept_anyway), starter=starter, check=check,
                says=(Said("squeeze", Squeeze | None, "the finger pressing now, or None"),))
