"""Deformation stage: a smooth skin and a timeline state in, a deformed skin out.

Deformations compose in a fixed order, fill, puff, twist, squash, then burst
(docs/contract.md#the-order-of-deformations).  Every one is a pure function of arrays (shapes in the
docstrings) returning a new :class:`~povballoon.geometry.surface.Surface` of
the same grid — except the burst, which turns the skin into flying shreds.
"""

from .burst import Pieces, Shreds, cut_pieces, shreds_at
from .fill import fill, seed_for
from .puff import four_neighbour_normals, puff, puff_offsets
from .squash import Dent, dents, squash, squeeze
from .stretch import edge_stretch, principal_stretches, vertex_stretch
from .twist import twist

__all__ = [
    "Dent",
    "Pieces",
    "Shreds",
    "cut_pieces",
    "dents",
    "edge_stretch",
    "fill",
    "four_neighbour_normals",
    "principal_stretches",
    "puff",
    "puff_offsets",
    "seed_for",
    "shreds_at",
    "squash",
    "squeeze",
    "twist",
    "vertex_stretch",
]
