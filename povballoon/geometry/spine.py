"""A curved sweep axis: a C2 spline through 3-D points, by arc length, with
rotation-minimising section frames (docs/contract.md#curved-spines).

The spine is the open cubic spline through the user's points on cumulative
chord length, not-a-knot at the ends (with two points: the segment itself;
three: the parabola).  Its arc length s is integrated once (Gauss-Legendre on
a dense sampling), and a monotone PCHIP of the parameter against s reads the
curve by arc length, so a keyframe's ``at`` is the distance along the spine
from the first point.

Section frames (T, N, B) — T the unit tangent, N the section's x, B = T x N
its y (as v1: y = axis x x) — are rotation-minimising: N is carried along the
spine by the **double reflection** method (Wang, Jüttler, Zheng, Liu 2008,
"Computation of rotation minimizing frames", ACM TOG 27(1)), on
``SAMPLES_PER_SPAN`` steps per span of equal arc length:

    v1 = x_{i+1} - x_i,     r_L = r_i - (2 / v1.v1) (v1 . r_i) v1,  t_L = t_i - (2 / v1.v1) (v1 . t_i) v1
    v2 = t_{i+1} - t_L,     r_{i+1} = r_L - (2 / v2.v2) (v2 . r_L) v2

(fourth-order accurate; no spin about the tangent, so a section does not turn
where the spine twists in space: the frame turns by minus the torsion
integral against the Frenet frame).  N at the first point is the v1 choice of
:func:`~povballoon.geometry.sweep.axis_frame` for the first tangent, so a
straight spine gives v1's frame.  Between the samples N is interpolated
linearly and re-orthogonalised to the exact tangent.  Past the ends the spine
runs on straight along its end tangents, the frame held (the lips and poles of
the sweep may reach beyond the last point).

Everything the sweep computes in section coordinates (x, y, s) reaches the
world through :meth:`Spine.to_world`:  world = C(s) + x N(s) + y B(s).
"""

from __future__ import annotations

import functools

from typing import TYPE_CHECKING

import numpy as np

from .surface import unit
from .tolerances import TOL

if TYPE_CHECKING:       # scipy is imported where a spine is made (a straight axis needs none)
    from scipy.spatial import cKDTree

__all__ = ["SAMPLES_PER_SPAN", "Spine", "first_normal"]

#: RMF and arc-length samples per span between two user points (at least MIN_SAMPLES in all)
SAMPLES_PER_SPAN = 256
MIN_SAMPLES = 1024
#: Gauss-Legendre nodes per dense interval of the arc-length integral
_GAUSS = np.polynomial.legendre.leggauss(5)


def first_normal(tangent: np.ndarray) -> np.ndarray:
    """The section x of a frame with unit ``tangent`` (3,): world x with its part
    along the tangent removed, or world z where |T . x| > TOL.axis_near_x (v1's rule)."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(tangent[0]) <= TOL.axis_near_x else np.array([0.0, 0.0, 1.0])
    x = ref - np.dot(ref, tangent) * tangent
    return x / np.linalg.norm(x)


class Spine:
    """A C2 spline through ``points`` (n, 3), n >= 2 distinct consecutive points, read by arc length."""

    def __init__(self, points):
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(P) < 2:
            raise ValueError("a spine needs at least two points")
        chord = np.linalg.norm(np.diff(P, axis=0), axis=1)
        if not (chord > 0).all():
            raise ValueError("consecutive spine points coincide")
        t = np.concatenate([[0.0], np.cumsum(chord)])
        self.points = P
        self.knots = t
        from scipy.interpolate import CubicSpline, PchipInterpolator

        # n == 2 with not-a-knot is the straight segment; n == 3 a parabola (scipy)
        self._curve = CubicSpline(t, P, bc_type="not-a-knot")
        self._speed = self._curve.derivative()

        m = max(MIN_SAMPLES, SAMPLES_PER_SPAN * (len(P) - 1))
        td = np.linspace(0.0, t[-1], m + 1)
        nodes, weights = _GAUSS
        half = 0.5 * np.diff(td)
        mid = 0.5 * (td[1:] + td[:-1])
        tq = mid[:, None] + half[:, None] * nodes[None, :]              # (m, 5)
        speed = np.linalg.norm(self._speed(tq), axis=-1)                # (m, 5)
        sd = np.concatenate([[0.0], np.cumsum((speed * weights).sum(axis=1) * half)])
        self.length = float(sd[-1])
        self._t_of_s = PchipInterpolator(sd, td)

        # the rotation-minimising frame on equal arc-length samples (double reflection)
        s = np.linspace(0.0, self.length, m + 1)
        x = self._curve(self._t_of_s(s))
        T = unit(self._speed(self._t_of_s(s)))
        r = np.empty_like(T)
        r[0] = first_normal(T[0])
        for i in range(m):
            v1 = x[i + 1] - x[i]
            c1 = v1 @ v1
            rl = r[i] - (2.0 / c1) * (v1 @ r[i]) * v1
            tl = T[i] - (2.0 / c1) * (v1 @ T[i]) * v1
            v2 = T[i + 1] - tl
            c2 = v2 @ v2
            r[i + 1] = rl if c2 < 1e-300 else rl - (2.0 / c2) * (v2 @ rl) * v2
        self._s, self._x, self._T, self._N = s, x, T, r

    # -- reading the spine -------------------------------------------------------

    def frames(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(point, T, N, B), each (..., 3), at arc lengths ``s`` (...,); straight past the ends."""
        s = np.asarray(s, dtype=np.float64)
        flat = s.ravel()
        inside = np.clip(flat, 0.0, self.length)
        t = self._t_of_s(inside)
        point = self._curve(t)
        T = unit(self._speed(t))
        N = np.column_stack([np.interp(inside, self._s, self._N[:, k]) for k in range(3)])
        N = unit(N - np.sum(N * T, axis=1, keepdims=True) * T)
        point = point + (flat - inside)[:, None] * T                   # run on along the end tangents
        B = np.cross(T, N)
        shape = s.shape + (3,)
        return point.reshape(shape), T.reshape(shape), N.reshape(shape), B.reshape(shape)

    def point(self, s) -> np.ndarray:
        return self.frames(s)[0]

    def to_world(self, section_points: np.ndarray) -> np.ndarray:
        """Map (..., 3) section coordinates (x, y, s) to world: C(s) + x N(s) + y B(s)."""
        q = np.asarray(section_points, dtype=np.float64)
        c, _, n, b = self.frames(q[..., 2])
        return c + q[..., :1] * n + q[..., 1:2] * b

    def from_world(self, points: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Section coordinates (n, 3) of world ``points`` (n, 3) taken at the given arc lengths (n,)."""
        c, _, n, b = self.frames(s)
        rel = np.asarray(points, dtype=np.float64) - c
        return np.column_stack([np.sum(rel * n, axis=1), np.sum(rel * b, axis=1), s])

    @functools.cached_property
    def _tree(self) -> cKDTree:
        from scipy.spatial import cKDTree

        return cKDTree(self._x)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Arc length (n,) of the nearest spine point to each of ``points`` (n, 3)
        (the nearest dense sample, refined on its two segments)."""
        p = np.asarray(points, dtype=np.float64)
        _, i = self._tree.query(p)
        best = np.full(len(p), np.inf)
        out = np.zeros(len(p))
        for a in (np.maximum(i - 1, 0), i):
            b = np.minimum(a + 1, len(self._s) - 1)
            seg = self._x[b] - self._x[a]
            den = np.maximum(np.sum(seg * seg, axis=1), 1e-300)
            f = np.clip(np.sum((p - self._x[a]) * seg, axis=1) / den, 0.0, 1.0)
            d = np.linalg.norm(self._x[a] + f[:, None] * seg - p, axis=1)
            take = d < best
            best[take] = d[take]
            out[take] = (self._s[a] + f * (self._s[b] - self._s[a]))[take]
        return out


def fold_problem(spine: Spine, vertices: np.ndarray, along: np.ndarray) -> tuple[float, str] | None:
    """Where a skin swept along ``spine`` folds onto itself, or None.

    vertices: (n, 3) the rest skin; along: (n,) each vertex's arc length
    (``Surface.spine_s``).  Returns (arc length, what is wrong) for

    * a **local fold**: the map (x, y, s) -> C(s) + x N + y B turns inside out
      where the section reaches past the centre of curvature, i.e. where
      (x N + y B) . k >= 1 with k = dT/ds the curvature vector — sections of
      neighbouring s then cross;
    * a **fold back**: a skin point lies inside the skin of a part of the
      spine more than ``FAR`` times the skin's largest radius away along it
      (the spine came back onto itself).
    """
    s = np.asarray(along, dtype=np.float64)
    local = spine.from_world(vertices, s)
    offset = vertices - spine.point(s)
    inside = (s >= 0.0) & (s <= spine.length)
    t = spine._t_of_s(np.clip(s, 0.0, spine.length))
    d1, d2 = spine._speed(t), spine._curve.derivative(2)(t)
    speed2 = np.sum(d1 * d1, axis=1, keepdims=True)
    tangent = d1 / np.sqrt(speed2)
    k = (d2 - np.sum(d2 * tangent, axis=1, keepdims=True) * tangent) / speed2
    reach = np.sum(offset * k, axis=1)
    bad = inside & (reach >= 1.0)
    if bad.any():
        i = int(np.argmax(np.where(bad, reach, -np.inf)))
        return float(s[i]), (f"the spine bends too tightly for the balloon near arc length {s[i]:.3g}: "
                             f"the skin reaches {reach[i]:.3g} times past the centre of curvature, so "
                             "neighbouring sections intersect (expected a gentler bend, or a thinner section)")
    radius = np.hypot(local[:, 0], local[:, 1])
    largest = float(radius.max())
    order = np.argsort(s, kind="stable")
    s_sorted = s[order]
    # the skin's radius along the spine: the largest radius within each bin of arc length
    bins = np.linspace(s_sorted[0], s_sorted[-1], 257)
    which = np.clip(np.searchsorted(bins, s, side="right") - 1, 0, 255)
    bin_radius = np.zeros(256)
    np.maximum.at(bin_radius, which, radius)
    nearest = spine.project(vertices)
    other = np.abs(nearest - s) > FAR * largest
    if other.any():
        j = np.clip(np.searchsorted(bins, nearest, side="right") - 1, 0, 255)
        dist = np.linalg.norm(vertices - spine.point(nearest), axis=1)
        crossing = other & (dist < bin_radius[j]) & (nearest >= bins[0]) & (nearest <= bins[-1])
        if crossing.any():
            i = int(np.flatnonzero(crossing)[0])
            return float(s[i]), (f"the spine folds back onto itself: the skin near arc length {s[i]:.3g} "
                                 f"runs into the skin near arc length {nearest[i]:.3g} (expected the "
                                 "spine's parts to stay farther apart than the balloon is thick)")
    return None


#: a part of the spine this many largest radii away along it is "another part" (fold-back check)
FAR = 3.0
