"""The rubber's own viscosity (Kelvin-Voigt): a dissipation on the rate of strain.

A viscous stress tau times the elastic stress of the strain rate: with the
in-plane Green strain rate E' = (F'^T F + F^T F') / 2 (F the element's 3 x 2
deformation gradient, ``physics/membrane.py``) and the membrane's linearised
strain energy density mu (E:E + (tr E)^2) (neo-Hookean, incompressible, small
strain: I1 - 3 = 2 (tr E)^2 + 2 E:E to second order), the power dissipated is

    P(v) = sum_e A0_e H_e tau mu (E':E' + (tr E')^2).

E' vanishes for rigid motion (F' = Omega F), so only deformation is damped: a
wobble of angular frequency omega gets the damping ratio tau omega / 2, and a
swing on a string or a fall none.  F is taken at the step's start (lagged), so
P is quadratic in v, P = v^T D v / 2 with D constant over the step.  In f-space
(f_k the columns of F, e' = (E'11, E'22, E'12) = L f'):

    L = [[f1^T, 0], [0, f2^T], [f2^T/2, f1^T/2]],   P_e = w tau mu e'^T Q e',
    Q = [[2, 1, 0], [1, 2, 0], [0, 0, 2]],         d2P_e/df'2 = 2 w tau mu L^T Q L.
"""

from __future__ import annotations

import numpy as np

from ..membrane import Membrane
from .base import Dissipation, Last, Velocity, block_matrix, corner_dofs

_Q = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 2.0]])


class Viscosity(Dissipation):
    """``membrane`` on vertices [start, start + n) of N, its F taken at ``x0`` (the whole
    system's positions); tau: the retardation time (s)."""

    def __init__(self, membrane: Membrane, start: int, n_total: int, tau: float, x0: np.ndarray,
                 velocity: Velocity, weight: float):
        super().__init__(velocity, weight)
        self.start, self.stop, self.n_total = start, start + len(membrane.rest), n_total
        f = membrane.gradients(x0[self.start:self.stop])                     # (m, 2, 3)
        m = len(f)
        L = np.zeros((m, 3, 6))
        L[:, 0, 0:3], L[:, 1, 3:6] = f[:, 0], f[:, 1]
        L[:, 2, 0:3], L[:, 2, 3:6] = 0.5 * f[:, 1], 0.5 * f[:, 0]
        hf = (2.0 * tau * membrane.law.mu) * membrane.weight[:, None, None] * np.matmul(np.transpose(L, (0, 2, 1)) @ _Q, L)
        # to the corners' dofs as the membrane's own Hessian: K[a i, b j] = sum_kl G[a,k] G[b,l] hf[k i, l j]
        left = np.matmul(membrane.G, hf.reshape(m, 2, 18)).reshape(m, 9, 2, 3)
        blocks = np.matmul(membrane.G[:, None], left).reshape(m, 9, 9)
        self.blocks = (corner_dofs(membrane.faces + start), blocks)      # D's, for the step's assembly
        self.D = block_matrix(blocks, self.blocks[0], 3 * n_total)
        self._product_at = Last()                     # D v of the last v

    def _product(self, v):
        """D v (3N,) (the last v's kept: the value at the line search's accepted trial and the next
        gradient there ask for the same product; read only)."""
        return self._product_at.of(v, lambda: self.D @ v.ravel())

    def power(self, v):
        return 0.5 * float(v.ravel() @ self._product(v))

    def power_gradient(self, v):
        return self._product(v).reshape(-1, 3).copy()

    def power_hessian(self, v):
        return self.D

    def power_blocks(self, v):
        return self.blocks
