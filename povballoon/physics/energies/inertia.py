"""Inertia: the kinetic part of the incremental potential.

    I(x) = (c/2) sum_i m_i |x_i - x_hat_i|^2

with the lumped masses m_i (kg) and the step's predictor x_hat; its minimum
balances M (x - x_hat) c against the forces.  (Newmark's trapezoidal step:
c = 4/h^2, ``physics/step.py``; per vertex, when bodies are integrated by
different rules.)
"""

from __future__ import annotations

import numpy as np

from .base import Energy
from ...lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)


class Inertia(Energy):
    """mass: (N,) float (kg); predictor: (N, 3) float; c: the step's coefficient (1/s^2), one
    number or one per vertex ((N,) float)."""

    def __init__(self, mass: np.ndarray, predictor: np.ndarray, c):
        self.predictor = predictor
        self.mass = np.asarray(mass, dtype=np.float64) * np.broadcast_to(c, np.shape(mass))
        self.c = 1.0          # the coefficient is folded into the masses
        self._hessian = None

    def value(self, x):
        d = x - self.predictor
        return 0.5 * self.c * float(np.dot(self.mass, np.einsum("ni,ni->n", d, d)))

    def gradient(self, x):
        return self.c * self.mass[:, None] * (x - self.predictor)

    def diagonal(self) -> np.ndarray:
        """(3N,): the Hessian's diagonal (it is diagonal), the numbers of :meth:`hessian`."""
        return np.repeat(self.c * self.mass, 3)

    def hessian(self, x):
        # the same at every x: made once (a Newton solve asks at every iteration)
        if self._hessian is None:
            self._hessian = sp.diags(np.repeat(self.c * self.mass, 3)).tocsr()
        return self._hessian
