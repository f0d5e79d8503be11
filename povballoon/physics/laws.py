"""Rubber laws: strain-energy densities of a thin incompressible membrane.

A law is a strain energy per unit rest volume psi(I1, I2) of the right
Cauchy-Green invariants of the 3-D stretch, the thickness stretch fixed by
incompressibility (lambda3 = 1 / (lambda1 lambda2)):

    I1 = l1^2 + l2^2 + l3^2            I2 = l1^-2 + l2^-2 + l3^-2

    neo-Hookean     psi = mu/2 (I1 - 3)
    Mooney-Rivlin   psi = C1 (I1 - 3) + C2 (I2 - 3),  C2 = alpha C1,  mu = 2 (C1 + C2)
    Gent            psi = -mu Jm/2 ln(1 - (I1 - 3)/Jm)

Each law returns psi and its first and second partial derivatives in
(I1, I2), so the element code (``membrane.py``) can chain them to the nodes
exactly.  ``sphere_pressure`` is each law's closed-form thin-sphere curve,
from P dV = dE for a uniformly stretched sphere of rest radius R, thickness H:

    P(l) = H / (R l^2) dpsi/dl,   I1 = 2 l^2 + l^-4,   I2 = l^4 + 2 l^-2

    neo-Hookean     P = 2 mu (H/R) (l^-1 - l^-7)                       (peak at l = 7^(1/6))
    Mooney-Rivlin   P = 2 mu/(1+alpha) (H/R) (l^-1 - l^-7) (1 + alpha l^2)
    Gent            P = 2 mu (H/R) (l^-1 - l^-7) / (1 - (2 l^2 + l^-4 - 3)/Jm)

Wrinkling (the tension field of Pipkin 1986 and Steigmann 1990).  A membrane has no
bending stiffness: a skin compressed in one direction wrinkles at no cost instead of
resisting, so its energy is the *relaxed* one.  With l1 >= l2 the in-plane principal
stretches, the skin pulled to l1 in one direction and free across it contracts to the
natural width nu(l1), where the tension across vanishes (dpsi/dl2 = 0).  For the three
laws here dpsi/dl2 carries the factor (l2 - l1^-2 l2^-3) (I1 and I2 alike), so

    nu(l1) = l1^(-1/2)        (uniaxial tension of incompressible rubber)

and the relaxed energy has three regimes:

    taut      l2 >= nu(l1)            psi(I1, I2)                     both tensions >= 0
    wrinkled  l1 > 1, l2 < nu(l1)     w(l1) = psi at (l1, nu(l1))     tension along l1 only
    slack     l1 <= 1, l2 < nu(l1)    0                               no tension at all

w and psi agree where the regimes meet, and so do their first derivatives (there
dpsi/dl2 = 0): the relaxed energy is C1, and it never stiffens compression.  In
s = l1^2 the uniaxial invariants are I1 = s + 2 s^(-1/2), I2 = 2 s^(1/2) + 1/s, and
``uniaxial`` gives w(s) with its two derivatives.  In terms of (t, d) = (tr C, det C)
the taut regime is d^2 >= s (l2 >= l1^(-1/2) is (l1 l2)^4 >= l1^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MODELS = ("neo-hookean", "mooney-rivlin", "gent")


@dataclass(frozen=True)
class Law:
    """One rubber law with its constants.

    model:  'neo-hookean' | 'mooney-rivlin' | 'gent'
    mu:     initial shear modulus (the storyboard's shear_modulus), > 0
    alpha:  Mooney-Rivlin C2/C1 (>= 0); unused by the others
    jm:     Gent's limiting value of I1 - 3 (> 0); unused by the others
    """

    model: str = "neo-hookean"
    mu: float = 1.0
    alpha: float = 0.0
    jm: float = 50.0

    def __post_init__(self):
        if self.model not in MODELS:
            raise ValueError(f"unknown rubber model {self.model!r} (expected one of {', '.join(MODELS)})")

    def admissible(self, i1: np.ndarray) -> bool:
        """False where the energy is undefined (Gent past its stretch limit)."""
        return self.model != "gent" or bool(np.all(i1 - 3.0 < self.jm))

    def energy(self, i1: np.ndarray, i2: np.ndarray):
        """psi, (psi_1, psi_2), (psi_11, psi_12, psi_22): each an array shaped like i1."""
        zero = np.zeros_like(i1)
        if self.model == "neo-hookean":
            return 0.5 * self.mu * (i1 - 3.0), (np.full_like(i1, 0.5 * self.mu), zero), (zero, zero, zero)
        if self.model == "mooney-rivlin":
            c1 = self.mu / (2.0 * (1.0 + self.alpha))
            c2 = self.alpha * c1
            psi = c1 * (i1 - 3.0) + c2 * (i2 - 3.0)
            return psi, (np.full_like(i1, c1), np.full_like(i1, c2)), (zero, zero, zero)
        # Gent: with s = 1 - (I1 - 3)/Jm, psi = -mu Jm/2 ln s, psi_1 = mu/(2 s), psi_11 = mu/(2 Jm s^2)
        s = 1.0 - (i1 - 3.0) / self.jm
        psi = -0.5 * self.mu * self.jm * np.log(s)
        return psi, (0.5 * self.mu / s, zero), (0.5 * self.mu / (self.jm * s * s), zero, zero)

    def sphere_pressure(self, stretch: np.ndarray, thickness_over_radius: float) -> np.ndarray:
        """Closed-form gauge pressure of a thin sphere at uniform stretch (module docstring)."""
        l = np.asarray(stretch, dtype=np.float64)
        base = 2.0 * self.mu * thickness_over_radius * (1.0 / l - l ** -7)
        if self.model == "neo-hookean":
            return base
        if self.model == "mooney-rivlin":
            return base * (1.0 + self.alpha * l * l) / (1.0 + self.alpha)
        return base / (1.0 - (2.0 * l * l + l ** -4 - 3.0) / self.jm)


def invariants(t: np.ndarray, d: np.ndarray):
    """I1, I2 and their derivatives in (t, d) = (tr C, det C) of the in-plane C.

    With l3^2 = 1/d:  I1 = t + 1/d,  I2 = d + t/d.
    Returns (I1, I2), dI1 = (dt, dd), dI2 = (dt, dd), d2I1 = (tt, td, dd), d2I2 = (tt, td, dd).
    """
    inv = 1.0 / d
    inv2 = inv * inv
    zero = np.zeros_like(t)
    i1 = t + inv
    i2 = d + t * inv
    return ((i1, i2), (np.ones_like(t), -inv2), (inv, 1.0 - t * inv2),
            (zero, zero, 2.0 * inv2 * inv), (zero, -inv2, 2.0 * t * inv2 * inv))


def energy_td(law: Law, t: np.ndarray, d: np.ndarray, second: bool = True):
    """psi and its derivatives in (t, d): psi, (W_t, W_d), (W_tt, W_td, W_dd) (None unless
    ``second``: a residual needs no Hessian).

    Chain rule: W_x = psi_1 I1_x + psi_2 I2_x;
    W_xy = sum_ab psi_ab Ia_x Ib_y + psi_1 I1_xy + psi_2 I2_xy.
    """
    if not second:                     # invariants' first derivatives only, the same numbers
        inv = 1.0 / d
        inv2 = inv * inv
        psi, (p1, p2), _ = law.energy(t + inv, d + t * inv)
        return psi, (p1 + p2 * inv, p1 * -inv2 + p2 * (1.0 - t * inv2)), None
    (i1, i2), g1, g2, h1, h2 = invariants(t, d)
    psi, (p1, p2), (p11, p12, p22) = law.energy(i1, i2)
    wt = p1 * g1[0] + p2 * g2[0]
    wd = p1 * g1[1] + p2 * g2[1]

    def second(x: int, y: int, k: int) -> np.ndarray:
        return (p11 * g1[x] * g1[y] + p12 * (g1[x] * g2[y] + g2[x] * g1[y]) + p22 * g2[x] * g2[y]
                + p1 * h1[k] + p2 * h2[k])

    return psi, (wt, wd), (second(0, 0, 0), second(0, 1, 1), second(1, 1, 2))


def uniaxial(law: Law, s: np.ndarray):
    """The wrinkled skin's energy w(s) = psi(I1, I2) at s = l1^2 and the natural width
    (module docstring), and its derivatives: w, w_s, w_ss, each shaped like s (s >= 1).

    I1 = s + 2 s^-1/2    I1' = 1 - s^-3/2     I1'' = 3/2 s^-5/2
    I2 = 2 s^1/2 + 1/s   I2' = s^-1/2 - s^-2  I2'' = -1/2 s^-3/2 + 2 s^-3
    w' = psi_1 I1' + psi_2 I2',   w'' = sum_ab psi_ab Ia' Ib' + psi_1 I1'' + psi_2 I2''
    """
    s = np.asarray(s, dtype=np.float64)
    r = 1.0 / np.sqrt(s)                       # s^-1/2
    i1, i2 = s + 2.0 * r, 2.0 / r + r * r
    d1, d2 = 1.0 - r ** 3, r - r ** 4
    dd1, dd2 = 1.5 * r ** 5, -0.5 * r ** 3 + 2.0 * r ** 6
    psi, (p1, p2), (p11, p12, p22) = law.energy(i1, i2)
    return (psi, p1 * d1 + p2 * d2,
            p11 * d1 * d1 + 2.0 * p12 * d1 * d2 + p22 * d2 * d2 + p1 * dd1 + p2 * dd2)


def closed_tube_curve(law: Law, hoop: np.ndarray, thickness_over_radius: float):
    """Uniform inflation of a long thin closed-ended tube: (axial stretch, pressure, volume ratio).

    Hoop stretch l (given) and axial stretch z, with the end caps' pressure load
    carried axially.  For a law of I1 alone (neo-Hookean, Gent), stationarity of
    E - P V with E ~ 2 pi R L H psi and V = pi R^2 L l^2 z gives

        P = (H/R) psi_l / (l z),    P = 2 (H/R) psi_z / l^2,

    and since psi_l = psi_1 dI1/dl, psi_z = psi_1 dI1/dz, z solves the law-free
    balance  dI1/dl / (l z) = 2 dI1/dz / l^2  (I1 = l^2 + z^2 + (l z)^-2).
    """
    from scipy.optimize import brentq

    if law.model == "mooney-rivlin" and law.alpha != 0.0:
        raise ValueError("closed_tube_curve: only laws of I1 alone (neo-Hookean, Gent)")
    hoop = np.atleast_1d(np.asarray(hoop, dtype=np.float64))

    def dI1(l: float, z: float) -> tuple[float, float]:
        return 2 * l - 2 / (l ** 3 * z ** 2), 2 * z - 2 / (l ** 2 * z ** 3)

    def balance(z: float, l: float) -> float:
        dl, dz = dI1(l, z)
        return dl / (l * z) - 2 * dz / l ** 2

    axial = np.array([brentq(balance, 0.1, 50.0, args=(l,)) for l in hoop])
    dl = 2 * hoop - 2 / (hoop ** 3 * axial ** 2)
    i1 = hoop ** 2 + axial ** 2 + 1 / (hoop * axial) ** 2
    _, (psi_1, _), _ = law.energy(i1, np.zeros_like(i1))
    pressure = thickness_over_radius * psi_1 * dl / (hoop * axial)
    return axial, pressure, hoop ** 2 * axial


def maxwell_pressure(pressure: np.ndarray, volume: np.ndarray) -> float:
    """The equal-area (Maxwell) pressure of an up-down-up curve P(v), v increasing:
    the P_M at which the areas of P - P_M above and below it, between its outer
    crossings, cancel; the pressure at which a bulge propagates (Chater & Hutchinson 1984)."""
    from scipy.optimize import brentq

    peak = int(np.flatnonzero(np.diff(pressure) < 0)[0])
    valley = peak + int(np.argmin(pressure[peak:]))

    def excess(pm: float) -> float:
        crossings = np.flatnonzero(np.diff(np.sign(pressure - pm)))
        lo, hi = crossings[0], crossings[-1] + 1
        return float(np.trapezoid(pressure[lo:hi + 1] - pm, volume[lo:hi + 1]))

    return brentq(excess, pressure[valley] + 1e-15, pressure[peak] - 1e-15)
