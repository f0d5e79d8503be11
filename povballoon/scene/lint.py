"""Warnings: a valid storyboard that does something its author surely did not mean.

docs/contract.md#warnings.  Each is a located :class:`~povballoon.errors.Diagnostic` whose
message starts with ``warning:``; the command line prints them on stderr as
``FILE:LINE:COL: key.path: warning: …`` and goes on (exit 0), or with
``--strict`` stops with exit 2 before writing anything.  Warnings never change
output: they only read the storyboard and the frames the builder would make.

- a track that starts at or after its balloon has burst (it can change nothing:
  from the burst frame on there is no intact balloon);
- a squash whose press line (from ``indenter.direction`` through the axis point
  at ``indenter.at``; the mirrored finger shares it) misses the skin at the
  track's first frame: no finger touches the balloon, nothing is pressed;
- a track whose start and end values are equal (it changes nothing over its frames);
- a camera key after the storyboard's last frame (the camera never gets there);
- an ``output.adc_bailout`` above a material's ``reflection`` (that reflection is
  never traced);
- a keyframe's ``moduli`` on a balloon with membrane physics and no fill
  track (the membrane reads its stiffness from ``physics``; a keyframe varies
  its ``thickness``), or a
  keyframe's ``thickness`` on a balloon without (only the membrane reads it);
- a join whose valve closes long before its flow settles, or whose flow is over within
  a couple of frames (the conductance is off by a factor the warning names), or whose
  balloons have the same pressure when the valve opens (nothing flows); an inflate
  track after a join that starts from another volume than the join left; a joined
  balloon that bursts by its stretch while the valve is open;
- a decal's ``u``/``v`` box on the side of the balloon away from the camera at frame 1
  (seen mirrored through the skin; ``facing: camera`` is what was meant), or a
  ``facing`` print too large for the skin around it (left bare where it would fold).
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..errors import Diagnostic
from ..storyboard.fields import fmt
from ..storyboard.model import BurstTrack, InflateTrack, JoinTrack, SquashTrack, Storyboard, Track

if TYPE_CHECKING:
    from .build import FrameBuilder

#: the value pair of each kind of track that moves something, and what it is called
VALUE_KEYS = {"puff": ("pressure", "pressure"), "inflate": ("volume", "volume"), "squash": ("depth", "depth"),
              "twist": ("angle", "angle")}

WARNING = "warning: "


def _warn(track: Track, key: str, message: str) -> Diagnostic:
    return Diagnostic(track.loc_of(key), f"{track.path}.{key}" if track.path else key, WARNING + message)


class Lint:
    """What the checks read: the storyboard, and a frame builder made only when a check needs
    the built balloons (``povballoon check`` stays quick: building imports the deformation
    and emission stages, and a sweep imports scipy).  ``make`` makes it (a workspace's
    builder, sharing its stage cache); default: a builder of its own."""

    def __init__(self, storyboard: Storyboard, builder: FrameBuilder | None = None,
                 make: Callable[[], FrameBuilder] | None = None):
        self.storyboard = storyboard
        self._make = make
        if builder is not None:
            self.__dict__["builder"] = builder

    @functools.cached_property
    def builder(self) -> FrameBuilder:
        if self._make is not None:
            return self._make()
        from .build import FrameBuilder

        return FrameBuilder(self.storyboard)


def _tracks(lint: Lint, kind: type | tuple = (Track, JoinTrack)):
    """(track, its balloon) for every track of ``kind`` in the timeline (a join: once per balloon)."""
    balloons = {b.id: b for b in lint.storyboard.balloons}
    for track in lint.storyboard.timeline:
        if isinstance(track, kind):
            yield from ((track, b) for b in balloons.values() if track.acts_on(b.id))


def track_after_burst(lint: Lint) -> list[Diagnostic]:
    """Tracks (other than burst tracks) that start at or after their balloon's burst."""
    out = []
    can_burst = {b.id for b in lint.storyboard.balloons if b.burst_stretch is not None} | {
        t.balloon for t in lint.storyboard.timeline if isinstance(t, BurstTrack)}
    for track, balloon in _tracks(lint):
        if isinstance(track, BurstTrack) or balloon.id not in can_burst:
            continue
        burst = lint.builder.burst_by(balloon, track.first)
        if burst is not None:
            out.append(_warn(track, "frames", (
                f"the {track.action} track starts at frame {track.first}, but balloon '{balloon.id}' "
                f"{burst.describe(balloon.burst_stretch)}: the track changes nothing "
                f"(expected it to start before frame {burst.frame})")))
    return out


def press_misses(lint: Lint) -> list[Diagnostic]:
    """Squash tracks whose finger finds no skin on its press line at the track's first frame
    (the builder's own dents of that frame: no dent, no press)."""
    out = []
    for track, balloon in _tracks(lint, SquashTrack):
        builder = lint.builder
        if builder.burst_by(balloon, track.first) is not None:
            continue                                # the burst warning says it already
        if builder.dents_at(balloon, track.first):
            continue
        ind = track.indenter
        out.append(_warn(track, "indenter", (
            f"the finger's press line misses the skin of balloon '{balloon.id}' at frame {track.first} "
            f"(the line from [{', '.join(fmt(x) for x in ind.direction)}] through the axis point at "
            f"{fmt(ind.at)}), so nothing is pressed (expected a line that crosses the balloon)")))
    return out


def volume_kept_anyway(lint: Lint) -> list[Diagnostic]:
    """``conserve_volume: false`` on a squash of a balloon under membrane physics, whose gas
    keeps its amount whatever the track says."""
    return [_warn(track, "conserve_volume", (
        f"balloon '{balloon.id}' has membrane physics: its gas keeps its amount under the finger "
        "whatever this says, so `conserve_volume: false` changes nothing (expected it left out)"))
        for track, balloon in _tracks(lint, SquashTrack)
        if balloon.physics is not None and not track.conserve_volume]


def constant_tracks(lint: Lint) -> list[Diagnostic]:
    """Tracks whose start and end values are equal."""
    out = []
    for track in lint.storyboard.timeline:
        keys = VALUE_KEYS.get(track.action)
        if keys is None:
            continue
        key, noun = keys
        start, end = getattr(track, key)
        if start == end:
            out.append(_warn(track, key, (
                f"the {track.action} track's {noun} starts and ends at {fmt(start)}: it changes nothing "
                f"over frames {track.first}-{track.last} (expected two different values; "
                "a value holds after its track ends without a track of its own)")))
    return out


#: a join's flow has settled when it has moved this share of the gas it moves by equal pressures;
#: it warns when the valve closes before SETTLED_WARN of it, or when it settles within FAST_FRAMES
SETTLED, SETTLED_WARN, FAST_FRAMES = 0.99, 0.9, 2


def join_flow_timing(lint: Lint) -> list[Diagnostic]:
    """Joins whose conductance makes the flow too slow to settle before the valve closes, or so
    fast that it is over within a couple of frames (a jump, not a flow)."""
    out = []
    fps = lint.storyboard.output.fps
    for track in lint.storyboard.timeline:
        if not isinstance(track, JoinTrack):
            continue
        flow = lint.builder.flow(track)
        if flow.sign == 0:
            a, b = track.balloons
            out.append(_warn(track, "frames", (
                f"balloons '{a}' and '{b}' have the same pressure when the valve opens at frame "
                f"{track.first}: no gas flows, the join changes nothing (expected balloons blown to "
                "different pressures; two equal balloons past their peak balance, unstably, as they are)")))
            continue
        settle = flow.time_to(SETTLED)
        if not math.isfinite(settle):
            continue
        moved = flow.moved(flow.duration) / flow.q[-1]
        c = track.conductance
        if moved < SETTLED_WARN:
            out.append(_warn(track, "conductance", (
                f"the valve closes at frame {track.last} when the flow has moved {moved:.0%} of the gas "
                f"it moves until the pressures are equal (expected a conductance of about "
                f"{c * settle / flow.duration:.3g}, which settles it by then, or a later last frame)")))
        elif settle * fps < FAST_FRAMES:
            out.append(_warn(track, "conductance", (
                f"the flow is over within {FAST_FRAMES} frames of the valve opening at frame {track.first}: "
                f"the balloons jump to their shared state (expected a conductance of about "
                f"{c * settle / (0.8 * flow.duration):.3g}, which settles it near frame "
                f"{track.first + round(0.8 * (track.last - track.first))})")))
    return out


#: an inflate track after a join that starts this far (relative) from the join's end volume jumps
JUMP_TOL = 0.01


def after_join(lint: Lint) -> list[Diagnostic]:
    """Inflate tracks that start, after a join, from another volume than the one the join
    left (the balloon jumps), and joined balloons that burst by their stretch while the valve
    is open (the flow out of a burst balloon is not modelled: the other goes on as if joined)."""
    board = lint.storyboard
    out = []
    for track in board.timeline:
        if not isinstance(track, JoinTrack):
            continue
        for balloon_id in track.balloons:
            balloon = board.balloon(balloon_id)
            if balloon.burst_stretch is not None:
                burst = lint.builder.burst(balloon)
                if burst is not None and track.first <= burst.frame <= track.last:
                    out.append(_warn(track, "frames", (
                        f"balloon '{balloon_id}' {burst.describe(balloon.burst_stretch)}, while the valve "
                        f"is open: the flow out of a burst balloon is not modelled, balloon "
                        f"'{track.balloons[1 - track.balloons.index(balloon_id)]}' goes on as if joined "
                        f"(expected the join to end before frame {burst.frame})")))
            later = [t for t in board.tracks_for(balloon_id) if t.first > track.last]
            following = min(later, key=lambda t: t.first, default=None)
            if not isinstance(following, InflateTrack):
                continue
            left = lint.builder.gas_volume(balloon, track.last)
            start = following.volume[0]
            if abs(start - left) > JUMP_TOL * left:
                out.append(_warn(following, "volume", (
                    f"the inflate track starts from volume {fmt(start)}, but the join (frames "
                    f"{track.first}-{track.last}) leaves balloon '{balloon_id}' at {left:.4g} times its "
                    f"rest volume: it jumps at frame {following.first} (expected volume: [{left:.4g}, …])")))
    return out


def camera_keys_past_the_end(lint: Lint) -> list[Diagnostic]:
    """Camera keys at frames the storyboard does not have."""
    board = lint.storyboard
    frames = board.output.frames
    out = []
    for key in board.camera.keys or ():
        if key.frame > frames:
            out.append(Diagnostic(key.loc_of("frame"), f"{key.path}.frame" if key.path else "frame",
                                  WARNING + f"camera key at frame {key.frame}, after the last frame "
                                  f"({frames}): the camera only heads for it (expected a frame within "
                                  f"1-{frames})"))
    return out


def bailout_hides_reflection(lint: Lint) -> list[Diagnostic]:
    """An ``output.adc_bailout`` above a material's reflection: POV-Ray never traces it."""
    board = lint.storyboard
    limit = board.output.adc_bailout
    if limit is None:
        return []
    scene = board.scene
    named = ([(f"balloon '{b.id}'", b.material) for b in board.balloons]
             + [(f"prop {i}", p.material) for i, p in enumerate(scene.props, start=1)]
             + ([("the floor", scene.floor.material)] if scene.floor is not None else []))
    hidden = [(name, m.reflection) for name, m in named if 0 < m.reflection < limit]
    if not hidden:
        return []
    name, r = min(hidden, key=lambda h: h[1])
    out = board.output
    return [Diagnostic(out.loc_of("adc_bailout"), f"{out.path}.adc_bailout" if out.path else "adc_bailout",
                       WARNING + f"adc_bailout {fmt(limit)} is above the reflection {fmt(r)} of {name}: "
                       "POV-Ray never traces that reflection (expected a value below "
                       f"{fmt(r)}, or null for the automatic one)")]


def unread_keyframe_keys(lint: Lint) -> list[Diagnostic]:
    """``moduli`` under membrane physics (with no fill track, the only stage that still reads
    them there: a squash presses the membrane itself), ``thickness`` without it: keys nothing
    of the balloon reads; one warning per balloon, at the first keyframe that gives the key,
    naming every keyframe that does."""
    out = []
    for balloon in lint.storyboard.balloons:
        if balloon.physics is not None and any(t.action == "fill" for t in lint.storyboard.tracks_for(balloon.id)):
            continue
        key, why = (("moduli", "has membrane physics, which takes its stiffness from physics.shear_modulus, "
                     "and no fill track (expected a keyframe `thickness` to make the rubber "
                     "stiffer or softer there)")
                    if balloon.physics is not None else
                    ("thickness", "has no membrane physics; only the membrane reads a rest thickness "
                     "(expected `physics:` on the balloon, or `moduli` for the atan law)"))
        given = [i for i, kf in enumerate(balloon.keyframes) if key in kf.key_locs]
        if not given:
            continue
        kf = balloon.keyframes[given[0]]              # once per balloon, at the first that gives it
        what = (f"the keyframe's {key} changes nothing" if len(given) == 1 else
                f"the keyframes' {key} change nothing (keyframes {_counted(given)} give them)")
        out.append(Diagnostic(kf.loc_of(key), f"{kf.path}.{key}" if kf.path else key,
                              WARNING + f"{what}: balloon '{balloon.id}' {why}"))
    return out


def _counted(indices: list[int]) -> str:
    """'1, 2 and 4' (keyframe indices as the key paths count them, from 0)."""
    words = [str(i) for i in indices]
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def decal_out_of_sight(lint: Lint) -> list[Diagnostic]:
    """A ``u``/``v`` decal box on the far side of the balloon from the camera (frame 1), and a
    ``facing`` print too large for the skin around it (where it would fold over itself it is
    left bare: look.decal)."""
    from ..look.appearance import decal_extent
    from ..storyboard.timeline import camera_at

    out = []
    camera = np.asarray(camera_at(lint.storyboard, 1).location, dtype=np.float64)
    for balloon in lint.storyboard.balloons:
        decal = balloon.decal
        if decal is None:
            continue
        where = lint.builder.placement(balloon)
        if where is not None:
            # (a sharp crease in the skin turns over a few faces: not the print's size)
            if not where.whole or where.folded > 0.02 * where.faces.sum():
                key = "size" if "size" in decal.key_locs else "facing"
                out.append(Diagnostic(decal.loc_of(key), f"{decal.path}.{key}",
                                      WARNING + f"the print is larger than the skin around it can take: "
                                      f"it is {fmt(where.width)} x {fmt(where.height)}, and where it would "
                                      "run round the balloon and fold back over itself it is left bare "
                                      "(expected a smaller size)"))
            continue
        if (decal.u[1] - decal.u[0]) >= 0.5 or "u" not in decal.key_locs:
            continue                                   # a band round the balloon, or the default
        rest = lint.builder.rest_surface(balloon)
        _, _, centre = decal_extent(rest, decal.u, decal.v)
        from ..geometry.surface import triangulate
        mesh = triangulate(rest)
        i = int(np.argmin(np.linalg.norm(mesh.vertices - centre, axis=1)))
        if mesh.normals[i] @ (camera - centre) < 0:
            out.append(Diagnostic(decal.loc_of("u"), f"{decal.path}.u",
                                  WARNING + "the decal's box lies on the side of the balloon away from the "
                                  "camera, so it is seen mirrored through the skin, or not at all (u runs "
                                  "from section x toward section y whatever order the points are drawn "
                                  "in); `facing: camera` instead of `u`/`v` prints it facing the camera"))
    return out


CHECKS = (track_after_burst, press_misses, volume_kept_anyway, constant_tracks, camera_keys_past_the_end,
          bailout_hides_reflection, unread_keyframe_keys, join_flow_timing, after_join, decal_out_of_sight)


INFO = "info: "


def can_burst(storyboard: Storyboard) -> bool:
    """Some balloon has a burst track or a ``burst_stretch`` (read from the storyboard alone:
    ``check`` of one that cannot burst builds nothing)."""
    return any(b.burst_stretch is not None or any(isinstance(t, BurstTrack) for t in storyboard.tracks_for(b.id))
               for b in storyboard.balloons)


def burst_notes(builder: FrameBuilder) -> list[Diagnostic]:
    """Where each balloon that bursts does so: ``FILE:LINE:COL: key.path: info: balloon 'red'
    bursts at frame 37, …``, at its burst track's ``frame`` or its ``burst_stretch``.  Not
    warnings (nothing is wrong, ``--strict`` lets them be); ``check`` and ``render`` print
    them on stderr.  Finding a stretch burst scans the frames (a membrane's are solved)."""
    out = []
    for balloon in builder.storyboard.balloons:
        burst = builder.burst(balloon)
        if burst is None:
            continue
        if burst.cause == "track":
            track = next(t for t in builder.storyboard.tracks_for(balloon.id) if isinstance(t, BurstTrack))
            loc, path = track.loc_of("frame"), f"{track.path}.frame"
        else:
            loc, path = balloon.loc_of("burst_stretch"), f"{balloon.path}.burst_stretch"
        out.append(Diagnostic(loc, path, INFO + f"balloon '{balloon.id}' {burst.describe(balloon.burst_stretch)}"))
    return out


def lint(source: Storyboard | FrameBuilder,
         make: Callable[[], FrameBuilder] | None = None) -> tuple[list[Diagnostic], FrameBuilder | None]:
    """Every warning of a storyboard (or a frame builder's), sorted by position in the file,
    and the frame builder the checks built balloons with (None when none needed one), so
    the command that goes on to compile or render does not build them again.  ``make``:
    how to make a builder of the storyboard if a check needs one."""
    lint = Lint(source, make=make) if isinstance(source, Storyboard) else Lint(source.storyboard, source)
    found = [d for check in CHECKS for d in check(lint)]
    found.sort(key=lambda d: (d.loc.file, d.loc.line, d.loc.col, d.path, d.message))
    return found, lint.__dict__.get("builder")


def storyboard_warnings(source: Storyboard | FrameBuilder) -> list[Diagnostic]:
    """Every warning of a storyboard (or a frame builder's), sorted by position in the file."""
    return lint(source)[0]
