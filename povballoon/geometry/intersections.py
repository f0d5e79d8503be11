"""Exact self-intersection of triangle meshes: does any triangle pass through another?

The test behind "no skin intersects itself or another" (tests/test_twisting.py):
every pair of triangles whose boxes overlap is decided by the signs of exact
orientation predicates, so a pair is never called clear (or crossing) by a
rounding error.  orient3d(a, b, c, d), the sign of det[b - a, c - a, d - a], is
evaluated in floating point with Shewchuk's static error bound (Shewchuk 1997,
"Adaptive precision floating-point arithmetic and fast robust geometric
predicates"); where the bound cannot tell the sign, the determinant is computed
exactly in rational arithmetic (a float is a dyadic rational: ``fractions.Fraction``).

Two closed triangles that do not share a vertex meet iff an edge of one meets the
other (their intersection is a segment, a point or a polygon whose boundary points
lie on their edges).  A segment meets a triangle it crosses the plane of iff the
segment's line passes the triangle's three edges on one side each (orient3d of the
segment with each edge, all of one sign or zero); a coplanar one is decided in the
plane by orient2d in the projection that drops the normal's largest axis.

Triangles sharing an edge (neighbours) are not tested; triangles sharing one vertex v
meet elsewhere iff the edge opposite v of either meets the other, or, lying in one
plane, an edge from v of one runs into the other's corner at v.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from scipy.spatial import cKDTree

_EPS = 2.0 ** -53
_O3_BOUND = (7.0 + 56.0 * _EPS) * _EPS
_O2_BOUND = (3.0 + 16.0 * _EPS) * _EPS


def _exact_orient3d(a, b, c, d) -> int:
    a, b, c, d = ([Fraction(float(v)) for v in p] for p in (a, b, c, d))
    u = [b[i] - a[i] for i in range(3)]
    v = [c[i] - a[i] for i in range(3)]
    w = [d[i] - a[i] for i in range(3)]
    det = (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
           + u[2] * (v[0] * w[1] - v[1] * w[0]))
    return (det > 0) - (det < 0)


def orient3d(a, b, c, d) -> np.ndarray:
    """Exact signs (-1, 0, 1) of det[b - a, c - a, d - a] for (k, 3) point arrays.

    The float determinant is taken on the differences d - a, ... as Shewchuk's orient3d is
    (its error bound covers that form)."""
    a, b, c, d = (np.atleast_2d(np.asarray(p, dtype=np.float64)) for p in (a, b, c, d))
    ad, bd, cd = a - d, b - d, c - d
    m1 = bd[:, 0] * cd[:, 1] - cd[:, 0] * bd[:, 1]
    m2 = cd[:, 0] * ad[:, 1] - ad[:, 0] * cd[:, 1]
    m3 = ad[:, 0] * bd[:, 1] - bd[:, 0] * ad[:, 1]
    det = ad[:, 2] * m1 + bd[:, 2] * m2 + cd[:, 2] * m3
    permanent = ((np.abs(bd[:, 0] * cd[:, 1]) + np.abs(cd[:, 0] * bd[:, 1])) * np.abs(ad[:, 2])
                 + (np.abs(cd[:, 0] * ad[:, 1]) + np.abs(ad[:, 0] * cd[:, 1])) * np.abs(bd[:, 2])
                 + (np.abs(ad[:, 0] * bd[:, 1]) + np.abs(bd[:, 0] * ad[:, 1])) * np.abs(cd[:, 2]))
    sign = np.sign(det).astype(np.int64)
    unsure = np.flatnonzero(np.abs(det) <= _O3_BOUND * permanent)
    for i in unsure:
        # det[a - d, b - d, c - d] = -det[b - a, c - a, d - a]: the float form's sign is the same as
        # Shewchuk's orient3d(a, b, c, d); the exact one is taken in that same form
        sign[i] = -_exact_orient3d(a[i], b[i], c[i], d[i])
    # Shewchuk's orient3d is positive when d lies below the plane of a, b, c (counter-clockwise
    # from above): the sign of det[a - d, b - d, c - d]; return the sign of det[b - a, c - a, d - a]
    return -sign


def _orient2d(a, b, c) -> int:
    """Exact sign of det[b - a, c - a] (2-D points)."""
    det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    bound = _O2_BOUND * (abs((b[0] - a[0]) * (c[1] - a[1])) + abs((b[1] - a[1]) * (c[0] - a[0])))
    if abs(det) > bound:
        return 1 if det > 0 else -1
    a, b, c = ([Fraction(float(v)) for v in p] for p in (a, b, c))
    det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    return (det > 0) - (det < 0)


def _on_segment_2d(p, a, b) -> bool:
    """p, known collinear with a and b, lies on the closed segment [a, b]."""
    return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])


def _segments_meet_2d(a, b, c, d) -> bool:
    o1, o2, o3, o4 = _orient2d(a, b, c), _orient2d(a, b, d), _orient2d(c, d, a), _orient2d(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return ((o1 == 0 and _on_segment_2d(c, a, b)) or (o2 == 0 and _on_segment_2d(d, a, b))
            or (o3 == 0 and _on_segment_2d(a, c, d)) or (o4 == 0 and _on_segment_2d(b, c, d)))


def _inside_2d(p, t) -> bool:
    s = [_orient2d(t[i], t[(i + 1) % 3], p) for i in range(3)]
    return all(v >= 0 for v in s) or all(v <= 0 for v in s)


def _project(points, normal_axis: int):
    keep = [i for i in range(3) if i != normal_axis]
    return [(float(p[keep[0]]), float(p[keep[1]])) for p in points]


def _drop_axis(t) -> int:
    n = np.cross(t[1] - t[0], t[2] - t[0])
    return int(np.argmax(np.abs(n)))


def _segment_meets_triangle(a, b, t) -> bool:
    """The closed segment [a, b] meets the closed triangle t ((3, 3))."""
    sa, sb = orient3d(t[0:1], t[1:2], t[2:3], a[None])[0], orient3d(t[0:1], t[1:2], t[2:3], b[None])[0]
    if sa * sb > 0:
        return False
    if sa == 0 and sb == 0:                                      # in the triangle's plane
        axis = _drop_axis(t)
        (pa, pb), tri = _project((a, b), axis), _project(t, axis)
        return (_inside_2d(pa, tri) or _inside_2d(pb, tri)
                or any(_segments_meet_2d(pa, pb, tri[i], tri[(i + 1) % 3]) for i in range(3)))
    s = [orient3d(a[None], b[None], t[i][None], t[(i + 1) % 3][None])[0] for i in range(3)]
    return all(v >= 0 for v in s) or all(v <= 0 for v in s)


def _segments_meet_triangles(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(k,) bool: closed segment [a_i, b_i] meets closed triangle t_i ((k, 3), (k, 3), (k, 3, 3)),
    all at once; the coplanar ones one by one (:func:`_segment_meets_triangle`)."""
    sa = orient3d(t[:, 0], t[:, 1], t[:, 2], a)
    sb = orient3d(t[:, 0], t[:, 1], t[:, 2], b)
    out = np.zeros(len(a), dtype=bool)
    crossing = np.flatnonzero((sa * sb <= 0) & ~((sa == 0) & (sb == 0)))
    if len(crossing):
        ac, bc, tc = a[crossing], b[crossing], t[crossing]
        s = np.stack([orient3d(ac, bc, tc[:, i], tc[:, (i + 1) % 3]) for i in range(3)], axis=1)
        out[crossing] = np.all(s >= 0, axis=1) | np.all(s <= 0, axis=1)
    for i in np.flatnonzero((sa == 0) & (sb == 0)):
        out[i] = _segment_meets_triangle(a[i], b[i], t[i])
    return out


def _triangles_meet_all(t1: np.ndarray, t2: np.ndarray) -> np.ndarray:
    """(k,) bool: triangles t1_i and t2_i ((k, 3, 3)) meet (module docstring)."""
    out = np.zeros(len(t1), dtype=bool)
    for one, other in ((t1, t2), (t2, t1)):
        for i in range(3):
            out |= _segments_meet_triangles(one[:, i], one[:, (i + 1) % 3], other)
    return out


def _in_open_wedge(v, c, d, p) -> bool:
    """p (coplanar with v, c, d, projected) lies strictly inside the angle c-v-d, or on one of its
    rays beyond v."""
    turn = _orient2d(v, c, d)
    s1, s2 = _orient2d(v, c, p), _orient2d(v, p, d)
    if s1 == turn and s2 == turn:
        return True
    for ray, side in ((c, s1), (d, s2)):
        if side == 0 and (p[0] - v[0]) * (ray[0] - v[0]) + (p[1] - v[1]) * (ray[1] - v[1]) > 0:
            return True
    return False


def _fans_meet(v, a, b, c, d) -> bool:
    """Triangles (v, a, b) and (v, c, d) meet somewhere other than at v."""
    t1, t2 = np.array([v, a, b]), np.array([v, c, d])
    if _segment_meets_triangle(a, b, t2) or _segment_meets_triangle(c, d, t1):
        return True
    if orient3d(v[None], c[None], d[None], a[None])[0] != 0 or orient3d(v[None], c[None], d[None], b[None])[0] != 0:
        return False                      # an edge from v leaves the other's plane at v
    axis = _drop_axis(t2)
    pv, pa, pb, pc, pd = _project((v, a, b, c, d), axis)
    return any(_in_open_wedge(pv, pc, pd, p) for p in (pa, pb)) or any(_in_open_wedge(pv, pa, pb, p) for p in (pc, pd))


def intersecting_pairs(x: np.ndarray, faces: np.ndarray, limit: int | None = None) -> list[tuple[int, int]]:
    """Pairs (i, j), i < j, of faces of the mesh (x (n, 3), faces (m, 3) int; faces may share
    vertices by index, never by position alone) that meet other than along what they share
    (module docstring); at most ``limit`` of them (None: all)."""
    x = np.asarray(x, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    tri = x[faces]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    centre = 0.5 * (lo + hi)
    reach = float(np.max(np.linalg.norm(hi - lo, axis=1)))
    pairs = cKDTree(centre).query_pairs(reach, output_type="ndarray")
    if not len(pairs):
        return []
    i, j = pairs[:, 0], pairs[:, 1]
    overlap = np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)
    i, j = i[overlap], j[overlap]
    shared = (faces[i][:, :, None] == faces[j][:, None, :]).sum(axis=(1, 2))
    apart = shared == 0                             # (sharing an edge: neighbours, not tested)
    hits = np.zeros(len(i), dtype=bool)
    hits[apart] = _triangles_meet_all(tri[i[apart]], tri[j[apart]])
    fan = np.flatnonzero(shared == 1)
    if len(fan):
        eq = faces[i[fan]][:, :, None] == faces[j[fan]][:, None, :]
        ia, ib = eq.any(axis=2).argmax(axis=1), eq.any(axis=1).argmax(axis=1)
        k = np.arange(len(fan))
        ta, tb = tri[i[fan]], tri[j[fan]]
        v = ta[k, ia]
        a1, a2 = ta[k, (ia + 1) % 3], ta[k, (ia + 2) % 3]
        b1, b2 = tb[k, (ib + 1) % 3], tb[k, (ib + 2) % 3]
        meet = _segments_meet_triangles(a1, a2, tb) | _segments_meet_triangles(b1, b2, ta)
        # coplanar corners: an edge from v may run into the other's corner (one by one; rare)
        flat = np.flatnonzero(~meet & (orient3d(v, b1, b2, a1) == 0) & (orient3d(v, b1, b2, a2) == 0))
        for q in flat:
            meet[q] = _fans_meet(v[q], a1[q], a2[q], b1[q], b2[q])
        hits[fan] = meet
    out = [(int(min(a, b)), int(max(a, b))) for a, b in zip(i[hits], j[hits])]
    out = sorted(out)
    return out if limit is None else out[:limit]
