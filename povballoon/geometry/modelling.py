"""The rest tube of a modelling balloon (a "260"): its sections and its mesh size.

A modelling balloon is sold by its inflated size: a 260 is 2 inches (5 cm) across and
60 inches (1.5 m) long when blown.  Uninflated it is a thin latex tube with a rolled
neck at one end and a small nipple at the other.  The storyboard gives the nominal
inflated ``length`` and ``diameter``; the rest tube is that size divided by the
stretches of a bulge propagating along a latex tube (the Maxwell state of the closed
tube's pressure curve, ``physics/laws.py``): for the default rubber of a modelling
balloon, Gent with Jm = 50,

    hoop stretch of the bulge  REST_HOOP  = 4.086    ->  rest diameter = diameter / 4.086
    axial stretch of the bulge REST_AXIAL = 2.890    ->  rest length   = length / 2.890

so a 260 (0.05 x 1.5) is a rest tube 12.2 mm across and 51.9 cm long, as an
uninflated 260 is.  A different rubber blows the same tube to its own size (a
stiffer-locking Gent, smaller Jm, gives a thinner, shorter balloon): the rest tube is
the product, the inflated size follows from the rubber (``docs/twisting.md``).

Along the rest tube, from the neck (s = 0) to the nipple (s = L), radius r:

* the neck, s in [0, NECK] r: rubber NECK_THICKNESS times the wall's (a neck hardly
  blows up), the sweep's rolled lip closing it at s = 0 (the hand holds the lip);
* the seed, s in [SEED] r: rubber SEED_THICKNESS times the wall's, the few
  centimetres an artist stretches between the fingers before pumping, where the
  first bubble of air forms and from where it runs along the tube;
* the wall, radius r, to the end, which rounds off into the nipple (radius
  NIPPLE_RADIUS r, NIPPLE_LENGTH r long) closed by a pole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the propagating bulge's stretches for the default rubber (Gent, Jm = 50), checked against
#: the Maxwell construction in tests/test_twisting.py
REST_HOOP = 4.086
REST_AXIAL = 2.890
#: the neck, in rest radii from the lip, and its rubber over the wall's
NECK = 2.0
NECK_THICKNESS = 3.0
#: the seed band (rest radii from the lip) and its rubber over the wall's
SEED = (5.0, 9.0)
SEED_THICKNESS = 0.97
#: the nipple: radius and length over the rest radius; its rubber over the wall's
NIPPLE_RADIUS = 0.32
NIPPLE_LENGTH = 0.45
NIPPLE_THICKNESS = 1.5
#: mesh of a modelling balloon by default: points around, and rest ring spacing over the
#: rest spacing around (the inflated bulge stretches REST_HOOP / REST_AXIAL = 1.41 times
#: more around than along, so the inflated elements come out about square)
AROUND = 16
SPACING_RATIO = REST_HOOP / REST_AXIAL


@dataclass(frozen=True)
class TubeSection:
    """One section of the rest tube: at ``at`` (from the neck), ``radius`` (None: the pole
    closing the nipple), rubber ``thickness`` times the wall's."""

    at: float
    radius: float | None
    thickness: float


def rest_size(length: float, diameter: float) -> tuple[float, float]:
    """(rest radius, rest length) of the tube blown to ``diameter`` x ``length``."""
    return 0.5 * diameter / REST_HOOP, length / REST_AXIAL


def min_length(diameter: float) -> float:
    """The shortest balloon of ``diameter`` with room for its neck, seed and nipple."""
    return (SEED[1] + 6.0 + 1.4 + NIPPLE_LENGTH) * rest_size(1.0, diameter)[0] * REST_AXIAL


def tube_sections(length: float, diameter: float) -> list[TubeSection]:
    """The sections of the rest tube of a balloon of nominal size ``diameter`` x ``length``
    (module docstring), neck first.  Within the wall the sections are a few rest radii
    apart, so the sweep's columns (C2 cubics through them) stay straight there."""
    r, L = rest_size(length, diameter)
    end = L - NIPPLE_LENGTH * r                       # where the wall has rounded into the nipple
    rim = end - 1.4 * r                               # the wall's last full section
    if length < min_length(diameter):
        raise ValueError(f"a modelling balloon {length:g} long and {diameter:g} across is too short for "
                         f"its neck, seed and nipple (expected length >= {min_length(diameter):.3g})")
    sections = [TubeSection(0.0, r, NECK_THICKNESS), TubeSection(NECK * r, r, NECK_THICKNESS),
                TubeSection(3.5 * r, r, 1.0), TubeSection(SEED[0] * r, r, SEED_THICKNESS),
                TubeSection(SEED[1] * r, r, SEED_THICKNESS), TubeSection((SEED[1] + 2.0) * r, r, 1.0)]
    # the wall: sections at most 8 rest radii apart up to the rim
    start = (SEED[1] + 2.0) * r
    count = max(1, int(np.ceil((rim - 3.0 * r - start) / (8.0 * r))))
    sections += [TubeSection(s, r, 1.0) for s in np.linspace(start, rim - 3.0 * r, count + 1)[1:]]
    sections += [TubeSection(rim - 1.5 * r, r, 1.0), TubeSection(rim, r, 1.0)]   # held straight to the rim
    # the rounded end and the nipple: a quarter round of radius ~ r onto the nipple's neck
    sections += [TubeSection(rim + 0.7 * r, 0.93 * r, 1.0),
                 TubeSection(rim + 1.15 * r, 0.62 * r, NIPPLE_THICKNESS),
                 TubeSection(end, NIPPLE_RADIUS * r, NIPPLE_THICKNESS),
                 TubeSection(L, None, NIPPLE_THICKNESS)]
    return sections


def tube_resolution(length: float, diameter: float, around: int = AROUND) -> int:
    """Rings along the rest tube for ``around`` points per ring (elements about square
    when blown; module docstring)."""
    r, L = rest_size(length, diameter)
    spacing = SPACING_RATIO * 2.0 * np.pi * r / around
    return int(np.ceil(L / spacing)) + 1
