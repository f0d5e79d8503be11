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

import shlex
import time
from pathlib import Path

import numpy as np

from ..scene.build import FrameBuilder
from ..scene.emit import FINGER_COLOR
from ..geometry.splines import closed_section
from ..errors import EditError
from ..storyboard.model import Storyboard

__all__ = ["SAMPLES_PER_SPAN", "actions", "section_curve", "sections", "timeline", "twists",
           "mesh", "design_origin", "find_target", "design_target", "render_preview"]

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
            "tracks": tracks, "bursts": bursts, "scanned": scanned, "modelling": twists(storyboard)}


def twists(storyboard: Storyboard) -> list[dict]:
    """Every modelling balloon's joints and locks as its timeline schedules them (no solve: what
    the editor's tube strip draws at any frame).

    One entry per modelling balloon: {"balloon", "length", "diameter", "joints": [{"track" (its
    index in ``timeline``), "at", "first", "last", "turns", "shut" (the frame its twist is shut
    at, None: too few turns to hold), "open" (the frame the gas has pushed such a twist open
    by, else None)}] from the neck (by ``at``), "locks": [{"track", "first", "last", "joints"
    (as written), "pair" (the two joints it brings together, indices into "joints"; None
    where fewer twists are shut when it starts: the solve's located error), "shut" (how many
    are), "turned" ([first, last]: the frames its loop is turned across the chain after it, None
    for a lock whose loop is not of two bubbles)}]}.  The rules are the solve's
    (physics/twisting.py): a lock's joints count from the neck among the twists shut before its
    first frame; a loop of two bubbles is turned across after its lock.
    """
    from ..storyboard.actions import BubbleTrack, LockTrack
    from ..storyboard.actions.bubble import UNWIND_FRAMES, shut_frame
    from ..storyboard.actions.lock import shut_before, turned

    out = []
    for balloon in storyboard.balloons:
        if balloon.modelling is None:
            continue
        mine = storyboard.tracks_for(balloon.id)
        bubbles = sorted((t for t in mine if isinstance(t, BubbleTrack)), key=lambda t: t.at)
        joints = []
        for t in bubbles:
            shut = shut_frame(t)
            joints.append({"track": storyboard.timeline.index(t), "at": t.at, "first": t.first, "last": t.last,
                           "turns": t.turns, "shut": shut, "open": None if shut is not None else t.last + UNWIND_FRAMES})
        locks = []
        for lock in (t for t in mine if isinstance(t, LockTrack)):
            shut = shut_before(lock, bubbles)
            i, j = lock.joints
            turn = turned(lock)
            locks.append({"track": storyboard.timeline.index(lock), "first": lock.first, "last": lock.last,
                          "joints": [i, j], "pair": [shut[i - 1], shut[j - 1]] if j <= len(shut) else None,
                          "shut": len(shut), "turned": None if turn is None else list(turn)})
        out.append({"balloon": balloon.id, "length": balloon.modelling.length,
                    "diameter": balloon.modelling.diameter, "joints": joints, "locks": locks})
    return out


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
    membrane, not blown yet, or burst); a modelling balloon's also has "chambers": [{"pressure",
    "volume_ratio"}] of each sealed chamber from the neck.  ``fingers``: the squash fingers the frame draws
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
                rest_volume = (builder.twisted(balloon) if balloon.modelling is not None
                               else builder.physics(balloon)).rest_volume
                entry["gas"] = {"volume": row.volume_ratio * rest_volume,
                                "volume_ratio": float(row.volume_ratio), "pressure": float(row.pressure)}
                if row.chambers is not None:
                    entry["gas"]["chambers"] = [{"pressure": float(p), "volume_ratio": float(v)}
                                                for p, v in row.chambers]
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


# --- inverse design: the target beside the designed balloon --------------------------

#: how the header `povballoon design` writes on top of a designed storyboard begins
#: (design/command.py): "# Designed by `povballoon design TARGET --balloon ID --ratio R -o OUT`:"
DESIGNED_BY = "Designed by `povballoon design "


def design_origin(text: str) -> dict | None:
    """What a designed storyboard was designed from, read from the header comment
    `povballoon design` writes on top of it: {"target": TARGET as the command was given it,
    "balloon": ID, "ratio": R}; None when ``text`` does not start with that header."""
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        if not line.startswith("#"):                # past the comments on top
            return None
        comment = line.lstrip("#").strip()
        if comment.startswith(DESIGNED_BY) and "`" in comment[len(DESIGNED_BY):]:
            args = comment[len(DESIGNED_BY):].split("`", 1)[0]
            try:
                words = shlex.split(args)
            except ValueError:
                return None
            named = dict(zip(words[1::2], words[2::2])) if words else {}
            if not words or "--balloon" not in named:
                return None
            try:
                ratio = float(named["--ratio"]) if "--ratio" in named else None
            except ValueError:
                ratio = None
            return {"target": words[0], "balloon": named["--balloon"], "ratio": ratio}
    return None


def find_target(written: str, storyboard_file: Path) -> Path | None:
    """The target file of a designed storyboard (``written`` as `povballoon design` was given
    it, relative to the folder that command ran in, which the header does not say): tried
    beside the designed storyboard, from the current folder, then by its name beside the
    designed storyboard; None when none of them is a file."""
    given = Path(written).expanduser()
    here = Path(storyboard_file).resolve().parent
    for path in ([given] if given.is_absolute() else [here / given, Path.cwd() / given]) + [here / given.name]:
        if path.is_file():
            return path.resolve()
    return None


#: the gap between the designed balloon and the target drawn beside it, as a share of the wider
BESIDE_GAP = 0.15


def design_target(builder: FrameBuilder, target_file: Path, balloon_id: str, shown_as: str | None = None) -> dict:
    """The target of balloon ``balloon_id`` (the balloon of that id in the storyboard at
    ``target_file``, drawn as it should look inflated) and how the designed balloon's last
    frame matches it, the way `povballoon design` measures it.

    {"target": its file (``shown_as``, else its path), "balloon", "frame" (the last),
    "vertices", "faces" (the target's swept skin, POV-Ray coordinates, as :func:`mesh`
    sends a skin), "color" (the target's material), "beside" (the offset [x, y, z] that
    puts it beside the designed balloon as the camera sees that frame: along the camera's
    right, past the balloon by ``BESIDE_GAP`` of the wider), "camera" ({"location", "look_at"}
    at that frame: the page looks along it), "match": {"rms", "max" (shares
    of the target's bounding-box diagonal, both ways: design/command.py ``compare``),
    "worst" (the target point missed most), "limits": [rms, max] (what `povballoon design`
    accepts), "within": bool}}.  Solves the designed membrane up to its last frame (once:
    the stage cache keeps it).  Raises EditError (no such balloon, no physics) and the
    target's StoryboardError (it does not load)."""
    from ..design.command import ACCEPT_MAX, ACCEPT_RMS, compare
    from ..design.inverse import target_surface
    from ..storyboard import load
    from ..storyboard.timeline import camera_at

    board = builder.storyboard
    designed = next((b for b in board.balloons if b.id == balloon_id), None)
    if designed is None:
        raise EditError(f"no balloon '{balloon_id}' in the storyboard (the design's --balloon)")
    if designed.physics is None:
        raise EditError(f"balloon '{balloon_id}' has no physics: a designed balloon is a membrane")
    target_board = load(target_file)
    target = next((b for b in target_board.balloons if b.id == balloon_id), None)
    if target is None:
        raise EditError(f"{shown_as or target_file}: no balloon '{balloon_id}' (the design's --balloon)")
    last = board.output.frames
    surface = target_surface(target)
    state = builder.equilibrium(designed, last)
    match = compare(state.x, builder.physics(designed).membrane.faces, surface)
    skin = builder.mesh(designed, last).vertices
    camera = camera_at(board, last)
    forward = np.subtract(camera.look_at, camera.location, dtype=np.float64)
    right = np.cross([0.0, 1.0, 0.0], forward)             # left-handed, y up: the screen's right
    if np.linalg.norm(right) < 1e-9 * max(1.0, np.linalg.norm(forward)):   # looking straight up or down
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    ours, theirs = skin @ right, surface.vertices @ right
    gap = BESIDE_GAP * max(np.ptp(ours), np.ptp(theirs))
    beside = right * (ours.max() + gap - theirs.min())
    return {"target": shown_as or str(target_file), "balloon": balloon_id, "frame": last,
            "vertices": np.round(surface.vertices, MESH_DECIMALS).ravel().tolist(),
            "faces": surface.faces.astype(np.int64).ravel().tolist(),
            "color": list(target.material.color),
            "beside": np.round(beside, MESH_DECIMALS).tolist(),
            "camera": {"location": list(camera.location), "look_at": list(camera.look_at)},
            "match": {"rms": match.rms, "max": match.max, "worst": np.round(match.worst, MESH_DECIMALS).tolist(),
                      "limits": [ACCEPT_RMS, ACCEPT_MAX],
                      "within": bool(match.rms <= ACCEPT_RMS and match.max <= ACCEPT_MAX)}}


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
