"""Coordinates on the skin around a point, as paper laid on it: the discrete exponential map.

A print is a flat picture smoothed onto the skin from one point outwards,
without stretching along the lines that leave that point: a point of the skin
at geodesic distance r from the origin, reached leaving it in direction θ,
gets the flat coordinates r (cos θ, sin θ) in the origin's tangent frame (the
exponential map's inverse, geodesic polar coordinates).  On a sphere of radius
R this is the azimuthal equidistant projection; on a cylinder, unrolling it.

It is computed as Schmidt, Grimm & Wyvill's discrete exponential map
("Interactive decal compositing with discrete exponential maps", SIGGRAPH
2006): vertices are visited in order of their (Dijkstra, along edges) distance
from the origin, and each takes its coordinates from its already visited
neighbours p,

    u(q) = u(p) + F_p (q - p)_p                      (averaged, weights 1/|q - p|²)

with (q - p)_p the edge laid into p's tangent plane (kept at its length) and
F_p the origin's frame carried to p by the smallest rotation taking the
origin's normal to p's.  Deterministic: vertices at equal distances are
visited in index order.
"""

from __future__ import annotations

import numpy as np


def neighbours(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The vertices joined to each vertex by an edge of ``faces`` (m, 3): CSR (indptr (n+1,), indices)."""
    a = faces.astype(np.int64).ravel()
    b = faces[:, [1, 2, 0]].astype(np.int64).ravel()
    key = np.unique(np.concatenate([a * n + b, b * n + a]))                   # sorted by (from, to)
    indptr = np.searchsorted(key // n, np.arange(n + 1))
    return indptr, key % n


def carried_frames(normals: np.ndarray, origin: int, frame: np.ndarray) -> np.ndarray:
    """The origin's tangent frame (2, 3) turned onto every vertex's tangent plane: (n, 2, 3).

    The rotation taking the origin's normal a to a vertex's normal b by the
    least angle: R w = c w + v x w + (v . w) v / (1 + c), v = a x b, c = a . b
    (Rodrigues' formula); a vertex facing straight away (c = -1) keeps the frame.
    """
    a = normals[origin]
    v = np.cross(a, normals)                                      # (n, 3)
    c = normals @ a                                               # (n,)
    k = 1.0 / np.maximum(1.0 + c, 1e-9)
    out = np.empty((len(normals), 2, 3))
    for i in range(2):
        w = frame[i]
        out[:, i] = c[:, None] * w + np.cross(v, w) + (v @ w)[:, None] * v * k[:, None]
    return out


def exponential_map(vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray, origin: int,
                    frame: np.ndarray, radius: float, origin_point: np.ndarray | None = None,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Flat coordinates around ``origin`` of the vertices within ``radius`` of it.

    vertices, normals: (n, 3) float (unit normals); faces: (m, 3) int;
    origin: a vertex index; frame: (2, 3) float, orthonormal, tangent at the
    origin — the directions of the first and second coordinate; radius: how
    far (along edges) the map is made.  origin_point: (3,) a point of the
    skin at the origin vertex to measure from instead (None: the vertex).
    Returns (coords (n, 2) float, NaN beyond ``radius``; distance (n,) float,
    the Dijkstra distance along edges, inf beyond it).

    The distances and the visiting order come from scipy's Dijkstra; every
    edge's flat step F_p (q - p)_p is computed at once; only the sums in
    visiting order (each vertex needs its upwind neighbours' coordinates) are a
    Python loop over plain floats.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    vertices = np.asarray(vertices, dtype=np.float64)
    n = len(vertices)
    indptr, indices = neighbours(np.asarray(faces), n)
    source = np.repeat(np.arange(n), np.diff(indptr))
    length = np.linalg.norm(vertices[indices] - vertices[source], axis=1)
    graph = csr_matrix((np.maximum(length, 1e-300), indices, indptr), shape=(n, n))
    distance = dijkstra(graph, indices=origin, limit=radius)
    reached = np.flatnonzero(np.isfinite(distance))
    order = reached[np.lexsort((reached, distance[reached]))]                 # ties: by index
    rank = np.full(n, n)
    rank[order] = np.arange(len(order))

    # every upwind edge p -> q (p visited before q): its flat step in p's carried frame
    upwind = (rank[source] < rank[indices]) & (rank[indices] < n)
    p, q = source[upwind], indices[upwind]
    frames = carried_frames(np.asarray(normals, dtype=np.float64), origin, np.asarray(frame, dtype=np.float64))
    edge = vertices[q] - vertices[p]
    local = np.einsum("kij,kj->ki", frames[p], edge)                          # (k, 2)
    size = np.linalg.norm(local, axis=1)
    local *= (length[upwind] / np.maximum(size, 1e-300))[:, None]             # laid flat at its length
    weight = 1.0 / np.maximum(length[upwind], 1e-150) ** 2
    by_q = np.argsort(q, kind="stable")
    q_ptr = np.searchsorted(q[by_q], np.arange(n + 1))
    p_list, w_list = p[by_q].tolist(), weight[by_q].tolist()
    lx, ly = local[by_q, 0].tolist(), local[by_q, 1].tolist()
    ptr = q_ptr.tolist()

    start = vertices[origin] if origin_point is None else np.asarray(origin_point, dtype=np.float64)
    cx, cy = [0.0] * n, [0.0] * n
    cx[origin], cy[origin] = (float(x) for x in frames[origin] @ (vertices[origin] - start))
    for v in order[1:].tolist():
        sw = sx = sy = 0.0
        for e in range(ptr[v], ptr[v + 1]):
            u, w = p_list[e], w_list[e]
            sw += w
            sx += w * (cx[u] + lx[e])
            sy += w * (cy[u] + ly[e])
        cx[v], cy[v] = sx / sw, sy / sw
    coords = np.full((n, 2), np.nan)
    coords[order, 0] = np.asarray(cx)[order]
    coords[order, 1] = np.asarray(cy)[order]
    return coords, distance
