"""Fill: phase 1 of blowing, from limp to smooth (thesis 3.2.1).

"A balloon with no air blown in, or with all its air let out, looks shrivelled
and flat, like a surface folded this way and that — the initial state.  Air
blown in slowly stretches every part of the skin until it is a smooth shape —
the inflated state.  Colour and transparency do not change in this phase."

The thesis gives no model for this phase; ours is a displacement field scaled
by the deflation a = 1 - fill, so fill = 1 returns the smooth skin itself
(bitwise) and fill = 0 is the limp balloon.  With rho the distance of a skin
point from the axis, theta = 2 pi u its angle around, v its place along and
s in [0, 1] its axial fraction between the poles, the limp skin is

    rho' = rho * (1 - a w (SHRINK + FOLD * env(v) * c(theta, v))) * flat(theta) * lumps(v)
    h'   = h0 + (h - h0) * (1 - a AXIAL_SHRINK)
    x'   = (axis point at h') + rho' * (unit radial) + a L s^2 (SAG g + FLOP e)

- w = sqrt(M_min / M) in (0, 1]: the softest skin was stretched most by the
  air, so it shrinks and folds most; a stiff neck stays nearly as it is.
- c(theta, v) = (1 - |W1|^GAMMA) - RIDGE (1 - |W2|^GAMMA), each W a sum of a few
  low-frequency waves cos(m theta + 2 pi n v + phi + drift(v)) with seeded
  phases: the zero lines of W1, sharpened by GAMMA < 1 into cusps, are V-shaped
  inward creases, those of W2 (slanting the other way) sharp outward ridges;
  where they cross the skin looks crumpled, as flattened rubber does.  The
  drift turns the folds slowly along the balloon so they wander like real ones.
- flat(theta) = 1 - a w FLATTEN cos^2(theta - theta_f): a limp balloon is
  flattened more in one (seeded) direction than the other.
- lumps(v): a weak transverse wave, the folds across the balloon.
- sag: gravity g (world -y, POV-Ray's "down") pulls the slack body down, and it
  flops sideways in a seeded direction e; both grow as s^2 from the base end
  (the neck, where a balloon is held), like a loaded cantilever.

Everything random comes from ``numpy.random.default_rng(seed)``'s uniform
doubles: the same seed gives the same balloon on every machine; never the clock.
"""

from __future__ import annotations

import numpy as np

from ..geometry.surface import Surface, unit
from ._mesh import axial_coordinates

#: radial shrink of the softest skin at fill 0 (fraction of its distance from the axis)
SHRINK = 0.26
#: extra inward depth of a crease valley (fraction of the distance from the axis)
FOLD = 0.24
#: crease sharpening exponent (< 1: the zero lines of the waves become cusps)
GAMMA = 0.5
#: outward ridges, relative to the inward creases
RIDGE = 0.5
#: extra flattening across one direction
FLATTEN = 0.30
#: shortening along the axis at fill 0 (fraction of the pole-to-pole length)
AXIAL_SHRINK = 0.12
#: droop under gravity and sideways flop of the top end (fractions of the length)
SAG = 0.16
FLOP = 0.20
#: transverse wrinkles: amplitude and number of waves along the balloon
LUMPS = 0.05
LUMP_WAVES = 2.5
#: default number of creases around (each wave order m gives 2m zero crossings)
DEFAULT_CREASES = 6
#: world "down"
GRAVITY = np.array([0.0, -1.0, 0.0])


def seed_for(balloon_id: str) -> int:
    """A default seed derived from a balloon id: stable across runs and machines."""
    import zlib

    return zlib.crc32(balloon_id.encode("utf-8"))


def _wave_sum(theta: np.ndarray, v: np.ndarray, waves, rng: np.random.Generator) -> np.ndarray:
    """W = sum_k w_k cos(m_k theta + 2 pi n_k v + phi_k + drift_k(v)) / sum_k w_k, in [-1, 1].

    theta: (1, A), v: (R, 1); waves: (m, n, w) triples — m turns around (an
    integer, so W is periodic across the seam), n waves along (n != 0 makes the
    fold run slantwise), w the weight.  Four uniform doubles per wave: the phase,
    a slow turn of the fold along the balloon, and a wobble's size and phase.
    """
    total = np.zeros(np.broadcast_shapes(theta.shape, v.shape))
    for m, n, weight in waves:
        phase, turn, wobble, wobble_phase = rng.random(4)
        drift = ((2 * turn - 1) * 1.2 * (v - 0.5)
                 + 0.35 * wobble * np.sin(2 * np.pi * (1.5 * v + wobble_phase)))
        total += weight * np.cos(m * theta + 2 * np.pi * n * v + 2 * np.pi * phase + drift)
    return total / sum(w for _, _, w in waves)


def _crease_field(u: np.ndarray, v: np.ndarray, creases: int, rng: np.random.Generator) -> np.ndarray:
    """c(theta, v), 1 at a crease valley, negative on a sharp outward ridge: (R, A) for u (A,), v (R,).

    c = (1 - |W1|^GAMMA) - RIDGE (1 - |W2|^GAMMA): the zero lines of W1 are the
    inward creases, those of W2 (slanting the other way) the outward ridges;
    where they cross, the skin looks crumpled.  ``creases`` sets the orders
    around: about ``creases`` valleys (a wave of order m crosses zero 2m times).
    """
    theta = 2.0 * np.pi * u[None, :]
    vv = v[:, None]
    m = max(2, int(round(creases / 2)))
    valleys = _wave_sum(theta, vv, [(m, 0.0, 1.0), (m + 1, 0.6, 0.6), (m - 1, -1.1, 0.5)], rng)
    ridges = _wave_sum(theta, vv, [(m + 2, -0.8, 1.0), (m, 1.6, 0.6)], rng)
    return (1.0 - np.abs(valleys) ** GAMMA) - RIDGE * (1.0 - np.abs(ridges) ** GAMMA)


def limp_vertices(surface: Surface, deflation: float, base: np.ndarray, direction: np.ndarray,
                      seed: int, creases: int = DEFAULT_CREASES, spine=None) -> np.ndarray:
    """Vertex positions of the limp skin at deflation a = 1 - fill in [0, 1]: (R*A + 2, 3) float.

    base: (3,) the axis' base point; direction: (3,) unit axis direction.
    spine: a curved spine instead: h is then each vertex's arc length
    (``Surface.spine_s``), the radial part its offset in the section frame there,
    carried to the frame at h' (the sag stays along world -y; the flop is
    across the line from pole to pole).
    """
    a = float(deflation)
    rng = np.random.default_rng(seed)
    R, A = surface.n_rings, surface.n_around
    x = surface.vertices
    if spine is None:
        h, radial = axial_coordinates(x, base, direction)
        h0, h1 = (surface.poles - base) @ direction
    else:
        h = surface.spine_s
        local = spine.from_world(x, h)[:, :2]                      # (n, 2) section x, y
        h0, h1 = h[0], h[-1]
        direction = unit(surface.poles[1] - surface.poles[0])
    length = h1 - h0
    s = np.clip((h - h0) / length, 0.0, 1.0)                      # (n,)

    m = surface.vertex_moduli
    w = np.sqrt(m.min() / m)                                       # (n,) in (0, 1]

    # Radial factor of the ring points (the poles, on the axis, have rho = 0).
    crease = _crease_field(surface.u, surface.v, creases, rng)    # (R, A)
    env = np.sin(np.pi * surface.v)[:, None] ** 0.35               # folds fade at the ends
    theta = 2.0 * np.pi * surface.u[None, :]
    theta_flat, lump_phase, flop_angle = rng.random(3)
    flat = 1.0 - FLATTEN * np.cos(theta - 2 * np.pi * theta_flat) ** 2
    lumps = 1.0 - LUMPS * 0.5 * (1 - np.cos(2 * np.pi * (LUMP_WAVES * surface.v[:, None] + lump_phase)))
    w_ring = w[1:-1].reshape(R, A)
    factor = (1.0 - a * w_ring * (SHRINK + FOLD * env * crease)) \
        * (1.0 - a * w_ring * (1.0 - flat)) * (1.0 - a * w_ring * (1.0 - lumps))
    radial_factor = np.concatenate([[1.0], factor.ravel(), [1.0]])

    h_new = h0 + (h - h0) * (1.0 - a * AXIAL_SHRINK)

    # Sag and flop: e is a seeded direction perpendicular to the axis (and to
    # gravity where the axis allows), the way the slack body falls over.
    e = np.array([np.cos(2 * np.pi * flop_angle), 0.0, np.sin(2 * np.pi * flop_angle)])
    e = e - (e @ direction) * direction
    if np.linalg.norm(e) < 1e-6:                                   # axis horizontal along e
        e = np.cross(direction, GRAVITY)
    e = unit(e)
    droop = a * length * s[:, None] ** 2 * (SAG * GRAVITY + FLOP * e)

    if spine is not None:
        foot, _, n, b = spine.frames(h_new)
        return foot + radial_factor[:, None] * (local[:, :1] * n + local[:, 1:] * b) + droop
    return base + h_new[:, None] * direction + radial * radial_factor[:, None] + droop


def fill(surface: Surface, fill_amount: float, base, direction, *, seed: int,
         creases: int = DEFAULT_CREASES, spine=None) -> Surface:
    """The skin at fill ``fill_amount`` in [0, 1] (0 limp, 1 the smooth ``surface``).

    base: (3,) the axis' base point; direction: (3,) axis direction (any length).
    ``fill_amount >= 1`` returns ``surface`` itself, so a filled balloon is
    bitwise its smooth shape.
    """
    if fill_amount >= 1.0:
        return surface
    base = np.asarray(base, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    deflation = 1.0 - max(0.0, float(fill_amount))
    return surface.with_vertices(limp_vertices(surface, deflation, base, d, seed, creases, spine))
