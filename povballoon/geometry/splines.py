"""The thesis' curves: closed C2 cross-sections and open C2 in-between profiles.

Thesis 4.2 builds every curve from cubic Bezier spans joined with C2
continuity, the span parameters in proportion to the chord lengths
(k_i = |A_{i-1}| / |A_i|, thesis 4.2.2).  That is exactly the C2 cubic spline
on cumulative chord length, so the library does the solving:

* closed cross-section (thesis 4.2.2)  -> ``CubicSpline(t, P, bc_type="periodic")``,
  solved here in numpy (:class:`ClosedSpline`, the same equations; a test
  holds it to scipy's to rounding): ``povballoon check`` tests every section
  for self-intersection, and importing ``scipy.interpolate`` would cost it
  ~0.7 CPU-s, longer than all the rest of the command
* open profile (thesis 4.2.3, third-derivative continuity at the second and
  second-to-last joints)               -> ``CubicSpline(t, P, bc_type="not-a-knot")``

The Bezier form is recovered from the spline (:func:`bezier_controls`); the
tests prove the thesis' own equations (4-3, 4-4) hold for it.

Arrays: ``points`` are (k, 2) float (a closed section's control points, not
repeated at the end); a spline parameter ``t`` is float, increasing.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from .tolerances import TOL

if TYPE_CHECKING:        # scipy.interpolate is imported where it is used (it takes ~0.7 s)
    from scipy.interpolate import CubicSpline

__all__ = [
    "chord_parameters",
    "ClosedSpline",
    "closed_section",
    "bezier_controls",
    "arc_length",
    "arc_table",
    "span_arc_lengths",
    "equal_arc_parameters",
    "resample_section",
    "resample_equal_arc",
    "control_arc_fractions",
    "open_profile",
    "open_profile_slopes",
    "hermite_eval",
    "pchip",
    "periodic_pchip",
]


# --- closed cross-sections (thesis 3.1.2.1, 4.2.2) -------------------------


def chord_parameters(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length around a closed polygon, closing chord included.

    points: (k, 2) float.  Returns t: (k + 1,) float, t[0] = 0, t[k] = perimeter;
    span i (from P_i to P_{i+1}, P_k = P_0) has length h_i = |A_i| = t[i+1] - t[i].
    """
    closed = np.concatenate([points, points[:1]])
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])


class ClosedSpline:
    """A periodic piecewise cubic, read like scipy's ``CubicSpline`` (``x``, ``c``, ``S(t, nu)``).

    x: (k + 1,) knots; c: (4, k, D) coefficients of span i in powers of
    (t - x_i), highest first (scipy's PPoly layout).  Evaluation wraps t into
    [x_0, x_k) (scipy's ``extrapolate="periodic"``).
    """

    def __init__(self, x: np.ndarray, c: np.ndarray):
        self.x = x
        self.c = c

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        x0, period = self.x[0], self.x[-1] - self.x[0]
        flat = x0 + np.mod(t.ravel() - x0, period)
        i = np.clip(np.searchsorted(self.x, flat, side="right") - 1, 0, len(self.x) - 2)
        s = (flat - self.x[i])[:, None]
        c0, c1, c2, c3 = self.c[:, i]                       # each (m, D)
        if nu == 0:
            out = ((c0 * s + c1) * s + c2) * s + c3
        elif nu == 1:
            out = (3.0 * c0 * s + 2.0 * c1) * s + c2
        elif nu == 2:
            out = 6.0 * c0 * s + 2.0 * c1
        elif nu == 3:
            out = 6.0 * c0 + 0.0 * s
        else:
            raise ValueError(f"nu: derivative order 0..3 (got {nu})")
        return out.reshape(t.shape + (self.c.shape[2],))


def closed_section(points: np.ndarray) -> ClosedSpline:
    """The closed C2 cubic spline through a section's control points.

    points: (k, 2) float, k >= 3, no two consecutive points equal.
    Returns S with S(t_i) = P_i on t = :func:`chord_parameters` (k + 1 knots),
    periodic with period t[k]; S(t) is (..., 2).

    thesis eq. 4-3 with k_i = h_{i-1} / h_i (thesis 4.2.2: k_i = |A_{i-1}|/|A_i|,
    cyclic) is the C2 joint condition of cubic spans of parameter lengths h_i,
    i.e. this periodic spline; the Bezier controls are :func:`bezier_controls`.
    In the knot slopes m_i (indices mod k), C2 at joint i reads

        h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1} = 3 (h_i d_{i-1} + h_{i-1} d_i),
        d_i = (P_{i+1} - P_i) / h_i,

    a cyclic system solved densely (k is the number of control points).
    """
    points = np.asarray(points, dtype=np.float64)
    t = chord_parameters(points)
    k = len(points)
    h = np.diff(t)                                               # (k,)
    if k < 3 or not np.all(h > 0):
        # scipy's CubicSpline refused these too ("x must be strictly increasing")
        raise ValueError("a closed section needs at least 3 points, no two consecutive ones equal")
    d = (np.roll(points, -1, axis=0) - points) / h[:, None]      # (k, 2)
    i = np.arange(k)
    prev = (i - 1) % k
    A = np.zeros((k, k))
    A[i, prev] += h
    A[i, i] += 2.0 * (h[prev] + h)
    A[i, (i + 1) % k] += h[prev]
    m = np.linalg.solve(A, 3.0 * (h[:, None] * d[prev] + h[prev][:, None] * d))   # (k, 2)
    m1 = np.roll(m, -1, axis=0)
    hh = h[:, None]
    c = np.stack([(m + m1 - 2.0 * d) / hh ** 2, (3.0 * d - 2.0 * m - m1) / hh, m, points])
    return ClosedSpline(t, c)


def bezier_controls(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inner Bezier control points of every span of :func:`closed_section`.

    Span i is the cubic Bezier (P_i, B_i, C_i, P_{i+1}) (P_k = P_0):
        B_i = P_i     + h_i S'(t_i)     / 3
        C_i = P_{i+1} - h_i S'(t_{i+1}) / 3
    (a cubic on [t_i, t_i + h_i] has Bezier handles h_i/3 times its end slopes).
    Returns (B, C), each (k, 2) float.  In the thesis' control *vectors*
    (thesis 4.2.1: A_i = P_{i,3} - P_{i,0}, B_i = P_{i,1} - P_{i,0},
    C_i = P_{i,3} - P_{i,2}) these are B - P and roll(P, -1) - C.
    """
    points = np.asarray(points, dtype=np.float64)
    spline = closed_section(points)
    t = spline.x
    h = np.diff(t)[:, None]
    slope = spline(t, 1)                                   # (k + 1, 2)
    b = points + h * slope[:-1] / 3.0
    c = np.roll(points, -1, axis=0) - h * slope[1:] / 3.0
    return b, c


# --- arc length and equal-arc resampling (thesis 3.1.2.2) ------------------


@lru_cache(maxsize=1)
def _gauss_rule() -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre rule on [0, 1]: nodes (q,), weights (q,)."""
    x, w = np.polynomial.legendre.leggauss(TOL.arc_gauss_nodes)
    return (x + 1.0) / 2.0, w / 2.0


def arc_length(spline: ClosedSpline, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Arc length of the curve S between parameters a and b, elementwise.

    a, b: (m,) float, each pair inside one panel of :func:`arc_table` (there
    |S'| — the square root of a quartic — is smooth enough for one
    Gauss-Legendre rule to be exact to rounding).
    Returns (m,) float = integral_a^b |S'(t)| dt.
    """
    nodes, weights = _gauss_rule()                        # cached, read-only use
    a = np.asarray(a, dtype=np.float64)
    d = np.asarray(b, dtype=np.float64) - a
    tt = a[:, None] + d[:, None] * nodes[None, :]         # (m, q)
    speed = np.linalg.norm(spline(tt, 1), axis=-1)        # (m, q)
    return d * (speed @ weights)


def arc_table(spline: ClosedSpline) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative arc length of a spline on a fine panel grid.

    Every span is cut into TOL.arc_panels equal panels (a span between
    unevenly spaced control points can turn sharply; |S'| then varies fast,
    and one Gauss rule per span would be off by ~1e-8), each integrated by
    :func:`arc_length`.  Returns (edges, cum), both (k * P + 1,) float: panel
    edges in t (every P-th one a knot) and the arc length from t[0] to each.
    """
    knots = spline.x
    p = TOL.arc_panels
    edges = knots[:-1, None] + np.diff(knots)[:, None] * (np.arange(p) / p)[None, :]
    edges = np.append(edges.ravel(), knots[-1])
    cum = np.concatenate([[0.0], np.cumsum(arc_length(spline, edges[:-1], edges[1:]))])
    return edges, cum


def span_arc_lengths(spline: ClosedSpline) -> np.ndarray:
    """Arc length of every span of a spline: (k,) float."""
    return np.diff(arc_table(spline)[1][:: TOL.arc_panels])


def equal_arc_parameters(
    spline: ClosedSpline, n: int, table: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Parameters of n points at equal arc length around a closed spline.

    Returns t: (n,) float, t[0] = spline.x[0] (the first control point), and
    arc(t[m], t[m+1]) = L / n for all m (the last gap closes the loop).
    Inversion: the target's panel is found in :func:`arc_table`; inside it,
    arc(e_p, t) = r is solved for t by Newton's method (derivative |S'(t)|),
    safeguarded by bisection, vectorised over the n targets.  The arc is
    recomputed from the panel edge at each step, so the spacing is exact to
    ~TOL.arc_newton_rtol of the length.  ``table``: :func:`arc_table` of the
    spline, if already computed.
    """
    edges, cum = arc_table(spline) if table is None else table
    total = cum[-1]
    target = total * np.arange(n) / n                     # (n,)
    i = np.clip(np.searchsorted(cum, target, side="right") - 1, 0, len(edges) - 2)
    r = target - cum[i]                                   # arc left to cover inside panel i
    lo, hi = edges[i].copy(), edges[i + 1].copy()
    t = lo + (hi - lo) * r / (cum[i + 1] - cum[i])        # proportional first guess
    for _ in range(TOL.arc_newton_max_iter):
        f = arc_length(spline, edges[i], t) - r
        if np.max(np.abs(f)) <= TOL.arc_newton_rtol * total:
            break
        hi = np.where(f > 0, t, hi)
        lo = np.where(f <= 0, t, lo)
        step = t - f / np.linalg.norm(spline(t, 1), axis=-1)
        t = np.where((step >= lo) & (step <= hi), step, 0.5 * (lo + hi))
    t[0] = edges[0]
    return t


def resample_section(points: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A section resampled at equal arc length, and its control points' u.

    points: (k, 2) float.  Returns (ring (n, 2), u (k,)): ring as
    :func:`resample_equal_arc`, u as :func:`control_arc_fractions` (one spline
    and one arc table for both).
    """
    points = np.asarray(points, dtype=np.float64)
    spline = closed_section(points)
    table = arc_table(spline)
    ring = spline(equal_arc_parameters(spline, n, table))
    ring[0] = points[0]
    at_knots = table[1][:: TOL.arc_panels]                 # (k + 1,) arc at the knots
    return ring, at_knots[:-1] / at_knots[-1]


def resample_equal_arc(points: np.ndarray, n: int) -> np.ndarray:
    """n points at equal arc length around the closed spline through ``points``.

    points: (k, 2) float.  Returns (n, 2) float, starting exactly at points[0]
    and running in the order of the control points (thesis 3.1.2.2: every
    section is cut into the same number of equal-arc segments from one
    control point, so points with the same index correspond across keyframes).
    """
    return resample_section(points, n)[0]


def control_arc_fractions(points: np.ndarray) -> np.ndarray:
    """Arc-length position of each control point around its closed spline.

    points: (k, 2) float.  Returns (k,) float in [0, 1), first 0, increasing:
    the u coordinate of each control point (u = arc fraction from points[0]).
    """
    spline = closed_section(np.asarray(points, dtype=np.float64))
    at_knots = arc_table(spline)[1][:: TOL.arc_panels]
    return at_knots[:-1] / at_knots[-1]


# --- open profiles across keyframes (thesis 3.1.2.2, 4.2.3) ----------------


def open_profile(
    t: np.ndarray,
    values: np.ndarray,
    start_slope: np.ndarray | None = None,
    end_slope: np.ndarray | None = None,
) -> CubicSpline:
    """The open C2 cubic spline through keyframe values (thesis 4.2.3).

    t: (K,) float, increasing (cumulative chord length); values: (K, ...) float.
    start_slope / end_slope: None for the thesis' end condition, or the first
    derivative dS/dt there (shape values.shape[1:]), e.g. where a pole demands
    that the curve meets the axis at a right angle.

    thesis 4.2.3 / eq. 4-4: third-derivative continuity at the second and the
    second-to-last joints, R'''_0(1) = k_1^3 R'''_1(0) — "not-a-knot".  scipy's
    small cases are the natural ones: K = 2 with two free ends is the straight
    line, K = 3 with two free ends the parabola through the three points.
    One case scipy does differently: K = 2 with one end clamped; scipy gives the
    free end the chord slope, we keep the spirit of not-a-knot (no cubic term)
    and return the parabola, whose far slope is 2 (y1 - y0)/h - m0.
    """
    t = np.asarray(t, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if len(t) == 2 and (start_slope is None) != (end_slope is None):
        chord = (values[1] - values[0]) / (t[1] - t[0])
        if start_slope is None:
            start_slope = 2.0 * chord - np.asarray(end_slope, dtype=np.float64)
        else:
            end_slope = 2.0 * chord - np.asarray(start_slope, dtype=np.float64)
    bc = tuple("not-a-knot" if s is None else (1, np.asarray(s, dtype=np.float64))
               for s in (start_slope, end_slope))
    from scipy.interpolate import CubicSpline

    return CubicSpline(t, values, bc_type=bc)


def open_profile_slopes(
    t: np.ndarray,
    values: np.ndarray,
    start_slope: np.ndarray | None = None,
    end_slope: np.ndarray | None = None,
) -> np.ndarray:
    """Knot slopes of many :func:`open_profile` splines at once, each with its own knots.

    t: (K, C) float, increasing along axis 0 — column c's chord parameters;
    values: (K, C, D) float; start_slope / end_slope: (C, D) float or None.
    Returns slopes s: (K, C, D) with s[k, c] = open_profile(t[:, c], values[:, c], ...)'(t[k, c]),
    the same equations as scipy's CubicSpline (C2 at the inner knots:
    h_k s_{k-1} + 2(h_{k-1} + h_k) s_k + h_{k-1} s_{k+1}
        = 3(h_k d_{k-1} + h_{k-1} d_k),   d = chord slopes),
    solved for all C columns with one batched dense solve (K is small).
    The sweep builds hundreds of columns; one CubicSpline each would be ~100x slower.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    K, C = t.shape
    h = np.diff(t, axis=0).T                               # (C, K-1)
    d = (np.diff(y, axis=0) / np.diff(t, axis=0)[..., None]).transpose(1, 0, 2)  # (C, K-1, D)
    m0 = None if start_slope is None else np.broadcast_to(start_slope, (C, y.shape[2]))
    m1 = None if end_slope is None else np.broadcast_to(end_slope, (C, y.shape[2]))

    if K == 2:                                             # see open_profile
        if m0 is None and m1 is None:
            s = np.stack([d[:, 0], d[:, 0]], axis=1)
        elif m0 is None:
            s = np.stack([2.0 * d[:, 0] - m1, m1], axis=1)
        elif m1 is None:
            s = np.stack([m0, 2.0 * d[:, 0] - m0], axis=1)
        else:
            s = np.stack([m0, m1], axis=1)
        return s.transpose(1, 0, 2)

    A = np.zeros((C, K, K))
    b = np.zeros((C, K, y.shape[2]))
    k = np.arange(1, K - 1)
    A[:, k, k - 1] = h[:, 1:]
    A[:, k, k] = 2.0 * (h[:, :-1] + h[:, 1:])
    A[:, k, k + 1] = h[:, :-1]
    b[:, 1:-1] = 3.0 * (h[:, 1:, None] * d[:, :-1] + h[:, :-1, None] * d[:, 1:])

    if K == 3 and m0 is None and m1 is None:
        # scipy's special case: both conditions are the same joint -> the parabola
        A[:, 0, 0] = A[:, 0, 1] = 1.0
        b[:, 0] = 2.0 * d[:, 0]
        A[:, 2, 1] = A[:, 2, 2] = 1.0
        b[:, 2] = 2.0 * d[:, 1]
    else:
        if m0 is None:                                     # not-a-knot, thesis eq. 4-4
            w = h[:, 0] + h[:, 1]
            A[:, 0, 0] = h[:, 1]
            A[:, 0, 1] = w
            b[:, 0] = ((h[:, 0] + 2.0 * w)[:, None] * h[:, 1, None] * d[:, 0]
                       + (h[:, 0] ** 2)[:, None] * d[:, 1]) / w[:, None]
        else:
            A[:, 0, 0] = 1.0
            b[:, 0] = m0
        if m1 is None:
            w = h[:, -1] + h[:, -2]
            A[:, -1, -1] = h[:, -2]
            A[:, -1, -2] = w
            b[:, -1] = ((h[:, -1] ** 2)[:, None] * d[:, -2]
                        + (2.0 * w + h[:, -1])[:, None] * h[:, -2, None] * d[:, -1]) / w[:, None]
        else:
            A[:, -1, -1] = 1.0
            b[:, -1] = m1
    return np.linalg.solve(A, b).transpose(1, 0, 2)


def hermite_eval(
    t: np.ndarray, values: np.ndarray, slopes: np.ndarray, interval: int, frac: np.ndarray
) -> np.ndarray:
    """Evaluate splines given as knot values and slopes inside one interval.

    t: (K, C), values and slopes: (K, C, D) (from :func:`open_profile_slopes`);
    interval: k, the span [t_k, t_{k+1}] of every column; frac: (m,) in [0, 1],
    the local parameter (t - t_k) / (t_{k+1} - t_k), the same for all columns.
    Returns (m, C, D) by the cubic Hermite basis — the spline itself, since a
    cubic is fixed by its end values and slopes.
    """
    s = np.asarray(frac, dtype=np.float64)[:, None, None]
    h = (t[interval + 1] - t[interval])[None, :, None]
    h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
    h10 = s * (1.0 - s) ** 2
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    return (h00 * values[interval] + h10 * h * slopes[interval]
            + h01 * values[interval + 1] + h11 * h * slopes[interval + 1])


# --- moduli: shape-preserving interpolation --------------------------------


def pchip(x: np.ndarray, y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Shape-preserving piecewise cubic Hermite interpolation (PCHIP, Fritsch-Carlson slopes
    with Fritsch-Butland's weighted harmonic mean, Moler's one-sided three-point ends):
    scipy's ``PchipInterpolator(x, y, axis=0)(u)``, extrapolating, in numpy.

    x: (k,) float, strictly increasing, k >= 2; y: (k, ...) float; u: (n,).  Returns (n, ...).
    The same operations in the same order as scipy's (its slopes, its PPoly coefficients, its
    power sum c3 + c2 s + c1 s^2 + c0 s^3), so the same bits (a test holds it to scipy's):
    the sweep's moduli and thickness go through it, and importing ``scipy.interpolate`` cost
    a command ~0.5 CPU-s, half of a membrane's set-up."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    shape = y.shape
    y = y.reshape(len(x), -1)
    h = (x[1:] - x[:-1])[:, None]                              # (k - 1, 1)
    m = (y[1:] - y[:-1]) / h
    d = np.zeros_like(y)
    if len(x) == 2:
        d[0] = d[1] = m[0]
    else:
        sign = np.sign(m)
        flat = (sign[1:] != sign[:-1]) | (m[1:] == 0) | (m[:-1] == 0)
        w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            mean = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)
        inner = d[1:-1]
        inner[~flat] = 1.0 / mean[~flat]
        d[0] = _pchip_end(h[0], h[1], m[0], m[1])
        d[-1] = _pchip_end(h[-1], h[-2], m[-1], m[-2])
    # scipy's CubicHermiteSpline coefficients (powers of s = u - x_i, highest first)
    t = (d[:-1] + d[1:] - 2 * m) / h
    c0, c1, c2, c3 = t / h, (m - d[:-1]) / h - t, d[:-1], y[:-1]
    u = np.asarray(u, dtype=np.float64)
    i = np.clip(np.searchsorted(x, u, side="right") - 1, 0, len(x) - 2)
    s = (u - x[i])[:, None]
    s2 = s * s
    out = ((c3[i] + c2[i] * s) + c1[i] * s2) + c0[i] * (s2 * s)
    return out.reshape((len(u),) + shape[1:])


def _pchip_end(h0, h1, m0, m1):
    """PCHIP's end slope (scipy's ``PchipInterpolator._edge_case``): the one-sided three-point
    estimate, zero where its sign is not the first span's, three times that span's slope where
    it would overshoot."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    wrong = np.sign(d) != np.sign(m0)
    over = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0)) & ~wrong
    d[wrong] = 0.0
    d[over] = 3.0 * m0[over]
    return d


def periodic_pchip(x: np.ndarray, y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Periodic shape-preserving (PCHIP) interpolation on [0, 1).

    x: (k,) float in [0, 1), distinct (any order); y: (k, ...) float; u: (n,).
    Returns (n, ...).  Periodic by wrapping one copy of the data on each side
    (PCHIP slopes depend on the two neighbours only, so the middle copy's
    slopes are the periodic ones).  Between two data points the value stays
    between them: positive data stay positive, no overshoot.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    if len(x) == 1:
        return np.broadcast_to(y[0], (len(u),) + y.shape[1:]).copy()
    xx = np.concatenate([x - 1.0, x, x + 1.0])
    yy = np.concatenate([y, y, y])
    return pchip(xx, yy, np.asarray(u, dtype=np.float64) % 1.0)
