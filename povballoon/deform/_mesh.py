"""Small vectorised mesh helpers shared by the deformations.

Everything here works on a :class:`~povballoon.geometry.surface.Surface`'s
flattened vertex order ``(R*A + 2, 3)`` and on the triangles of
:func:`~povballoon.geometry.surface.grid_faces`.
"""

from __future__ import annotations

import functools

from typing import TYPE_CHECKING

import numpy as np

from ..geometry.checks import volume
from ..geometry.surface import Surface, grid_faces

if TYPE_CHECKING:        # scipy.sparse is imported where it is used (start-up time)
    import scipy.sparse


@functools.lru_cache(maxsize=16)
def _faces(n_rings: int, n_around: int) -> np.ndarray:
    faces = grid_faces(n_rings, n_around)
    faces.setflags(write=False)
    return faces


def faces_of(surface: Surface) -> np.ndarray:
    """The triangles of ``surface``: (2*A*R, 3) int, read-only (cached by grid size)."""
    return _faces(surface.n_rings, surface.n_around)


@functools.lru_cache(maxsize=16)
def _edges(n_rings: int, n_around: int) -> np.ndarray:
    faces = _faces(n_rings, n_around)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    e.setflags(write=False)
    return e


def edges_of(surface: Surface) -> np.ndarray:
    """The unique undirected edges of ``surface``'s triangulation: (k, 2) int, i < j."""
    return _edges(surface.n_rings, surface.n_around)


def surface_volume(surface: Surface) -> float:
    """Enclosed volume of a skin (signed, > 0 for the outward orientation)."""
    return volume(surface.vertices, faces_of(surface))


def edge_graph(vertices: np.ndarray, edges: np.ndarray) -> scipy.sparse.csr_matrix:
    """Symmetric sparse (n, n) matrix of Euclidean edge lengths, for Dijkstra."""
    import scipy.sparse

    n = len(vertices)
    length = np.linalg.norm(vertices[edges[:, 1]] - vertices[edges[:, 0]], axis=1)
    length = np.maximum(length, 1e-15)               # a zero weight would read as "no edge"
    i = np.concatenate([edges[:, 0], edges[:, 1]])
    j = np.concatenate([edges[:, 1], edges[:, 0]])
    return scipy.sparse.csr_matrix((np.concatenate([length, length]), (i, j)), shape=(n, n))


def ray_hits(vertices: np.ndarray, faces: np.ndarray, origin: np.ndarray,
             direction: np.ndarray) -> np.ndarray:
    """Parameters t >= 0 where the ray origin + t * direction meets the mesh (Möller–Trumbore).

    vertices: (n, 3), faces: (m, 3), origin, direction: (3,).  Returns the sorted (h,) hits;
    edges and corners count (a ray through an edge may be reported twice, harmless here).
    """
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = origin - a
    bu = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    bv = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    eps = 1e-12
    hit = ok & (bu >= -eps) & (bv >= -eps) & (bu + bv <= 1 + eps) & (t >= 0)
    return np.sort(t[hit])


def axial_coordinates(vertices: np.ndarray, base: np.ndarray, direction: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Split points into distance along the axis and the offset off it.

    vertices: (n, 3); base: (3,) a point of the axis; direction: (3,) unit.
    Returns h: (n,) = (x - base) . d, and radial: (n, 3) = x - base - h d.
    """
    rel = vertices - base
    h = rel @ direction
    return h, rel - h[:, None] * direction
