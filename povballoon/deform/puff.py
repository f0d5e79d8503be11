"""Puff: phase 2 of blowing (thesis 3.2.2).

Each skin point Q moves along its four-neighbour normal by atan(P / M):

    x = x0 + gain * atan(P / M) * N,
    N = (QA x QB + QB x QC + QC x QD + QD x QA) / |...|

with A, B, C, D its neighbours in turn around it (next point around, next ring
up, previous point around, previous ring down).  The atan law stands for
rubber's stiffening: the strain no longer grows in proportion to the pressure.
"""

from __future__ import annotations

import numpy as np

from ..geometry.surface import Surface, cross3, unit


def four_neighbour_normals(surface: Surface) -> np.ndarray:
    """Thesis normals at every vertex: (R*A + 2, 3) float, unit, outward.

    A ring point's neighbours are A = next around, B = next ring toward the top
    (the top pole past the last ring), C = previous around, D = previous ring
    (the base pole before the first).  A pole's normal is the same sum taken
    over its fan of ring points.
    """
    rings, poles = surface.rings, surface.poles
    R, A = rings.shape[:2]
    up = np.concatenate([rings[1:], np.broadcast_to(poles[1], (1, A, 3))])
    down = np.concatenate([np.broadcast_to(poles[0], (1, A, 3)), rings[:-1]])
    # QA x QB + QB x QC + QC x QD + QD x QA = (QA - QC) x (QB - QD) = (A - C) x (B - D):
    # Q itself drops out, so one cross product of the two diagonals
    across = (np.roll(rings, -1, axis=1) - np.roll(rings, 1, axis=1)).reshape(-1, 3)
    along = (up - down).reshape(-1, 3)
    n = cross3(across, along)

    # Poles: the fan of the nearest ring, taken so that the normal points away
    # from the body (base: ring points in reverse turn order seen from below).
    base_fan = rings[0] - poles[0]
    top_fan = rings[-1] - poles[1]
    n_base = np.cross(np.roll(base_fan, -1, axis=0), base_fan).sum(axis=0)
    n_top = np.cross(top_fan, np.roll(top_fan, -1, axis=0)).sum(axis=0)
    return unit(np.concatenate([n_base[None], n.reshape(-1, 3), n_top[None]]))


def puff_offsets(surface: Surface, pressure: float, gain: float = 1.0) -> np.ndarray:
    """Displacement of every vertex under pressure P: (R*A + 2, 3) float."""
    if pressure == 0.0:
        return np.zeros((surface.n_rings * surface.n_around + 2, 3))
    magnitude = gain * np.arctan(pressure / surface.vertex_moduli)
    return magnitude[:, None] * four_neighbour_normals(surface)


def puff(surface: Surface, pressure: float, gain: float = 1.0) -> Surface:
    """The skin blown up by normalised pressure ``pressure`` in [0, 1]."""
    if pressure == 0.0:
        return surface
    return surface.with_vertices(surface.vertices + puff_offsets(surface, pressure, gain))
