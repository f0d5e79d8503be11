"""How an inflated membrane's equilibrium moves when its rest shape moves: the tangent
(forward) and adjoint sensitivities of the volume-controlled equilibrium.

The equilibrium of ``physics/solver.py`` at the volume ratio R is, on the free
dofs f (the pinned neck p sits where it rests, x_p = X_p),

    r(x, p; X) = dE/dx_f (x; X) - p dV/dx_f (x) = 0,        V(x) - R V(X) = 0,

with X the rest positions: the gas is R times the rest shape's volume, so moving
the rest shape moves the volume too.  Differentiating in X (the implicit-function
theorem) gives, for a rest change dX,

    [ K_ff  -g_f ] [dx_f]     [ B_f dX + K_fp dX_p        ]
    [ g_f^T   0  ] [ dp ] = - [ g_p . dX_p - R Vr . dX    ]

K = d2E/dx2 - p d2V/dx2 (the Lagrangian Hessian), g = dV/dx at x, Vr = dV/dX at the
rest shape, and B = d2E/dx dX the mixed derivative of the elastic force in the
rest positions (:func:`rest_force_blocks`).  The bordered system is eliminated
through solves with K as the solver does:  K a = c,  K b = g,
dp = (rhs_v - g . a) / (g . b),  dx_f = a + dp b.

The adjoint of an objective Phi(x), j = dPhi/dx, solves the transposed system
once, K l = j_f - mu g_f with g . l = 0 (mu = g . K^-1 j / g . K^-1 g), and

    dPhi/dX = -B^T l - P K l + mu (R Vr - P g) + P j

(P keeps the pinned dofs; l is zero there).  :meth:`Sensitivity.gradient` is that
adjoint; :meth:`Sensitivity.tangent` the forward map, one solve per column.

The element's energy w(X) psi(t, d) is written through the two metrics of the
triangle: with edge matrices Dx = [x1 - x0, x2 - x0] and DX = [X1 - X0, X2 - X0]
(3 x 2), a = Dx^T Dx, g = DX^T DX, h = g^-1,

    t = tr(a h),   d = det a / det g,   w = H sqrt(det g) / 2,

the same (t, d) as ``physics/membrane.py`` (C = B^T a B with B B^T = h).  The
force on the edges is  f = dE/dDx = w (psi_t 2 Dx h + psi_d 2 Dx adj(a) / det g),
and its derivative along a rest change E of DX (dg = E^T DX + DX^T E,
dh = -h dg h, tau = tr(h dg)) is

    dw = w tau / 2,   dt = tr(a dh),   dd = -d tau,
    df = (dw / w) f + w (dpsi_t 2 Dx h + psi_t 2 Dx dh + (dpsi_d - psi_d tau) 2 Dx adj(a) / det g)

with dpsi_t = psi_tt dt + psi_td dd, dpsi_d = psi_td dt + psi_dd dd.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..physics.laws import energy_td, uniaxial
from ..physics.membrane import TAUT, WRINKLED, Membrane

#: corners from edges: node a's share of edge column k (x0 = -(e1 + e2), x1 = e1, x2 = e2)
_CORNERS = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])


def _edges(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3, 2): the edge matrix [p1 - p0, p2 - p0] of every face."""
    p0, p1, p2 = (points[faces[:, k]] for k in range(3))
    return np.stack([p1 - p0, p2 - p0], axis=2)


def rest_force_blocks(membrane: Membrane, x: np.ndarray) -> np.ndarray:
    """(m, 9, 9) float: d(dE/dx_a,i) / dX_b,j for every element, corners a, b and
    coordinates i, j (rows the force, columns the rest position), at the current
    positions ``x`` (n, 3), for the membrane's own energy: the law's, or with
    ``membrane.relaxed`` the tension field's by regime (taut: the law's; wrinkled:
    its uniaxial energy of the larger stretch; slack: none).  See the module docstring."""
    faces = membrane.faces
    dx = _edges(x, faces)                                        # (m, 3, 2)
    dX = _edges(membrane.rest, faces)
    a = np.einsum("mik,mil->mkl", dx, dx)
    g = np.einsum("mik,mil->mkl", dX, dX)
    det_g = g[:, 0, 0] * g[:, 1, 1] - g[:, 0, 1] ** 2
    h = _adjugate(g) / det_g[:, None, None]
    det_a = a[:, 0, 0] * a[:, 1, 1] - a[:, 0, 1] ** 2
    t = np.einsum("mkl,mlk->m", a, h)
    d = det_a / det_g
    regime = membrane._regimes(t, d)
    out = np.zeros((len(faces), 3, 2, 3, 2))                     # (m, i, k, j, l): df[i, k] / dDX[j, l]
    taut, wrinkled = regime == TAUT, regime == WRINKLED          # slack: no force, no derivative
    if np.any(taut):
        out[taut] = _taut_blocks(membrane, dx[taut], dX[taut], a[taut], h[taut], det_g[taut], d[taut],
                                 t[taut], membrane.weight[taut])
    if np.any(wrinkled):
        out[wrinkled] = _wrinkled_blocks(membrane, dx[wrinkled], dX[wrinkled], a[wrinkled], g[wrinkled],
                                         h[wrinkled], membrane.weight[wrinkled])
    # to corners: block[a i, b j] = sum_kl C[a, k] C[b, l] out[i, k, j, l]
    blocks = np.einsum("ak,bl,mikjl->maibj", _CORNERS, _CORNERS, out)
    return blocks.reshape(len(faces), 9, 9)


def _adjugate(q: np.ndarray) -> np.ndarray:
    """adj(q) of (m, 2, 2) matrices."""
    return np.stack([np.stack([q[:, 1, 1], -q[:, 0, 1]], -1), np.stack([-q[:, 1, 0], q[:, 0, 0]], -1)], 1)


def _metric_changes(dX: np.ndarray, h: np.ndarray, j: int, l: int):
    """The rest metric's change dg = E^T DX + DX^T E for the edge change E = e_j e_l^T, with
    dh = -h dg h and tau = tr(h dg) = d ln det g: (dg, dh, tau)."""
    row = dX[:, j, :]                                            # (m, 2): DX[j, :]
    dg = np.zeros((len(dX), 2, 2))
    dg[:, l, :] += row
    dg[:, :, l] += row
    dh = -np.matmul(np.matmul(h, dg), h)
    return dg, dh, np.einsum("mkl,mlk->m", h, dg)


def _taut_blocks(membrane, dx, dX, a, h, det_g, d, t, w) -> np.ndarray:
    """(m, 3, 2, 3, 2) df / dDX of taut elements: the law's energy psi(t, d)."""
    _, (wt, wd), (wtt, wtd, wdd) = energy_td(membrane.law, t, d)
    dx_h = 2.0 * np.matmul(dx, h)                                # dt/dDx      (m, 3, 2)
    dx_adj = 2.0 * np.matmul(dx, _adjugate(a)) / det_g[:, None, None]   # dd/dDx
    f = w[:, None, None] * (wt[:, None, None] * dx_h + wd[:, None, None] * dx_adj)
    out = np.empty((len(dx), 3, 2, 3, 2))
    for j in range(3):
        for l in range(2):
            _, dh, tau = _metric_changes(dX, h, j, l)
            dt = np.einsum("mkl,mlk->m", a, dh)
            dd = -d * tau
            dwt = wtt * dt + wtd * dd
            dwd = wtd * dt + wdd * dd
            out[:, :, :, j, l] = (0.5 * tau)[:, None, None] * f + w[:, None, None] * (
                dwt[:, None, None] * dx_h + wt[:, None, None] * 2.0 * np.matmul(dx, dh)
                + (dwd - wd * tau)[:, None, None] * dx_adj)
    return out


def _wrinkled_blocks(membrane, dx, dX, a, g, h, w) -> np.ndarray:
    """(m, 3, 2, 3, 2) df / dDX of wrinkled elements: psi = w(s1) (``laws.uniaxial``), s1 the
    larger root of det(a - s g) = 0 (the larger eigenvalue of C).  With v, u the pencil's
    eigenvectors (a v = s1 g v, a u = s2 g u, v^T g v = u^T g u = 1, u^T g v = 0) and
    P = v v^T:

        ds1 = v^T da v - s1 v^T dg v,    f = dE/dDx = w psi' 2 Dx P,

    and along a rest change (da = 0): ds1 = -s1 v^T dg v, dv = alpha u + beta v with
    alpha = s1 u^T dg v / (s2 - s1), beta = -v^T dg v / 2, so that

        df = (tau / 2) f + w (psi'' ds1 2 Dx P + psi' 2 Dx (dv v^T + v dv^T))."""
    hal = np.matmul(h, a)                                        # h a: eigenvalues s1 >= s2
    half = 0.5 * (hal[:, 0, 0] + hal[:, 1, 1])
    det = hal[:, 0, 0] * hal[:, 1, 1] - hal[:, 0, 1] * hal[:, 1, 0]
    r = np.sqrt(np.maximum(half * half - det, 0.0))
    s1, s2 = half + r, half - r
    v, u = _pencil_vector(a, g, s1), _pencil_vector(a, g, s2)
    # u g-orthogonal to v (it is, up to rounding when the roots are apart: wrinkled, s1 - s2 > 3/2 (s1 - 1))
    u = u - np.einsum("mk,mkl,ml->m", v, g, u)[:, None] * v
    u = u / np.sqrt(np.einsum("mk,mkl,ml->m", u, g, u))[:, None]
    _, w1, w2 = uniaxial(membrane.law, s1)
    P = v[:, :, None] * v[:, None, :]
    dx_p = 2.0 * np.matmul(dx, P)                                # ds1/dDx   (m, 3, 2)
    f = (w * w1)[:, None, None] * dx_p
    out = np.empty((len(dx), 3, 2, 3, 2))
    for j in range(3):
        for l in range(2):
            dg, _, tau = _metric_changes(dX, h, j, l)
            vgv = np.einsum("mk,mkl,ml->m", v, dg, v)
            ugv = np.einsum("mk,mkl,ml->m", u, dg, v)
            ds1 = -s1 * vgv
            dv = (s1 * ugv / (s2 - s1))[:, None] * u - (0.5 * vgv)[:, None] * v
            dP = dv[:, :, None] * v[:, None, :] + v[:, :, None] * dv[:, None, :]
            out[:, :, :, j, l] = (0.5 * tau)[:, None, None] * f + w[:, None, None] * (
                (w2 * ds1)[:, None, None] * dx_p + w1[:, None, None] * 2.0 * np.matmul(dx, dP))
    return out


def _pencil_vector(a: np.ndarray, g: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(m, 2): the eigenvector of (a - s g) v = 0 for the root s, normalised v^T g v = 1, from
    whichever row of a - s g is the larger (the better conditioned)."""
    q = a - s[:, None, None] * g
    first = np.abs(q[:, 0, 0]) + np.abs(q[:, 0, 1]) >= np.abs(q[:, 1, 0]) + np.abs(q[:, 1, 1])
    row = np.where(first[:, None], q[:, 0, :], q[:, 1, :])
    v = np.stack([-row[:, 1], row[:, 0]], -1)
    return v / np.sqrt(np.einsum("mk,mkl,ml->m", v, g, v))[:, None]


def assemble(membrane: Membrane, blocks: np.ndarray) -> sp.csr_matrix:
    """(3n, 3n) sparse from (m, 9, 9) element blocks in the corners' dofs (duplicates summed)."""
    dofs = (3 * membrane.faces[:, :, None] + np.arange(3)).reshape(-1, 9)
    rows = np.repeat(dofs, 9, axis=1).ravel()
    cols = np.tile(dofs, (1, 9)).ravel()
    n = membrane.n_dofs
    return sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(n, n))


class Sensitivity:
    """The linearised equilibrium at one solved state (x, p) of ``membrane`` with the
    ``pinned`` (n,) bool vertices held at their rest positions and the gas at ``ratio``
    times the rest volume.  Factorises the Lagrangian Hessian once (exact, not
    projected: the sensitivities are those of the true equilibrium)."""

    def __init__(self, membrane: Membrane, pinned: np.ndarray, x: np.ndarray, pressure: float, ratio: float):
        self.membrane = membrane
        self.x = np.asarray(x, dtype=np.float64)
        self.pressure = float(pressure)
        self.ratio = float(ratio)
        self.pinned = np.repeat(np.asarray(pinned, dtype=bool), 3)      # (3n,) dof mask
        free = (~self.pinned).astype(np.float64)
        self.K = membrane.lagrangian_hessian(self.x, self.pressure)       # natural order, full
        self.B = assemble(membrane, rest_force_blocks(membrane, self.x))
        self.g = membrane.volume_gradient(self.x).ravel()
        self.rest_gradient = membrane.volume_gradient(membrane.rest).ravel()
        # a tiny diagonal shift removes rigid rotations about a single pinned pole (zero modes
        # of K); the force and the volume are rotation-invariant, so no right-hand side here
        # excites them and the shift moves nothing else measurably
        scale = float(np.mean(np.abs(self.K.diagonal())))
        order = membrane.solve_order
        self._order = order
        self._lu = splu(membrane.newton_matrix(self.x, self.pressure, free, np.full(len(free), 1e-12 * scale)),
                        permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        self._free = free
        gf = self.g * free
        self._b = self._solve(gf)
        self._gb = float(gf @ self._b)

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        """K_ff^-1 on the free dofs (pinned rows as identity): (3n[, k]) -> (3n[, k])."""
        rhs = rhs * (self._free if rhs.ndim == 1 else self._free[:, None])
        out = np.empty_like(rhs)
        out[self._order] = self._lu.solve(np.ascontiguousarray(rhs[self._order]))
        return out

    def tangent(self, dX: np.ndarray) -> np.ndarray:
        """dx for rest changes dX: (3n,) or (3n, k) -> same shape (pinned dofs follow dX)."""
        column = dX.ndim == 1
        dX = dX[:, None] if column else dX
        pinned_part = dX * self.pinned[:, None]
        c = -(self.B @ dX + self.K @ pinned_part)                 # free rows are read
        rhs_v = self.ratio * (self.rest_gradient @ dX) - self.g @ pinned_part
        a = self._solve(c)
        dp = (rhs_v - (self.g * self._free) @ a) / self._gb
        dx = a + self._b[:, None] * dp[None, :] + pinned_part
        return dx[:, 0] if column else dx

    def gradient(self, j: np.ndarray) -> np.ndarray:
        """dPhi/dX (3n,) of an objective Phi(x) whose gradient at x is ``j`` (3n,): the adjoint."""
        jf = j * self._free
        a = self._solve(jf)
        mu = float((self.g * self._free) @ a) / self._gb
        lam = a - mu * self._b                                      # zero on the pinned dofs
        out = -(self.B.T @ lam) - self.pinned * (self.K @ lam)
        out += mu * (self.ratio * self.rest_gradient - self.pinned * self.g)
        out += self.pinned * j
        return out
