"""A storyboard balloon under membrane physics: its membrane and its solved frames.

The rest (stress-free) shape is the swept keyframe skin; the rest thickness is
swept like the moduli (the balloon's ``physics.thickness``, or a keyframe's
own ``thickness`` per section or per control point), and each triangle takes
the mean of its corners.  The neck is held by the hand: the base pole is
pinned, and where the base is an open end closed by the sweep's rolled lip,
the whole lip is (a thick bead of rubber that does not stretch).

Frames are solved in order: frame f's equilibrium is reached by volume
continuation from frame f-1's (frame 0 is the rest shape), so the result at f
is a deterministic function of the storyboard and f (the path 1..f), and a
builder asking for frames in any order solves each frame once.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from ..geometry.surface import Surface, grid_faces
from ..geometry.sweep import NECK_CAP_RINGS, sweep
from ..storyboard.model import Balloon, Physics
from .laws import Law
from .membrane import Membrane
from .solver import Equilibrium, SolveError, VolumeSolver


def law_of(physics: Physics) -> Law:
    return Law(physics.model, physics.shear_modulus, physics.alpha, physics.jm)


def rest_thickness(balloon: Balloon) -> np.ndarray:
    """Rest thickness at every vertex of the swept skin: (R*A + 2,) float, > 0.

    Swept exactly as the moduli are (the sweep's own interpolation), by sweeping
    the balloon with each keyframe's thickness in place of its moduli."""
    default = balloon.physics.thickness
    keyframes = tuple(replace(kf, moduli=np.full(len(kf.moduli), default) if kf.thickness is None
                              else np.asarray(kf.thickness, dtype=np.float64))
                      for kf in balloon.keyframes)
    return sweep(replace(balloon, keyframes=keyframes)).vertex_moduli


class BalloonPhysics:
    """The membrane of one balloon and its memoised frame equilibria."""

    def __init__(self, balloon: Balloon, rest: Surface):
        self.balloon_id = balloon.id
        self.rest = rest
        faces = grid_faces(rest.n_rings, rest.n_around)
        thickness = rest_thickness(balloon)
        self.membrane = Membrane(rest.vertices, faces, thickness[faces].mean(axis=1), law_of(balloon.physics))
        fixed = np.zeros(len(rest.vertices), dtype=bool)
        fixed[0] = True                                   # the base pole: the neck, held
        if not balloon.keyframes[0].pole:                 # ... and its rolled lip
            fixed[1:1 + NECK_CAP_RINGS * rest.n_around] = True
        self.fixed = fixed                                # (n,) bool: the held vertices
        self.solver = VolumeSolver(self.membrane, fixed)
        self._frames: list[Equilibrium] = [self.solver.rest_state()]

    @property
    def rest_volume(self) -> float:
        return self._frames[0].volume

    @property
    def solved(self) -> int:
        """The last frame solved so far (0: none yet)."""
        return len(self._frames) - 1

    def at(self, frame: int, volume_at: Callable[[int], float]) -> Equilibrium:
        """The equilibrium at ``frame`` (>= 1); ``volume_at(f)`` is the timeline's volume ratio."""
        while len(self._frames) <= frame:
            f = len(self._frames)
            target = volume_at(f) * self.rest_volume
            try:
                self._frames.append(self.solver.advance(self._frames[-1], target))
            except SolveError as err:
                raise SolveError(f"balloon '{self.balloon_id}', frame {f}: the membrane solve failed "
                                 f"({err}); try smaller volume steps or a softer law") from None
        return self._frames[frame]

    def skin(self, equilibrium: Equilibrium) -> Surface:
        return self.rest.with_vertices(equilibrium.x)

    def max_stretch(self, equilibrium: Equilibrium) -> float:
        """The largest principal stretch of any element."""
        return float(self.membrane.principal_stretches(equilibrium.x)[:, 0].max())
