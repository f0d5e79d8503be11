"""Invariants of the thesis' curves (povballoon.geometry.splines).

The Bezier equations of thesis chapter 4 are checked against the scipy splines
the code uses, and re-solved independently here with numpy.linalg.solve.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad

from povballoon.geometry.splines import (
    arc_table,
    bezier_controls,
    chord_parameters,
    closed_section,
    control_arc_fractions,
    equal_arc_parameters,
    hermite_eval,
    open_profile,
    open_profile_slopes,
    pchip,
    periodic_pchip,
    resample_equal_arc,
    resample_section,
    span_arc_lengths,
)


def star(k: int, seed: int, wobble: float = 0.4) -> np.ndarray:
    """A star-shaped closed section with k unevenly spaced control points: (k, 2)."""
    rng = np.random.default_rng(seed)
    angle = np.sort(rng.uniform(0.0, 2.0 * np.pi, k))
    radius = 1.0 + wobble * rng.uniform(-1.0, 1.0, k)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


SECTIONS = [
    np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]),
    np.array([[0.0, 0.0], [2.0, 0.1], [0.7, 1.5]]),                  # 3 points, uneven chords
    star(7, seed=3),
    star(11, seed=5, wobble=0.25) * [1.5, 0.6] + [0.3, -0.2],
]
IDS = ["square4", "triangle3", "star7", "ellipse11"]


def span_derivatives(spline, i: int, at_end: bool) -> np.ndarray:
    """S, S', S'', S''' of span i at its start or end, from the PPoly coefficients: (4, ...)."""
    c = spline.c[:, i]                                   # c0 x^3 + c1 x^2 + c2 x + c3
    x = spline.x[i + 1] - spline.x[i] if at_end else 0.0
    return np.stack([
        ((c[0] * x + c[1]) * x + c[2]) * x + c[3],
        (3 * c[0] * x + 2 * c[1]) * x + c[2],
        6 * c[0] * x + 2 * c[1],
        6 * c[0],
    ])


def thesis_vectors(points: np.ndarray, b: np.ndarray, c: np.ndarray):
    """The thesis' control vectors (thesis 4.2.1) of every span i (P_i, B_i, C_i, P_{i+1}):
    A_i = P_{i,3} - P_{i,0}, B_i = P_{i,1} - P_{i,0}, C_i = P_{i,3} - P_{i,2}; and k_i."""
    nxt = np.roll(points, -1, axis=0)
    a_vec, b_vec, c_vec = nxt - points, b - points, nxt - c
    h = np.diff(chord_parameters(points))
    k = np.roll(h, 1) / h                                # k_i = h_{i-1} / h_i (cyclic)
    return a_vec, b_vec, c_vec, k


# --- closed sections (thesis 3.1.2.1, 4.2.2) -------------------------------


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_closed_section_interpolates_the_control_points(points):
    spline = closed_section(points)
    np.testing.assert_allclose(spline(spline.x[:-1]), points, rtol=0, atol=1e-14)
    np.testing.assert_allclose(spline(spline.x[-1]), points[0], rtol=0, atol=1e-13)


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_closed_section_is_c2_at_every_joint_and_the_seam(points):
    spline = closed_section(points)
    k = len(points)
    for i in range(k):                                    # joint between span i-1 and span i
        left = span_derivatives(spline, (i - 1) % k, at_end=True)
        right = span_derivatives(spline, i, at_end=False)
        np.testing.assert_allclose(left[:3], right[:3], rtol=0, atol=1e-11)
    # a cubic spline: the third derivative does jump somewhere (not one polynomial)
    jumps = [np.abs(span_derivatives(spline, i - 1, True)[3] - span_derivatives(spline, i, False)[3]).max()
             for i in range(1, k)]
    assert max(jumps) > 1e-6


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_bezier_controls_satisfy_thesis_eq_4_3(points):
    # Derivation (thesis 4.2.1, control vectors A, B, C, D = P2 - P1 = A - B - C;
    # span i on t in [0, 1] has R'(0) = 3B_i, R'(1) = 3C_i, R''(0) = 6(D_i - B_i),
    # R''(1) = 6(C_i - D_i); in the common chord-length parameter span i is h_i long):
    #   C1:  R'_{i-1}(1) = k_i R'_i(0)       ->  C_{i-1} = k_i B_i              (eq. 4-1)
    #   C2:  R''_{i-1}(1) = k_i^2 R''_i(0)   ->  C_{i-1} - D_{i-1} = k_i^2 (D_i - B_i)
    # with k_i = h_{i-1} / h_i = |A_{i-1}| / |A_i| (thesis 4.2.2).  Substituting
    # D_{i-1} = A_{i-1} - B_{i-1} - k_i B_i and D_i = A_i - B_i - k_{i+1} B_{i+1}:
    #   B_{i-1} + 2 k_i (k_i + 1) B_i + k_i^2 k_{i+1} B_{i+1} = A_{i-1} + k_i^2 A_i   (eq. 4-3)
    # — docs/contract.md#shape's transcription exactly, read with the thesis' control *vectors*
    # (A_i the chord P_{i+1} - P_i, B_i = B-point - P_i) and span i from P_i to P_{i+1}.
    b, c = bezier_controls(points)
    a_vec, b_vec, c_vec, k = thesis_vectors(points, b, c)
    kn = np.roll(k, -1)[:, None]                          # k_{i+1}
    kk = k[:, None]
    prev = lambda x: np.roll(x, 1, axis=0)                # noqa: E731  x_{i-1}
    nxt = lambda x: np.roll(x, -1, axis=0)                # noqa: E731  x_{i+1}
    np.testing.assert_allclose(prev(c_vec), kk * b_vec, rtol=0, atol=1e-13)                # eq. 4-1
    lhs = prev(b_vec) + 2 * kk * (kk + 1) * b_vec + kk**2 * kn * nxt(b_vec)
    rhs = prev(a_vec) + kk**2 * a_vec
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-12)                                # eq. 4-3
    np.testing.assert_allclose(k, np.roll(np.linalg.norm(a_vec, axis=1), 1) / np.linalg.norm(a_vec, axis=1))


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_independent_solve_of_the_thesis_periodic_system_matches_scipy(points):
    # thesis 4.2.2: n equations (4-3), cyclic, for the n unknown vectors B_i; then C_i by (4-1)
    a_vec = np.roll(points, -1, axis=0) - points
    h = np.linalg.norm(a_vec, axis=1)
    n = len(points)
    k = np.roll(h, 1) / h
    system = np.zeros((n, n))
    for i in range(n):
        system[i, (i - 1) % n] += 1.0
        system[i, i] += 2.0 * k[i] * (k[i] + 1.0)
        system[i, (i + 1) % n] += k[i] ** 2 * k[(i + 1) % n]
    rhs = np.roll(a_vec, 1, axis=0) + k[:, None] ** 2 * a_vec
    b_vec = np.linalg.solve(system, rhs)
    c_vec = np.roll(k, -1)[:, None] * np.roll(b_vec, -1, axis=0)          # C_i = k_{i+1} B_{i+1}
    b, c = bezier_controls(points)
    np.testing.assert_allclose(points + b_vec, b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.roll(points, -1, axis=0) - c_vec, c, rtol=0, atol=1e-12)


def test_bezier_spans_reproduce_the_spline():
    points = SECTIONS[2]
    spline = closed_section(points)
    b, c = bezier_controls(points)
    s = np.linspace(0, 1, 7)[:, None]
    for i in range(len(points)):
        p0, p3 = points[i], points[(i + 1) % len(points)]
        bezier = ((1 - s) ** 3 * p0 + 3 * (1 - s) ** 2 * s * b[i]
                  + 3 * (1 - s) * s**2 * c[i] + s**3 * p3)
        t = spline.x[i] + s[:, 0] * (spline.x[i + 1] - spline.x[i])
        np.testing.assert_allclose(bezier, spline(t), rtol=0, atol=1e-13)


# --- open profiles (thesis 4.2.3) ------------------------------------------


def thesis_open_solve(t: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bezier vectors of the thesis' open curve through p (n+1 points, n >= 3 spans),
    solved independently: unknowns B_0..B_{n-1} and C_{n-1}; (4-3) at the n-1 inner
    joints; (4-4) third-derivative continuity at the second and second-to-last
    joints, R'''_i = 6(3 C_i - 2 A_i + 3 B_i) (thesis: 6(3 k_{i+1} B_{i+1} - 2A_i + 3B_i)).
    Returns (B (n, D), C (n, D)) as control vectors."""
    n = len(p) - 1
    h = np.diff(t)
    a_vec = np.diff(p, axis=0)
    k = np.concatenate([[np.nan], h[:-1] / h[1:]])        # k_i = h_{i-1}/h_i, i = 1..n-1
    nu = n + 1                                            # x = [B_0..B_{n-1}, C_{n-1}]

    def c_row(i):                                         # coefficients of C_i in x
        row = np.zeros(nu)
        if i == n - 1:
            row[n] = 1.0
        else:
            row[i + 1] = k[i + 1]                         # C_i = k_{i+1} B_{i+1}
        return row

    def b_row(i):
        row = np.zeros(nu)
        row[i] = 1.0
        return row

    rows, rhs = [], []
    for i in range(1, n):                                 # C2 at joint i: C_{i-1} - D_{i-1} = k_i^2 (D_i - B_i)
        # D_j = A_j - B_j - C_j
        lhs = c_row(i - 1) - (-b_row(i - 1) - c_row(i - 1)) - k[i] ** 2 * (-b_row(i) - c_row(i) - b_row(i))
        rows.append(lhs)
        rhs.append(a_vec[i - 1] + k[i] ** 2 * a_vec[i])
        # C1 is built in through C_{i-1} = k_i B_i
    third = lambda i: (3 * c_row(i) + 3 * b_row(i), -2 * a_vec[i])  # noqa: E731  R'''_i / 6 = row.x + const
    for i in (1, n - 1):                                  # thesis eq. 4-4: R'''_{i-1} = k_i^3 R'''_i
        (r0, c0), (r1, c1) = third(i - 1), third(i)
        rows.append(r0 - k[i] ** 3 * r1)
        rhs.append(-(c0 - k[i] ** 3 * c1))
    x = np.linalg.solve(np.array(rows), np.array(rhs))
    b_vec = x[:n]
    c_vec = np.array([c_row(i) @ x for i in range(n)])
    return b_vec, c_vec


@pytest.mark.parametrize("n_points", [4, 5, 7])
def test_independent_solve_of_the_thesis_open_system_matches_not_a_knot(n_points):
    rng = np.random.default_rng(n_points)
    p = np.cumsum(rng.normal(size=(n_points, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    spline = open_profile(t, p)
    h = np.diff(t)[:, None]
    slope = spline(t, 1)
    b_vec, c_vec = thesis_open_solve(t, p)
    np.testing.assert_allclose(h * slope[:-1] / 3, b_vec, rtol=0, atol=1e-12)
    np.testing.assert_allclose(h * slope[1:] / 3, c_vec, rtol=0, atol=1e-12)


def test_open_profile_is_c2_with_third_derivative_continuity_at_second_and_second_to_last_joints():
    rng = np.random.default_rng(1)
    p = np.cumsum(rng.normal(size=(6, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    spline = open_profile(t, p)
    np.testing.assert_allclose(spline(t), p, rtol=0, atol=1e-13)
    for i in range(1, 5):
        left, right = span_derivatives(spline, i - 1, True), span_derivatives(spline, i, False)
        np.testing.assert_allclose(left[:3], right[:3], rtol=0, atol=1e-11)
        if i in (1, 4):
            np.testing.assert_allclose(left[3], right[3], rtol=0, atol=1e-10)


def test_open_profile_small_cases_line_and_parabola():
    t2, p2 = np.array([0.0, 2.0]), np.array([[0.0, 1.0], [2.0, 3.0]])
    line = open_profile(t2, p2)                           # two keyframes: a straight line
    np.testing.assert_allclose(line.c[:2], 0.0, atol=1e-15)
    t3 = np.array([0.0, 1.0, 3.0])
    p3 = np.array([[0.0], [1.0], [0.5]])
    parabola = open_profile(t3, p3)                       # three keyframes: the parabola
    np.testing.assert_allclose(parabola.c[0], 0.0, atol=1e-14)
    q = np.polyfit(t3, p3[:, 0], 2)
    x = np.linspace(0, 3, 11)
    np.testing.assert_allclose(parabola(x)[:, 0], np.polyval(q, x), atol=1e-13)


@pytest.mark.parametrize("end", ["start", "end"])
def test_open_profile_two_keyframes_with_a_clamp_is_a_parabola(end):
    t, p, m = np.array([0.0, 1.5]), np.array([[0.0, 0.0], [1.0, 1.2]]), np.array([1.0, 0.0])
    kw = {"start_slope": m} if end == "start" else {"end_slope": m}
    spline = open_profile(t, p, **kw)
    np.testing.assert_allclose(spline.c[0], 0.0, atol=1e-14)
    np.testing.assert_allclose(spline(t[0] if end == "start" else t[1], 1), m, atol=1e-14)
    np.testing.assert_allclose(spline(t), p, atol=1e-14)


def test_open_profile_clamped_end_has_the_given_slope_and_keeps_not_a_knot_at_the_other():
    rng = np.random.default_rng(2)
    p = np.cumsum(rng.normal(size=(5, 3)), axis=0)
    t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    m0 = np.array([1.0, 0.0, 0.0])
    spline = open_profile(t, p, start_slope=m0)
    np.testing.assert_allclose(spline(t[0], 1), m0, atol=1e-13)
    left, right = span_derivatives(spline, 2, True), span_derivatives(spline, 3, False)
    np.testing.assert_allclose(left[3], right[3], atol=1e-10)          # second-to-last joint


@pytest.mark.parametrize("n_knots", [2, 3, 4, 6])
@pytest.mark.parametrize("clamps", [(False, False), (True, False), (False, True), (True, True)])
def test_batched_open_profile_slopes_match_scipy_per_column(n_knots, clamps):
    rng = np.random.default_rng(10 * n_knots + 2 * clamps[0] + clamps[1])
    n_cols = 9
    y = rng.normal(size=(n_knots, n_cols, 3))
    t = np.cumsum(rng.uniform(0.2, 2.0, size=(n_knots, n_cols)), axis=0)
    m0 = rng.normal(size=(n_cols, 3)) if clamps[0] else None
    m1 = rng.normal(size=(n_cols, 3)) if clamps[1] else None
    slopes = open_profile_slopes(t, y, m0, m1)
    frac = np.linspace(0, 1, 5)
    for j in range(n_cols):
        spline = open_profile(t[:, j], y[:, j],
                              None if m0 is None else m0[j], None if m1 is None else m1[j])
        np.testing.assert_allclose(slopes[:, j], spline(t[:, j], 1), rtol=1e-12, atol=1e-12)
        for k in range(n_knots - 1):
            x = t[k, j] + frac * (t[k + 1, j] - t[k, j])
            np.testing.assert_allclose(hermite_eval(t, y, slopes, k, frac)[:, j], spline(x),
                                       rtol=1e-12, atol=1e-12)


# --- arc length and equal-arc resampling (thesis 3.1.2.2) ------------------


def quad_arc(spline, a: float, b: float) -> float:
    """Adaptive-quadrature arc length (independent of the Gauss tables), split at knots."""
    cuts = np.concatenate([[a], spline.x[(spline.x > a) & (spline.x < b)], [b]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationWarning)
        return sum(quad(lambda x: np.linalg.norm(spline(x, 1)), lo, hi,
                        epsabs=1e-15, epsrel=1e-14, limit=200)[0] for lo, hi in zip(cuts[:-1], cuts[1:]))


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_span_arc_lengths_match_adaptive_quadrature(points):
    spline = closed_section(points)
    expected = [quad_arc(spline, a, b) for a, b in zip(spline.x[:-1], spline.x[1:])]
    np.testing.assert_allclose(span_arc_lengths(spline), expected, rtol=1e-12)
    edges, cum = arc_table(spline)
    assert edges[0] == spline.x[0] and edges[-1] == spline.x[-1] and np.all(np.diff(cum) > 0)


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
@pytest.mark.parametrize("n", [17, 96, 333])
def test_resampled_points_are_at_equal_arc_length(points, n):
    spline = closed_section(points)
    t = equal_arc_parameters(spline, n)
    assert t[0] == spline.x[0] and np.all(np.diff(t) > 0) and t[-1] < spline.x[-1]
    bounds = np.append(t, spline.x[-1])
    arcs = np.array([quad_arc(spline, a, b) for a, b in zip(bounds[:-1], bounds[1:])])
    np.testing.assert_allclose(arcs, arcs.mean(), rtol=1e-9)
    ring = resample_equal_arc(points, n)
    np.testing.assert_allclose(ring, spline(t), rtol=0, atol=1e-14)    # on the curve


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_resampling_starts_exactly_at_the_first_control_point(points):
    ring = resample_equal_arc(points, 50)
    assert ring.shape == (50, 2)
    assert np.array_equal(ring[0], points[0])


def test_resampled_chords_are_equal_on_a_circle_and_converge_to_arc_spacing():
    angle = 2 * np.pi * np.arange(16) / 16
    circle = np.column_stack([np.cos(angle), np.sin(angle)])
    for n, tol in [(96, 1e-5), (512, 1e-6)]:
        ring = resample_equal_arc(circle, n)
        chords = np.linalg.norm(np.diff(np.vstack([ring, ring[:1]]), axis=0), axis=1)
        assert np.ptp(chords) / chords.mean() < tol
    # a general section: chords differ only by the curvature term, chord = arc (1 - O(arc^2))
    spline = closed_section(SECTIONS[2])
    length = span_arc_lengths(spline).sum()
    for n in (200, 2000):
        ring = resample_equal_arc(SECTIONS[2], n)
        chords = np.linalg.norm(np.diff(np.vstack([ring, ring[:1]]), axis=0), axis=1)
        assert 0 < 1 - chords.sum() / length < 50.0 / n**2
        assert chords.max() <= length / n * (1 + 1e-12)


def test_control_arc_fractions_are_the_u_of_the_control_points():
    np.testing.assert_allclose(control_arc_fractions(SECTIONS[0]), [0, 0.25, 0.5, 0.75], atol=1e-14)
    points = SECTIONS[3]
    u = control_arc_fractions(points)
    assert u[0] == 0 and np.all(np.diff(u) > 0) and u[-1] < 1
    spline = closed_section(points)
    total = quad_arc(spline, spline.x[0], spline.x[-1])
    for i in (3, 7):
        assert u[i] == pytest.approx(quad_arc(spline, 0.0, spline.x[i]) / total, rel=1e-12)
    ring, u2 = resample_section(points, 64)
    np.testing.assert_array_equal(u, u2)
    np.testing.assert_array_equal(ring, resample_equal_arc(points, 64))


# --- moduli interpolation ---------------------------------------------------


def test_pchip_is_scipy_s_to_the_bit():
    """``pchip`` (numpy) against scipy's PchipInterpolator, and ``periodic_pchip`` against it on
    the data wrapped once each side: random knots and values (1-, 2- and 3-d), flat spans, ties
    and zero slopes, inside, at and beyond the knots -- the same bits, so the sweep's moduli are
    what they were."""
    from scipy.interpolate import PchipInterpolator

    rng = np.random.default_rng(7)
    for trial in range(300):
        k = int(rng.integers(2, 10))
        x = np.cumsum(rng.uniform(0.05, 1.0, k))
        y = rng.normal(size=[(k,), (k, 3), (k, 2, 2)][trial % 3])
        if trial % 4 == 0:
            y = np.round(y)                                # zero slopes, ties, sign changes
        u = np.concatenate([rng.uniform(x[0] - 0.5, x[-1] + 0.5, 30), x])
        np.testing.assert_array_equal(pchip(x, y, u), PchipInterpolator(x, y, axis=0)(u))
        xp = rng.permutation(np.sort(rng.choice(1000, k, replace=False)) / 1000.0)
        order = np.argsort(xp, kind="stable")
        xs, ys = xp[order], y[order]
        u = rng.random(30)
        wrapped = PchipInterpolator(np.concatenate([xs - 1, xs, xs + 1]), np.concatenate([ys, ys, ys]), axis=0)
        np.testing.assert_array_equal(periodic_pchip(xp, y, u), wrapped(u % 1.0))


def test_periodic_pchip_interpolates_stays_in_range_and_wraps():
    x = np.array([0.0, 0.2, 0.45, 0.8])
    y = np.array([1.0, 3.0, 0.5, 2.0])
    np.testing.assert_allclose(periodic_pchip(x, y, x), y, atol=1e-14)
    u = np.linspace(0, 1, 2001, endpoint=False)
    values = periodic_pchip(x, y, u)
    assert values.min() >= y.min() - 1e-14 and values.max() <= y.max() + 1e-14
    eps = 1e-7                                             # continuous across u = 0 / 1
    assert periodic_pchip(x, y, np.array([1 - eps]))[0] == pytest.approx(periodic_pchip(x, y, np.array([0.0]))[0], abs=1e-5)
    # between two data points the value stays between them (no overshoot)
    between = values[(u > 0.45) & (u < 0.8)]
    assert between.min() >= 0.5 - 1e-14 and between.max() <= 2.0 + 1e-14
    np.testing.assert_array_equal(periodic_pchip(x, np.full(4, 2.5), u), 2.5)


@pytest.mark.parametrize("points", SECTIONS, ids=IDS)
def test_numpy_closed_section_is_scipys_periodic_spline_gh14(points):
    """closed_section solves the periodic system itself (issue 14: `check` must not
    import scipy.interpolate); it is scipy's CubicSpline(periodic) to rounding."""
    from scipy.interpolate import CubicSpline

    ours = closed_section(points)
    t = chord_parameters(points)
    theirs = CubicSpline(t, np.concatenate([points, points[:1]]), bc_type="periodic")
    np.testing.assert_array_equal(ours.x, theirs.x)
    np.testing.assert_allclose(ours.c, theirs.c, rtol=1e-10, atol=1e-12 * t[-1] ** -3)
    s = np.linspace(-0.5 * t[-1], 2.3 * t[-1], 301)            # periodic beyond one turn too
    for nu in range(4):
        np.testing.assert_allclose(ours(s, nu), theirs(s, nu), rtol=1e-9, atol=1e-9)
    assert ours(s.reshape(7, 43)).shape == (7, 43, 2)
