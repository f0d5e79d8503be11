"""Distances between a skin and a triangle-mesh surface: closest points, both ways.

The designed balloon matches its target when every vertex of its inflated skin
lies on the target surface and every target vertex on the inflated skin (a
one-sided measure would pass a skin that covers only part of the target).  Both
directions use the same query: the closest point of a triangle mesh to each of
a set of points, found among the faces around the mesh vertices nearest to it
(a k-d tree, scipy), each candidate by the exact point-triangle projection
(Ericson, Real-Time Collision Detection, 5.1.5: the Voronoi regions of the
corners, the edges and the face, vectorised).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: mesh vertices whose faces are searched for each query point
NEAREST = 3


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Closest points of triangles (a, b, c) to points p, all (q, 3), pairwise.

    Returns (points (q, 3), barycentric weights (q, 3) of a, b, c)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("qi,qi->q", ab, ap), np.einsum("qi,qi->q", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("qi,qi->q", ab, bp), np.einsum("qi,qi->q", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("qi,qi->q", ab, cp), np.einsum("qi,qi->q", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_face, w_face = vb / denom, vc / denom
        v_ab = d1 / (d1 - d3)
        w_ac = d2 / (d2 - d6)
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    q = len(p)
    w = np.zeros((q, 3))
    # the face, then the regions in reverse order of Ericson's tests (an earlier test wins)
    w[:, 0], w[:, 1], w[:, 2] = 1.0 - v_face - w_face, v_face, w_face
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), (np.zeros(q), 1.0 - w_bc, w_bc)),   # edge bc
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), (1.0 - w_ac, np.zeros(q), w_ac)),             # edge ac
        ((d6 >= 0) & (d5 <= d6), (np.zeros(q), np.zeros(q), np.ones(q))),                 # corner c
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), (1.0 - v_ab, v_ab, np.zeros(q))),             # edge ab
        ((d3 >= 0) & (d4 <= d3), (np.zeros(q), np.ones(q), np.zeros(q))),                 # corner b
        ((d1 <= 0) & (d2 <= 0), (np.ones(q), np.zeros(q), np.zeros(q))),                  # corner a
    ]
    for mask, (wa, wb, wc) in regions:
        w[mask] = np.column_stack([wa, wb, wc])[mask]
    w = np.nan_to_num(w, nan=1.0 / 3.0)
    return w[:, :1] * a + w[:, 1:2] * b + w[:, 2:] * c, w


@dataclass(frozen=True)
class Closest:
    """Closest points of a mesh to query points.

    points: (q, 3) the closest points; faces: (q,) the face each lies on;
    weights: (q, 3) their barycentric weights in that face's corners;
    normals: (q, 3) unit outward normals of those faces; distance: (q,)."""

    points: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    normals: np.ndarray
    distance: np.ndarray


class MeshSurface:
    """A triangle mesh to measure against: vertices (n, 3), outward faces (m, 3)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        cross = np.cross(b - a, c - a)
        self.face_area = 0.5 * np.linalg.norm(cross, axis=1)
        self.face_normals = cross / np.maximum(2.0 * self.face_area, 1e-300)[:, None]
        #: (n,) float: a third of the area of every face around each vertex
        self.vertex_area = np.bincount(self.faces.ravel(), np.repeat(self.face_area / 3.0, 3),
                                       minlength=len(self.vertices))
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self.diagonal = float(np.linalg.norm(hi - lo))
        self._tree = cKDTree(self.vertices)
        order = np.argsort(self.faces.ravel(), kind="stable")
        self._star_faces = order // 3                                       # faces by vertex
        self._star_start = np.searchsorted(self.faces.ravel()[order], np.arange(len(self.vertices) + 1))

    def closest(self, points: np.ndarray) -> Closest:
        """The closest point of this mesh to each of ``points`` (q, 3)."""
        points = np.asarray(points, dtype=np.float64)
        _, near = self._tree.query(points, k=NEAREST)
        near = near.reshape(len(points), -1)
        # candidate faces: the stars of the nearest vertices, one (query, face) pair per row
        starts, ends = self._star_start[near], self._star_start[near + 1]
        counts = (ends - starts).ravel()
        query = np.repeat(np.repeat(np.arange(len(points)), near.shape[1]), counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        faces = self._star_faces[np.repeat(starts.ravel(), counts) + offsets]
        corners = self.faces[faces]
        on, w = closest_on_triangles(points[query], *(self.vertices[corners[:, k]] for k in range(3)))
        dist2 = np.sum((points[query] - on) ** 2, axis=1)
        # the nearest candidate of every query (lexsort: by query, then distance)
        order = np.lexsort((dist2, query))
        first = order[np.searchsorted(query[order], np.arange(len(points)))]
        face = faces[first]
        return Closest(on[first], face, w[first], self.face_normals[face], np.sqrt(dist2[first]))
