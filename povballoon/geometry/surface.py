"""The balloon skin as a ring grid closed by two poles, and its triangulation.

Every balloon shape goes through this one representation (the sweep builds it,
every deformation maps it to another one, the emitter and the OBJ exporter
triangulate it), so the topology is the same at every frame: a sphere.

Vertex order of the flattened skin, used everywhere (mesh2, OBJ, stretch):
    0                      the base pole (v = 0)
    1 + i*A + j            ring i (0 = nearest the base), point j around
    1 + R*A                the top pole (v = 1)

Orientation convention: for every face (a, b, c) the numeric cross product
(b - a) x (c - a) points out of the balloon, so the signed volume
sum(a . (b x c)) / 6 is positive.  Coordinates are POV-Ray's own (left-handed,
y up); the storyboard is written in them too, so no change of handedness
happens anywhere (``pov_from_world`` is the identity by contract).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True, eq=False)
class Surface:
    """A closed skin with grid topology.

    rings:  (R, A, 3) float — ring i, point j around (j = 0 at the first control point)
    poles:  (2, 3) float    — [base pole, top pole]
    u:      (A,) float      — u of each column, in [0, 1), increasing
    v:      (R,) float      — v of each ring, in (0, 1), increasing
    moduli: (R, A) float    — elastic modulus M at every ring point, > 0
    pole_moduli: (2,) float — M at the two poles
    body:   (first, last)   — ring indices of the end keyframe sections; the rings
                              before ``first`` and after ``last`` (and their pole)
                              are the rolled lips closing open ends.  Where an end
                              is a pole keyframe there is no lip: ``first == 0``
                              or ``last == R - 1``.  None: no lips at all.
    spine_s: (R*A + 2,) float or None — on a curved spine, the arc length s at which
                              the sweep placed each vertex (vertex order), kept through
                              every deformation; None for a straight axis.
    """

    rings: np.ndarray
    poles: np.ndarray
    u: np.ndarray
    v: np.ndarray
    moduli: np.ndarray
    pole_moduli: np.ndarray
    body: tuple[int, int] | None = None
    spine_s: np.ndarray | None = None

    @property
    def lips(self) -> tuple[bool, bool]:
        """(base end is a lip, top end is a lip)."""
        if self.body is None:
            return (False, False)
        first, last = self.body
        return (first > 0, last < self.n_rings - 1)

    @property
    def n_rings(self) -> int:
        return self.rings.shape[0]

    @property
    def n_around(self) -> int:
        return self.rings.shape[1]

    @property
    def vertices(self) -> np.ndarray:
        """(R*A + 2, 3) float, in the vertex order of this module."""
        return np.concatenate([self.poles[:1], self.rings.reshape(-1, 3), self.poles[1:]])

    @property
    def vertex_moduli(self) -> np.ndarray:
        """(R*A + 2,) float, aligned with :attr:`vertices`."""
        return np.concatenate([self.pole_moduli[:1], self.moduli.ravel(), self.pole_moduli[1:]])

    def with_vertices(self, vertices: np.ndarray) -> "Surface":
        """The same skin (topology, uv, moduli) with new vertex positions (R*A + 2, 3)."""
        R, A = self.n_rings, self.n_around
        vertices = np.asarray(vertices, dtype=np.float64)
        return replace(
            self,
            rings=vertices[1:-1].reshape(R, A, 3),
            poles=np.stack([vertices[0], vertices[-1]]),
        )


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A triangulated skin, ready to emit.

    vertices: (n, 3) float
    normals:  (n, 3) float, unit, outward (smooth, area-weighted)
    faces:    (m, 3) int   — indices into vertices (and normals)
    uv:       (k, 2) float — texture coordinates; the seam column u = 1 is duplicated
    uv_faces: (m, 3) int   — indices into uv, per face corner
    """

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    uv_faces: np.ndarray


def grid_faces(n_rings: int, n_around: int) -> np.ndarray:
    """Triangles of a closed R x A ring grid with two poles: (2*A*R, 3) int.

    Outward by the module's convention when rings go base -> top and the points
    of a ring go counter-clockwise seen from the top in a right-handed reading
    of the numbers (section x, y with y = axis x x).
    """
    R, A = n_rings, n_around
    j = np.arange(A)
    jn = (j + 1) % A
    top = 1 + R * A
    ring = lambda i, jj: 1 + i * A + jj  # noqa: E731

    base_fan = np.stack([np.zeros(A, int), ring(0, jn), ring(0, j)], axis=1)
    top_fan = np.stack([np.full(A, top), ring(R - 1, j), ring(R - 1, jn)], axis=1)
    i = np.arange(R - 1)[:, None]
    a, b = ring(i, j), ring(i, jn)            # ring i
    c, d = ring(i + 1, j), ring(i + 1, jn)    # ring i+1
    quads_1 = np.stack([a, b, d], axis=-1).reshape(-1, 3)
    quads_2 = np.stack([a, d, c], axis=-1).reshape(-1, 3)
    quads = np.stack([quads_1, quads_2], axis=1).reshape(-1, 3)
    return np.concatenate([base_fan, quads, top_fan]).astype(np.int64)


def grid_uv(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    """uv table and per-corner uv indices matching :func:`grid_faces`.

    uv: (R*(A+1) + 2*A, 2) — ring points with the seam column duplicated at u = 1,
        then A base-pole corners and A top-pole corners (u at the fan's middle).
    """
    R, A = surface.n_rings, surface.n_around
    u_col = np.append(surface.u, 1.0)                      # (A+1,)
    uu, vv = np.meshgrid(u_col, surface.v)                 # (R, A+1)
    ring_uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    u_mid = 0.5 * (u_col[:-1] + u_col[1:])
    base_uv = np.stack([u_mid, np.zeros(A)], axis=1)
    top_uv = np.stack([u_mid, np.ones(A)], axis=1)
    uv = np.concatenate([ring_uv, base_uv, top_uv])

    j = np.arange(A)
    ring = lambda i, jj: i * (A + 1) + jj  # noqa: E731
    base0 = R * (A + 1)
    top0 = base0 + A
    base_fan = np.stack([base0 + j, ring(0, j + 1), ring(0, j)], axis=1)
    top_fan = np.stack([top0 + j, ring(R - 1, j), ring(R - 1, j + 1)], axis=1)
    i = np.arange(R - 1)[:, None]
    a, b = ring(i, j), ring(i, j + 1)
    c, d = ring(i + 1, j), ring(i + 1, j + 1)
    q1 = np.stack([a, b, d], axis=-1).reshape(-1, 3)
    q2 = np.stack([a, d, c], axis=-1).reshape(-1, 3)
    quads = np.stack([q1, q2], axis=1).reshape(-1, 3)
    return uv, np.concatenate([base_fan, quads, top_fan]).astype(np.int64)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Smooth unit vertex normals, area-weighted face normals summed: (n, 3)."""
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    face_n = np.cross(b - a, c - a)                         # length = 2 * area
    corners = faces.ravel()                                 # (3m,)
    weights = np.repeat(face_n, 3, axis=0)                  # (3m, 3), one row per corner
    n = np.stack([np.bincount(corners, weights[:, c], minlength=len(vertices)) for c in range(3)], axis=1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def triangulate(surface: Surface) -> TriMesh:
    """The skin as a :class:`TriMesh` with smooth normals and seam-aware uv."""
    faces = grid_faces(surface.n_rings, surface.n_around)
    vertices = surface.vertices
    uv, uv_faces = grid_uv(surface)
    return TriMesh(vertices, vertex_normals(vertices, faces), faces, uv, uv_faces)
