"""The gas inside a skin: sealed (p V^gamma = const), or its volume prescribed while inflating.

Sealed: the gas's potential, with the atmosphere's work p_atm V,

    U(V) = p0 V0^gamma V^(1-gamma) / (gamma - 1) + p_atm V          (gamma != 1)
    U(V) = -p0 V0 ln V + p_atm V                                    (gamma = 1, isothermal)

    dU/dV = p_atm - p(V) = -(gauge pressure),   p(V) = p0 (V0/V)^gamma (absolute)
    d2U/dV2 = gamma p(V) / V  (> 0)

so on the skin (V = V(x), ``membrane.volume``) the Hessian is
U'(V) d2V + U''(V) dV dV^T: a sparse part and a rank-one part that couples
every vertex of the skin (kept apart, ``rank_one``; the step solves with it by
the Sherman-Morrison-Woodbury identity).

While inflating, the volume is prescribed instead (a constraint V(x) = V*,
its multiplier the gauge pressure), as the quasi-static solver does.
"""

from __future__ import annotations

import numpy as np

from ..membrane import Membrane
from .base import Energy, corner_dofs, element_matrix


class _OnSkin(Energy):
    """Something of the volume of ``membrane`` on vertices [start, start + n) of N."""

    def __init__(self, membrane: Membrane, start: int, n_total: int):
        self.membrane, self.start, self.n_total = membrane, start, n_total
        self.stop = start + len(membrane.rest)
        self._dofs = corner_dofs(membrane.faces + start)

    def volume(self, x: np.ndarray) -> float:
        return self.membrane.volume(x[self.start:self.stop])

    def volume_gradient(self, x: np.ndarray) -> np.ndarray:
        g = np.zeros((self.n_total, 3))
        g[self.start:self.stop] = self.membrane.volume_gradient(x[self.start:self.stop])
        return g

    def volume_hessian(self, x: np.ndarray):
        return element_matrix(self._volume_blocks(x), 3 * self.n_total)

    def _volume_blocks(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._dofs, self.membrane.element_volume_hessians(x[self.start:self.stop])

    def _scaled_volume_blocks(self, x: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """(dofs, blocks) of scale d2V: the numbers of ``scale * volume_hessian(x)``."""
        dofs, blocks = self._volume_blocks(x)
        blocks *= scale                               # (made afresh: scaled in place)
        return dofs, blocks


class SealedGas(_OnSkin):
    """A sealed gas: absolute pressure ``p0`` (Pa) at volume ``v0`` (m^3), exponent ``gamma``,
    outside pressure ``p_atm`` (Pa)."""

    def __init__(self, membrane: Membrane, start: int, n_total: int, p0: float, v0: float, gamma: float,
                 p_atm: float):
        super().__init__(membrane, start, n_total)
        self.p0, self.v0, self.gamma, self.p_atm = p0, v0, gamma, p_atm

    def pressure(self, volume: float) -> float:
        """Absolute pressure (Pa) at ``volume``."""
        return self.p0 * (self.v0 / volume) ** self.gamma

    def potential(self, volume: float) -> float:
        """U(V) - U(V0) (J): the work the gas and the atmosphere do from V0 to V, turned; taken
        from V0 so that a step's potential is not a small change of a large number."""
        r = volume / self.v0
        if self.gamma == 1.0:
            gas = -self.p0 * self.v0 * np.log(r)
        else:
            gas = self.p0 * self.v0 * np.expm1((1.0 - self.gamma) * np.log(r)) / (self.gamma - 1.0)
        return gas + self.p_atm * (volume - self.v0)

    def value(self, x):
        return float(self.potential(self.volume(x)))

    def gradient(self, x):
        return (self.p_atm - self.pressure(self.volume(x))) * self.volume_gradient(x)

    def hessian(self, x):
        return (self.p_atm - self.pressure(self.volume(x))) * self.volume_hessian(x)

    def element_blocks(self, x):
        return self._scaled_volume_blocks(x, self.p_atm - self.pressure(self.volume(x)))

    def rank_one(self, x):
        volume = self.volume(x)
        return [(self.gamma * self.pressure(volume) / volume, self.volume_gradient(x))]


class VolumeConstraint(_OnSkin):
    """V(x) - target = 0 (m^3): ``value`` is the residual, its multiplier the gauge pressure."""

    def __init__(self, membrane: Membrane, start: int, n_total: int, target: float):
        super().__init__(membrane, start, n_total)
        self.target = target

    def value(self, x):
        return self.volume(x) - self.target

    def gradient(self, x):
        return self.volume_gradient(x)

    def hessian(self, x):
        return self.volume_hessian(x)

    def element_blocks(self, x):
        return self._volume_blocks(x)


class PrescribedVolume(VolumeConstraint):
    """The constraint V(x) = target as an augmented Lagrangian term (Hestenes, Powell):

        -mu c(x) + (rho/2) c(x)^2,     c = V - target,

    minimised for a multiplier estimate mu (Pa, the gauge pressure), then
    mu <- mu - rho c and again, until c vanishes (:meth:`update`).  Its Hessian's
    rank-one part rho dV dV^T is solved with like a sealed gas's.  (A bordered
    Newton step on the constraint needs a merit function whose line search stalls
    near the solution, the Maratos effect; this one is an energy.)"""

    def __init__(self, membrane: Membrane, start: int, n_total: int, target: float, mu: float, rho: float):
        super().__init__(membrane, start, n_total, target)
        self.mu, self.rho = mu, rho

    def residual(self, x: np.ndarray) -> float:
        return self.volume(x) - self.target

    def value(self, x):
        c = self.residual(x)
        return -self.mu * c + 0.5 * self.rho * c * c

    def gradient(self, x):
        return (self.rho * self.residual(x) - self.mu) * self.volume_gradient(x)

    def hessian(self, x):
        return (self.rho * self.residual(x) - self.mu) * self.volume_hessian(x)

    def element_blocks(self, x):
        return self._scaled_volume_blocks(x, self.rho * self.residual(x) - self.mu)

    def rank_one(self, x):
        return [(self.rho, self.volume_gradient(x))]

    def update(self, x: np.ndarray) -> None:
        """The multiplier's next estimate, mu - rho c (x the minimiser for the present one)."""
        self.mu -= self.rho * self.residual(x)
