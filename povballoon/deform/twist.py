"""Twist: the balloon wrung about its axis (thesis fig. 6.4), the angle growing along it.

A skin point at axial fraction s — 0 at the first keyframe section, 1 at the
last, by distance along the axis between them — turns about the axis by

    phi(s) = s * angle,                                     (docs/contract.md#twist)

so the base end stays put and the top end turns by the whole ``angle``.  An
end keyframe that is a pole is itself the end (s measured from the pole); the
rolled lip closing an open end turns rigidly with its end section (s = 0 or 1
for all of it), so the lips never take a share of the twist.  The
rotation is taken point by point (a twist field of space restricted to the
skin), so a ring that is not quite planar (after fill or puff) still turns as
one piece, and the poles, on the axis, stay on it.

On a curved spine (docs/contract.md#curved-spines) s is the arc length at which the sweep put
the point (``Surface.spine_s``), and each point turns about the spine's local
tangent at that arc length (:func:`twist_on_spine`).

Rotation sense: POV-Ray's own ``rotate`` about the axis direction (the
left-hand rule of its left-handed coordinates: thumb along the axis, fingers
curl the way positive angles turn).  Numerically that is plain Rodrigues,
x -> r cos(phi) + (d x r) sin(phi) with the cross product taken on the numbers:
for d = +y it takes +x toward -z, exactly as ``rotate <0, phi, 0>`` does.
"""

from __future__ import annotations

import numpy as np

from ..geometry.surface import Surface
from ._mesh import axial_coordinates


def axial_fraction(vertices: np.ndarray, poles: np.ndarray, base: np.ndarray,
                   direction: np.ndarray) -> np.ndarray:
    """s in [0, 1] of every point between the base pole and the top pole: (n,) float.

    vertices: (n, 3); poles: (2, 3) [base, top]; base: (3,); direction: (3,) unit.
    """
    h, _ = axial_coordinates(vertices, base, direction)
    h0, h1 = (poles - base) @ direction
    return np.clip((h - h0) / (h1 - h0), 0.0, 1.0)


def twist_vertices(vertices: np.ndarray, fraction: np.ndarray, angle_deg: float,
                   base: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Rotate each point about the axis by fraction * angle: (n, 3) float.

    vertices: (n, 3); fraction: (n,); base: (3,) a point of the axis; direction: (3,) unit.
    Rodrigues' formula with the axial part kept (r is perpendicular to d):
        x' = base + h d + r cos(phi) + (d x r) sin(phi),  r = x - base - h d
    """
    h, radial = axial_coordinates(vertices, base, direction)
    phi = np.radians(angle_deg) * fraction
    turned = (radial * np.cos(phi)[:, None]
              + np.cross(direction, radial) * np.sin(phi)[:, None])
    return base + h[:, None] * direction + turned


def twist_fraction(surface: Surface, base: np.ndarray, direction: np.ndarray,
                   along: np.ndarray | None = None) -> np.ndarray:
    """s of every skin vertex, in :attr:`Surface.vertices` order: (n,) float in [0, 1].

    base: (3,) a point of the axis; direction: (3,) unit.  The ends are the
    axial positions of the end keyframe sections (their rings' mean) or of
    the poles where an end keyframe is a pole; lip vertices get their end's s.
    along: (n,) the vertices' own positions along a curved spine (arc length,
    ``Surface.spine_s``) instead of their projections on the straight axis.
    """
    R, A = surface.n_rings, surface.n_around
    lip_base, lip_top = surface.lips
    first, last = surface.body if surface.body is not None else (0, R - 1)
    if along is None:
        h0 = (surface.rings[first].mean(axis=0) if lip_base else surface.poles[0]) - base
        h1 = (surface.rings[last].mean(axis=0) if lip_top else surface.poles[1]) - base
        h, _ = axial_coordinates(surface.vertices, base, direction)
        s = np.clip((h - h0 @ direction) / ((h1 - h0) @ direction), 0.0, 1.0)
    else:
        ring_s = along[1:-1].reshape(R, A)
        s0 = ring_s[first].mean() if lip_base else along[0]
        s1 = ring_s[last].mean() if lip_top else along[-1]
        s = np.clip((along - s0) / (s1 - s0), 0.0, 1.0)
    ring = np.concatenate([[-1], np.repeat(np.arange(R), A), [R]])   # ring of each vertex; poles -1, R
    if lip_base:
        s[ring < first] = 0.0
    if lip_top:
        s[ring > last] = 1.0
    return s


def twist_on_spine(surface: Surface, angle_deg: float, spine) -> np.ndarray:
    """Vertices (n, 3) of ``surface`` twisted about a curved spine: each point turns
    about the spine's tangent T at its own arc length s (``Surface.spine_s``) by
    fraction(s) * angle, the fraction by arc length between the end keyframe sections.
    Rodrigues' formula in full (r need not be quite perpendicular to T after a puff):
        x' = C(s) + r cos(phi) + (T x r) sin(phi) + T (T . r)(1 - cos(phi)),  r = x - C(s)
    """
    along = surface.spine_s
    fraction = twist_fraction(surface, np.zeros(3), np.zeros(3), along=along)
    foot, tangent, _, _ = spine.frames(along)
    r = surface.vertices - foot
    phi = np.radians(angle_deg) * fraction
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    return foot + r * c + np.cross(tangent, r) * s + tangent * np.sum(tangent * r, axis=1, keepdims=True) * (1 - c)


def twist(surface: Surface, angle_deg: float, base, direction, spine=None) -> Surface:
    """The skin twisted by ``angle_deg`` degrees (top relative to base).

    base: (3,) the axis' base point; direction: (3,) the axis direction (any length);
    spine: a curved :class:`~povballoon.geometry.spine.Spine` instead (then base and
    direction are unused).  ``angle_deg == 0`` returns ``surface`` itself.
    """
    if angle_deg == 0.0:
        return surface
    if spine is not None:
        return surface.with_vertices(twist_on_spine(surface, angle_deg, spine))
    base = np.asarray(base, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    s = twist_fraction(surface, base, d)
    return surface.with_vertices(twist_vertices(surface.vertices, s, angle_deg, base, d))
