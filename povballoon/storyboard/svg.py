"""Sections from drawing programs: the first closed path of an SVG file (docs/contract.md#svg-sections).

A keyframe's ``svg: FILE`` (with ``scale:``) becomes its control points:

1. the file is parsed by svgelements (paths, circles, ellipses, rects, polygons,
   polylines;
   group and element transforms applied, units resolved);
2. the first closed subpath in document order is taken — a subpath ending in
   ``Z``, or whose end meets its start, of at least three distinct points;
3. it is sampled into control points: every segment contributes its start point
   (so the corners of a polygon or a star are control points exactly), and a
   curved segment (cubic, quadratic, arc) also ``CURVE_SAMPLES - 1`` points
   between, at equal parameter steps;
4. the points are centred on the polygon's area centroid, y is flipped (SVG's
   y runs down the page, the section's y up), and they are scaled by ``scale``.

Errors (a missing file is the loader's) raise :class:`SvgError` with a message
in the storyboard's ``what is wrong (what was expected)`` form.
"""

from __future__ import annotations

from pathlib import Path
from xml.etree.ElementTree import ParseError

import numpy as np

from ..errors import SvgError

__all__ = ["CURVE_SAMPLES", "SvgError", "svg_section"]

#: control points per curved segment (a quarter arc of an ellipse is then within 1e-4 of it)
CURVE_SAMPLES = 12
#: points closer than this, relative to the path's size, are one point
_MERGE = 1e-9


def _closed_subpaths(path):
    import svgelements as se

    for sub in path.as_subpaths():
        segments = [seg for seg in sub if not isinstance(seg, se.Move)]
        if not segments:
            continue
        start, end = segments[0].start, segments[-1].end
        closed = isinstance(segments[-1], se.Close) or (
            start is not None and end is not None and abs(complex(start) - complex(end)) <= 1e-9 * max(1.0, abs(complex(start))))
        if closed:
            yield segments


def _sample(segments) -> np.ndarray:
    import svgelements as se

    out = []
    for seg in segments:
        if seg.start is None or seg.end is None:
            continue
        if isinstance(seg, (se.Line, se.Close)):
            out.append((seg.start.x, seg.start.y))
        else:
            for t in np.arange(CURVE_SAMPLES) / CURVE_SAMPLES:
                p = seg.point(float(t))
                out.append((p.x, p.y))
    pts = np.asarray(out, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return pts
    size = max(float(np.ptp(pts, axis=0).max()), 1e-300)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > _MERGE * size])
    pts = pts[keep]
    while len(pts) > 1 and np.linalg.norm(pts[-1] - pts[0]) <= _MERGE * size:   # the closing point
        pts = pts[:-1]
    return pts


def _centroid(p: np.ndarray) -> np.ndarray:
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum()
    if abs(area) < 1e-300:
        return p.mean(axis=0)
    return np.array([np.sum((x + xn) * cross), np.sum((y + yn) * cross)]) / (3.0 * area)


def svg_section(file: Path | str, scale: float = 1.0, max_points: int | None = None) -> np.ndarray:
    """Control points (k, 2) of the first closed path of the SVG ``file``: centred on its
    centroid, y flipped, times ``scale``.  Raises :class:`SvgError`."""
    import svgelements as se

    file = Path(file)
    try:
        svg = se.SVG.parse(str(file), reify=True)
    except ParseError as exc:
        line, col = getattr(exc, "position", (1, 0))
        raise SvgError(f"cannot read SVG {file.name!r}: bad XML: {exc} (expected an SVG file)",
                       (line, col + 1)) from None
    except Exception as exc:           # svgelements parses untrusted text: any failure means unusable
        raise SvgError(f"cannot read SVG {file.name!r}: {type(exc).__name__}: {exc} "
                       "(expected an SVG file)") from None
    if not isinstance(svg, se.SVG):
        raise SvgError(f"cannot read SVG {file.name!r}: no <svg> root element (expected an SVG file)")
    for element in svg.elements():
        if not isinstance(element, se.Shape) or isinstance(element, se.SimpleLine):
            continue
        try:
            path = se.Path(element)
        except Exception:
            continue
        for segments in _closed_subpaths(path):
            pts = _sample(segments)
            if len(pts) < 3:
                continue
            if max_points is not None and len(pts) > max_points:
                raise SvgError(f"too many control points from {file.name!r}: its first closed path "
                               f"gives {len(pts)} (limit {max_points}; expected a simpler path)")
            centred = pts - _centroid(pts)
            return np.column_stack([centred[:, 0], -centred[:, 1]]) * float(scale)
    raise SvgError(f"no closed path in {file.name!r} (expected a closed <path> ending in Z, "
                   "a <circle>, <ellipse>, <rect> or <polygon>)")


def keyframe_yaml(points: np.ndarray, at: float = 0.0, moduli: float = 1.0) -> str:
    """The keyframe as storyboard YAML (for ``povballoon import-svg``): a flow mapping
    in a list item, 6 decimals per coordinate."""
    def num(v: float) -> str:
        text = f"{v:.6f}".rstrip("0").rstrip(".")
        return "0" if text in ("-0", "") else text

    rows = ",\n      ".join(f"[{num(x)}, {num(y)}]" for x, y in points)
    return (f"- at: {num(at)}\n"
            f"  moduli: {num(moduli)}\n"
            f"  points: [\n      {rows}]\n")
