"""Gravity and buoyancy.

Gravity on the lumped masses (rubber and gas, kg):  G(x) = -sum_i m_i g . x_i.

Buoyancy is the atmosphere's hydrostatic pressure on the closed skin; its
potential is that of the displaced air, with the sign turned:

    B(x) = rho_air g . Q(x),     Q(x) = integral over the enclosed volume of x dV

and on an outward triangle mesh Q is exact, a sum over the tetrahedra (0, a, b, c):

    Q = sum_faces vol_f (a + b + c) / 4,     vol_f = a . (b x c) / 6.

A uniform translation d of the skin changes B by rho_air V g . d: the force is
-rho_air V g, the weight of the displaced air, upward.  ``VolumeMoment`` is
k g . Q for any density k (buoyancy: k = rho_air).
"""

from __future__ import annotations

import numpy as np

from .base import Energy, Last, corner_dofs, element_matrix, scatter_rows
from ...lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)


class Gravity(Energy):
    """mass: (N,) float (kg); g: (3,) float (m/s^2)."""

    def __init__(self, mass: np.ndarray, g: np.ndarray):
        self.mass, self.g = np.asarray(mass, dtype=np.float64), np.asarray(g, dtype=np.float64)

    def value(self, x):
        return -float(np.dot(self.mass, x @ self.g))

    def gradient(self, x):
        return -self.mass[:, None] * self.g[None, :]

    def hessian(self, x):
        return sp.csr_matrix((3 * len(x), 3 * len(x)))


class VolumeMoment(Energy):
    """k g . Q(x) over the skin ``faces`` (outward, global vertex indices), k in kg/m^3.

    With s = g . (a + b + c) and u = a . (b x c), a face adds k s u / 24; its
    derivatives, n_a = du/da = b x c (cyclic):

        d/da = (g u + s n_a) / 24,      d2/da2 = (g n_a^T + n_a g^T) / 24,
        d2/da db = (g n_b^T + n_a g^T + s dn_a/db) / 24,   dn_a/db = -[c]x.
    """

    def __init__(self, faces: np.ndarray, n_total: int, k: float, g: np.ndarray):
        self.faces, self.n_total, self.k = np.asarray(faces, dtype=np.int64), n_total, k
        self.g = np.asarray(g, dtype=np.float64)
        self._dofs = corner_dofs(self.faces)
        self._at = Last()                             # _parts of the last x

    def _parts(self, x):
        """The corners, their cross products, u and s at x (the last x's kept: a Newton step asks
        for the gradient and the Hessian at the same x; read only)."""
        def make():
            a, b, c = (x[self.faces[:, j]] for j in range(3))
            normals = np.stack([_cross(b, c), _cross(c, a), _cross(a, b)], axis=1)     # (m, 3, 3)
            return (a, b, c), normals, np.einsum("mi,mi->m", a, normals[:, 0]), (a + b + c) @ self.g
        return self._at.of(x, make)

    def value(self, x):
        a, b, c = (x[self.faces[:, j]] for j in range(3))
        u = np.einsum("mi,mi->m", a, _cross(b, c))
        return self.k * float(np.dot((a + b + c) @ self.g, u)) / 24.0

    def gradient(self, x):
        _, normals, u, s = self._parts(x)
        per_corner = (self.g[None, None, :] * u[:, None, None] + s[:, None, None] * normals) * (self.k / 24.0)
        return scatter_rows(self.faces.ravel(), per_corner.reshape(-1, 3), self.n_total)

    def hessian(self, x):
        return element_matrix(self.element_blocks(x), 3 * self.n_total)

    def element_blocks(self, x):
        (a, b, c), normals, u, s = self._parts(x)
        g9 = np.tile(self.g, 3)
        flat = normals.reshape(-1, 9)
        # the (3 x 3 corners) x (3 x 3 coordinates) blocks: g n_j^T + n_i g^T everywhere, as (m, 9, 9)
        # (n_i g^T is the transpose of g n_i^T; numpy broadcasts the inner axis fast, not the middle one)
        outer = flat[:, :, None] * g9
        h = outer + outer.transpose(0, 2, 1)
        # and s dn_a/db = -s [c]x in block (a, b), its transpose s [c]x in (b, a) (cyclic): linear
        # in s (a, b, c), one product with a constant (9, 81) map
        h += (s[:, None] * np.concatenate([a, b, c], axis=1) @ _SKEW_MAP).reshape(-1, 9, 9)
        h *= self.k / 24.0
        return self._dofs, h


def _skew_map() -> np.ndarray:
    """(9, 81): s (a, b, c) -> the blocks -s [c]x at (a, b), -s [a]x at (b, c), -s [b]x at (c, a)
    and their transposes, a (9, 9) matrix flattened ([v]x w = v x w)."""
    out = np.zeros((9, 81))
    entries = ((0, 1, 2, 1.0), (0, 2, 1, -1.0), (1, 0, 2, -1.0), (1, 2, 0, 1.0), (2, 0, 1, 1.0), (2, 1, 0, -1.0))
    for i, j, opposite in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        for p, q, k, sign in entries:                 # -[v]x's entry (p, q) is sign v_k
            out[3 * opposite + k, (3 * i + p) * 9 + 3 * j + q] += sign
            out[3 * opposite + k, (3 * j + q) * 9 + 3 * i + p] += sign
    return out


_SKEW_MAP = _skew_map()


def _cross(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Row-wise p x q of (m, 3) arrays: np.cross's sums, without its axis handling (a third of
    the buoyancy's cost at the dynamics' every evaluation)."""
    out = np.empty_like(p)
    out[:, 0] = p[:, 1] * q[:, 2] - p[:, 2] * q[:, 1]
    out[:, 1] = p[:, 2] * q[:, 0] - p[:, 0] * q[:, 2]
    out[:, 2] = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
    return out
