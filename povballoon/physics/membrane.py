"""Constant-strain triangles of a thin incompressible membrane, and the gas volume.

Element e with rest corners X0, X1, X2 gets a 2-D orthonormal frame in its
own plane; Dm = [X1 - X0, X2 - X0] in that frame (2 x 2), B = Dm^-1.  With
current corners x, the deformation gradient (3 x 2) is

    F = [x1 - x0, x2 - x0] B = sum_a x_a G_a^T,     G = [[-B00-B10, -B01-B11], [B00, B01], [B10, B11]]

and its columns f1, f2 give the in-plane right Cauchy-Green tensor C = F^T F:

    t = tr C = |f1|^2 + |f2|^2,      d = det C = |f1 x f2|^2 = (l1 l2)^2.

The energy is E = sum_e A0_e H_e psi(t_e, d_e) (rest area, rest thickness,
the law of ``laws.py``).  Derivatives in f = (f1, f2):

    dt/df1 = 2 f1                        dd/df1 = 2 (|f2|^2 f1 - (f1.f2) f2)
    d2t/df2 = 2 I                        d2d/df1df1 = 2 |f2|^2 I - 2 f2 f2^T
                                         d2d/df1df2 = 4 f1 f2^T - 2 f2 f1^T - 2 (f1.f2) I

and the nodes follow through the constant G.  The enclosed volume of the
outward mesh is V = sum_faces a . (b x c) / 6, with dV/da = (b x c)/6 and
d2V/dadb = -[c]x / 6 (cyclic in a, b, c; [c]x the cross-product matrix).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .laws import Law, energy_td
from .ordering import dof_order, nested_dissection


#: elements whose smaller principal stretch is below this get their Hessian projected
SLACK_STRETCH = 1.0 + 1e-3


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]x for every row of v: (m, 3) -> (m, 3, 3), [v]x w = v x w."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], -1),
                     np.stack([v[:, 2], z, -v[:, 0]], -1),
                     np.stack([-v[:, 1], v[:, 0], z], -1)], axis=1)


class Membrane:
    """A membrane on a fixed triangle mesh; holds the rest-state constants.

    rest:      (n, 3) float — stress-free vertex positions
    faces:     (m, 3) int   — outward triangles
    thickness: (m,) float   — rest thickness of each element (> 0)
    law:       the rubber law
    """

    def __init__(self, rest: np.ndarray, faces: np.ndarray, thickness: np.ndarray, law: Law):
        self.rest = np.asarray(rest, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        self.law = law
        a, b, c = (self.rest[self.faces[:, k]] for k in range(3))
        e1, e2 = b - a, c - a
        n = np.cross(e1, e2)
        area2 = np.linalg.norm(n, axis=1)
        ux = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
        uy = np.cross(n / area2[:, None], ux)
        dm = np.empty((len(self.faces), 2, 2))
        dm[:, 0, 0], dm[:, 1, 0] = np.einsum("mi,mi->m", e1, ux), 0.0
        dm[:, 0, 1], dm[:, 1, 1] = np.einsum("mi,mi->m", e2, ux), np.einsum("mi,mi->m", e2, uy)
        bmat = np.linalg.inv(dm)
        self.G = np.stack([-bmat[:, 0] - bmat[:, 1], bmat[:, 0], bmat[:, 1]], axis=1)   # (m, 3, 2)
        self.rest_area = 0.5 * area2
        self.weight = self.rest_area * np.broadcast_to(np.asarray(thickness, dtype=np.float64),
                                                       (len(self.faces),))
        self.n_dofs = 3 * len(self.rest)
        self._dofs = (3 * self.faces[:, :, None] + np.arange(3)).reshape(-1, 9)      # (m, 9)
        self._natural = _Pattern(self._dofs, np.arange(self.n_dofs))
        # F's columns as one sparse product: row 2e + k of S x is f_k of element e
        m = len(self.faces)
        self._S = sp.csr_matrix((np.transpose(self.G, (0, 2, 1)).ravel(),
                                 (np.repeat(np.arange(2 * m), 3), np.repeat(self.faces, 2, axis=0).ravel())),
                                shape=(2 * m, len(self.rest)))
        self._St = self._S.T.tocsr()
        # corner -> vertex sums as one sparse product
        self._corners = sp.csr_matrix((np.ones(3 * m), (self.faces.ravel(), np.arange(3 * m))),
                                      shape=(len(self.rest), 3 * m))
        self._ordered: _Pattern | None = None

    @property
    def solve_order(self) -> np.ndarray:
        """(3n,) int: the dofs in elimination order (nested dissection, ``ordering.py``)."""
        return self.ordered_pattern.order

    @property
    def ordered_pattern(self) -> "_Pattern":
        if self._ordered is None:
            self._ordered = _Pattern(self._dofs, dof_order(nested_dissection(self.rest, self.faces)))
        return self._ordered

    # --- kinematics ---------------------------------------------------------

    def gradients(self, x: np.ndarray) -> np.ndarray:
        """F's columns per element: (m, 2, 3) float, f[:, k] = sum_a G[a, k] x_a."""
        return (self._S @ x).reshape(-1, 2, 3)

    def invariants(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(t, d) = (tr C, det C) per element."""
        f = self.gradients(x)
        return np.einsum("mki,mki->m", f, f), np.sum(np.cross(f[:, 0], f[:, 1]) ** 2, axis=1)

    def principal_stretches(self, x: np.ndarray) -> np.ndarray:
        """(m, 2) float: l1 >= l2 of every element (eigenvalues of C, square-rooted)."""
        t, d = self.invariants(x)
        disc = np.sqrt(np.maximum(0.25 * t * t - d, 0.0))
        return np.sqrt(np.stack([0.5 * t + disc, np.maximum(0.5 * t - disc, 0.0)], axis=1))

    def admissible(self, x: np.ndarray) -> bool:
        """No element flattened to zero area, and the law defined everywhere."""
        t, d = self.invariants(x)
        return bool(np.all(d > 1e-12)) and self.law.admissible(t + 1.0 / d)

    # --- energy ---------------------------------------------------------------

    def energy(self, x: np.ndarray) -> float:
        t, d = self.invariants(x)
        psi, _, _ = energy_td(self.law, t, d)
        return float(np.dot(self.weight, psi))

    def energy_gradient(self, x: np.ndarray) -> np.ndarray:
        """dE/dx: (n, 3) float."""
        f = self.gradients(x)
        t = np.einsum("mki,mki->m", f, f)
        gt, gd, d, _ = self._td_derivatives(f, hessian=False)
        _, (wt, wd), _ = energy_td(self.law, t, d)
        dw_df = (wt[:, None, None] * gt + wd[:, None, None] * gd) * self.weight[:, None, None]
        return self._St @ dw_df.reshape(-1, 3)                      # sum_e,k G[e, a, k] dw/df_k

    def energy_hessian(self, x: np.ndarray) -> sp.csr_matrix:
        """d2E/dx2: (3n, 3n) sparse, dof 3*vertex + coordinate."""
        return self._assemble(self.element_hessians(x))

    def element_hessians(self, x: np.ndarray) -> np.ndarray:
        """(m, 9, 9) float: each element's Hessian in its corners' dofs."""
        f = self.gradients(x)
        m = len(f)
        t = np.einsum("mki,mki->m", f, f)
        gt, gd, d, hd = self._td_derivatives(f)
        _, (wt, wd), (wtt, wtd, wdd) = energy_td(self.law, t, d)
        gt6, gd6 = gt.reshape(m, 6), gd.reshape(m, 6)
        hf = (wtt[:, None, None] * gt6[:, :, None] * gt6[:, None, :]
              + wtd[:, None, None] * (gt6[:, :, None] * gd6[:, None, :] + gd6[:, :, None] * gt6[:, None, :])
              + wdd[:, None, None] * gd6[:, :, None] * gd6[:, None, :]
              + wd[:, None, None] * hd.reshape(m, 6, 6))
        hf += (2.0 * wt)[:, None, None] * np.eye(6)                     # d2t/df2 = 2 I
        hf *= self.weight[:, None, None]
        # K[a i, b j] = sum_kl G[a, k] G[b, l] hf[k i, l j], as two batched products
        left = np.matmul(self.G, hf.reshape(m, 2, 18)).reshape(m, 9, 2, 3)       # (m, a i, l, j)
        return np.matmul(self.G[:, None], left).reshape(m, 9, 9)                  # (m, a i, b j)

    @staticmethod
    def _td_derivatives(f: np.ndarray, hessian: bool = True):
        """dt/df, dd/df (m, 2, 3), d (m,), d2d/df2 (m, 2, 3, 2, 3) (None unless ``hessian``)."""
        f1, f2 = f[:, 0], f[:, 1]
        s11 = np.einsum("mi,mi->m", f1, f1)
        s22 = np.einsum("mi,mi->m", f2, f2)
        s12 = np.einsum("mi,mi->m", f1, f2)
        d = s11 * s22 - s12 * s12
        gt = 2.0 * f
        gd = np.stack([2.0 * (s22[:, None] * f1 - s12[:, None] * f2),
                       2.0 * (s11[:, None] * f2 - s12[:, None] * f1)], axis=1)
        if not hessian:
            return gt, gd, d, None
        eye = np.eye(3)
        outer = lambda p, q: p[:, :, None] * q[:, None, :]  # noqa: E731
        h11 = 2.0 * s22[:, None, None] * eye - 2.0 * outer(f2, f2)
        h22 = 2.0 * s11[:, None, None] * eye - 2.0 * outer(f1, f1)
        h12 = 4.0 * outer(f1, f2) - 2.0 * outer(f2, f1) - 2.0 * s12[:, None, None] * eye
        hd = np.empty((len(f), 2, 3, 2, 3))
        hd[:, 0, :, 0], hd[:, 1, :, 1] = h11, h22
        hd[:, 0, :, 1], hd[:, 1, :, 0] = h12, np.transpose(h12, (0, 2, 1))
        return gt, gd, d, hd

    # --- gas ------------------------------------------------------------------

    def volume(self, x: np.ndarray) -> float:
        a, b, c = (x[self.faces[:, k]] for k in range(3))
        return float(np.einsum("mi,mi->", a, np.cross(b, c)) / 6.0)

    def volume_gradient(self, x: np.ndarray) -> np.ndarray:
        """dV/dx: (n, 3) float."""
        a, b, c = (x[self.faces[:, k]] for k in range(3))
        return self._scatter(np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1) / 6.0)

    def element_volume_hessians(self, x: np.ndarray) -> np.ndarray:
        """(m, 9, 9) float: d2V in each face's corner dofs (zero diagonal blocks)."""
        a, b, c = (x[self.faces[:, k]] for k in range(3))
        h = np.zeros((len(a), 3, 3, 3, 3))
        for (i, j, opposite) in ((0, 1, c), (1, 2, a), (2, 0, b)):
            block = -_skew(opposite) / 6.0
            h[:, i, :, j, :] = block
            h[:, j, :, i, :] = np.transpose(block, (0, 2, 1))
        return h.reshape(-1, 9, 9)

    def volume_hessian(self, x: np.ndarray) -> sp.csr_matrix:
        return self._assemble(self.element_volume_hessians(x))

    # --- assembly -------------------------------------------------------------

    def _scatter(self, per_corner: np.ndarray) -> np.ndarray:
        """Sum (m, 3, 3) corner vectors into (n, 3) vertex vectors."""
        return self._corners @ per_corner.reshape(-1, 3)

    def _assemble(self, blocks: np.ndarray) -> sp.csr_matrix:
        return self._natural.matrix(blocks)

    def lagrangian_hessian(self, x: np.ndarray, pressure: float) -> sp.csr_matrix:
        """d2(E - p V)/dx2, assembled in one pass (natural dof order)."""
        return self._assemble(self.element_hessians(x) - pressure * self.element_volume_hessians(x))

    def newton_matrix(self, x: np.ndarray, pressure: float, free: np.ndarray, shift: np.ndarray,
                      project: bool = False) -> sp.csc_matrix:
        """d2(E - p V) + diag(shift), pinned dofs (free == 0) replaced by identity rows and
        columns, in :attr:`solve_order` (row/column k is dof solve_order[k])."""
        pattern = self.ordered_pattern
        blocks = self.element_hessians(x)
        if project:
            # Projected Newton (Teran et al. 2005): each element's Hessian with its negative
            # eigenvalues clamped to zero.  Slack or compressed skin (a membrane has no bending
            # stiffness) then cannot turn the step uphill; the equilibrium is the same.
            # Only elements not stretched both ways can have negative eigenvalues (in
            # biaxial tension the membrane tangent and the geometric stiffness are positive).
            slack = np.flatnonzero(self.principal_stretches(x)[:, 1] < SLACK_STRETCH)
            if len(slack):
                w, v = np.linalg.eigh(blocks[slack])
                blocks = blocks.copy()
                blocks[slack] = np.matmul(v * np.maximum(w, 0.0)[:, None, :], np.transpose(v, (0, 2, 1)))
        blocks = blocks - pressure * self.element_volume_hessians(x)
        return pattern.matrix(blocks, free, shift).tocsc()


class _Pattern:
    """The sparsity of the element matrices in one dof order, computed once:
    element entry -> slot of the CSR data (duplicates summed by bincount)."""

    def __init__(self, dofs: np.ndarray, order: np.ndarray):
        n = len(order)
        self.order = order
        position = np.empty(n, dtype=np.int64)
        position[order] = np.arange(n)
        placed = position[dofs]                                                      # (m, 9)
        rows = np.repeat(placed, 9, axis=1).ravel()
        cols = np.tile(placed, (1, 9)).ravel()
        key, self.slot = np.unique(rows * n + cols, return_inverse=True)
        self.n = n
        self.rows = key // n
        self.indices = (key % n).astype(np.int32)
        self.indptr = np.searchsorted(self.rows, np.arange(n + 1)).astype(np.int32)
        self.diagonal = np.flatnonzero(self.rows == self.indices)                   # every dof has one
        self.dof_of_row = order[self.rows]
        self.dof_of_col = order[self.indices]

    def matrix(self, blocks: np.ndarray, free: np.ndarray | None = None,
               shift: np.ndarray | None = None) -> sp.csr_matrix:
        data = np.bincount(self.slot.ravel(), blocks.ravel(), minlength=len(self.indices))
        if free is not None:
            data *= free[self.dof_of_row] * free[self.dof_of_col]
            data[self.diagonal] += (1.0 - free[self.order]) + shift[self.order]
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
