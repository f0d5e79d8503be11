"""What the editor's page asks, answered by the compiler's own stage functions.

Nothing here models a balloon a second way: a section's curve is
``geometry.splines.closed_section``, the validation messages are the storyboard
loader's, the 3-D mesh at a frame is the :class:`~povballoon.scene.build.FrameBuilder`'s
(sweep, then fill → puff → twist → squash, burst), and the in-page render is
``pipeline.render_frames`` at preview quality (sandboxed POV-Ray, cached by the
content-hash manifest).  So the page cannot disagree with ``make render``.
Every function takes data and returns JSON-ready data.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..scene.build import FrameBuilder
from ..scene.emit import FINGER_COLOR
from ..geometry.splines import closed_section
from ..storyboard.model import Storyboard

__all__ = ["SAMPLES_PER_SPAN", "actions", "section_curve", "sections", "timeline",
           "mesh", "render_preview"]

#: points of the drawn curve per span between two control points
SAMPLES_PER_SPAN = 24


def section_curve(points) -> dict | None:
    """The closed C2 chord-length spline through ``points`` (k, 2), sampled for drawing.

    Returns {"curve": [[x, y], ...] (k * SAMPLES_PER_SPAN + 1 points, closed: the last
    is the first), "span": [i, ...] (the span each sample lies in)}, or None when no
    spline goes through these points (fewer than 3, or two consecutive ones equal —
    the loader says which).
    """
    try:
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.all(np.isfinite(pts)):
            return None
        spline = closed_section(pts)
    except (ValueError, TypeError, ZeroDivisionError):
        return None
    t = section_parameters(spline.x)
    xy = spline(t)
    k = len(pts)
    span = np.minimum(np.arange(len(t)) // SAMPLES_PER_SPAN, k - 1)
    return {"curve": xy.tolist(), "span": span.tolist()}


def section_parameters(knots: np.ndarray) -> np.ndarray:
    """SAMPLES_PER_SPAN equal steps inside every span of the spline, then the closing knot."""
    frac = np.arange(SAMPLES_PER_SPAN) / SAMPLES_PER_SPAN
    t = knots[:-1, None] + np.diff(knots)[:, None] * frac[None, :]
    return np.append(t.ravel(), knots[-1])


def sections(values) -> list[list[dict | None]]:
    """The drawn curve of every keyframe of every balloon in the document's values
    (plain data, so an invalid draft is still drawn); None for a pole or an unusable one."""
    out = []
    balloons = values.get("balloons") if isinstance(values, dict) else None
    for balloon in balloons if isinstance(balloons, list) else []:
        keyframes = balloon.get("keyframes") if isinstance(balloon, dict) else None
        row = []
        for kf in keyframes if isinstance(keyframes, list) else []:
            points = kf.get("points") if isinstance(kf, dict) else None
            row.append(section_curve(points) if isinstance(points, list) else None)
        out.append(row)
    return out


def timeline(storyboard: Storyboard, builder: FrameBuilder) -> dict:
    """Frames, tracks ({balloon, action, first, last}), each balloon's burst frame (None: none
    found in frames 1..scanned[id]) and how far that was looked for."""
    tracks = []
    for track in storyboard.timeline:               # (a one-frame track has first == last)
        balloons = getattr(track, "balloons", None) or (track.balloon,)      # a join acts on two
        tracks.append({"balloon": " + ".join(balloons), "action": track.action,
                       "first": track.first, "last": track.last})
    bursts, scanned = {}, {}
    for balloon in storyboard.balloons:
        # a membrane's burst is told as far as its frames are at hand (solved by the mesh and
        # render requests, or before); solving them all here would hold every edit for as long
        known = builder.known_frames(balloon)
        burst = builder.burst_by(balloon, known)
        bursts[balloon.id] = None if burst is None else burst.frame
        scanned[balloon.id] = known if burst is None else burst.frame
    return {"frames": storyboard.output.frames, "fps": storyboard.output.fps,
            "tracks": tracks, "bursts": bursts, "scanned": scanned}


def actions(storyboard: Storyboard | None = None) -> list[dict]:
    """The timeline's actions as their own declarations say them (``storyboard.actions.ACTIONS``,
    one object each): what the editor's track list, its track form and "+ track" are made from.

    One entry per action, in their order: {"action", "doc", "colour", "schema" (the track's
    JSON Schema object: every key with its description, type, bounds, choices and default),
    "defs" (the schemas it refers to: the squash's indenter), "starters"}.  ``starters``:
    {balloon id: the values of the keys a new track of this action on that balloon must have
    and that have no default (``Action.start``: a finger's radius, side and place from the
    balloon's own size; a join's partner)}; a balloon the action cannot act on (an inflate
    without membrane physics) has none; empty without a valid ``storyboard``.
    """
    from ..storyboard.actions import ACTIONS

    out = []
    for action in ACTIONS:
        defs: dict = {}
        schema = action.keys.json_object(defs)
        starters = {} if storyboard is None else {
            b.id: start for b in storyboard.balloons if (start := action.start(storyboard, b)) is not None}
        out.append({"action": action.name, "doc": action.doc, "colour": action.colour,
                    "schema": schema, "defs": defs, "starters": starters})
    return out


#: decimals of the mesh coordinates sent to the page (1e-5 scene units: far below a pixel)
MESH_DECIMALS = 5


def mesh(builder: FrameBuilder, frame: int) -> dict:
    """Every balloon's deformed, triangulated skin at ``frame`` (POV-Ray coordinates), and
    what the 3-D view draws around it.

    {"frame": f, "balloons": [{"id", "burst": bool, "color": [r, g, b],
    "vertices": [x0, y0, z0, x1, ...], "faces": [a0, b0, c0, ...], "gas"}], "fingers",
    "scene"}; from its burst frame on a balloon's arrays are its flying shreds (an open
    mesh; empty once they are all gone).  ``gas``: a membrane balloon's {"volume" (storyboard
    units³), "volume_ratio" (over the rest shape's), "pressure" (gauge, the units of
    ``shear_modulus``)} at the frame, as ``povballoon report`` gives them (None: not a
    membrane, not blown yet, or burst).  ``fingers``: the squash fingers the frame draws
    (the builder's own list, as the .pov has them): [{"balloon", "centre", "radius",
    "color"}].  ``scene``: :func:`scene_shapes`.
    """
    from ..output.report import report_row

    out = []
    for balloon in builder.storyboard.balloons:
        entry = {"id": balloon.id, "color": list(balloon.material.color), "burst": False, "gas": None}
        if builder.is_burst(balloon, frame):
            entry["burst"] = True
            shreds = builder.shreds(balloon, frame)
            vertices, faces = ((np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)) if shreds is None
                               else (shreds.vertices, shreds.faces))
        else:
            tri = builder.mesh(balloon, frame)
            vertices, faces = tri.vertices, tri.faces
            if balloon.physics is not None and builder.state(balloon, frame).fill >= 1.0:
                row = report_row(builder, balloon, frame)
                entry["gas"] = {"volume": row.volume_ratio * builder.physics(balloon).rest_volume,
                                "volume_ratio": float(row.volume_ratio), "pressure": float(row.pressure)}
        entry["vertices"] = np.round(vertices, MESH_DECIMALS).ravel().tolist()
        entry["faces"] = faces.astype(np.int64).ravel().tolist()
        out.append(entry)
    fingers = [{"balloon": balloon_id, "centre": np.round(dent.centre, MESH_DECIMALS).tolist(),
                "radius": float(dent.radius), "color": list(FINGER_COLOR)}
               for balloon_id, dent in builder.fingers(frame)]
    return {"frame": frame, "balloons": out, "fingers": fingers, "scene": scene_shapes(builder.storyboard)}


def scene_shapes(storyboard: Storyboard) -> dict:
    """The floor and the props as the 3-D view draws them: {"floor": {"height", "color"} or
    None, "props": [{"sphere": {"center", "radius"}} | {"box": {"corner1", "corner2"}} |
    {"cylinder": {"base", "cap", "radius"}} | {"plane": {"normal", "distance"}}, each with
    "color"]} (the storyboard's own values: a still scene)."""
    from dataclasses import fields

    floor = storyboard.scene.floor
    props = []
    for prop in storyboard.scene.props:
        kind = next(k for k in ("sphere", "box", "cylinder", "plane") if getattr(prop, k) is not None)
        value = getattr(prop, kind)
        shape = {f.name: (list(v) if isinstance(v := getattr(value, f.name), tuple) else v)
                 for f in fields(value) if f.compare}            # its own keys, not where it was written
        props.append({kind: shape, "color": list(prop.material.color)})
    return {"floor": None if floor is None else {"height": floor.height, "color": list(floor.material.color)},
            "props": props}


def render_preview(storyboard: Storyboard, work_dir: Path, frame: int,
                   builder: FrameBuilder | None = None) -> dict:
    """Render ``frame`` at preview quality into ``work_dir`` through the normal pipeline.

    Returns {"frame", "seconds", "cached": bool, "png": Path}.  A frame whose scene
    is unchanged since the last render is not rendered again (the manifest cache).
    ``builder``: the storyboard's frame builder, if one is at hand (its membrane solves
    are not repeated).
    """
    from ..pipeline import frame_name, render_frames

    start = time.perf_counter()
    report = render_frames(storyboard, work_dir, [frame], quality="preview", assemble=False,
                           progress="quiet", jobs=1, builder=builder)
    return {"frame": frame, "seconds": time.perf_counter() - start,
            "cached": frame in report.cached, "png": work_dir / frame_name(frame, ".png")}
