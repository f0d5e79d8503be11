"""geometry/intersections.py: exact triangle-triangle intersection, against cases whose answer is
known exactly and against ipctk's edge-triangle test (robust predicates of its own)."""

from __future__ import annotations

import ipctk
import numpy as np
import pytest

from povballoon.geometry.intersections import intersecting_pairs, orient3d

FLAT = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def pair(other: np.ndarray) -> list:
    """Does triangle ``other`` meet FLAT (z = 0), the two as one mesh of six vertices?"""
    return intersecting_pairs(np.vstack([FLAT, other]), np.array([[0, 1, 2], [3, 4, 5]]))


@pytest.mark.parametrize("z, meets", [(0.0, True), (5e-324, False), (-5e-324, True), (1e-300, False)])
def test_a_corner_on_the_plane_is_told_from_one_a_denormal_off_it(z, meets):
    """A triangle standing on FLAT with one corner at height z inside it: touching (z = 0) and
    crossing (z < 0) meet, a corner the smallest float above does not (a rounded determinant
    could not tell these apart)."""
    other = np.array([[0.25, 0.25, z], [0.3, 0.2, 1.0], [0.2, 0.3, 1.0]])
    assert bool(pair(other)) == meets


def test_crossing_apart_and_coplanar_triangles():
    assert pair(np.array([[0.2, 0.2, -1.0], [0.3, 0.2, 1.0], [0.2, 0.3, 1.0]])) == [(0, 1)]   # pierces
    assert pair(np.array([[2.0, 2.0, -1.0], [3.0, 2.0, 1.0], [2.0, 3.0, 1.0]])) == []         # beside it
    assert pair(np.array([[0.5, 0.5, 0.0], [1.5, 0.5, 0.0], [0.5, 1.5, 0.0]])) == [(0, 1)]    # coplanar, touching
    assert pair(np.array([[0.6, 0.6, 0.0], [1.5, 0.6, 0.0], [0.6, 1.5, 0.0]])) == []          # coplanar, apart
    # an edge through the other's interior, no corner inside it (the segment-segment case)
    assert pair(np.array([[0.2, -1.0, 0.1], [0.2, 2.0, 0.1], [0.2, 0.5, -1.0]])) == [(0, 1)]


def test_triangles_sharing_a_corner_meet_only_when_one_folds_through_the_other():
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    faces = np.array([[0, 1, 2], [0, 3, 4]])
    assert intersecting_pairs(x, faces) == []                           # a flat fan, opposite corners
    x[3] = [0.6, 0.3, 0.5]
    x[4] = [0.3, 0.6, -0.5]                                             # folded through the first
    assert intersecting_pairs(x, faces) == [(0, 1)]
    x[3] = [0.5, 0.2, 0.0]
    x[4] = [0.2, 0.5, 0.0]                                              # coplanar, inside its corner
    assert intersecting_pairs(x, faces) == [(0, 1)]


def uv_sphere(rings: int = 10, around: int = 16) -> tuple[np.ndarray, np.ndarray]:
    theta = np.linspace(0, np.pi, rings + 2)[1:-1]
    phi = np.linspace(0, 2 * np.pi, around, endpoint=False)
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] * np.sin(phi),
                     np.cos(theta)[:, None] * np.ones_like(phi)], axis=2).reshape(-1, 3)
    x = np.vstack([[0, 0, 1], ring, [0, 0, -1]])
    faces = [[0, 1 + (k + 1) % around, 1 + k] for k in range(around)]
    for r in range(rings - 1):
        for k in range(around):
            a, b = 1 + r * around + k, 1 + r * around + (k + 1) % around
            faces += [[a, b, b + around], [a, b + around, a + around]]
    last = 1 + (rings - 1) * around
    faces += [[len(x) - 1, last + k, last + (k + 1) % around] for k in range(around)]
    return x, np.array(faces)


def test_a_closed_sphere_is_clear_until_a_vertex_is_pushed_through_it():
    x, faces = uv_sphere()
    assert intersecting_pairs(x, faces) == []
    x[40] *= -1.5                                # through the centre and out of the other side
    assert intersecting_pairs(x, faces) != []


def test_agrees_with_ipctk_on_crumpled_sheets():
    """Random crumpled sheets (shared vertices, many near misses): a pair meets here exactly when
    ipctk finds an edge through a triangle (the same question in general position: for triangles
    sharing no vertex, they meet iff an edge of one meets the other; for a shared corner, iff an
    opposite edge does)."""
    rng = np.random.default_rng(7)
    n = 9
    grid = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), axis=2).reshape(-1, 2) / (n - 1)
    idx = np.arange(n * n).reshape(n, n)
    faces = np.concatenate([np.stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()], 1),
                            np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()], 1)])
    edges = ipctk.edges(faces.astype(np.int32))
    agree = hits = 0
    for trial in range(40):
        amplitude = 0.01 + 0.005 * trial
        x = np.column_stack([grid, np.zeros(len(grid))]) + amplitude * rng.standard_normal((len(grid), 3))
        ours = bool(intersecting_pairs(x, faces, limit=1))
        mesh = ipctk.CollisionMesh(np.asfortranarray(x), np.asfortranarray(edges), np.asfortranarray(faces.astype(np.int32)))
        theirs = bool(ipctk.has_intersections(mesh, np.asfortranarray(x)))
        agree += ours == theirs
        hits += ours
    assert agree == 40 and 5 < hits < 40


def test_orient3d_is_exact_where_floating_point_is_not():
    # four points on the plane x + y + z = 1 in binary fractions: exactly coplanar
    a, b, c = np.array([[0.5, 0.25, 0.25]]), np.array([[0.125, 0.375, 0.5]]), np.array([[0.75, 0.125, 0.125]])
    d = np.array([[0.1, 0.2, 0.7]])                   # 0.1 + 0.2 + 0.7 != 1 in floating point
    exact = np.sign(float((sum(map(__import__("fractions").Fraction, d[0]))) - 1))
    s = orient3d(a, b, c, d)[0]
    assert s == exact * np.sign(np.linalg.det(np.stack([b[0] - a[0], c[0] - a[0], [1.0, 1.0, 1.0]])))
