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

A squash track's fingers press the membrane itself (:meth:`BalloonPhysics.pressed`):
over each run of consecutive frames a finger presses, the pressed state of
frame f is reached from frame f-1's (the finger grips the rubber, so the result
depends on the path), starting at the run's first frame from the unpressed
equilibrium with the fingers just touching.  The unpressed chain goes on
beside it (it places the fingers), on its own solver, so neither chain's solves
depend on the other's.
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
from .solver import Equilibrium, Finger, SolveError, VolumeSolver


#: a pressed state's force tolerance (times the solver's force scale: the nodes sit within
#: about this many mesh spacings of their equilibrium) and iteration limit; looser than the
#: unpressed solve's: the skin pressed in around a gripping finger is near wrinkling, where
#: Newton's Hessian (projected onto its positive part) converges only linearly
PRESS_FORCE_TOL = 1e-5
PRESS_MAX_ITERATIONS = 200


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


def gripped_neck(rest: Surface, pole_base: bool) -> np.ndarray:
    """(n,) bool: the skin the hand grips while a finger presses the balloon.

    The rings from the base section up to the neck's narrowest ring (the first
    ring going up whose successor is wider), or at a pole base the first ring
    around the pole.  Slack rubber there has no bending stiffness to carry the
    push a finger sends down the balloon: without the grip the neck buckles (a
    zero-stiffness mode of the membrane), and a balloon held at a point swings
    away from the finger instead of being dented."""
    n_rings, n_around = rest.n_rings, rest.n_around
    rings = rest.vertices[1:-1].reshape(n_rings, n_around, 3)
    radius = np.linalg.norm(rings - rings.mean(axis=1, keepdims=True), axis=2).mean(axis=1)
    first = 0 if pole_base else (rest.body[0] if rest.body is not None else NECK_CAP_RINGS)
    last = first
    while not pole_base and last + 1 < n_rings and radius[last + 1] <= radius[last]:
        last += 1
    grip = np.zeros(len(rest.vertices), dtype=bool)
    grip[1 + first * n_around:1 + (last + 1) * n_around] = True
    return grip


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
        self.press_solver = VolumeSolver(self.membrane, fixed | gripped_neck(rest, balloon.keyframes[0].pole),
                                         force_tol=PRESS_FORCE_TOL, max_iterations=PRESS_MAX_ITERATIONS)
        self._frames: list[Equilibrium] = [self.solver.rest_state()]
        self._pressed: dict[int, Equilibrium] = {}
        self.pressing: int | None = None     # the frame a finger's press is being solved for, if any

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
                # only the newest frame's warm-start data (its tangent, the substep states before
                # it) are read again: an older frame keeps its state alone (about half the memory)
                self._frames[-2] = replace(self._frames[-2], tangent=None, past=())
            except SolveError as err:
                raise SolveError(f"balloon '{self.balloon_id}', frame {f}: the membrane solve failed "
                                 f"({err}); try smaller volume steps or a softer law") from None
        return self._frames[frame]

    def forget_presses(self) -> None:
        """Drop the pressed states (a builder taking this membrane over may press it otherwise)."""
        self._pressed.clear()

    def pressed(self, frame: int, unpressed: Callable[[int], Equilibrium],
                fingers_at: Callable[[int], tuple[tuple[Finger, ...], tuple[Finger, ...]]]) -> Equilibrium:
        """The equilibrium at ``frame`` with its fingers pressed in (module docstring).

        unpressed(f) is the unpressed equilibrium at frame f (its gas amount is the pressed
        state's too); fingers_at(f) is (fingers, touching): where the fingers are at frame f
        and where they would just touch the unpressed skin (empty where none press at f)."""
        if frame in self._pressed:
            return self._pressed[frame]
        count = len(fingers_at(frame)[0])
        run = [frame]                                    # back to the run's first frame, or a solved one
        while run[-1] > 1 and run[-1] - 1 not in self._pressed and len(fingers_at(run[-1] - 1)[0]) == count:
            run.append(run[-1] - 1)
        first = run[-1]
        if first - 1 in self._pressed and len(fingers_at(first - 1)[0]) == count:
            state, before = self._pressed[first - 1], fingers_at(first - 1)[0]
        else:
            state, before = unpressed(first), fingers_at(first)[1]
        try:
            for f in reversed(run):
                fingers = fingers_at(f)[0]
                self.pressing = f
                try:
                    state = self.press_solver.press(state, before, fingers, unpressed(f).volume)
                except SolveError as err:
                    raise SolveError(f"balloon '{self.balloon_id}', frame {f}: the finger's press on the "
                                     f"membrane failed ({err}); try a shallower or slower squash") from None
                self._pressed[f], before = state, fingers
        finally:
            self.pressing = None
        return state

    def skin(self, equilibrium: Equilibrium) -> Surface:
        return self.rest.with_vertices(equilibrium.x)

    def max_stretch(self, equilibrium: Equilibrium) -> float:
        """The largest principal stretch of any element."""
        return float(self.membrane.principal_stretches(equilibrium.x)[:, 0].max())
