"""Semantic checks of a storyboard that no single key can make.

Numeric checks of a cross-section (pure numpy/scipy, no storyboard objects) and
the storyboard-wide checks of the timeline against the balloons and the output.
The declarations in ``keys.py`` call them from their ``check`` hooks; every
problem is reported located, none stops the others.

Tolerances live here, in one place.
"""

from __future__ import annotations

import difflib
import math
import re
from typing import Iterator

import numpy as np

from ..geometry.splines import chord_parameters, closed_section
from .fields import Entries, Identifier, fmt, index_path, key_path, suggest
from .actions import BY_NAME
from .model import SquashTrack
from .yamlloc import YMap, YScalar, YSeq

#: two control points closer than this, relative to the section's size, coincide
COINCIDENT_TOL = 1e-9
#: control points whose spread across their main line is below this (relative) are collinear
COLLINEAR_TOL = 1e-9
#: samples per spline span for the self-intersection test, and the cap on the total
SAMPLES_PER_SPAN = 32
MAX_SAMPLES = 2048


# --- cross-sections -----------------------------------------------------------


def closed_spline_samples(points: np.ndarray, per_span: int) -> np.ndarray:
    """Dense samples of the closed cross-section curve through ``points``.

    points: (k, 2) float, k >= 3, no two consecutive equal.
    Returns (k * per_span, 2) float: ``per_span`` samples per span, uniform in
    the spline parameter, starting at each control point.

    The curve is the periodic C2 cubic spline on cumulative chord length
    (thesis eq. 4-3 is exactly this spline, docs/contract.md#shape).
    """
    t = chord_parameters(points)                                   # (k + 1,)
    chords = np.diff(t)                                            # (k,)
    s = (t[:-1, None] + chords[:, None] * (np.arange(per_span) / per_span)).ravel()
    return closed_section(points)(s)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def first_crossing(polygon: np.ndarray, block: int = 512) -> np.ndarray | None:
    """Where the closed polygon first crosses itself, or None.

    polygon: (n, 2) float, edges q[j] -> q[(j + 1) % n].  Every pair of
    non-adjacent edges is considered, vectorised ``block`` edges against all at
    a time: first their bounding boxes (cheap, (block, n) booleans), then, for
    the few pairs whose boxes overlap, the orientation test -- edges AB and CD
    cross properly when C, D lie on opposite sides of AB and A, B on opposite
    sides of CD:
        d1 d2 < 0  and  d3 d4 < 0,   d1 = (B-A) x (C-A), d2 = (B-A) x (D-A),
                                     d3 = (D-C) x (A-C), d4 = (D-C) x (B-C);
    they meet at A + s (B - A), s = d3 / (d3 - d4).  Returns that point for the
    first crossing in edge order (deterministic).
    """
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    n = len(a)
    lo, hi = np.minimum(a, b), np.maximum(a, b)                    # (n, 2) edge boxes
    j = np.arange(n)
    for start in range(0, n, block):
        i = np.arange(start, min(start + block, n))
        overlap = ((lo[i, None, 0] <= hi[None, :, 0]) & (lo[None, :, 0] <= hi[i, None, 0])
                   & (lo[i, None, 1] <= hi[None, :, 1]) & (lo[None, :, 1] <= hi[i, None, 1]))
        overlap &= j[None, :] > i[:, None] + 1                      # each pair once, not adjacent
        if start == 0:
            overlap[0, n - 1] = False                              # the closing edge meets edge 0
        r, c = np.nonzero(overlap)                                 # row-major: edge order
        if not len(r):
            continue
        A, B, C, D = a[i[r]], b[i[r]], a[c], b[c]                   # (p, 2) each
        d1, d2 = _cross(B - A, C - A), _cross(B - A, D - A)
        d3, d4 = _cross(D - C, A - C), _cross(D - C, B - C)
        hit = np.flatnonzero((d1 * d2 < 0) & (d3 * d4 < 0))
        if len(hit):
            h = hit[0]
            return A[h] + d3[h] / (d3[h] - d4[h]) * (B[h] - A[h])
    return None


def _coord(x: float, scale: float) -> str:
    decimals = max(2, 1 - math.floor(math.log10(scale))) if scale > 0 else 2
    text = f"{x:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def section_problems(points: np.ndarray) -> Iterator[tuple[int | None, str]]:
    """Problems of one keyframe's control points, as (point index or None, message).

    points: (k, 2) float, k >= 3.  Checks, in order (a failing check stops the
    later ones, which would be meaningless): coincident points (any two),
    collinear points (no area), a self-crossing closed spline.
    """
    k = len(points)
    scale = float(np.max(np.abs(points))) or 1.0
    dist = np.linalg.norm(points[:, None, :] - points[None, :, :], axis=-1)   # (k, k)
    close = np.triu(dist <= COINCIDENT_TOL * scale, k=1)
    if close.any():
        for jj in np.flatnonzero(close.any(axis=0)):
            ii = int(np.flatnonzero(close[:, jj])[0])
            x, y = points[jj]
            hint = " (the curve closes by itself: do not repeat the first point)" \
                if ii == 0 and jj == k - 1 else ""
            yield int(jj), f"coincides with points[{ii}] at ({fmt(x)}, {fmt(y)}){hint}"
        return
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if spread[-1] <= COLLINEAR_TOL * scale:
        yield None, "cross-section has no area (the points are collinear)"
        return
    per_span = max(1, min(SAMPLES_PER_SPAN, MAX_SAMPLES // k))
    hit = first_crossing(closed_spline_samples(points, per_span))
    if hit is not None:
        yield None, (f"cross-section crosses itself near "
                     f"({_coord(hit[0], scale)}, {_coord(hit[1], scale)})")


# --- the storyboard as a whole ---------------------------------------------------


def _written_ids(balloons_node) -> list[tuple[int, str, YScalar]]:
    """(index, id, node) of every balloon id written as a string, valid or not."""
    out = []
    if isinstance(balloons_node, YSeq):
        for i, item in enumerate(balloons_node.items):
            node = item.get("id") if isinstance(item, YMap) else None
            if isinstance(node, YScalar) and isinstance(node.value, str):
                out.append((i, node.value, node))
    return out


def check_storyboard(e: Entries) -> None:
    """Checks across balloons, output and timeline (the top-level mapping's hook).

    They read key values through ``ctx.value`` and balloon ids as written, so
    an error elsewhere in a balloon or a track hides none of these.
    """
    ctx = e.ctx
    ids: dict[str, int] = {}
    for i, name, node in _written_ids(e.nodes.get("balloons")):
        if name in ids:
            e.error(None, f"duplicate id '{name}' (first at balloons[{ids[name]}])",
                    loc=node.loc, path=key_path(index_path("balloons", i), "id"))
        else:
            ids[name] = i
    frames = ctx.value("output", "frames")
    timeline = e.nodes.get("timeline")
    earlier: dict[tuple[str, str], list[tuple[int, int, int]]] = {}
    for i in range(len(timeline.items) if isinstance(timeline, YSeq) else 0):
        path = index_path("timeline", i)
        t = ctx.entries.get(path)
        if t is None:                               # not a mapping, or no valid action
            continue
        declared = BY_NAME[t.keys.model.action]
        action = declared.name
        balloon = ctx.value(path, "balloon")
        if balloon is not None and ids and balloon not in ids:
            e.error(None, _unknown_balloon(balloon, ids), loc=t.loc("balloon"), path=key_path(path, "balloon"))
        if declared.dynamics and not _has_dynamics(e):
            e.error(None, f"a {action} track needs `scene.dynamics` (expected a `dynamics:` section in "
                          "`scene`: without it nothing moves by itself)", loc=t.loc("action"),
                    path=key_path(path, "action"))
        elif balloon in ids and declared.modelling and not _has_modelling(e, index_path("balloons", ids[balloon])):
            e.error(None, f"balloon '{balloon}' is not a modelling balloon (expected `modelling:` on the balloon: "
                          f"only a modelling balloon is twisted into bubbles)",
                    loc=t.loc("action"), path=key_path(path, "action"))
        elif balloon in ids and declared.physics is not None:
            _check_physics(e, t, path, declared, balloon, index_path("balloons", ids[balloon]))
        one_frame = declared.one_frame
        key = "frame" if one_frame else "frames"
        span = ctx.value(path, key)
        if span is None:
            continue
        first, last = (span, span) if one_frame else span
        if frames is not None and last > frames:
            got = fmt(first) if one_frame else f"[{first}, {last}]"
            e.error(None, f"must be within the output's frames [1, {frames}] (got {got})",
                    loc=t.loc(key), path=key_path(path, key))
        if balloon is None:
            continue
        same = earlier.setdefault((balloon, action), [])
        if declared.once and same:
            e.error(None, f"second {action} track for balloon '{balloon}' "
                          f"(expected one; the first is timeline[{same[0][0]}])",
                    loc=t.node.loc, path=path)
        elif same:
            clash = next(((j, a, b) for j, a, b in same if first <= b and a <= last), None)
            if clash is not None:
                j, a, b = clash
                e.error(None, f"overlaps timeline[{j}], another {action} track of balloon "
                              f"'{balloon}' (frames [{a}, {b}])",
                        loc=t.loc(key), path=key_path(path, key))
        same.append((i, first, last))
        if declared.check is not None and balloon in ids:      # the action's own (its module's)
            declared.check(e, path, balloon, index_path("balloons", ids[balloon]))
    if ids:
        _check_joins(e, ids)


def _unknown_balloon(balloon: str, ids: dict[str, int]) -> str:
    """``unknown balloon 'x' (did you mean ...)``: suggests only valid ids (an invalid one is
    reported at the balloon)."""
    valid = [i for i in ids if re.fullmatch(Identifier.PATTERN, i)]
    near_valid = difflib.get_close_matches(balloon, valid, n=1, cutoff=0.6)
    near_invalid = difflib.get_close_matches(balloon, [i for i in ids if i not in valid], n=1, cutoff=0.6)
    if near_valid or (valid and not near_invalid):
        hint = suggest(balloon, valid)
    elif near_invalid:
        hint = (f" (did you mean {near_invalid[0]!r}? that id is invalid: "
                f"see balloons[{ids[near_invalid[0]]}].id)")
    else:
        hint = " (expected the id of a balloon)"
    return f"unknown balloon {balloon!r}" + hint


def _check_physics(e: Entries, t, path: str, action, balloon: str, balloon_path: str) -> None:
    """An action only for a balloon with membrane physics (``Action.physics`` True: `inflate`)
    or only for one without (False: `puff`, the atan law), on the other kind of balloon."""
    physics = _has_physics(e, balloon_path)
    if action.physics and not physics:
        e.error(None, f"balloon '{balloon}' has no physics (expected `physics:` on the balloon, "
                      f"or {action.instead})", loc=t.loc("action"), path=key_path(path, "action"))
    elif not action.physics and physics:
        e.error(None, f"balloon '{balloon}' has membrane physics (expected {action.instead})",
                loc=t.loc("action"), path=key_path(path, "action"))


def _has_modelling(e: Entries, balloon_path: str) -> bool:
    """The balloon at ``balloon_path`` has a ``modelling:`` mapping written (valid or not)."""
    entries = e.ctx.entries.get(balloon_path)
    node = entries.nodes.get("modelling") if entries is not None else None
    return node is not None and not (isinstance(node, YScalar) and node.value is None)


def _has_dynamics(e: Entries) -> bool:
    """The storyboard has a ``scene.dynamics`` mapping written (valid or not)."""
    scene = e.ctx.entries.get("scene")
    node = scene.nodes.get("dynamics") if scene is not None else None
    return node is not None and not (isinstance(node, YScalar) and node.value is None)


def _has_physics(e: Entries, balloon_path: str) -> bool:
    """The balloon at ``balloon_path`` has a ``physics:`` mapping written (valid or not)."""
    entries = e.ctx.entries.get(balloon_path)
    node = entries.nodes.get("physics") if entries is not None else None
    return node is not None and not (isinstance(node, YScalar) and node.value is None)


#: tracks whose gas or shape a join's flow cannot share frames with (a burst: the flow into a
#: burst balloon is not modelled)
JOIN_EXCLUSIVE = ("inflate", "fill", "burst", "join")


def _check_joins(e: Entries, ids: dict[str, int]) -> None:
    """Join tracks: two different known balloons, both with physics, and over the join's frames
    no inflate, fill, burst or other join track on either (reported at the later track)."""
    ctx = e.ctx
    timeline = e.nodes.get("timeline")
    spans = []                                  # (index, action, balloons, first, last)
    for i in range(len(timeline.items) if isinstance(timeline, YSeq) else 0):
        path = index_path("timeline", i)
        t = ctx.entries.get(path)
        if t is None or t.keys.model.action not in JOIN_EXCLUSIVE:
            continue
        action = t.keys.model.action
        key = "frame" if action == "burst" else "frames"
        span = ctx.value(path, key)
        if action == "join":
            names = ctx.value(path, "balloons")
            if names is not None:
                _check_join_balloons(e, t, path, names, ids)
        else:
            balloon = ctx.value(path, "balloon")
            names = None if balloon is None else (balloon,)
        if span is None or names is None:
            continue
        first, last = (span, span) if action == "burst" else span
        for j, other, other_names, a, b in spans:
            shared = [n for n in names if n in other_names]
            if not shared or not (first <= b and a <= last) or "join" not in (action, other):
                continue
            if action == "join" and other == "join":
                what = f"another join of balloon '{shared[0]}'"
            elif other == "join":
                what = f"the join of balloons '{other_names[0]}' and '{other_names[1]}'"
            else:
                what = f"{'a' if other != 'inflate' else 'an'} {other} track of balloon '{shared[0]}'"
            span_text = f"frame {a}" if other == "burst" else f"frames [{a}, {b}]"
            e.error(None, f"overlaps timeline[{j}], {what} ({span_text}): {JOIN_CLASH[action, other]}",
                    loc=t.loc(key), path=key_path(path, key))
            break
        spans.append((i, action, names, first, last))


#: why a track cannot share frames with a join, by (this track's action, the earlier one's)
JOIN_CLASH = {
    **{("join", other): reason for other, reason in (
        ("inflate", "while the valve is open the flow sets the gas (expected the join to start after "
                    "the inflate track ends)"),
        ("fill", "a limp balloon holds no gas to push (expected the join to start after the fill track ends)"),
        ("burst", "the flow out of a burst balloon is not modelled (expected the join to end before the "
                  "burst)"),
        ("join", "a balloon is joined to one other at a time (expected the joins one after the other)"))},
    ("inflate", "join"): ("while the valve is open the flow sets the gas (expected the inflate track "
                          "outside the join's frames)"),
    ("fill", "join"): "a limp balloon holds no gas to push (expected the fill track before the join)",
    ("burst", "join"): "the flow out of a burst balloon is not modelled (expected the burst after the join)",
}


def _check_join_balloons(e: Entries, t: Entries, path: str, names: tuple, ids: dict[str, int]) -> None:
    """Each of a join's ``balloons`` (the track's entries ``t`` at ``path``) is another known
    balloon with physics; reported at the id."""
    items = t.nodes["balloons"].items
    for k, name in enumerate(names):
        at, item_path = items[k].loc, index_path(key_path(path, "balloons"), k)
        if k == 1 and name == names[0]:
            e.error(None, "the same balloon as balloons[0] (expected two different balloons)",
                    loc=at, path=item_path)
        elif name not in ids:
            e.error(None, _unknown_balloon(name, ids), loc=at, path=item_path)
        elif not _has_physics(e, index_path("balloons", ids[name])):
            e.error(None, f"balloon '{name}' has no physics (expected `physics:` on both balloons of a "
                          "join: the gas flows between their membranes' pressures)", loc=at, path=item_path)


# --- geometry of the built storyboard -------------------------------------------------

#: resolution of the coarse rest skin the squash-depth check measures
DEPTH_CHECK_AROUND, DEPTH_CHECK_ALONG = 64, 64


def _skin_reach(balloon, at: float) -> tuple[float, float] | None:
    """(largest distance of the rest skin from the axis at ``at``, widest extent
    across the axis there) on a coarse sweep; None when ``at`` is beyond the rings."""
    import dataclasses

    from ..geometry.sweep import spine_of, sweep

    res = balloon.resolution
    coarse = dataclasses.replace(balloon, resolution=dataclasses.replace(
        res, around=min(res.around, DEPTH_CHECK_AROUND),
        along=max(len(balloon.keyframes), min(res.along, DEPTH_CHECK_ALONG))))
    skin = sweep(coarse)
    rings = skin.rings                                           # (R, A, 3)
    if skin.spine_s is not None:                                 # a curved spine: the sweep's own s
        s = skin.spine_s[1:-1].reshape(rings.shape[:2])
        local = spine_of(balloon.axis).from_world(rings.reshape(-1, 3), s.ravel())
        radial = np.hypot(local[:, 0], local[:, 1]).reshape(s.shape)
    else:
        base = np.asarray(balloon.axis.base, dtype=float)
        d = np.asarray(balloon.axis.direction, dtype=float)
        d = d / np.linalg.norm(d)
        rel = rings - base
        s = rel @ d                                              # (R, A) along the axis
        radial = np.linalg.norm(rel - s[..., None] * d, axis=-1)  # (R, A) from the axis
    ring_s = s.mean(axis=1)
    order = np.argsort(ring_s, kind="stable")
    ring_s, ring_reach = ring_s[order], radial.max(axis=1)[order]
    if not ring_s[0] <= at <= ring_s[-1]:
        return None
    # the ring's farthest point from the axis, over all directions (any twist),
    # interpolated between the rings either side of ``at``
    reach = float(np.interp(at, ring_s, ring_reach))
    return reach, 2.0 * reach


def _spine_fold(balloon):
    """A located problem where a curved spine folds the balloon's rest skin onto itself, or None."""
    if balloon.axis.points is None:
        return None
    import dataclasses

    from ..errors import Diagnostic
    from ..geometry.spine import fold_problem
    from ..geometry.sweep import spine_of, sweep

    res = balloon.resolution
    coarse = dataclasses.replace(balloon, resolution=dataclasses.replace(
        res, around=min(res.around, DEPTH_CHECK_AROUND), along=max(len(balloon.keyframes), res.along)))
    skin = sweep(coarse)
    found = fold_problem(spine_of(balloon.axis), skin.vertices, skin.spine_s)
    if found is None:
        return None
    return Diagnostic(balloon.axis.loc_of("points"), key_path(balloon.axis.path, "points"), found[1])


def geometry_problems(board) -> list:
    """Located problems only the built balloons show: a finger pressed through the axis.

    ``depth`` is how far the finger pushes past the skin.  With ``mirror`` the
    two fingers meet at the axis when the depth reaches the skin's distance
    from it; without, the finger reaches the far wall at the balloon's width.
    The bound is generous: the largest distance of the rest skin near
    ``indenter.at`` over all directions (any twist), plus the most a puff
    track can add (``atan(P / M)``, P its highest pressure, M the lowest
    modulus).  Returns :class:`~povballoon.errors.Diagnostic`\\ s.
    """
    from ..errors import Diagnostic
    from .model import PuffTrack

    out = [problem for b in board.balloons if (problem := _spine_fold(b)) is not None]
    balloons = {b.id: b for b in board.balloons}
    for track in board.timeline:
        if not isinstance(track, SquashTrack) or track.balloon not in balloons:
            continue
        balloon = balloons[track.balloon]
        found = _skin_reach(balloon, float(track.indenter.at))
        if found is None:
            continue
        reach, width = found
        pressure = max((max(t.pressure) for t in board.timeline
                        if isinstance(t, PuffTrack) and t.balloon == balloon.id), default=0.0)
        moduli = min(float(np.min(k.moduli)) for k in balloon.keyframes)
        grow = math.atan(pressure / moduli) if pressure > 0 else 0.0
        limit = (reach if track.mirror else width) + (1 if track.mirror else 2) * grow
        depth = max(track.depth)
        if depth >= limit:
            why = ("the two fingers (mirror: true) would meet at the axis" if track.mirror
                   else "the finger would reach the far side")
            puffed = ", puffed at most" if grow else ""
            out.append(Diagnostic(
                track.loc_of("depth"), key_path(track.path, "depth"),
                f"too deep: {fmt(depth)} pushes through balloon '{balloon.id}': {why} "
                f"(expected a depth below {limit:.3g}, the skin's "
                f"{'distance from the axis' if track.mirror else 'width across the axis'} at "
                f"indenter.at {fmt(track.indenter.at)}{puffed})"))
    return out
