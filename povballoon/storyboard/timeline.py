"""What every track says at frame f — a pure function of (storyboard, frame).

Evolution laws (thesis 3.2.2) map a track's progress ``fract`` in [0, 1] to the
fraction of its change that has happened:

    linear        P-fract = fract
    acceleration  P-fract = 1 - cos(pi * fract / 2)
    deceleration  P-fract = sin(pi * fract / 2)

A track over frames [first, last] has fract = (f - first) / (last - first),
held at 0 before ``first`` and at 1 after ``last`` (a one-frame track jumps at
``first``).  Tracks of one action on one balloon form a single channel: at
frame f the most recently started track speaks; before the first one starts,
its start value holds.  A balloon with no fill track is smooth (fill 1) from
frame 1; with no puff track its pressure is 0; with no twist track 0 degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .model import (
    BurstTrack, FillTrack, Indenter, InflateTrack, PuffTrack, SquashTrack, Storyboard, Track, TwistTrack,
)

LAWS = {
    "linear": lambda fract: fract,
    "acceleration": lambda fract: 1.0 - math.cos(math.pi * fract / 2.0),
    "deceleration": lambda fract: math.sin(math.pi * fract / 2.0),
}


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


def _speaking(tracks: list[Track], frame: int) -> Track | None:
    """The track of a channel that speaks at ``frame`` (see module docstring)."""
    if not tracks:
        return None
    started = [t for t in tracks if t.first <= frame]
    return max(started, key=lambda t: t.first) if started else min(tracks, key=lambda t: t.first)


@dataclass(frozen=True)
class Squeeze:
    """A finger pressing at one frame: the indenter and how deep it is."""

    indenter: Indenter
    depth: float
    mirror: bool
    track: SquashTrack


@dataclass(frozen=True)
class BalloonState:
    """Everything the timeline says about one balloon at one frame.

    fill:      0 = limp and deflated, 1 = smooth inflated shape
    pressure:  P in [0, 1] (thesis' normalised pressure)
    twist:     degrees, rotation of the top relative to the base
    squeeze:   the finger pressing now, or None
    burst_at:  the frame of an explicit burst track, or None
    fill_track: the fill track speaking now (its seed and creases), or None
    volume:    enclosed gas volume / rest volume (membrane physics; 1 with no inflate track)
    """

    frame: int
    fill: float
    pressure: float
    twist: float
    squeeze: Squeeze | None
    burst_at: int | None
    fill_track: FillTrack | None = None
    volume: float = 1.0


def balloon_state(storyboard: Storyboard, balloon_id: str, frame: int) -> BalloonState:
    """Evaluate every track of ``balloon_id`` at ``frame`` (pure)."""
    tracks = storyboard.tracks_for(balloon_id)
    by_kind = {kind: [t for t in tracks if isinstance(t, kind)]
               for kind in (FillTrack, PuffTrack, InflateTrack, TwistTrack, SquashTrack, BurstTrack)}

    fill_track = _speaking(by_kind[FillTrack], frame)
    fill = 1.0 if fill_track is None else progress(fill_track, frame)

    puff_track = _speaking(by_kind[PuffTrack], frame)
    pressure = 0.0 if puff_track is None else lerp(puff_track.pressure, progress(puff_track, frame))

    inflate_track = _speaking(by_kind[InflateTrack], frame)
    volume = 1.0 if inflate_track is None else lerp(inflate_track.volume, progress(inflate_track, frame))

    twist_track = _speaking(by_kind[TwistTrack], frame)
    twist = 0.0 if twist_track is None else lerp(twist_track.angle, progress(twist_track, frame))

    squash_track = _speaking(by_kind[SquashTrack], frame)
    squeeze = None
    if squash_track is not None and squash_track.indenter is not None:
        squeeze = Squeeze(squash_track.indenter, lerp(squash_track.depth, progress(squash_track, frame)),
                          squash_track.mirror, squash_track)

    bursts = by_kind[BurstTrack]
    burst_at = min(t.first for t in bursts) if bursts else None
    return BalloonState(frame, fill, pressure, twist, squeeze, burst_at, fill_track, volume)


# --- the camera ---------------------------------------------------------------------


#: the field of view a camera spline is held within (degrees)
MIN_ANGLE, MAX_ANGLE = 0.1, 179.0


@dataclass(frozen=True)
class CameraState:
    """Where the camera stands at one frame."""

    location: tuple[float, float, float]
    look_at: tuple[float, float, float]
    angle: float


def camera_at(storyboard: Storyboard, frame: int) -> CameraState:
    """The camera at ``frame``: the still camera, or the move through ``camera.keys``.

    Through the keys' frames f_k, location, look_at and angle are each a cubic
    spline in the frame number, C2 (not-a-knot; two keys: the straight line
    between them, ``CubicSpline``'s own reading of two points).  At a key's
    frame the key's own numbers are returned (not the spline's rounding of
    them), before the first key and after the last the end key holds.  A key's
    ``law`` reads the spline between it and the next key at the law-mapped time
    a + (b - a) law((f - a) / (b - a)) (linear: f itself).
    """
    cam = storyboard.camera
    if cam.keys is None:
        return CameraState(tuple(cam.location), tuple(cam.look_at), float(cam.angle))
    keys = cam.keys
    for k in keys:
        if k.frame == frame:
            return CameraState(tuple(k.location), tuple(k.look_at), float(k.angle))
    if frame <= keys[0].frame or frame >= keys[-1].frame:
        k = keys[0] if frame <= keys[0].frame else keys[-1]
        return CameraState(tuple(k.location), tuple(k.look_at), float(k.angle))
    spline = camera_spline(keys)
    k = next(i for i in range(len(keys) - 1) if keys[i].frame < frame < keys[i + 1].frame)
    a, b = keys[k].frame, keys[k + 1].frame
    v = spline(a + (b - a) * LAWS[keys[k].law]((frame - a) / (b - a)))     # linear: frame itself
    angle = min(max(float(v[6]), MIN_ANGLE), MAX_ANGLE)        # a spline may overshoot between keys
    return CameraState(tuple(float(x) for x in v[:3]), tuple(float(x) for x in v[3:6]), angle)


def camera_spline(keys):
    """The C2 cubic spline (frame -> [location, look_at, angle], 7 numbers) through the keys."""
    import numpy as np
    from scipy.interpolate import CubicSpline

    f = np.array([k.frame for k in keys], dtype=np.float64)
    y = np.array([[*k.location, *k.look_at, k.angle] for k in keys], dtype=np.float64)
    return CubicSpline(f, y, bc_type="not-a-knot", axis=0)
