"""The sweep: keyframe cross-sections -> a closed skin (thesis 3.1.2, 4.2).

Steps (each a vectorised array stage):

1. every section keyframe is resampled to ``resolution.around`` points at
   equal arc length, from its first control point (thesis 3.1.2.2), and
   traversed counter-clockwise in section coordinates (x, y) — a clockwise
   section is read backwards from the same first point, so the skin is outward;
2. column j (the j-th point of every section keyframe) is an open C2 cubic
   spline on its own cumulative chord length, not-a-knot at both end sections
   (thesis 4.2.3) — the body;
3. a ``pole: true`` end closes the body by a cap (:func:`_pole_caps`): each
   column runs on from the end section, G1 (its tangent continues the body's),
   to the pole point on the axis, which it meets at a right angle (a round pole,
   no cone tip), along the cubic on the triangle of the two tangent lines —
   exactly a circle's arc where the body ends on a sphere, a quarter ellipse
   where it ends straight, as a sausage's tube does.  The pole is not a knot
   of the body's spline: a C2 joint to a round cap cannot be had where the body
   is straight (a cylinder's curvature is 0 along it, a cap's is not), and
   through the pole knot the spline rang along the whole body (a tube of equal
   sections bulged 15% beside each pole, with a 4% ripple beyond);
4. the in-between rings sample every column at the same fractions of each
   keyframe interval; the keyframe rings are the resampled sections themselves,
   exactly at their ``at``;
5. an open (non-pole) end is closed by a rolled neck lip of ``NECK_CAP_RINGS``
   extra rings curling into a pole vertex on the section's centroid line;
6. u, v, and the moduli (around by periodic PCHIP at the control points' arc
   positions, then along by PCHIP at the keyframes) complete the :class:`Surface`.

Everything is computed in section coordinates (x, y, s) — s the distance
along the axis — and mapped to the world once: by ``world_from_section`` for a
straight axis, or point by point through the frames of a curved spine,
C(s) + x N(s) + y B(s) (:mod:`.spine`; ``Surface.spine_s`` keeps each vertex's s).

The sweep reads a balloon's keyframes, axis and resolution through the
structural types below (:class:`SweepKeyframe`, :class:`SweepAxis`,
:class:`SweepBalloon`); the storyboard's model satisfies them, and geometry
imports nothing from the storyboard (the loader's own checks use these
functions, so the dependency runs one way).
"""

from __future__ import annotations

import functools
from typing import Protocol, Sequence

import numpy as np

from .spine import Spine, first_normal
from .splines import hermite_eval, open_profile_slopes, pchip, periodic_pchip, resample_section
from .surface import Surface, unit

__all__ = [
    "NECK_CAP_RINGS",
    "NECK_CAP_DEPTH",
    "POLE_GRADING",
    "axis_frame",
    "to_world",
    "ring_budget",
    "spine_of",
    "sweep",
]

#: Extra rings of the rolled lip closing an open (non-pole) end; they are not
#: counted in ``resolution.along``, so ``Surface.n_rings`` is
#: ``along + NECK_CAP_RINGS * (number of open ends)`` (when along covers the keyframes).
NECK_CAP_RINGS = 8
#: How far the lip reaches past the end section, times the section's mean radius
#: (1 would be a quarter circle; a little flatter reads as a rolled neck).  No
#: outward bead: at 8 rings one would make ~35 degree jumps between ring normals.
NECK_CAP_DEPTH = 0.8
#: Rings of an interval ending at a pole are graded toward it: local fraction
#: g(f) = f + POLE_GRADING f (1 - f) toward a top pole (mirrored at the base),
#: so the spacing at the pole is (1 - POLE_GRADING) times the mean spacing.
POLE_GRADING = 0.5



class SweepKeyframe(Protocol):
    """A cross-section at distance ``at`` along the axis: ``points`` (k, 2) float,
    k >= 3, or None for a ``pole``; ``moduli`` (k,) float (k = 1 for a pole)."""

    at: float
    points: np.ndarray | None
    moduli: np.ndarray
    pole: bool


class SweepAxis(Protocol):
    """A straight axis — ``base`` point and (non-zero, unnormalised) ``direction`` —
    or, where ``points`` is not None, a curved spine through those (n, 3) points
    (:class:`~povballoon.geometry.spine.Spine`; base and direction are then unused)."""

    base: Sequence[float]
    direction: Sequence[float]
    points: Sequence[Sequence[float]] | None


class SweepResolution(Protocol):
    around: int          # points per ring
    along: int           # rings from base to top, keyframe rings included


class SweepBalloon(Protocol):
    """What the sweep reads of a balloon (``path``/``id`` only name it in errors)."""

    id: str
    path: str
    keyframes: Sequence[SweepKeyframe]
    axis: SweepAxis
    resolution: SweepResolution


# Cubic Hermite slope magnitude (times the radius) that makes a quarter circle.
_QUARTER = 4.0 * (np.sqrt(2.0) - 1.0)


def axis_frame(axis: SweepAxis) -> np.ndarray:
    """The section frame of a straight axis: world_from_section, (4, 4) float.

    world = world_from_section @ (x, y, s, 1): the columns are the unit section
    x reference X, Y = D x X, the unit axis direction D, and the axis base.
    X is world x = (1, 0, 0) with its component along D removed, or world
    z = (0, 0, 1) so treated when |D . x| > TOL.axis_near_x (deterministic;
    (X, Y, D) is right-handed, so (x, y) counter-clockwise turns about D).
    """
    d = np.asarray(axis.direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    x = first_normal(d)
    y = np.cross(d, x)
    world_from_section = np.eye(4)
    world_from_section[:3, 0], world_from_section[:3, 1], world_from_section[:3, 2] = x, y, d
    world_from_section[:3, 3] = np.asarray(axis.base, dtype=np.float64)
    return world_from_section


@functools.lru_cache(maxsize=64)
def _spine(points: tuple) -> Spine:
    return Spine(points)


def spine_of(axis: SweepAxis) -> Spine | None:
    """The curved spine of ``axis`` (cached by its points), or None for a straight axis."""
    points = getattr(axis, "points", None)
    if points is None:
        return None
    return _spine(tuple(tuple(float(c) for c in p) for p in points))


def to_world(world_from_section: np.ndarray, section_points: np.ndarray) -> np.ndarray:
    """Map (..., 3) section coordinates (x, y, s) to (..., 3) world points."""
    return section_points @ world_from_section[:3, :3].T + world_from_section[:3, 3]


def ring_budget(interval_lengths: np.ndarray, extra: int) -> np.ndarray:
    """In-between rings per keyframe interval: (n,) int summing to max(extra, 0).

    interval_lengths: (n,) float > 0.  Every interval first gets one ring where
    the budget allows (else the longest intervals get one each); the rest go
    one at a time to the interval whose spacing L_k / (n_k + 1) is largest
    (D'Hondt: the rings are spread in proportion to the lengths, minimising
    the largest gap).  Ties go to the earlier interval: deterministic.
    """
    lengths = np.asarray(interval_lengths, dtype=np.float64)
    n = len(lengths)
    extra = max(int(extra), 0)
    if extra < n:
        counts = np.zeros(n, dtype=np.int64)
        counts[np.lexsort((np.arange(n), -lengths))[:extra]] = 1
        return counts
    rest = extra - n
    # candidate gaps L_k / m for the m-th ring beyond the first (m = 2 .. rest + 1)
    m = np.arange(2, rest + 2)
    gaps = (lengths[:, None] / (m[None, :] + 1.0)).ravel()
    owner = np.repeat(np.arange(n), len(m))
    chosen = np.lexsort((owner, -gaps))[:rest]
    return 1 + np.bincount(owner[chosen], minlength=n)


def _section(keyframe: SweepKeyframe, around: int) -> tuple[np.ndarray, np.ndarray]:
    """A keyframe's ring in section (x, y): (A, 2), and its moduli around: (A,), read-only.

    The ring is counter-clockwise (the sweep's orientation convention); a
    clockwise section is traversed backwards from the same first point, its
    control points' u positions mirrored, f -> (1 - f) mod 1.  Memoised on the
    section's numbers: resampling is most of a sweep's cost, and a sweep again
    after one keyframe changed (an editor's drag, a design's finite differences)
    resamples only that one.
    """
    points = np.ascontiguousarray(keyframe.points, dtype=np.float64)
    moduli = np.ascontiguousarray(np.broadcast_to(keyframe.moduli, (len(points),)), dtype=np.float64)
    return _resampled(points.tobytes(), moduli.tobytes(), around)


@functools.lru_cache(maxsize=512)
def _resampled(points_bytes: bytes, moduli_bytes: bytes, around: int) -> tuple[np.ndarray, np.ndarray]:
    points = np.frombuffer(points_bytes).reshape(-1, 2)
    moduli = np.frombuffer(moduli_bytes)
    ring, frac = resample_section(points, around)
    x, y = ring[:, 0], ring[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) < 0:   # shoelace: clockwise
        ring = np.concatenate([ring[:1], ring[:0:-1]])
        frac = (1.0 - frac) % 1.0
    u = np.arange(around) / around
    around_moduli = periodic_pchip(frac, moduli, u)
    ring.flags.writeable = around_moduli.flags.writeable = False
    return ring, around_moduli


def _centroid(ring: np.ndarray) -> np.ndarray:
    """Area centroid of a closed polygon (A, 2): (2,)."""
    x, y = ring[:, 0], ring[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    return np.array([np.sum((x + xn) * cross), np.sum((y + yn) * cross)]) / (3.0 * np.sum(cross))


def _radial(ring: np.ndarray) -> np.ndarray:
    """Unit directions (A, 3) from the ring's (A, 2) centroid to its points,
    perpendicular to the axis: the directions in which the columns leave a pole."""
    radial = unit(ring - _centroid(ring))
    return np.column_stack([radial, np.zeros(len(ring))])


def _pole_caps(end: np.ndarray, tangent: np.ndarray, pole: np.ndarray, radial: np.ndarray) -> np.ndarray:
    """Bézier control points (4, A, 3) of the cap closing the body at a pole.

    end: (A, 3) the end section's ring (x, y, s); tangent: (A, 3) unit tangents
    of the body's columns there, heading toward the pole; pole: (3,) the pole
    point on the axis; radial: (A, 3) unit, the directions in which the columns
    leave the pole (:func:`_radial`), so each arrives along -radial, at a right
    angle to the axis.

    Column j is the cubic Bézier E, E + hA T, O + hB r, O (E the end point, T
    its tangent, O the pole, r its radial): G1 with the body at E, round at O.
    The handles come from the triangle of the two tangent lines: they meet at
    E + a T = O + b r (least squares where they are skew), and with α the angle
    the column turns through, hA = κ a, hB = κ b with

        κ = (4/3) tan(α/4) / tan(α/2) = (2/3) (1 - tan²(α/4))

    the circle's handle: the cap is a circle's arc when E lies on a circle
    about the pole's centre of curvature, and κ = 4(√2 - 1)/3 at α = 90°, the
    quarter ellipse of a straight body's end (a tube: its radius never passes
    the body's).  Where the triangle is degenerate (the body's tangent line
    misses the pole's side of the axis, or runs radially) a and b are held
    within [L, 2(ρ + L)] and [ρ/4, 2(ρ + L)], L and ρ the axial and radial
    distances from E to the pole: continuous in the data, and an S-shaped cap
    rather than a spike.
    """
    w = pole - end                                             # (A, 3) E -> O
    axis_dir = np.array([0.0, 0.0, 1.0])
    L = np.abs(w @ axis_dir)
    rho = np.linalg.norm(w[:, :2], axis=1)
    c = np.einsum("ij,ij->i", tangent, radial)                  # T . r
    p, q = np.einsum("ij,ij->i", tangent, w), -np.einsum("ij,ij->i", radial, w)
    det = np.maximum(1.0 - c * c, 1e-12)
    a = (p + c * q) / det                                      # E + a T = O + b r
    b = (c * p + q) / det
    top = 2.0 * (rho + L)
    a = np.clip(a, L, top)
    b = np.clip(b, 0.25 * rho, top)
    alpha = np.arccos(np.clip(-c, -1.0, 1.0))                  # angle from T to -r
    kappa = (2.0 / 3.0) * (1.0 - np.tan(np.minimum(alpha, np.radians(170.0)) / 4.0) ** 2)
    return np.stack([end, end + (kappa * a)[:, None] * tangent,
                     pole + (kappa * b)[:, None] * radial, np.broadcast_to(pole, end.shape)])


def _bezier(controls: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Cubic Bézier curves (4, A, 3) at the parameters f (m,): (m, A, 3)."""
    f = np.asarray(f, dtype=np.float64)[:, None, None]
    g = 1.0 - f
    return (g ** 3 * controls[0] + 3.0 * g * g * f * controls[1]
            + 3.0 * g * f * f * controls[2] + f ** 3 * controls[3])


def _beyond(slope: np.ndarray, sign: float) -> np.ndarray:
    """Unit tangents (A, 3) continuing the columns past an end (sign -1 at the
    base, +1 at the top); along the axis when there is no column (one section)."""
    tangent = sign * slope
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    if not length.all():
        return np.tile([0.0, 0.0, sign], (len(slope), 1))
    return tangent / length


def _neck_lip(
    ring: np.ndarray, s: float, beyond: np.ndarray, sign: float
) -> tuple[np.ndarray, np.ndarray]:
    """Rings of the rolled lip closing an open end, and its pole vertex.

    ring: (A, 2) the end section; s: its axial position; beyond: (A, 3) unit
    tangents of the columns continuing past the end; sign: -1 past the base,
    +1 past the top.  Column j follows the cubic Hermite curve from its end
    point E_j (slope q h beyond_j, so the skin is G1 across the end ring) to
    the pole O = (centroid, s ± h) (slope
    -q (p_j - c): arriving perpendicular to the axis, so the lip's pole is
    round), h = NECK_CAP_DEPTH times the mean radius, q the quarter-circle
    handle (a quarter ellipse when beyond_j is axial).  Sampled at the local
    parameter f = m / (M + 1), m = 1..M, M = NECK_CAP_RINGS.
    Returns (rings (M, A, 3) from the end ring toward the pole, pole (3,)).
    """
    c = _centroid(ring)
    radial = ring - c                                       # (A, 2)
    mean_rho = np.linalg.norm(radial, axis=1).mean()
    depth = NECK_CAP_DEPTH * mean_rho
    end = np.column_stack([ring, np.full(len(ring), s)])    # (A, 3)
    pole = np.array([c[0], c[1], s + sign * depth])
    m0 = _QUARTER * depth * beyond
    m1 = -_QUARTER * np.column_stack([radial, np.zeros(len(ring))])
    f = (np.arange(1, NECK_CAP_RINGS + 1) / (NECK_CAP_RINGS + 1))[:, None, None]
    h00 = (1.0 + 2.0 * f) * (1.0 - f) ** 2
    h10 = f * (1.0 - f) ** 2
    h01 = f * f * (3.0 - 2.0 * f)
    h11 = f * f * (f - 1.0)
    return h00 * end + h10 * m0 + h01 * pole + h11 * m1, pole


def sweep(balloon: SweepBalloon) -> Surface:
    """The balloon's rest skin: a closed ring grid in world coordinates.

    Rings run base -> top; ``n_rings`` = ``resolution.along`` (keyframe rings
    included, or just the keyframe rings when ``along`` is smaller) plus
    NECK_CAP_RINGS per open end.  ``Surface.poles`` are the pole keyframes'
    axis points or the neck lips' pole vertices.  See the module docstring.
    """
    keyframes = balloon.keyframes
    A = balloon.resolution.around
    base_pole, top_pole = keyframes[0].pole, keyframes[-1].pole
    sections = keyframes[int(base_pole):len(keyframes) - int(top_pole)]
    if not sections or any(kf.pole for kf in sections):
        raise ValueError(f"{balloon.path or balloon.id}: poles only at the ends, and at least one section")
    spine = spine_of(balloon.axis)

    # 1. sections: rings (S, A, 2) and moduli around (S, A); knots in (x, y, s)
    ring_list, moduli_list = zip(*(_section(kf, A) for kf in sections))
    knots = [np.column_stack([r, np.full(A, kf.at)]) for r, kf in zip(ring_list, sections)]
    knot_moduli = list(moduli_list)
    if base_pole:
        knots.insert(0, np.tile([0.0, 0.0, keyframes[0].at], (A, 1)))
        knot_moduli.insert(0, np.full(A, keyframes[0].moduli[0]))
    if top_pole:
        knots.append(np.tile([0.0, 0.0, keyframes[-1].at], (A, 1)))
        knot_moduli.append(np.full(A, keyframes[-1].moduli[0]))
    Q = np.stack(knots)                                     # (K, A, 3)
    M = np.stack(knot_moduli)                               # (K, A)
    K = len(Q)

    # 2. the body's columns: chord parameters (S, A) and knot slopes (S, A, 3) through the
    #    sections alone, not-a-knot at both end sections (thesis 4.2.3); one section: axial
    body = Q[int(base_pole):K - int(top_pole)]              # (S, A, 3)
    t = np.concatenate([np.zeros((1, A)), np.cumsum(np.linalg.norm(np.diff(body, axis=0), axis=2), axis=0)])
    slopes = (open_profile_slopes(t, body) if len(body) > 1
              else np.broadcast_to([0.0, 0.0, 1.0], (1, A, 3)))

    # 3. caps from the end sections to the poles (thesis: none; see _pole_caps)
    def cap(k: int, sign: float) -> np.ndarray:
        tangent = unit(sign * slopes[k])
        return _pole_caps(body[k], tangent, Q[0 if sign < 0 else -1, 0], _radial(body[k][:, :2]))
    base_cap = cap(0, -1.0) if base_pole else None
    top_cap = cap(-1, 1.0) if top_pole else None

    # 4. rings: keyframe rings exactly, in-betweens at shared interval fractions
    # (K-1,) mean chord per interval, pole spans included (through the cumulative sum, as the
    # columns' parameters are: ties in the ring budget fall the same way on every machine)
    t_all = np.concatenate([np.zeros((1, A)), np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=2), axis=0)])
    lengths = np.diff(t_all, axis=0).mean(axis=1)
    counts = ring_budget(lengths, balloon.resolution.along - len(sections))
    x_knots = np.concatenate([[0.0], np.cumsum(lengths)])   # mean-chord ring parameter at the knots
    rings, x_rings = [], []
    for k in range(K):
        if not ((k == 0 and base_pole) or (k == K - 1 and top_pole)):
            rings.append(Q[k][None])
            x_rings.append(x_knots[k:k + 1])
        if k < K - 1 and counts[k]:
            f = np.arange(1, counts[k] + 1) / (counts[k] + 1)
            if k == 0 and base_pole:
                f = f - POLE_GRADING * f * (1.0 - f)
                rings.append(_bezier(base_cap, 1.0 - f))       # the cap runs section -> pole
            elif k == K - 2 and top_pole:
                f = f + POLE_GRADING * f * (1.0 - f)
                rings.append(_bezier(top_cap, f))
            else:
                rings.append(hermite_eval(t, body, slopes, k - int(base_pole), f))
            x_rings.append(x_knots[k] + f * lengths[k])
    x_rings = np.concatenate(x_rings)
    moduli = pchip(x_knots, M, x_rings) if K > 1 else M.copy()       # thesis: around, then along

    # 5. poles, or neck lips closing the open ends
    if base_pole:
        base = Q[0, 0]
    else:
        lip, base = _neck_lip(ring_list[0], sections[0].at, _beyond(np.asarray(slopes[0]), -1.0), -1.0)
        rings.insert(0, lip[::-1])
        moduli = np.concatenate([np.tile(M[0], (NECK_CAP_RINGS, 1)), moduli])
    if top_pole:
        top = Q[-1, 0]
    else:
        lip, top = _neck_lip(ring_list[-1], sections[-1].at, _beyond(np.asarray(slopes[-1]), 1.0), 1.0)
        rings.append(lip)
        moduli = np.concatenate([moduli, np.tile(M[K - 1], (NECK_CAP_RINGS, 1))])
    grid = np.concatenate(rings)                            # (R, A, 3) section coordinates
    poles = np.stack([base, top])
    pole_moduli = np.array([
        keyframes[0].moduli[0] if base_pole else M[0].mean(),
        keyframes[-1].moduli[0] if top_pole else M[-1].mean(),
    ])

    # 6. u: arc fraction around; v: cumulative mean arc length, 0 at the base pole
    chain = np.concatenate([np.broadcast_to(poles[0], (1, A, 3)), grid,
                            np.broadcast_to(poles[1], (1, A, 3))])
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(chain, axis=0), axis=2).mean(axis=1))])
    if spine is None:
        world_from_section = axis_frame(balloon.axis)
        rings, pole_points, spine_s = to_world(world_from_section, grid), to_world(world_from_section, poles), None
    else:       # per-point frames along the curved spine: C(s) + x N(s) + y B(s)
        rings, pole_points = spine.to_world(grid), spine.to_world(poles)
        spine_s = np.concatenate([poles[:1, 2], grid[..., 2].ravel(), poles[1:, 2]])
    return Surface(
        rings=rings,
        poles=pole_points,
        u=np.arange(A) / A,
        v=along[1:-1] / along[-1],
        moduli=moduli,
        pole_moduli=pole_moduli,
        body=(0 if base_pole else NECK_CAP_RINGS, len(grid) - 1 - (0 if top_pole else NECK_CAP_RINGS)),
        spine_s=spine_s,
    )
