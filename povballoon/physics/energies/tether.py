"""A massless, inextensible string from a skin vertex (the knotted neck) to a fixed anchor.

The string pulls only when taut and never stretches: the neck stays within
``length`` of the anchor.  As contact does, that is a barrier on the slack
s = L - |x_k - anchor| (IPC's log barrier, ipctk.barrier):

    T(x) = kappa b(s, s_hat),    b(s) = -(s - s_hat)^2 ln(s / s_hat)   for s < s_hat, else 0,

and the step's line search never lets s reach 0 (:meth:`Tether.max_step`:
the largest fraction of a step that keeps the neck strictly inside the sphere
of radius L): the string is never longer than L.  kappa sets how close to L a
loaded string settles (:func:`stiffness_for`).
"""

from __future__ import annotations

import numpy as np
import ipctk

from .base import Energy
from ...lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)


def stiffness_for(load: float, s_hat: float, share: float = 0.1) -> float:
    """The kappa at which a string pulled by ``load`` (N) rests at slack ``share * s_hat``."""
    s = share * s_hat
    return load / abs(ipctk.barrier_first_derivative(s, s_hat))


class Tether(Energy):
    """vertex: the skin vertex tied (system index); anchor (3,) m; length m; s_hat m; kappa N/m."""

    def __init__(self, vertex: int, anchor: np.ndarray, length: float, s_hat: float, kappa: float, n_total: int):
        self.vertex, self.anchor = vertex, np.asarray(anchor, dtype=np.float64)
        self.length, self.s_hat, self.kappa, self.n_total = length, s_hat, kappa, n_total

    def slack(self, x: np.ndarray) -> float:
        return self.length - float(np.linalg.norm(x[self.vertex] - self.anchor))

    def value(self, x):
        s = self.slack(x)
        if s >= self.s_hat:
            return 0.0
        return self.kappa * ipctk.barrier(s, self.s_hat) if s > 0 else np.inf

    def gradient(self, x):
        g = np.zeros((self.n_total, 3))
        s = self.slack(x)
        if 0 < s < self.s_hat:
            r = x[self.vertex] - self.anchor
            g[self.vertex] = -self.kappa * ipctk.barrier_first_derivative(s, self.s_hat) * r / np.linalg.norm(r)
        return g

    def hessian(self, x):
        n = 3 * self.n_total
        s = self.slack(x)
        if not 0 < s < self.s_hat:
            return sp.csr_matrix((n, n))
        r = x[self.vertex] - self.anchor
        d = np.linalg.norm(r)
        u = r / d
        b1 = ipctk.barrier_first_derivative(s, self.s_hat)            # < 0
        b2 = ipctk.barrier_second_derivative(s, self.s_hat)           # > 0
        # s = L - |r|: ds/dr = -u, d2s/dr2 = -(I - u u^T)/|r|
        block = self.kappa * (b2 * np.outer(u, u) - b1 * (np.eye(3) - np.outer(u, u)) / d)
        # -b1 (I - uu^T)/d is positive (b1 < 0): the whole block is positive semi-definite
        dofs = 3 * self.vertex + np.arange(3)
        return sp.csr_matrix((block.ravel(), (np.repeat(dofs, 3), np.tile(dofs, 3))), shape=(n, n))

    def max_step(self, x: np.ndarray, dx: np.ndarray, margin: float = 0.9) -> float:
        """The largest t in [0, 1] with |x_k + t dx_k - anchor| <= L - (1 - margin) s0 on the way
        (s0 the slack at x; the path is a line, so its distance is convex in t)."""
        r, d = x[self.vertex] - self.anchor, dx[self.vertex]
        limit = self.length - (1.0 - margin) * self.slack(x)
        # |r + t d|^2 = limit^2:  (d.d) t^2 + 2 (r.d) t + (r.r - limit^2) = 0, larger root
        a, b, c = float(d @ d), float(r @ d), float(r @ r) - limit * limit
        if a == 0.0 or (a + 2 * b + c) <= 0.0:
            return 1.0
        return float(min(1.0, max(0.0, (-b + np.sqrt(max(b * b - a * c, 0.0))) / a)))
