"""Where a print lies on the skin: a decal's ``facing``, ``size`` and ``rotate``.

A decal given ``facing`` (instead of a ``u``/``v`` box) is placed like a
sticker pressed onto the rest skin (the smooth, unpressurised sweep) and then
rides with it: every vertex of the rest skin gets print coordinates (s, t) —
(0, 0) the picture's bottom left, (1, 1) its top right, as read from outside —
and keeps them in every frame, so the print stretches, thins, twists and is
squeezed with the skin.  The rules (docs/reference.md quotes them):

* **Centre.** The vertex of the rest skin whose outward normal n best faces
  the way asked: for ``facing: [x, y, z]`` the largest n · d (d the unit
  direction); for ``facing: camera`` the largest n · (c - p) / |c - p|, with
  c the camera's location at frame 1 (a moving camera's first key) — the
  point that looks most squarely at the camera, not merely the nearest one.
  Where many vertices face it equally well (within FACING_TOLERANCE of the
  best: the side of a straight tube, a flat), the middle of them: the one
  nearest their area-weighted mean.  The same on a curved spine (only the
  skin and its normals are read).
* **Upright.** The print's up is the world's up (+y) laid into the skin's
  tangent plane at the centre; where the skin faces straight up or down (up
  lies within 0.1° of the normal), its top points away from the camera (its
  look direction laid in the plane).
* **Reading left to right from outside.** Its right is n x up — numerically,
  in the storyboard's (POV-Ray's left-handed) coordinates, where a skin facing
  a camera at -z has n = (0, 0, -1), up (0, 1, 0) and right (1, 0, 0).
* **rotate** turns the print about the normal, degrees counter-clockwise as
  seen from outside.  **size** is the print's width on the rest skin
  (storyboard units), its height the width over the picture's aspect; null:
  half the rest skin's extent along the print's right.
* **Laid flat** by the exponential map of the rest skin
  (:mod:`..geometry.expmap`): distances from the centre along the skin are
  kept, as paper smoothed onto a ball.  It reads only the skin, never its u,
  so a section's points may run either way round and the print is the same.
* **Never mirrored.** A face wears the print only where the map keeps the
  face's orientation (its outward winding, read in print coordinates, turns
  clockwise: right then up; a sliver turned over by less than a quarter of its
  size, in a sharp crease, is the map's own error and keeps it).  A print larger than the skin can take (more
  than about half way round) folds back on itself there; those faces are
  left bare and counted (``PrintPlacement.folded``), never shown mirrored.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.expmap import exponential_map
from ..geometry.surface import Surface, triangulate, unit

#: vertices whose facing is within this of the best (1 - cos: about 2.6 degrees) share the centre
FACING_TOLERANCE = 1e-3
#: print coordinates of vertices the map does not reach (far outside the picture)
OUTSIDE = -8.0
#: the world's up (storyboard y)
WORLD_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True, eq=False)
class PrintPlacement:
    """A decal's place on the rest skin.

    centre, normal, right, up: (3,) float — the centre vertex, and the print's
        outward normal and unit right and up directions there
    width, height: the print's size on the rest skin (storyboard units)
    coords: (n,) x 2 float, read-only — every vertex's print coordinates (s, t)
        (vertex order of ``geometry.surface``; OUTSIDE where the map does not reach)
    faces: (m,) bool, read-only — the faces of the grid that wear the print
    folded: faces within the print left bare because the map mirrors them there
    whole: every corner of the print lies on a face that wears it (False: the print runs
        off the skin it can be laid on — larger than the balloon around it)
    """

    centre: np.ndarray
    normal: np.ndarray
    right: np.ndarray
    up: np.ndarray
    width: float
    height: float
    coords: np.ndarray
    faces: np.ndarray
    folded: int
    whole: bool = True


def print_centre(vertices: np.ndarray, normals: np.ndarray, areas: np.ndarray, facing,
                 camera_location) -> int:
    """The vertex at the print's centre (see the module docstring).

    vertices, normals: (n, 3) float; areas: (n,) float, each vertex's share of the
    skin; facing: ``"camera"`` or a direction (3,).
    """
    if isinstance(facing, str):
        towards = np.asarray(camera_location, dtype=np.float64) - vertices
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300)
        score = np.einsum("ij,ij->i", normals, towards)
    else:
        score = normals @ unit(np.asarray(facing, dtype=np.float64))
    best = np.flatnonzero(score >= score.max() - FACING_TOLERANCE)
    mean = (areas[best] @ vertices[best]) / max(float(areas[best].sum()), 1e-300)
    return int(best[np.argmin(np.linalg.norm(vertices[best] - mean, axis=1))])


def print_frame(normal: np.ndarray, away: np.ndarray, rotate: float) -> tuple[np.ndarray, np.ndarray]:
    """(right, up) of a print on skin of outward ``normal``: up the world's up laid into the
    tangent plane (``away`` laid in instead where the skin faces straight up or down), right
    = normal x up, both turned by ``rotate`` degrees counter-clockwise seen from outside."""
    up = WORLD_UP - (WORLD_UP @ normal) * normal
    if np.linalg.norm(up) < np.sin(np.radians(0.1)):
        up = away - (away @ normal) * normal
        if np.linalg.norm(up) < 1e-9:                      # looking straight down the normal
            up = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    up = unit(up)
    right = np.cross(normal, up)
    a = np.radians(rotate)
    return np.cos(a) * right + np.sin(a) * up, np.cos(a) * up - np.sin(a) * right


def place_print(rest: Surface, facing, size: float | None, rotate: float, aspect: float,
                camera_location, camera_look_at) -> PrintPlacement:
    """Place a print of ``aspect`` (width / height) on the rest skin (see the module docstring)."""
    from .appearance import skin_areas

    mesh = triangulate(rest)
    vertices, normals = mesh.vertices, mesh.normals
    centre = print_centre(vertices, normals, skin_areas(rest), facing, camera_location)
    normal = normals[centre]
    away = np.asarray(camera_look_at, dtype=np.float64) - np.asarray(camera_location, dtype=np.float64)
    right, up = print_frame(normal, unit(away), rotate)
    if size is None:
        size = 0.5 * float(np.ptp(vertices @ right))
    width, height = float(size), float(size) / float(aspect)
    edges = np.linalg.norm(vertices[mesh.faces] - vertices[np.roll(mesh.faces, 1, axis=1)], axis=2)
    radius = 0.75 * np.hypot(width, height) + 3.0 * float(np.median(edges))    # Dijkstra overshoots geodesics
    flat, _ = exponential_map(vertices, normals, mesh.faces, centre, np.stack([right, up]), radius)
    coords = np.column_stack([0.5 + flat[:, 0] / width, 0.5 + flat[:, 1] / height])
    reached = np.isfinite(coords).all(axis=1)
    coords[~reached] = OUTSIDE
    corners = coords[mesh.faces]                                                 # (m, 3, 2)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    meets = reached[mesh.faces].all(axis=1) & (hi > 0).all(axis=1) & (lo < 1).all(axis=1)
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    # outward winding read in print coordinates: right-then-up is clockwise (cross < 0); a
    # face mapped the other way by a quarter of its own size or more reads mirrored (a sliver
    # in a sharp crease, turned over by the map's own error, still carries the print)
    chart = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    a, b, c = (vertices[mesh.faces[:, k]] for k in range(3))
    own = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1) / (width * height)
    reads = chart < 0.25 * own
    faces = meets & reads
    coords.flags.writeable = faces.flags.writeable = False
    return PrintPlacement(vertices[centre].copy(), normal.copy(), right, up, width, height, coords, faces,
                          int((meets & ~reads).sum()), _covers_corners(corners[faces]))


def _covers_corners(triangles: np.ndarray) -> bool:
    """Whether the print's four corners (0 or 1 in s and t) each lie in one of ``triangles``
    (k, 3, 2), the inked faces in print coordinates: the whole print is on the skin."""
    for corner in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)):
        p = np.asarray(corner)
        a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
        d1 = (b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[0] - a[:, 0])
        d2 = (c[:, 0] - b[:, 0]) * (p[1] - b[:, 1]) - (c[:, 1] - b[:, 1]) * (p[0] - b[:, 0])
        d3 = (a[:, 0] - c[:, 0]) * (p[1] - c[:, 1]) - (a[:, 1] - c[:, 1]) * (p[0] - c[:, 0])
        inside = ((d1 <= 0) & (d2 <= 0) & (d3 <= 0)) | ((d1 >= 0) & (d2 >= 0) & (d3 >= 0))
        if not inside.any():
            return False
    return True


# --- how many pixels the print needs ----------------------------------------------------------

#: texture pixels per pixel the print covers on screen (the skin may stretch; antialiasing)
OVERSAMPLE = 2.0
#: smallest and largest texture side, in pixels
MIN_TEXTURE, MAX_TEXTURE = 64, 2048


def screen_pixels(length: float, point, cameras, frame_width: int) -> float:
    """How many pixels ``length`` (storyboard units) at ``point`` covers on screen, seen
    face-on by the nearest of ``cameras`` ((location, angle) pairs; angle the horizontal
    field of view in degrees) in a frame ``frame_width`` pixels wide."""
    best = 0.0
    for location, angle in cameras:
        d = max(float(np.linalg.norm(np.asarray(point) - np.asarray(location))), 1e-9)
        best = max(best, length * frame_width / (2.0 * d * np.tan(np.radians(angle) / 2.0)))
    return best


def texture_side(pixels_on_screen: float, stretch: float = 1.0) -> int:
    """Texture pixels along a side the screen shows as ``pixels_on_screen`` at rest:
    OVERSAMPLE times that, times the skin's ``stretch``, within [MIN_TEXTURE, MAX_TEXTURE]."""
    return int(np.clip(np.ceil(OVERSAMPLE * pixels_on_screen * stretch), MIN_TEXTURE, MAX_TEXTURE))
