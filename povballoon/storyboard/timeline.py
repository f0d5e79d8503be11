"""What every track says at frame f — a pure function of (storyboard, frame).

Each action says its part (storyboard/actions/: ``Action.state``); the evolution laws
and the rule of a channel — tracks of one action on one balloon, the most recently
started one speaking, before the first one its start value — are in
``storyboard/actions/base.py``.  A balloon with no fill track is smooth (fill 1) from
frame 1; with no puff track its pressure is 0; with no twist track 0 degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, make_dataclass

from .actions import ACTIONS, LAWS, lerp, progress, speaking
from .actions.squash import Squeeze
from .model import Storyboard

__all__ = ["LAWS", "progress", "lerp", "speaking", "Squeeze", "BalloonState", "balloon_state", "CameraState",
           "camera_at", "camera_spline"]


def _state_class() -> type:
    """``BalloonState``: the frame, then each field each action says (``Action.says``), in the
    order of ``ACTIONS``."""
    said = [f for action in ACTIONS for f in action.says]
    names = [f.name for f in said]
    clash = {n for n in names if names.count(n) > 1} | ({"frame"} & set(names))
    if clash:
        raise TypeError(f"BalloonState fields said twice: {', '.join(sorted(clash))}")
    doc = "\n".join(["Everything the timeline says about one balloon at one frame.", "",
                     "frame:      the frame", *(f"{f.name + ':':11} {f.doc}" for f in said)])
    return make_dataclass("BalloonState", [("frame", int), *((f.name, f.type) for f in said)], frozen=True,
                          namespace={"__doc__": doc, "__module__": __name__})


#: everything the timeline says about one balloon at one frame: ``frame`` and a field for
#: each value an action says (``Action.says``: fill, fill_track, pressure, volume, squeeze,
#: twist, burst_at); a frozen dataclass
BalloonState = _state_class()


def balloon_state(storyboard: Storyboard, balloon_id: str, frame: int) -> BalloonState:
    """Evaluate every track of ``balloon_id`` at ``frame`` (pure): each action's part."""
    tracks = storyboard.tracks_for(balloon_id)
    said: dict = {}
    for action in ACTIONS:
        if action.state is not None:
            said.update(action.state([t for t in tracks if isinstance(t, action.track)], frame))
    return BalloonState(frame, **said)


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
