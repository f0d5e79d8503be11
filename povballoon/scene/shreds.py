"""Emission of a burst balloon's shreds: a :class:`~povballoon.deform.burst.Shreds`
mesh in, the numbers of ``templates/shreds.pov.j2`` out.

Like :mod:`povballoon.scene.emit` (whose environment, filters and material view it
reuses), only numbers and validated identifiers reach the template.  The
shreds wear the balloon's own material; as they fly they fade (their filter
and transmit rise toward clear), on top of shrinking away.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from . import povtext
from ..deform.burst import GONE_AFTER, Shreds
from .emit import MaterialView, _identifier, material_view
from ..storyboard.model import Material

#: how far the shreds have faded (toward fully transmitting) when the last one goes
FADE_AT_END = 0.6


@dataclass(frozen=True)
class ShredsView:
    """One balloon's shreds as preformatted number blocks."""

    id: str
    pieces: int
    age: float
    n_vertices: int
    n_faces: int
    vertices: str
    normals: str
    faces: str
    pigment: tuple[float, ...]          # linear r, g, b, filter, transmit (faded)
    material: MaterialView


def faded_pigment(pigment: tuple[float, ...], age: float) -> tuple[float, ...]:
    """rgbft with transmit raised by FADE_AT_END * (age / GONE_AFTER)^2 of what is left."""
    r, g, b, f, t = pigment
    fade = FADE_AT_END * min(1.0, age / GONE_AFTER) ** 2
    return (r, g, b, f, round(t + (1.0 - t) * fade, 6))


def shreds_view(balloon_id: str, shreds: Shreds, material: Material) -> ShredsView:
    mat = material_view(material)
    return ShredsView(
        id=_identifier(balloon_id),
        pieces=shreds.pieces,
        age=round(shreds.age, 6),
        n_vertices=len(shreds.vertices),
        n_faces=len(shreds.faces),
        vertices=povtext.vector_list(shreds.vertices, 6),
        normals=povtext.vector_list(shreds.normals, 5),
        faces=povtext.vector_list(shreds.faces),
        pigment=faded_pigment(mat.pigment, shreds.age),
        material=mat,
    )


@dataclass(frozen=True)
class ShredsContext:
    """What templates/shreds.pov.j2 reads on its own (frame.pov.j2 includes it per shred)."""

    TEMPLATE: ClassVar[str] = "shreds.pov.j2"
    shred: ShredsView


def shreds_text(view: ShredsView) -> str:
    """The shreds' mesh2 on its own (the frame template includes the same template)."""
    from .emit import render

    return render(ShredsContext(view))
