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

import functools

import numpy as np

from .laws import Law, energy_td, uniaxial
from .ordering import dof_order, nested_dissection
from ..lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)


#: an element's regime under the relaxed (tension-field) energy, ``laws.py``
TAUT, WRINKLED, SLACK = 0, 1, 2
#: the share of the rubber's own (projected) stiffness a loose element's Newton model takes
MODEL_SHARE = 0.1
#: elements crushed below this area stretch keep the relaxed (zero) stiffness in the Newton model
MODEL_MIN_AREA = 0.2
#: slack of the test d^2 >= s1 that calls an element taut: the rest state sits on it, and there
#: s1 = t/2 + sqrt(t^2/4 - d) carries the square root of d's rounding (1e-16 -> 1e-8)
TAUT_TOLERANCE = 1e-6


#: Q_G: an orthonormal basis (3 x 2) of the vectors orthogonal to (1, 1, 1); Q = Q_G (x) I_3 (9 x 6)
#: spans the corner displacements that are not translations (``positive_part``)
_QG = np.array([[1.0 / np.sqrt(2.0), 1.0 / np.sqrt(6.0)],
                [-1.0 / np.sqrt(2.0), 1.0 / np.sqrt(6.0)],
                [0.0, -2.0 / np.sqrt(6.0)]])
_Q = np.kron(_QG, np.eye(3))
_QT = np.ascontiguousarray(_Q.T)
#: a block counts as annihilating the translations where |K t| stays below this share of its
#: largest entry (a constant-strain triangle's: ~1e-16, the rounding of G's rows' zero sums)
NULL_TOLERANCE = 1e-10
#: a reduced block C counts as positive definite where each pivot of its Cholesky (Gaussian
#: elimination without pivoting) is above this share of its diagonal entry
DEFINITE_MARGIN = 1e-8


def positive_part(blocks: np.ndarray) -> np.ndarray:
    """Element Hessian blocks (k, 9, 9) clamped to their positive parts (negative eigenvalues to
    zero; a new array): the projection of projected Newton.

    A constant-strain triangle's energy does not change when the three corners move together,
    so its Hessian K annihilates the translations: K = Q C Q^T with Q = Q_G (x) I (``_Q``: the
    corner displacements orthogonal to the translations) and C = Q^T K Q (6 x 6), whose
    eigenvalues are K's six others (K's three more are the translations' zeros).  K's clamp is
    then Q clamp(C) Q^T: a C found positive definite (``_definite``) leaves K as it is, the
    others are clamped by numpy's batched ``eigh`` of C, 6 x 6 (about a third of a 9 x 9's
    work).  Blocks that do not annihilate the translations (|K t| above NULL_TOLERANCE of
    their largest entry: none of this module's element Hessians, but a block with a pressure's
    volume Hessian added would be one) take the 9 x 9 ``eigh``.  Within ~1e-14 of the 9 x 9
    clamp (relative to the block's largest entry; tests/test_physics.py)."""
    k = len(blocks)
    out = np.empty_like(blocks)
    if not k:
        return out
    scale = np.abs(blocks).max(axis=(1, 2))
    residual = np.abs(blocks[:, :, 0:3] + blocks[:, :, 3:6] + blocks[:, :, 6:9]).max(axis=(1, 2))
    reducible = residual <= NULL_TOLERANCE * scale
    if not reducible.all():
        full = np.flatnonzero(~reducible)
        w, v = np.linalg.eigh(blocks[full])
        out[full] = np.matmul(v * np.maximum(w, 0.0)[:, None, :], np.transpose(v, (0, 2, 1)))
        if not reducible.any():
            return out
    which = np.flatnonzero(reducible)
    kept = blocks[which] if len(which) < k else blocks
    c = np.matmul(np.matmul(_QT, kept), _Q)                                    # (k', 6, 6)
    definite = _definite(c)
    out[which[definite]] = kept[definite]
    if not definite.all():
        w, v = np.linalg.eigh(c[~definite])
        u = np.matmul(_Q, v)                                                   # K's eigenvectors
        out[which[~definite]] = np.matmul(u * np.maximum(w, 0.0)[:, None, :], np.transpose(u, (0, 2, 1)))
    return out


def _definite(c: np.ndarray) -> np.ndarray:
    """(k,) bool: each of the symmetric c (k, 6, 6) positive definite, by Gaussian elimination
    without pivoting (its pivots are the Cholesky factor's squared diagonal), every pivot above
    DEFINITE_MARGIN of its diagonal entry; batched with the blocks along the last axis (numpy's
    ``cholesky`` raises for the whole batch where one block is not definite)."""
    n = c.shape[1]
    a = np.ascontiguousarray(c.transpose(1, 2, 0))                               # (6, 6, k)
    bound = DEFINITE_MARGIN * np.abs(np.diagonal(a).T)
    ok = np.ones(len(c), dtype=bool)
    for j in range(n):
        pivot = a[j, j]
        ok &= pivot > bound[j]
        if j < n - 1:
            row = a[j, j + 1:] / np.where(ok, pivot, 1.0)
            a[j + 1:, j + 1:] -= a[j + 1:, j, None] * row
    return ok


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
    relaxed:   the tension-field energy (``laws.py``): compressed skin wrinkles at no cost
               (True); False: the law itself, which resists compression with a negative stiffness
    """

    def __init__(self, rest: np.ndarray, faces: np.ndarray, thickness: np.ndarray, law: Law, *,
                 relaxed: bool = False):
        self.rest = np.asarray(rest, dtype=np.float64)
        self.relaxed = relaxed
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
        self.closed = _is_closed(self.faces)
        self._ordered: _Pattern | None = None
        self._natural_pattern: _Pattern | None = None
        # the last state's element energies and face cross products: a solve asks for E, dE/dx,
        # V and dV/dx of one state in turn (x copied, so a caller's later change is seen)
        self._last_energy: tuple | None = None
        self._last_faces: tuple | None = None
        self._last_gradients: tuple | None = None

    @functools.cached_property
    def _S(self) -> sp.csr_matrix:
        """F's columns as one sparse product: row 2e + k of S x is f_k of element e (made at the
        first use: building a membrane to read its solved states needs no sparse matrix)."""
        m = len(self.faces)
        return sp.csr_matrix((np.transpose(self.G, (0, 2, 1)).ravel(),
                              (np.repeat(np.arange(2 * m), 3), np.repeat(self.faces, 2, axis=0).ravel())),
                             shape=(2 * m, len(self.rest)))

    @functools.cached_property
    def _GG(self) -> np.ndarray:
        """(m, 3, 3, 3): the products of G's columns g1, g2 per element, g1 g1^T, g2 g2^T and
        g1 g2^T + g2 g1^T (the taut Hessian's isotropic part is a sum of them)."""
        g1, g2 = self.G[:, :, 0], self.G[:, :, 1]
        outer = lambda p, q: p[:, :, None] * q[:, None, :]       # noqa: E731
        return np.stack([outer(g1, g1), outer(g2, g2), outer(g1, g2) + outer(g2, g1)], axis=1)

    @functools.cached_property
    def _St(self) -> sp.csr_matrix:
        return self._S.T.tocsr()

    @functools.cached_property
    def _corners(self) -> sp.csr_matrix:
        """Corner -> vertex sums as one sparse product."""
        m = len(self.faces)
        return sp.csr_matrix((np.ones(3 * m), (self.faces.ravel(), np.arange(3 * m))), shape=(len(self.rest), 3 * m))

    @functools.cached_property
    def _incidence(self) -> sp.csr_matrix:
        """Face -> its three corners' vertices as one sparse product ((n, m), ones)."""
        m = len(self.faces)
        return sp.csr_matrix((np.ones(3 * m), (self.faces.ravel(), np.repeat(np.arange(m), 3))),
                             shape=(len(self.rest), m))

    @property
    def solve_order(self) -> np.ndarray:
        """(3n,) int: the dofs in elimination order (nested dissection, ``ordering.py``)."""
        return self.ordered_pattern.order

    @property
    def _natural(self) -> "_Pattern":
        """The element matrices' sparsity in the natural dof order, made at the first matrix
        (a command that only reads solved states never needs it)."""
        if self._natural_pattern is None:
            self._natural_pattern = _Pattern(self._dofs, np.arange(self.n_dofs))
        return self._natural_pattern

    @property
    def ordered_pattern(self) -> "_Pattern":
        if self._ordered is None:
            self._ordered = _Pattern(self._dofs, dof_order(nested_dissection(self.rest, self.faces)))
        return self._ordered

    # --- kinematics ---------------------------------------------------------

    def gradients(self, x: np.ndarray) -> np.ndarray:
        """F's columns per element: (m, 2, 3) float, f[:, k] = sum_a G[a, k] x_a (read only:
        the last state's are kept, a solve asks for them in admissible, E and dE/dx in turn)."""
        last, key = self._last_gradients, _state_key(x)
        if last is not None and last[0] == key:
            return last[1]
        f = (self._S @ x).reshape(-1, 2, 3)
        f.flags.writeable = False
        self._last_gradients = (key, f)
        return f

    def invariants(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(t, d) = (tr C, det C) per element."""
        f = self.gradients(x)
        f1, f2 = f[:, 0], f[:, 1]
        s11, s22 = np.einsum("mi,mi->m", f1, f1), np.einsum("mi,mi->m", f2, f2)
        s12 = np.einsum("mi,mi->m", f1, f2)
        # d = |f1 x f2|^2 = s11 s22 - s12^2 (Lagrange's identity, as ``_response`` takes it)
        return s11 + s22, s11 * s22 - s12 * s12

    def principal_stretches(self, x: np.ndarray) -> np.ndarray:
        """(m, 2) float: l1 >= l2 of every element (eigenvalues of C, square-rooted)."""
        t, d = self.invariants(x)
        disc = np.sqrt(np.maximum(0.25 * t * t - d, 0.0))
        return np.sqrt(np.stack([0.5 * t + disc, np.maximum(0.5 * t - disc, 0.0)], axis=1))

    def admissible(self, x: np.ndarray) -> bool:
        """The law defined everywhere (a Gent skin short of its limit) and, without the
        relaxation, no element flattened to zero area.  (A relaxed skin may fold flat: slack
        rubber has no energy, a wrinkled one only that of its larger stretch.)"""
        t, d = self.invariants(x)
        if not self.relaxed:
            return bool(np.all(d > 1e-12)) and self.law.admissible(t + 1.0 / d)
        return self.law.admissible(self.stretch_invariant(x, t, d))

    def stretch_invariant(self, x: np.ndarray, t: np.ndarray | None = None, d: np.ndarray | None = None):
        """(m,) float: the I1 each element's energy sees (the uniaxial one where it wrinkles, 3
        where it is slack): what a Gent skin's limit bounds."""
        if t is None:
            t, d = self.invariants(x)
        regime = self._regimes(t, d)
        i1 = np.full(len(t), 3.0)
        taut = regime == TAUT
        i1[taut] = t[taut] + 1.0 / d[taut]
        wrinkled = regime == WRINKLED
        s1 = 0.5 * t[wrinkled] + np.sqrt(np.maximum(0.25 * t[wrinkled] ** 2 - d[wrinkled], 0.0))
        i1[wrinkled] = s1 + 2.0 / np.sqrt(s1)
        return i1

    # --- energy ---------------------------------------------------------------

    def regimes(self, x: np.ndarray) -> np.ndarray:
        """(m,) int per element: TAUT, WRINKLED or SLACK (``laws.py``; all TAUT when not relaxed)."""
        t, d = self.invariants(x)
        return self._regimes(t, d)

    def _regimes(self, t: np.ndarray, d: np.ndarray, relaxed: bool | None = None) -> np.ndarray:
        regime = np.full(len(t), TAUT)
        if self.relaxed if relaxed is None else relaxed:
            s1 = 0.5 * t + np.sqrt(np.maximum(0.25 * t * t - d, 0.0))
            # taut where l2 >= l1^-1/2, i.e. d^2 >= s1 (the rest state, d = s1 = 1, is taut: its
            # stiffness is the elastic one, not that of a skin about to wrinkle)
            loose = d * d < s1 - TAUT_TOLERANCE
            regime[loose] = np.where(s1[loose] > 1.0, WRINKLED, SLACK)
        return regime

    def _energy_terms(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """psi (m,) and dpsi/df (m, 2, 3) at x (the last state's kept: the same numbers again)."""
        last, key = self._last_energy, _state_key(x)
        if last is not None and last[0] == key:
            return last[1], last[2]
        psi, dw_df = self._response(self.gradients(x))
        self._last_energy = (key, psi, dw_df)
        return psi, dw_df

    def energy(self, x: np.ndarray) -> float:
        psi, _ = self._energy_terms(x)
        return float(np.dot(self.weight, psi))

    def energy_gradient(self, x: np.ndarray) -> np.ndarray:
        """dE/dx: (n, 3) float."""
        _, dw_df = self._energy_terms(x)
        return self._St @ (dw_df * self.weight[:, None, None]).reshape(-1, 3)   # sum_e,k G[e, a, k] dw/df_k

    def energy_hessian(self, x: np.ndarray) -> sp.csr_matrix:
        """d2E/dx2: (3n, 3n) sparse, dof 3*vertex + coordinate."""
        return self._assemble(self.element_hessians(x))

    def element_hessians(self, x: np.ndarray, relaxed: bool | None = None) -> np.ndarray:
        """(m, 9, 9) float: each element's Hessian in its corners' dofs (``relaxed``: of the
        relaxed energy or of the law itself; default: the membrane's own)."""
        return self._hessian_blocks(self.gradients(x), None, relaxed)

    def _element_hessians_of(self, x: np.ndarray, which: np.ndarray, relaxed: bool) -> np.ndarray:
        """element_hessians for the elements ``which`` ((m,) bool) only."""
        which = np.flatnonzero(which)
        return self._hessian_blocks(self.gradients(x)[which], which, relaxed)

    def _hessian_blocks(self, f: np.ndarray, which: np.ndarray | None, relaxed: bool | None,
                        apart: bool = False):
        """The Hessian blocks (k, 9, 9) of the elements ``which`` (indices; None: all), f their
        F's columns: taut ones in the corners' dofs directly (``_taut_blocks``), wrinkled ones
        from their Hessian in f (``_wrinkled``) carried to the corners through G, slack ones zero.
        ``apart``: (blocks, v) without the taut elements' cyclic skew part -[v]x, v (k, 3)
        (zero for the others), for the caller to add with the volume's (``newton_matrix``)."""
        g, gg, weight, area = ((self.G, self._GG, self.weight, self.rest_area) if which is None
                               else (self.G[which], self._GG[which], self.weight[which], self.rest_area[which]))
        f1, f2 = f[:, 0], f[:, 1]
        s11, s22 = np.einsum("mi,mi->m", f1, f1), np.einsum("mi,mi->m", f2, f2)
        s12 = np.einsum("mi,mi->m", f1, f2)
        regime = self._regimes(s11 + s22, s11 * s22 - s12 * s12, relaxed)
        taut = np.flatnonzero(regime == TAUT)
        if len(taut) == len(f):                     # the common case: no gathers
            blocks, skew = self._taut_blocks(f, s11, s22, s12, g, gg, weight, area)
            return (blocks, skew) if apart else _add_cyclic_skew(blocks, _cyclic(skew))
        blocks, skew = np.zeros((len(f), 9, 9)), np.zeros((len(f), 3))
        if len(taut):
            blocks[taut], skew[taut] = self._taut_blocks(f[taut], s11[taut], s22[taut], s12[taut], g[taut],
                                                         gg[taut], weight[taut], area[taut])
        wrinkled = np.flatnonzero(regime == WRINKLED)
        if len(wrinkled):
            _, _, hf = self._wrinkled(f[wrinkled], s11[wrinkled], s22[wrinkled], s12[wrinkled], True)
            hf *= weight[wrinkled][:, None, None]
            # K[a i, b j] = sum_kl G[a, k] G[b, l] hf[k i, l j], as two batched products
            k, gw = len(wrinkled), g[wrinkled]
            left = np.matmul(gw, hf.reshape(k, 2, 18)).reshape(k, 9, 2, 3)          # (k, a i, l, j)
            blocks[wrinkled] = np.matmul(gw[:, None], left).reshape(k, 9, 9)       # (k, a i, b j)
        return (blocks, skew) if apart else _add_cyclic_skew(blocks, _cyclic(skew))

    def _taut_blocks(self, f, s11, s22, s12, g, gg, weight, area) -> tuple[np.ndarray, np.ndarray]:
        """(k, 9, 9), (k, 3): the Hessians of taut elements in their corners' dofs, made there (not
        as the 6 x 6 Hessian in f carried through G by two batched products of tiny matrices).
        With the 9-vectors T = dt/dx and D = dd/dx (T_a = 2 sum_k G[a, k] f_k, D_a = sum_k
        G[a, k] dd/df_k), u_a = G[a, 1] f2 - G[a, 2] f1 and n = f1 x f2, the module
        docstring's d2d/df2 carried to the corners is

            d2d/dx_a dx_b = 2 (G adj(C) G^T)_ab I - 2 u_a u_b^T - 4 c_ab [n]x,
            adj(C) = [[s22, -s12], [-s12, s11]],   c_ab = G[a, 1] G[b, 2] - G[a, 2] G[b, 1]

        (u u^T takes every outer product but 4 c_ab (f1 f2^T - f2 f1^T) = -4 c_ab [n]x), and
        c_ab = det B = 1 / (2 A0) for (a, b) cyclic, -1 / (2 A0) the other way, so that

            K / (A0 H) = [T D u] [[W_tt, W_td, 0], [W_td, W_dd, 0], [0, 0, -2 W_d]] [T D u]^T
                         + (G (2 W_t I + 2 W_d adj(C)) G^T) (x) I  -  (2 W_d / A0) n-blocks,

        the last -[n]x in the cyclic corner pairs' blocks and its transpose in the others
        (d2t/df2 = 2 I gives 2 W_t G G^T (x) I).  That part is returned as its vector, (2 W_d H) n,
        not added (``_add_cyclic_skew``)."""
        k = len(f)
        f1, f2 = f[:, 0], f[:, 1]
        _, (wt, wd), (wtt, wtd, wdd) = energy_td(self.law, s11 + s22, s11 * s22 - s12 * s12, second=True)
        rhs = np.empty((k, 2, 3, 3))                       # (k, G's column, coordinate, [t, d, u])
        rhs[:, :, :, 0] = 2.0 * f
        rhs[:, 0, :, 1] = 2.0 * (s22[:, None] * f1 - s12[:, None] * f2)
        rhs[:, 1, :, 1] = 2.0 * (s11[:, None] * f2 - s12[:, None] * f1)
        rhs[:, 0, :, 2] = f2
        rhs[:, 1, :, 2] = -f1
        tdu = np.matmul(g, rhs.reshape(k, 2, 9)).reshape(k, 9, 3)                  # (k, a i, [T D u])
        w = np.zeros((k, 3, 3))
        w[:, 0, 0], w[:, 1, 1], w[:, 2, 2] = wtt * weight, wdd * weight, -2.0 * wd * weight
        w[:, 0, 1] = w[:, 1, 0] = wtd * weight
        blocks = np.matmul(np.matmul(tdu, w), tdu.transpose(0, 2, 1))                # (k, a i, b j)
        a, b = 2.0 * wt * weight, 2.0 * wd * weight
        # G c G^T for c = 2 W_t I + 2 W_d adj(C), out of the products of G's columns
        g00, g11, g01 = (gg[:, q] for q in range(3))
        scalar = (a + b * s22)[:, None, None] * g00
        scalar += (a + b * s11)[:, None, None] * g11
        scalar -= (b * s12)[:, None, None] * g01                                  # (k, a, b)
        grid = blocks.reshape(k, 3, 3, 3, 3)
        for i in range(3):
            grid[:, :, i, :, i] += scalar
        n = np.empty((k, 3))                                # np.cross's products, without its set-up
        n[:, 0] = f1[:, 1] * f2[:, 2] - f1[:, 2] * f2[:, 1]
        n[:, 1] = f1[:, 2] * f2[:, 0] - f1[:, 0] * f2[:, 2]
        n[:, 2] = f1[:, 0] * f2[:, 1] - f1[:, 1] * f2[:, 0]
        n *= (b / area)[:, None]                            # 2 W_d A0 H / A0 (the weight is A0 H)
        return blocks, n

    def _response(self, f: np.ndarray, relaxed: bool | None = None):
        """The energy density of every element and its first derivatives in f = (f1, f2):
        psi (m,) and dpsi/df (m, 2, 3), by regime (the Hessians: ``_hessian_blocks``)."""
        m = len(f)
        t = np.einsum("mki,mki->m", f, f)
        f1, f2 = f[:, 0], f[:, 1]
        s11, s22 = np.einsum("mi,mi->m", f1, f1), np.einsum("mi,mi->m", f2, f2)
        s12 = np.einsum("mi,mi->m", f1, f2)
        d = s11 * s22 - s12 * s12
        regime = self._regimes(t, d, relaxed)
        psi = np.zeros(m)
        grad = np.zeros((m, 2, 3))
        taut = np.flatnonzero(regime == TAUT)
        if len(taut):
            # the first derivatives in the products already made (of the taut elements; a skin
            # taut all over, the common case, gathers none)
            every = len(taut) == m
            pick = (lambda a: a) if every else (lambda a: a[taut])     # noqa: E731
            p, (wt, wd), _ = energy_td(self.law, pick(t), pick(d), second=False)
            # coordinates first, (2, 3, k): each product runs along the elements (numpy's loops
            # over rows of 3 cost ten times as much), the same products in the same order
            a1, a2 = np.ascontiguousarray(pick(f).transpose(1, 2, 0))
            q11, q22, q12 = pick(s11), pick(s22), pick(s12)
            wd2, wt2 = 2.0 * wd, 2.0 * wt
            g = np.empty((2, 3, len(taut)))
            g[0] = wt2 * a1 + wd2 * (q22 * a1 - q12 * a2)
            g[1] = wt2 * a2 + wd2 * (q11 * a2 - q12 * a1)
            g = np.ascontiguousarray(g.transpose(2, 0, 1))
            if every:
                return p, g
            psi[taut], grad[taut] = p, g
        wrinkled = np.flatnonzero(regime == WRINKLED)
        if len(wrinkled):
            p, g, _ = self._wrinkled(f[wrinkled], s11[wrinkled], s22[wrinkled], s12[wrinkled], False)
            psi[wrinkled], grad[wrinkled] = p, g
        return psi, grad

    def _wrinkled(self, f: np.ndarray, a: np.ndarray, c: np.ndarray, b: np.ndarray, hessian: bool):
        """psi = w(s1) of wrinkled elements (``laws.uniaxial``), s1 the larger eigenvalue of
        C = [[a, b], [b, c]], with n, m its unit eigenvectors (s1, s2), u = F n, v = F m:

            ds1/df_k = 2 n_k u,
            d2s1/df2 = 2 N^T N + 2 q q^T / (s1 - s2),   N = [n_1 I, n_2 I],  q = [n_1 v + m_1 u, n_2 v + m_2 u]

        (the second term is the turn of the eigenvector, d2s1 = n^T d2C n + 2 (m^T dC n)^2 / (s1 - s2)).
        Both terms are positive semi-definite and w', w'' >= 0: a wrinkled element never
        softens.  In the wrinkled regime s2 < s1^-1/2 < 1 < s1, so the gap s1 - s2 stays
        above 3/2 (s1 - 1) while w' vanishes like (s1 - 1): no division blows up."""
        half = 0.5 * (a + c)
        r = np.sqrt(0.25 * (a - c) ** 2 + b * b)
        s1, s2 = half + r, half - r
        # the eigenvector of s1, from whichever row of C - s1 I is better conditioned
        first = a >= c
        n = np.where(first[:, None], np.stack([s1 - c, b], -1), np.stack([b, s1 - a], -1))
        norm = np.linalg.norm(n, axis=1)
        n = np.where(norm[:, None] > 0, n / np.maximum(norm, 1e-300)[:, None], np.array([1.0, 0.0]))
        mvec = np.stack([-n[:, 1], n[:, 0]], -1)
        u = n[:, 0, None] * f[:, 0] + n[:, 1, None] * f[:, 1]
        w, w1, w2 = uniaxial(self.law, s1)
        grad = 2.0 * w1[:, None, None] * n[:, :, None] * u[:, None, :]
        if not hessian:
            return w, grad, None
        v = mvec[:, 0, None] * f[:, 0] + mvec[:, 1, None] * f[:, 1]
        g = (2.0 * n[:, :, None] * u[:, None, :]).reshape(-1, 6)
        q = (n[:, :, None] * v[:, None, :] + mvec[:, :, None] * u[:, None, :]).reshape(-1, 6)
        nn = np.einsum("mk,ml->mkl", n, n)                                           # N^T N = n n^T (x) I
        h_s1 = 2.0 * (nn[:, :, None, :, None] * np.eye(3)[None, None, :, None, :]).reshape(-1, 6, 6)
        h_s1 += (2.0 / (s1 - s2))[:, None, None] * q[:, :, None] * q[:, None, :]
        h = w2[:, None, None] * g[:, :, None] * g[:, None, :] + w1[:, None, None] * h_s1
        return w, grad, h

    # --- gas ------------------------------------------------------------------

    def _face_terms(self, x: np.ndarray, keep: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Each face's first corner a (m, 3) and twice its area vector (b - a) x (c - a) =
        b x c + c x a + a x b (m, 3) at x (the last state's kept, unless ``keep`` is False).

        The area vector comes from F's columns, which the energy has made at x already:
        [b - a, c - a] = F Dm, Dm upper triangular, so (b - a) x (c - a) = det(Dm) f1 x f2 =
        2 A0 f1 x f2 (A0 the rest area)."""
        last, key = self._last_faces, _state_key(x)
        if last is not None and last[0] == key:
            return last[1:]
        f = self.gradients(x) if keep else (self._S @ x).reshape(-1, 2, 3)
        p, q = f[:, 0], f[:, 1]
        area2 = np.empty((len(f), 3))                     # np.cross's products, without its set-up
        area2[:, 0] = p[:, 1] * q[:, 2] - p[:, 2] * q[:, 1]
        area2[:, 1] = p[:, 2] * q[:, 0] - p[:, 0] * q[:, 2]
        area2[:, 2] = p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]
        area2 *= (2.0 * self.rest_area)[:, None]
        a = x[self.faces[:, 0]]
        if keep:
            self._last_faces = (key, a, area2)
        return a, area2

    def volume(self, x: np.ndarray, keep: bool = True) -> float:
        """V = sum_faces a . (b x c) / 6 = sum_faces a . ((b - a) x (c - a)) / 6 (a . (a x .) = 0)."""
        a, area2 = self._face_terms(x, keep)
        return float(np.einsum("mi,mi->", a, area2) / 6.0)

    def volume_gradient(self, x: np.ndarray, keep: bool = True) -> np.ndarray:
        """dV/dx: (n, 3) float.  dV/da = (b x c) / 6 summed over a's faces; on a closed mesh
        that is the sum of their area vectors (b - a) x (c - a) / 6 (the difference, a x (b - c)
        summed round a's fan, vanishes: its far edges close a loop), one product per face."""
        if self.closed:
            return self._incidence @ (self._face_terms(x, keep)[1] / 6.0)
        a, b, c = (x[self.faces[:, k]] for k in range(3))
        return self._scatter(np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1) / 6.0)

    def element_volume_hessians(self, x: np.ndarray) -> np.ndarray:
        """(m, 9, 9) float: d2V in each face's corner dofs (zero diagonal blocks)."""
        return self._add_volume_hessians(np.zeros((len(self.faces), 9, 9)), x, 1.0)

    def _add_volume_hessians(self, blocks: np.ndarray, x: np.ndarray, scale: float) -> np.ndarray:
        """``blocks`` ((m, 9, 9)) plus ``scale`` times d2V, in place: the block of corners (i, j)
        is -[c]x / 6 for c the third corner (cyclic i, j, c), and its transpose that of (j, i)."""
        corners = x[self.faces] * (scale / 6.0)                               # (m, 3, 3)
        return _add_cyclic_skew(blocks, corners[:, [2, 0, 1]])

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
                      project: bool = False, natural: bool = False) -> sp.csc_matrix:
        """d2(E - p V) + diag(shift), pinned dofs (free == 0) replaced by identity rows and
        columns, in :attr:`solve_order` (row/column k is dof solve_order[k]), or with ``natural``
        in the natural dof order."""
        pattern = self._natural if natural else self.ordered_pattern
        blocks, skew = self._hessian_blocks(self.gradients(x), None, None, apart=True)
        if project:
            # Projected Newton (Teran et al. 2005): the law's own element Hessians with their
            # negative eigenvalues clamped to zero.  Only elements with a compressive stress can
            # have negative eigenvalues: taut ones (both tensions >= 0, l2 >= l1^-1/2: ``laws.py``)
            # have a positive tangent and a positive geometric stiffness (tests/test_physics.py
            # checks it), and those are the relaxed energy's too.  Where the skin is not taut
            # the relaxed energy has no stiffness across its wrinkles (or none at all, slack):
            # a Newton step modelled on it would fly off along them, so the model keeps the
            # rubber's own stiffness there, made positive; the gradient, and so the equilibrium,
            # stay the relaxed energy's.  (Elements crushed flat, l1 l2 < MODEL_MIN_AREA, keep the
            # relaxed zero: the law's own stiffness grows without bound there.)
            t, d = self.invariants(x)
            loose = self._regimes(t, d, relaxed=True) != TAUT
            modelled = loose & (np.sqrt(np.maximum(d, 0.0)) > MODEL_MIN_AREA)
            slack = np.flatnonzero(modelled if self.relaxed else loose)
            if len(slack):
                # these blocks change as wholes: their skew part in first
                changed = _add_cyclic_skew(blocks[slack], _cyclic(skew[slack]))
                skew[slack] = 0.0
                if self.relaxed:
                    own = positive_part(self._element_hessians_of(x, modelled, relaxed=False))
                    changed += MODEL_SHARE * (own - changed)
                else:
                    changed = positive_part(changed)
                blocks[slack] = changed
        # the energy's skew part and the pressure's volume Hessian (-p d2V: the block of corners
        # (i, j) -[-p c / 6]x, c the third corner) in one pass
        corners = x[self.faces] * (-pressure / 6.0)
        _add_cyclic_skew(blocks, corners[:, [2, 0, 1]] + skew[:, None])
        return pattern.matrix(blocks, free, shift, csc=True)

    def volume_along(self, x: np.ndarray, direction: np.ndarray) -> tuple[float, float, float, float]:
        """The cubic V(x + s direction) = c0 + c1 s + c2 s^2 + c3 s^3: (c0, c1, c2, c3).

        Each face's a . (b x c) / 6 is trilinear and alternating in its corners, so with
        a = a0 + s a1 (and b, c alike) it expands exactly, and the sums over the faces are
        V and dV/dx at x and at the direction y: c0 = V(x), c1 = y . dV/dx(x),
        c2 = x . dV/dx(y), c3 = V(y)."""
        y = np.asarray(direction, dtype=np.float64)
        c0, c1 = self.volume(x), float(np.sum(y * self.volume_gradient(x)))
        if not self.closed:
            return c0, c1, float(np.sum(x * self.volume_gradient(y, keep=False))), self.volume(y, keep=False)
        a, area2 = self._face_terms(y, keep=False)
        return (c0, c1, float(np.sum(x * (self._incidence @ area2))) / 6.0,
                float(np.einsum("mi,mi->", a, area2)) / 6.0)


def _state_key(x: np.ndarray) -> tuple:
    """What the last-state memos compare: x's shape and its float64 bytes (one bytes compare: a
    tenth of np.array_equal's cost at a skin's size, and exact where it took -0 for 0)."""
    return x.shape, np.ascontiguousarray(x, dtype=np.float64).tobytes()


def _add_cyclic_skew(blocks: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``blocks`` ((m, 9, 9)) plus -[v]x in the block of corners (0, 1) for v = vectors[:, 0],
    of (1, 2) for vectors[:, 1], of (2, 0) for vectors[:, 2], and their transposes in the
    blocks the other way, in place: only the six entries of each are written, no temporaries
    of the whole size."""
    for pair, (i, j) in enumerate(((0, 1), (1, 2), (2, 0))):
        v = vectors[:, pair]
        r, c = 3 * i, 3 * j
        # -[v]x = [[0, v2, -v1], [-v2, 0, v0], [v1, -v0, 0]]; the (j, i) block is its transpose
        for (a, b, axis, positive) in ((0, 1, 2, True), (0, 2, 1, False), (1, 0, 2, False),
                                       (1, 2, 0, True), (2, 0, 1, True), (2, 1, 0, False)):
            value = v[:, axis] if positive else -v[:, axis]
            blocks[:, r + a, c + b] += value
            blocks[:, c + b, r + a] += value
    return blocks


def _cyclic(v: np.ndarray) -> np.ndarray:
    """(k, 3) -> (k, 3, 3): the same vector for the three corner pairs of ``_add_cyclic_skew``."""
    return np.broadcast_to(v[:, None], (len(v), 3, 3))


class _Pattern:
    """The sparsity of the element matrices in one dof order, computed once: element entry ->
    slot of the CSR data (duplicates summed by bincount), and of the CSC data (the pattern is
    symmetric: the same index arrays, the slots of the transposed entries).  In the natural
    order each is made at the first matrix that reads it (the solver's are all CSC: the CSR
    slots, 10 MB at 96 x 72, were made and never read, ~10 ms of a fresh process's frame).

    ``summed``: the element entries (m * 81, the blocks' own order) in the order each slot's are
    summed in (None: the elements' order) -- ``chambers.py`` keeps the sums its matrices had when
    scipy's COO -> CSR conversion made them, to the bit."""

    def __init__(self, dofs: np.ndarray, order: np.ndarray, summed: np.ndarray | None = None):
        n = len(order)
        self.order = order
        self.n = n
        self.summed = summed
        if np.array_equal(order, np.arange(n)):
            # from the vertex pairs, not the 81 dof pairs of every element (``_natural_layout``)
            self._parts, self.indices, self.indptr = _natural_layout(dofs[:, 0::3] // 3, n // 3)
            self._slot = None
            self.rows = np.repeat(np.arange(n), np.diff(self.indptr))
        else:
            position = np.empty(n, dtype=np.int64)
            position[order] = np.arange(n)
            placed = position[dofs]                                                  # (m, 9)
            rows = np.repeat(placed, 9, axis=1).ravel()
            cols = np.tile(placed, (1, 9)).ravel()
            # every dof's diagonal, whether an element has it or not (a merged vertex's dofs, in
            # ``chambers.py``, are in none: its row is the identity's)
            key, slot = np.unique(np.concatenate([rows * n + cols, np.arange(n) * (n + 1)]), return_inverse=True)
            self._slot = slot[:len(rows)]
            self._parts = None
            self.rows = key // n
            self.indices = (key % n).astype(np.int32)
            self.indptr = np.searchsorted(self.rows, np.arange(n + 1)).astype(np.int32)
        self.diagonal = np.flatnonzero(self.rows == self.indices)                   # every dof has one
        natural = self._parts is not None                  # (the dofs themselves: no copies)
        self.dof_of_row = self.rows if natural else order[self.rows]
        self.dof_of_col = self.indices if natural else order[self.indices]
        self._pinned: tuple[np.ndarray, np.ndarray] | None = None     # free, and its mask of the entries
        self._summed_slot: dict[bool, np.ndarray] = {}

    @functools.cached_property
    def slot(self) -> np.ndarray:
        """Element entry (m * 81,) -> the slot of the CSR data it is summed into."""
        return self._slot if self._parts is None else _natural_slots(*self._parts, transposed=False)

    @functools.cached_property
    def slot_csc(self) -> np.ndarray:
        """Element entry (row, col) -> the CSC slot of that entry: the CSR slot of (col, row)."""
        if self._parts is not None:
            return _natural_slots(*self._parts, transposed=True)
        # an element's entry (c, r) is the transpose of its (r, c)
        return self.slot.reshape(-1, 9, 9).transpose(0, 2, 1).ravel()

    def _summed_slots(self, csc: bool) -> np.ndarray:
        """The slots of the entries in ``summed``'s order (made once each way)."""
        if csc not in self._summed_slot:
            self._summed_slot[csc] = (self.slot_csc if csc else self.slot).ravel()[self.summed]
        return self._summed_slot[csc]

    def matrix(self, blocks: np.ndarray, free: np.ndarray | None = None,
               shift: np.ndarray | None = None, csc: bool = False) -> sp.csr_matrix | sp.csc_matrix:
        """The sum of ``blocks`` ((m, 9, 9)) as CSR (or ``csc``): each entry the same sum, in the
        same order, either way.  With ``free``: rows and columns of pinned dofs (free == 0) as
        the identity's, plus ``shift`` on the diagonal."""
        slot, values = (self.slot_csc if csc else self.slot).ravel(), blocks.ravel()
        if self.summed is not None:
            slot, values = self._summed_slots(csc), values[self.summed]
        data = np.bincount(slot, values, minlength=len(self.indices))
        if free is not None:
            pinned = self._pinned
            if pinned is None or not np.array_equal(pinned[0], free):
                pinned = self._pinned = (np.array(free), free[self.dof_of_row] * free[self.dof_of_col])
            data *= pinned[1]
            data[self.diagonal] += (1.0 - free[self.order]) + shift[self.order]
        kind = sp.csc_matrix if csc else sp.csr_matrix
        return kind((data, self.indices, self.indptr), shape=(self.n, self.n))


def _natural_layout(faces: np.ndarray, n_vertices: int):
    """The natural dof order's (dof 3 v + a) pattern of the element matrices, found from the
    vertex pairs instead of the 81 times as many dof pairs: the parts of the slots each element
    entry is summed into (``_natural_slots``: the CSR one as np.unique of the entries' keys would
    give it, the CSC one, the slot of the transposed entry), and the CSR indices and indptr.  Entry (r, c) = (3 i + a, 3 j + b) of face
    f couples its corners i and j; row 3 v + a (v = faces[f, i]) holds, for each vertex w paired
    with v (ascending, pair p), the three columns 3 w + b, so the slot is
    9 start(v) + 3 degree(v) a + 3 (p - start(v)) + b = 6 start(v) + 3 p + 3 degree(v) a + b."""
    m = len(faces)
    first = np.repeat(faces, 3, axis=1)                            # (m, 9): corner pair (i, j)
    second = np.tile(faces, (1, 3))
    pairs, pair = np.unique(first * np.int64(n_vertices) + second, return_inverse=True)
    owner, other = pairs // n_vertices, pairs % n_vertices
    start = np.searchsorted(owner, np.arange(n_vertices + 1))
    degree = np.diff(start)
    pair = pair.reshape(m, 3, 3)
    ab = np.arange(3)
    # the CSR layout: row 3 v + a holds the pairs of v in turn, three columns each
    p = np.arange(len(pairs))
    place = np.empty(3 * len(pairs), dtype=np.int64)
    place[(3 * start[owner] + (p - start[owner]))[:, None] + degree[owner][:, None] * ab] = p[:, None]
    indices = (3 * other[place][:, None] + ab).ravel().astype(np.int32)
    indptr = np.append((9 * start[:-1, None] + 3 * degree[:, None] * ab).ravel(), 9 * len(pairs)).astype(np.int32)
    return (6 * start[faces], pair, 3 * degree[faces]), indices, indptr


def _natural_slots(head: np.ndarray, pair: np.ndarray, width: np.ndarray, transposed: bool) -> np.ndarray:
    """(m * 81,): the CSR slot of each element entry (f, i, a, j, b) from ``_natural_layout``'s
    parts (head 6 start(v), the pair index p of each corner pair (i, j), 3 degree(v); each (m, 3)
    or (m, 3, 3)), or with ``transposed`` the CSC one (the CSR slot of the entry (3 j + b, 3 i + a):
    the pair (j, i), row b of v_j, column a)."""
    ab = np.arange(3)
    if not transposed:
        # (f, i, a, j, b): the part of (i, j), plus that of (i, a, b)
        slot = (head[:, :, None, None, None] + 3 * pair[:, :, None, :, None]
                + (width[:, :, None, None] * ab[:, None] + ab)[:, :, :, None, :])
    else:
        slot = (head[:, None, None, :, None] + 3 * np.ascontiguousarray(pair.transpose(0, 2, 1))[:, :, None, :, None]
                + width[:, None, None, :, None] * ab + ab[:, None, None])
    return slot.reshape(-1)


def _is_closed(faces: np.ndarray) -> bool:
    """Every edge of ``faces`` ((m, 3) int) shared by exactly two faces, once each way (a
    closed, consistently oriented mesh: the volume gradient's one product per face holds)."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    n = int(faces.max()) + 1 if len(faces) else 0
    forward = np.sort(edges[:, 0] * n + edges[:, 1])
    backward = np.sort(edges[:, 1] * n + edges[:, 0])
    return len(faces) > 0 and bool(np.all(np.diff(forward) > 0)) and np.array_equal(forward, backward)
