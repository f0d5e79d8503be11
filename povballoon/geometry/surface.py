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

import functools
import weakref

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

    @functools.cached_property
    def vertices(self) -> np.ndarray:
        """(R*A + 2, 3) float, in the vertex order of this module; read-only, made once
        (the normals, the thinning and the emitter of a frame all read it)."""
        out = np.concatenate([self.poles[:1], self.rings.reshape(-1, 3), self.poles[1:]])
        out.flags.writeable = False
        return out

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


@functools.lru_cache(maxsize=8)
def grid_faces(n_rings: int, n_around: int) -> np.ndarray:
    """Triangles of a closed R x A ring grid with two poles: (2*A*R, 3) int, read-only.

    Outward by the module's convention when rings go base -> top and the points
    of a ring go counter-clockwise seen from the top in a right-handed reading
    of the numbers (section x, y with y = axis x x).  The same for every frame
    of a balloon, so computed once per grid size.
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
    faces = np.concatenate([base_fan, quads, top_fan]).astype(np.int64)
    faces.flags.writeable = False
    return faces


def grid_uv(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    """uv table and per-corner uv indices matching :func:`grid_faces` (read-only: every
    frame of a balloon has the same, so they are made once per column and ring layout).

    uv: (R*(A+1) + 2*A, 2) — ring points with the seam column duplicated at u = 1,
        then A base-pole corners and A top-pole corners (u at the fan's middle).
    """
    u, v = np.asarray(surface.u, dtype=np.float64), np.asarray(surface.v, dtype=np.float64)
    return _grid_uv(u.tobytes(), v.tobytes())


@functools.lru_cache(maxsize=8)
def _grid_uv(u_bytes: bytes, v_bytes: bytes) -> tuple[np.ndarray, np.ndarray]:
    u, v = np.frombuffer(u_bytes), np.frombuffer(v_bytes)
    R, A = len(v), len(u)
    u_col = np.append(u, 1.0)                      # (A+1,)
    uu, vv = np.meshgrid(u_col, v)                 # (R, A+1)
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
    uv_faces = np.concatenate([base_fan, quads, top_fan]).astype(np.int64)
    uv.flags.writeable = uv_faces.flags.writeable = False
    return uv, uv_faces


def unit(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` along the last axis, any shape (..., d); zero vectors stay zero."""
    v = np.asarray(v, dtype=np.float64)
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(length > 0, length, 1.0)


def cross3(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """p x q row by row for (m, 3) arrays: (m, 3), as np.cross but ~3x faster on big arrays."""
    p0, p1, p2 = p[:, 0], p[:, 1], p[:, 2]
    q0, q1, q2 = q[:, 0], q[:, 1], q[:, 2]
    return np.stack([p1 * q2 - p2 * q1, p2 * q0 - p0 * q2, p0 * q1 - p1 * q0], axis=1)


#: results computed from read-only arrays, by the arrays (see _memo)
_MEMO: dict[tuple, tuple[tuple, object]] = {}


def _memo(kind: str, arrays: tuple[np.ndarray, ...], make):
    """``make()``, computed once while ``arrays`` are the same read-only arrays.

    A frame's skin is built once and then read by the normals, the thinning and
    the emitter; each asks for the same face products.  Writable arrays (which
    could change under the memo) are never memoised.
    """
    if any(a.flags.writeable for a in arrays):
        return make()
    key = (kind,) + tuple(id(a) for a in arrays)
    hit = _MEMO.get(key)
    if hit is not None and all(ref() is a for ref, a in zip(hit[0], arrays)):
        return hit[1]
    value = make()
    if len(_MEMO) >= 32:
        _MEMO.clear()
    # an entry goes as soon as one of its arrays does (a frame's skin lives for one frame)
    forget = lambda _ref, key=key: _MEMO.pop(key, None)  # noqa: E731
    _MEMO[key] = (tuple(weakref.ref(a, forget) for a in arrays), value)
    return value


def _columns(faces: np.ndarray) -> np.ndarray:
    """faces.T as a contiguous (3, m) array (memoised for the read-only grid faces)."""
    return _memo("columns", (faces,), lambda: np.ascontiguousarray(faces.T))


def face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(b - a) x (c - a) of every face: (3, m) -- components first --, outward, of length
    twice the face's area.

    Worked in rows of one component over all faces (contiguous gathers and
    products: ~4x faster than fancy-indexing (m, 3) rows and ``np.cross``).
    """
    def make() -> np.ndarray:
        v = np.ascontiguousarray(vertices.T)                        # (3, n)
        ia, ib, ic = _columns(faces)                                # (m,) each
        a = np.take(v, ia, axis=1)
        e1 = np.take(v, ib, axis=1) - a
        e2 = np.take(v, ic, axis=1) - a
        out = np.stack([e1[1] * e2[2] - e1[2] * e2[1],
                        e1[2] * e2[0] - e1[0] * e2[2],
                        e1[0] * e2[1] - e1[1] * e2[0]])
        out.flags.writeable = False
        return out

    return _memo("cross", (vertices, faces), make)


def corner_sums(faces: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum over the faces around each vertex of a per-face value: (m,) -> (n,); (d, m) -> (d, n)."""
    if values.ndim == 2:
        return np.stack([corner_sums(faces, row, n) for row in values])
    ia, ib, ic = _columns(faces)
    return np.bincount(ia, values, n) + np.bincount(ib, values, n) + np.bincount(ic, values, n)


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A third of the area of every triangle around each vertex (its lumped,
    barycentric area): (n,) float; they sum to the mesh's area."""
    x, y, z = face_cross(vertices, faces)                        # twice each face's area
    return corner_sums(faces, np.sqrt(x * x + y * y + z * z) / 6.0, len(vertices))


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Smooth unit vertex normals, area-weighted face normals summed: (n, 3)."""
    n = corner_sums(faces, face_cross(vertices, faces), len(vertices))   # (3, n); |cross| = 2 * area
    length = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    return (n / np.where(length > 0, length, 1.0)).T


def triangulate(surface: Surface) -> TriMesh:
    """The skin as a :class:`TriMesh` with smooth normals and seam-aware uv."""
    faces = grid_faces(surface.n_rings, surface.n_around)
    vertices = surface.vertices
    uv, uv_faces = grid_uv(surface)
    return TriMesh(vertices, vertex_normals(vertices, faces), faces, uv, uv_faces)
