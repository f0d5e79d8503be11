"""A long Gent balloon inflated by volume: a bulge forms and runs along it at
the Maxwell pressure (Kyriakides & Chang 1990, latex tubes; Chater & Hutchinson 1984)."""

from __future__ import annotations

import numpy as np
import pytest

from povballoon.physics import Law
from povballoon.physics.laws import closed_tube_curve, maxwell_pressure
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads

RADIUS, THICKNESS, JM = 0.5, 0.01, 30.0
SECTION = "[[0.5, 0], [0, 0.5], [-0.5, 0], [0, -0.5]]"
# length 4.8 = 9.6 radii; the band at 2.4 is 3% thinner: the imperfection that seeds the bulge
KEYFRAMES = "\n".join(
    ["      - {at: 0.0, pole: true}"]
    + [f"      - {{at: {at}, points: {SECTION}{', thickness: 0.0097' if at == 2.4 else ''}}}"
       for at in (0.4, 1.2, 2.0, 2.4, 2.8, 3.6, 4.4)]
    + ["      - {at: 4.8, pole: true}"])
TUBE = f"""\
output: {{frames: 12}}
balloons:
  - id: tube
    resolution: {{around: 32, along: 100}}
    physics: {{model: gent, shear_modulus: 1.0, thickness: {THICKNESS}, jm: {JM}}}
    keyframes:
{KEYFRAMES}
timeline:
  - {{balloon: tube, action: inflate, frames: [1, 12], volume: [1, 12]}}
"""


def test_uniform_tube_curve_satisfies_both_stationarity_conditions():
    law = Law("neo-hookean", 1.0)
    axial, pressure, volume = closed_tube_curve(law, np.array([1.0 + 1e-9, 1.5]), 0.02)
    assert pressure[0] == pytest.approx(0.0, abs=1e-9) and axial[0] == pytest.approx(1.0)
    # the two stationarity conditions both hold at the solution
    l, z = 1.5, axial[1]
    i1 = l * l + z * z + 1 / (l * z) ** 2
    dz = 2 * z - 2 / (l ** 2 * z ** 3)
    assert pressure[1] == pytest.approx(2 * 0.02 * 0.5 * dz / l ** 2, rel=1e-9)       # axial
    dl = 2 * l - 2 / (l ** 3 * z ** 2)
    assert pressure[1] == pytest.approx(0.02 * 0.5 * dl / (l * z), rel=1e-9)          # hoop
    assert i1 > 3 and volume[1] == pytest.approx(l * l * z)


def test_long_gent_balloon_bulges_and_the_bulge_runs_at_the_maxwell_pressure():
    board = loads(TUBE)
    builder = FrameBuilder(board)
    tube = board.balloons[0]
    rest = builder.rest_surface(tube)

    def hoop(surface):
        centre = surface.rings.mean(axis=1, keepdims=True)
        return np.linalg.norm(surface.rings - centre, axis=2).mean(axis=1)

    r0 = hoop(rest)
    interior = slice(10, -10)                        # away from the round ends
    pressure, bulged, widest, narrowest = [], [], [], []
    for frame in range(1, 13):
        eq = builder.equilibrium(tube, frame)
        h = hoop(builder.physics(tube).skin(eq))[interior] / r0[interior]
        pressure.append(eq.pressure)
        widest.append(h.max())
        narrowest.append(h.min())
        bulged.append(int(np.sum(h > 0.5 * (h.max() + h.min()))))
    pressure = np.array(pressure)

    # the uniform tube's own curve (closed form) and its equal-area pressure
    law = Law("gent", 1.0, jm=JM)
    stretch = np.linspace(1.001, 3.9, 4000)
    axial, p_uniform, v_uniform = closed_tube_curve(law, stretch, THICKNESS / RADIUS)
    assert np.all(stretch ** 2 + axial ** 2 + 1 / (stretch * axial) ** 2 - 3 < JM)
    p_maxwell = maxwell_pressure(p_uniform, v_uniform)

    # a bulge: part of the tube far wider than the rest
    assert widest[8] > 1.8 * narrowest[8]
    # further gas lengthens the bulged part while the rest hardly grows ...
    assert bulged[9] > bulged[4] and narrowest[9] < 1.1 * narrowest[4]
    # ... at a nearly constant pressure, within 5% of the Maxwell pressure
    plateau = pressure[4:10]
    assert np.ptp(plateau) < 0.03 * plateau.mean()
    assert plateau.mean() == pytest.approx(p_maxwell, rel=0.05)
    # the peak came first (the hard first breath), then the pressure fell
    assert pressure.max() > plateau.max() and np.argmax(pressure) < 4
