"""A fill-reducing ordering for the membrane's sparse factorisation.

SuperLU's own orderings fill the factors of a surface-mesh matrix badly
(COLAMD ~ 11 M entries, MMD(A'+A) far worse, for the default balloon's 23 k
unknowns).  A mesh is a planar-like graph, for which geometric nested dissection
is near-optimal (George 1973; Lipton, Rose & Tarjan 1979): cut the vertices by
the median plane across their widest extent, keep the vertices of one side that
touch the other side as the separator, order each side recursively and the
separator last.  Computed once per mesh on vertices, then expanded to the
3 coordinates of each vertex.
"""

from __future__ import annotations

import numpy as np

from ..lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)

#: sets this small are ordered as they come (dissecting them gains nothing)
LEAF = 48


def vertex_adjacency(faces: np.ndarray, n: int) -> sp.csr_matrix:
    """(n, n) boolean-valued adjacency of the mesh's edges."""
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    a = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    return ((a + a.T) > 0).astype(np.float64).tocsr()


def nested_dissection(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Vertex elimination order: (n,) int, a permutation of range(n)."""
    n = len(points)
    adjacency = vertex_adjacency(faces, n)
    order: list[np.ndarray] = []
    stack = [(np.arange(n), False)]
    # Depth-first, separators emitted after both halves (an explicit stack keeps it iterative).
    while stack:
        nodes, emit = stack.pop()
        if emit or len(nodes) <= LEAF:
            order.append(nodes)
            continue
        coords = points[nodes]
        centred = coords - coords.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        along = centred @ vt[0]
        rank = np.argsort(along, kind="stable")
        right = np.zeros(n, dtype=bool)
        right[nodes[rank[len(nodes) // 2:]]] = True
        left_nodes = nodes[rank[: len(nodes) // 2]]
        touches = (adjacency[left_nodes] @ right.astype(np.float64)) > 0
        separator = left_nodes[touches]
        stack.append((separator, True))
        stack.append((nodes[rank[len(nodes) // 2:]], False))
        stack.append((left_nodes[~touches], False))
    return np.concatenate(order)


def dof_order(vertex_order: np.ndarray) -> np.ndarray:
    """The vertex order expanded to dofs 3 v + c: (3n,) int."""
    return (3 * vertex_order[:, None] + np.arange(3)).ravel()
