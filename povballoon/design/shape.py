"""The rest shape being designed, as storyboard keyframes: parameters <-> keyframes <-> skin.

The design is always a storyboard balloon, so the unknowns are keyframes: the
base keyframe is the target's own (the neck is held by the hand, so its rubber
sits where it rests, inflated or not: ``physics/balloon.py``) and stays fixed;
every other section keyframe moves each of its control points along that point's
outward normal in the section's plane (one number per point: a point sliding
along its own curve changes the curve hardly at all, so those moves would only
make the problem singular), and the last keyframe's ``at`` moves (the length of
the balloon along its axis).  The parameters are these offsets, in storyboard
length units, from a reference set of keyframes; :meth:`RestShape.rebased`
makes the current keyframes the new reference (the normals follow the shape).

The skin is the sweep of the keyframes (``geometry/sweep.py``), exactly as a
storyboard renders it.  Its derivative in the parameters is by central finite
differences of the sweep (one sweep per parameter and side; the sweep memoises
every section it resampled, so a difference re-samples one section only).  The
sweep spreads its in-between rings over the keyframe intervals in proportion to
their lengths (whole rings), so a parameter that moves a ring across an interval
boundary moves vertices by a jump; where the two one-sided differences disagree
the smaller is kept.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..geometry.splines import closed_section, resample_section
from ..geometry.surface import Surface, unit
from ..geometry.sweep import axis_frame, spine_of, sweep
from ..storyboard.model import Balloon, Keyframe


@dataclass(frozen=True)
class Section:
    """A designed keyframe in its reference state.

    at: position along the axis; points (k, 2) and their outward unit normals (k, 2)
    in the section plane (None for a pole); moduli (k,); thickness (k,) or None
    (the balloon's physics.thickness)."""

    at: float
    points: np.ndarray | None
    normals: np.ndarray | None
    moduli: np.ndarray
    thickness: np.ndarray | None = None

    @property
    def pole(self) -> bool:
        return self.points is None


def outward_normals(points: np.ndarray) -> np.ndarray:
    """(k, 2) unit normals of the closed spline through ``points`` (k, 2) at its control
    points, pointing out of the section whichever way round its points run."""
    spline = closed_section(points)
    tangent = spline(spline.x[:-1], 1)
    x, y = points[:, 0], points[:, 1]
    ccw = np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) > 0
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]]) * (1.0 if ccw else -1.0)
    return unit(normal)


def section_of(keyframe: Keyframe) -> Section:
    if keyframe.pole:
        return Section(keyframe.at, None, None, np.asarray(keyframe.moduli, dtype=np.float64),
                       None if keyframe.thickness is None else np.asarray(keyframe.thickness, dtype=np.float64))
    points = np.array(keyframe.points, dtype=np.float64)
    k = len(points)
    return Section(keyframe.at, points, outward_normals(points),
                   np.broadcast_to(np.asarray(keyframe.moduli, dtype=np.float64), (k,)).copy(),
                   None if keyframe.thickness is None
                   else np.broadcast_to(np.asarray(keyframe.thickness, dtype=np.float64), (k,)).copy())


class RestShape:
    """The fixed neck keyframes and the designed keyframes after them (module docstring).

    balloon: the target balloon (axis, resolution, physics, id); sections: the designed
    keyframes base -> top, ``sections[:neck]`` the fixed neck."""

    def __init__(self, balloon: Balloon, sections: list[Section], neck: int = 1):
        self.balloon = balloon
        self.sections = list(sections)
        self.neck = neck
        #: for every parameter: (section index, point index) or (section index, None) for `at`
        self.slots: list[tuple[int, int | None]] = []
        for i, s in enumerate(self.sections[neck:], start=neck):
            if not s.pole:
                self.slots.extend((i, j) for j in range(len(s.points)))
        self.slots.append((len(self.sections) - 1, None))

    @property
    def n_params(self) -> int:
        return len(self.slots)

    def current(self, theta: np.ndarray) -> list[Section]:
        """The sections with the offsets ``theta`` applied (normals as in the reference)."""
        theta = np.asarray(theta, dtype=np.float64)
        out = [replace(s, points=None if s.pole else s.points.copy()) for s in self.sections]
        for value, (i, j) in zip(theta, self.slots):
            if j is None:
                out[i] = replace(out[i], at=out[i].at + value)
            else:
                out[i].points[j] += value * self.sections[i].normals[j]
        return out

    def keyframes(self, theta: np.ndarray) -> tuple[Keyframe, ...]:
        return tuple(Keyframe(at=float(s.at), points=None if s.pole else s.points,
                              moduli=s.moduli, pole=s.pole, thickness=s.thickness)
                     for s in self.current(theta))

    def balloon_at(self, theta: np.ndarray) -> Balloon:
        return replace(self.balloon, keyframes=self.keyframes(theta))

    def skin(self, theta: np.ndarray) -> Surface:
        return sweep(self.balloon_at(theta))

    def rest(self, theta: np.ndarray) -> np.ndarray:
        """(n, 3) float: the rest skin's vertices."""
        return np.array(self.skin(theta).vertices)

    def jacobian(self, theta: np.ndarray, step: float) -> np.ndarray:
        """(3n, n_params): d rest / d theta by central differences of the sweep (module docstring)."""
        theta = np.asarray(theta, dtype=np.float64)
        here = self.rest(theta).ravel()
        out = np.empty((len(here), self.n_params))
        for k in range(self.n_params):
            e = np.zeros(self.n_params)
            e[k] = step
            ahead = (self.rest(theta + e).ravel() - here) / step
            behind = (here - self.rest(theta - e).ravel()) / step
            na, nb = np.linalg.norm(ahead), np.linalg.norm(behind)
            if abs(na - nb) > 0.5 * (na + nb):          # a ring moved to another interval on one side
                out[:, k] = ahead if na < nb else behind
            else:
                out[:, k] = 0.5 * (ahead + behind)
        return out

    def rebased(self, theta: np.ndarray) -> "RestShape":
        """The same shape with the current keyframes as the reference (offsets 0)."""
        sections = [s if s.pole else replace(s, normals=outward_normals(s.points)) for s in self.current(theta)]
        return RestShape(self.balloon, sections, self.neck)


def size(section: Section) -> float:
    """A section's mean distance from its control points' centroid."""
    return float(np.mean(np.linalg.norm(section.points - section.points.mean(axis=0), axis=1)))


def neck_keyframes(balloon: Balloon) -> int:
    """How many keyframes from the base make the neck the hand holds: a pole base alone,
    else the base section and those after it that narrow (up to the narrowest, as
    ``physics/balloon.py`` grips the neck's rings); at least the base, never the top."""
    keyframes = balloon.keyframes
    if keyframes[0].pole:
        return 1

    def radius(kf: Keyframe) -> float:
        return float(np.mean(np.linalg.norm(kf.points - kf.points.mean(axis=0), axis=1)))

    n = 1
    while n < len(keyframes) - 1 and not keyframes[n].pole and radius(keyframes[n]) <= radius(keyframes[n - 1]):
        n += 1
    return n


def scaled_copy(balloon: Balloon, scale: float, neck: int) -> list[Section]:
    """The balloon's own keyframes, those after the neck shrunk by ``scale`` about the
    neck's end (sections, and their distances from it), the ``neck`` first ones kept:
    the first guess of a rest shape inflating into ``balloon``."""
    sections = [section_of(kf) for kf in balloon.keyframes]
    end = sections[neck - 1]
    centre = np.zeros(2) if end.pole else end.points.mean(axis=0)
    out = sections[:neck]
    for s in sections[neck:]:
        at = end.at + scale * (s.at - end.at)
        if s.pole:
            out.append(replace(s, at=at))
        else:
            points = centre + scale * (convex(s.points) - centre)
            out.append(replace(s, at=at, points=points, normals=outward_normals(points)))
    return out


def convex(points: np.ndarray) -> np.ndarray:
    """A section's control points pushed out along their normals onto the convex hull of
    its curve (k, 2) -> (k, 2); a convex section comes back as it is.

    The first guess starts convex: a membrane under pressure pushes a dent of its rest
    shape outward, through hoop compression (slack rubber) that the equilibrium does not
    pass; from a convex start the design carves the dent in small steps instead, each
    from a taut equilibrium."""
    from scipy.spatial import ConvexHull

    from ..geometry.splines import resample_equal_arc

    curve = resample_equal_arc(points, 256)
    chull = ConvexHull(curve)
    hull = curve[chull.vertices]
    normals = outward_normals(points)
    out = points.copy()
    edges = np.roll(hull, -1, axis=0) - hull
    # signed distances to the hull's edge lines (negative inside): a point on the curve's
    # convex part lies on the hull, to the sampling's sagitta
    depth = np.max(points @ chull.equations[:, :2].T + chull.equations[:, 2], axis=1)
    size = float(np.ptp(curve, axis=0).max())
    for j, (p, n) in enumerate(zip(points, normals)):
        if depth[j] > -1e-3 * size:
            continue
        # the ray p + s n (s >= 0) against every hull edge a + u e (0 <= u <= 1)
        a = hull - p
        det = n[0] * (-edges[:, 1]) - n[1] * (-edges[:, 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            s_ = (a[:, 0] * (-edges[:, 1]) - a[:, 1] * (-edges[:, 0])) / det
            u = (n[0] * a[:, 1] - n[1] * a[:, 0]) / det
        hits = s_[(np.abs(det) > 1e-15) & (u >= -1e-9) & (u <= 1 + 1e-9) & (s_ >= -1e-9)]
        if len(hits):
            out[j] = p + max(float(hits.min()), 0.0) * n
    return out


def between(a: Section, b: Section, at: float, thickness: float) -> Section:
    """A section at ``at`` between sections a and b (a before b): both resampled to the
    larger number of points at equal arc length from their first points, then blended
    linearly in ``at`` (a pole counts as its neighbour shrunk onto the axis); its
    modulus and thickness are the blend of theirs (``thickness``: the balloon's own,
    for a keyframe that names none)."""
    f = (at - a.at) / (b.at - a.at)
    k = max(len(s.points) for s in (a, b) if not s.pole)
    rings = []
    for s, other in ((a, b), (b, a)):
        if s.pole:
            ring = resample_section(other.points, k)[0]
            rings.append(np.broadcast_to(ring.mean(axis=0), ring.shape))
        else:
            rings.append(resample_section(s.points, k)[0])
    points = (1.0 - f) * rings[0] + f * rings[1]
    moduli = ((1.0 - f) * np.mean(a.moduli) + f * np.mean(b.moduli)) * np.ones(k)
    if a.thickness is None and b.thickness is None:
        thick = None
    else:
        ta = thickness if a.thickness is None else np.mean(a.thickness)
        tb = thickness if b.thickness is None else np.mean(b.thickness)
        thick = ((1.0 - f) * ta + f * tb) * np.ones(k)
    return Section(float(at), points, outward_normals(points), moduli, thick)


def section_coordinates(balloon: Balloon, skin: Surface) -> np.ndarray:
    """(n, 3) float: every skin vertex in section coordinates (x, y, s) of the balloon's axis."""
    spine = spine_of(balloon.axis)
    if spine is None:
        world_from_section = axis_frame(balloon.axis)
        return (np.asarray(skin.vertices) - world_from_section[:3, 3]) @ world_from_section[:3, :3]
    return spine.from_world(np.asarray(skin.vertices), skin.spine_s)


def cut(balloon: Balloon, skin: Surface, at: float, k: int) -> np.ndarray:
    """The skin's section at ``at`` along the axis as k control points (k, 2): every
    column (one per point around) cut where it crosses ``at`` (linearly between its
    rings), then every (around / k)-th of those from the first (the rings are at
    equal arc length, the first point of each is where the sections' first points are)."""
    xys = section_coordinates(balloon, skin)[1:-1].reshape(skin.n_rings, skin.n_around, 3)
    s = xys[..., 2]
    ring = np.empty((skin.n_around, 2))
    for j in range(skin.n_around):
        i = int(np.clip(np.searchsorted(s[:, j], at) - 1, 0, skin.n_rings - 2))
        f = (at - s[i, j]) / (s[i + 1, j] - s[i, j])
        ring[j] = (1.0 - f) * xys[i, j, :2] + f * xys[i + 1, j, :2]
    pick = np.round(np.arange(k) * skin.n_around / k).astype(int)
    return ring[pick]


def inserted(shape: RestShape, theta: np.ndarray, at: float) -> RestShape:
    """``shape`` at ``theta`` (rebased) with one more keyframe at ``at``: its points cut
    from the current rest skin there, as many as the more detailed neighbour has, its
    modulus and thickness blended from its neighbours'."""
    sections = shape.rebased(theta).sections
    i = next(i for i in range(1, len(sections)) if sections[i].at > at)
    a, b = sections[i - 1], sections[i]
    thickness = shape.balloon.physics.thickness if shape.balloon.physics is not None else 0.0
    new = between(a, b, at, thickness)
    k = len(new.points)
    points = cut(shape.balloon, shape.skin(theta), at, k)
    new = replace(new, points=points, normals=outward_normals(points))
    return RestShape(shape.balloon, sections[:i] + [new] + sections[i:], shape.neck)


def roughness(shape: RestShape) -> np.ndarray:
    """(q, n_params) float: second differences of the point offsets, around every section
    (periodic) and along every run of consecutive sections with as many points
    (divided by the keyframe spacings, times their mean): ``|L theta|`` is small
    for offsets that vary smoothly over the skin (the regulariser of ``optimise.py``)."""
    index = {slot: k for k, slot in enumerate(shape.slots)}
    rows = []
    for i, s in enumerate(shape.sections):
        if s.pole or (i, 0) not in index:
            continue
        k = len(s.points)
        for j in range(k):
            row = np.zeros(shape.n_params)
            row[index[(i, (j - 1) % k)]] += 1.0
            row[index[(i, j)]] -= 2.0
            row[index[(i, (j + 1) % k)]] += 1.0
            rows.append(row)
    sections = shape.sections
    for i in range(1, len(sections) - 1):
        trio = sections[i - 1:i + 2]
        if any(s.pole for s in trio) or any((i + d, 0) not in index for d in (-1, 0, 1)):
            continue
        if len({len(s.points) for s in trio}) != 1:
            continue
        h0, h1 = trio[1].at - trio[0].at, trio[2].at - trio[1].at
        mean = 0.5 * (h0 + h1)
        for j in range(len(trio[1].points)):
            row = np.zeros(shape.n_params)
            row[index[(i - 1, j)]] += mean / h0
            row[index[(i, j)]] -= mean / h0 + mean / h1
            row[index[(i + 1, j)]] += mean / h1
            rows.append(row)
    return np.array(rows).reshape(-1, shape.n_params)
