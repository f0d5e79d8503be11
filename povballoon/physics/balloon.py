"""A storyboard balloon under membrane physics: its membrane and the step from one frame to the next.

The rest (stress-free) shape is the swept keyframe skin; the rest thickness is
swept like the moduli (the balloon's ``physics.thickness``, or a keyframe's
own ``thickness`` per section or per control point), and each triangle takes
the mean of its corners.  The neck is held by the hand: the base pole is
pinned, and where the base is an open end closed by the sweep's rolled lip,
the whole lip is (a thick bead of rubber that does not stretch).

Frames are solved in order: frame f's equilibrium is reached by volume
continuation from frame f-1's (frame 0 is the rest shape), so the result at f
is a deterministic function of the storyboard and f (the path 1..f).  The
chain of states is the stage graph's (scene/graph.py): it keeps each frame's
:class:`MembraneState` under the digest of the volumes of frames 1..f, and
stores it on disk, so a builder asking for frames in any order — or the next
command — solves each frame once.

A squash track's fingers press the membrane itself (:meth:`BalloonPhysics.press`):
over each run of consecutive frames a finger presses, the pressed state of
frame f is reached from frame f-1's (the finger grips the rubber, so the result
depends on the path), starting at the run's first frame from the unpressed
equilibrium with the fingers just touching.  The unpressed chain goes on
beside it (it places the fingers), on its own solver, so neither chain's solves
depend on the other's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import SolveError
from ..geometry.surface import Surface, grid_faces
from ..geometry.sweep import NECK_CAP_RINGS, sweep
from ..storyboard.model import Balloon, Physics
from . import diagnose
from .laws import Law
from .membrane import Membrane
from .solver import Equilibrium, Finger, VolumeSolver, Warm


#: a pressed state's force tolerance (times the solver's force scale: the nodes sit within
#: about this many mesh spacings of their equilibrium) and iteration limit; looser than the
#: unpressed solve's: the skin pressed in around a gripping finger is near wrinkling, where
#: Newton's Hessian (projected onto its positive part) converges only linearly
PRESS_FORCE_TOL = 1e-5
PRESS_MAX_ITERATIONS = 200
#: the first frame from rest starts from the balloon solved on a mesh this many times coarser
#: each way (``BalloonPhysics._coarse_start``), never coarser than COARSEST (around, along), and
#: only where that mesh has at most COARSE_SHARE of the vertices; the coarse solve stops at
#: COARSE_FORCE_TOL (it is only the fine solve's start: the fine one meets the full tolerance)
COARSE_FACTOR = 3
COARSEST = (24, 16)
COARSE_SHARE = 0.4
COARSE_FORCE_TOL = 1e-4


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


def carried(coarse: Surface, displacement: np.ndarray, fine: Surface) -> np.ndarray:
    """(n_fine, 3) float: a field on the vertices of ``coarse`` ((n_coarse, 3), e.g. a
    displacement) at the vertices of ``fine``, another sweep of the same balloon: bilinear in
    the skin's (v, u) -- v through the rings, the poles at v = 0 and 1; u periodic."""
    rings = displacement[1:-1].reshape(coarse.n_rings, coarse.n_around, 3)
    rings = np.concatenate([np.broadcast_to(displacement[0], rings[:1].shape), rings,
                            np.broadcast_to(displacement[-1], rings[:1].shape)])
    rings = np.concatenate([rings, rings[:, :1]], axis=1)                 # u wraps round
    v = np.concatenate([[0.0], coarse.v, [1.0]])
    u = np.concatenate([coarse.u, [coarse.u[0] + 1.0]])
    i = np.clip(np.searchsorted(v, fine.v) - 1, 0, len(v) - 2)
    j = np.clip(np.searchsorted(u, fine.u, side="right") - 1, 0, len(u) - 2)
    tv = ((fine.v - v[i]) / (v[i + 1] - v[i]))[:, None, None]
    tu = ((fine.u - u[j]) / (u[j + 1] - u[j]))[None, :, None]
    below = rings[i][:, j] * (1.0 - tu) + rings[i][:, j + 1] * tu
    above = rings[i + 1][:, j] * (1.0 - tu) + rings[i + 1][:, j + 1] * tu
    inner = (below * (1.0 - tv) + above * tv).reshape(-1, 3)
    return np.concatenate([displacement[:1], inner, displacement[-1:]])


@dataclass(frozen=True)
class MembraneState:
    """One frame of a membrane's unpressed chain: its equilibrium (with the tangent and the
    substep states the next frame's warm start reads) and the solver's :class:`Warm` data,
    so the chain goes on from here with the same bits in any process.  ``stretch``: the
    largest principal stretch of any element (``report``'s max_stretch), made with the
    solve so a command that reads the stored state reads it too (None only at rest, frame 0)."""

    eq: Equilibrium
    warm: Warm | None = None
    stretch: float | None = None


@dataclass(frozen=True)
class PressState:
    """One frame of a press: the pressed equilibrium (``held``: the vertices each finger
    holds) and the fingers it was solved with (the next frame's press starts from them);
    ``stretch`` as :class:`MembraneState`'s."""

    eq: Equilibrium
    fingers: tuple[Finger, ...]
    warm: Warm | None = None
    stretch: float | None = None


class BalloonPhysics:
    """The membrane of one balloon, its held vertices and its solves, one frame at a time.

    It keeps no frames: the stage graph (scene/graph.py) keeps and stores the chains of
    states that :meth:`advance` and :meth:`press` step, keyed by what they were solved from."""

    def __init__(self, balloon: Balloon, rest: Surface, thickness: np.ndarray | None = None):
        """``thickness``: the rest thickness per vertex, :func:`rest_thickness` (swept again
        when not given; the stage graph passes its stored one)."""
        self.balloon_id = balloon.id
        self._balloon = balloon                           # (its coarse twin is made from it)
        self._coarse: BalloonPhysics | None | bool = False  # False: not made yet; None: none
        self.rest = rest
        faces = grid_faces(rest.n_rings, rest.n_around)
        thickness = rest_thickness(balloon) if thickness is None else thickness
        self.membrane = Membrane(rest.vertices, faces, thickness[faces].mean(axis=1), law_of(balloon.physics))
        fixed = np.zeros(len(rest.vertices), dtype=bool)
        fixed[0] = True                                   # the base pole: the neck, held
        if not balloon.keyframes[0].pole:                 # ... and its rolled lip
            fixed[1:1 + NECK_CAP_RINGS * rest.n_around] = True
        self.fixed = fixed                                # (n,) bool: the held vertices
        self.press_solver = VolumeSolver(self.membrane, fixed | gripped_neck(rest, balloon.keyframes[0].pole),
                                         force_tol=PRESS_FORCE_TOL, max_iterations=PRESS_MAX_ITERATIONS)
        self._rest_state = VolumeSolver(self.membrane, fixed).rest_state()
        self._gent_bound = diagnose.gent_volume_bound(self.membrane)   # the most a Gent skin holds

    @property
    def rest_volume(self) -> float:
        return self._rest_state.volume

    def rest_state(self) -> MembraneState:
        """Frame 0 of the chain: the rest shape, no gas pressure."""
        return MembraneState(self._rest_state)

    @property
    def solver(self) -> VolumeSolver:
        """A new solver of the unpressed membrane (each time: a solver keeps its last
        factorisation, so it is not shared)."""
        return VolumeSolver(self.membrane, self.fixed)

    def advance(self, state: MembraneState, ratio: float, frame: int,
                solver: VolumeSolver | None = None) -> tuple[MembraneState, VolumeSolver]:
        """The equilibrium at ``frame`` with the gas at ``ratio`` times the rest volume, by
        volume continuation from ``state`` (frame - 1's).  ``solver``: the one that solved
        ``state``, if at hand (it keeps its factorisation); else one resumed from the state's
        warm data — the same bits either way.  Returns (the new state, the solver).

        A frame the membrane cannot reach raises a SolveError that says why (``diagnose.py``)
        and carries ``frame`` and ``key`` ('volume'), for the caller to place at its track."""
        target = ratio * self.rest_volume
        if self._gent_bound is not None and target > self._gent_bound:     # past the lock of any shape
            raise self._failure(frame, diagnose.gent_cause(self.membrane.law, ratio, None,
                                                           self._gent_bound / self.rest_volume))
        if solver is None:
            solver = self.solver
            solver.resume(state.warm, state.eq)
        start = self._coarse_start(ratio) if self._at_rest(state.eq) else None
        try:
            eq = solver.advance(state.eq, target, start)
        except SolveError as err:
            raise self._failure(frame, self._cause(err, state.eq, target)) from None
        return MembraneState(eq, solver.warm(), self.max_stretch(eq)), solver

    def _at_rest(self, eq: Equilibrium) -> bool:
        return eq.pressure == 0.0 and np.array_equal(eq.x, self.membrane.rest)

    def coarse(self) -> "BalloonPhysics | None":
        """The same balloon on a mesh COARSE_FACTOR times coarser each way (not below
        COARSEST), None where that would not be much smaller (COARSE_SHARE)."""
        if self._coarse is False:
            res = self._balloon.resolution
            around, along = max(COARSEST[0], round(res.around / COARSE_FACTOR)), max(COARSEST[1], round(res.along / COARSE_FACTOR))
            self._coarse = None
            if around * along <= COARSE_SHARE * res.around * res.along:
                balloon = replace(self._balloon, resolution=replace(res, around=around, along=along))
                self._coarse = BalloonPhysics(balloon, sweep(balloon))
        return self._coarse

    def _coarse_start(self, ratio: float) -> tuple[np.ndarray, float] | None:
        """A start for the solve from rest to ``ratio`` times the rest volume: the coarse
        twin's equilibrium there (solved from its own rest, to COARSE_FORCE_TOL), its
        displacement carried onto this mesh through the skin's (u, v) and its pressure.

        From rest Newton is at its worst: the stress-free skin has no stiffness across
        itself, the projected Hessian of its loose elements converges only linearly, and the
        shape the gas blows it into is a change of the whole meridian (the neck holds, the
        body swells, the crown flattens), which no local guess makes.  Solved on a mesh a
        ninth the size that change costs a ninth; the fine solve from it is left with the
        mesh's own detail (bench/solver.py: 21 -> 8 iterations, 8 -> 1 factorisations at
        96 x 72).  None where there is no coarse twin or it fails (the continuation then)."""
        coarse = self.coarse()
        if coarse is None:
            return None
        solver = coarse.solver
        solver.force_tol = max(solver.force_tol, COARSE_FORCE_TOL)
        rest = coarse.rest_state().eq
        try:
            guess = solver.advance(rest, ratio * coarse.rest_volume, coarse._coarse_start(ratio), tangent=False)
        except SolveError:
            return None
        moved = self.membrane.rest + carried(coarse.rest, guess.x - coarse.membrane.rest, self.rest)
        moved[self.fixed] = self.membrane.rest[self.fixed]
        return moved, guess.pressure

    def _failure(self, frame: int, cause: str, key: str = "volume") -> SolveError:
        err = SolveError(f"balloon '{self.balloon_id}', frame {frame}: {cause}")
        err.frame, err.key, err.balloon = frame, key, self.balloon_id
        return err

    def _cause(self, err: SolveError, last: Equilibrium, target: float) -> str:
        """What a failed volume solve from ``last`` (the frame before's) says of the balloon
        (``diagnose.py``): a Gent lock and the most the skin holds, or where the solve left
        its force (and whether the mesh is coarse there)."""
        reached = getattr(err, "reached", None) or last
        ratio = target / self.rest_volume
        if diagnose.lock_share(self.membrane, reached.x) > diagnose.LOCK_SHARE:
            points = [(v, p) for v, _, p in reached.past + last.past] + [(reached.volume, reached.pressure),
                                                                         (last.volume, last.pressure)]
            # the most it holds lies between the last volume reached and the one asked
            reachable = diagnose.gent_reachable(points)
            reachable = float(np.clip(reachable if reachable is not None else reached.volume,
                                      reached.volume, target))
            return diagnose.gent_cause(self.membrane.law, ratio, reachable / self.rest_volume, None)
        where = ""
        residual = getattr(err, "residual", None)
        if residual is not None:
            worst = int(np.argmax(np.linalg.norm(residual, axis=1)))
            u, v = diagnose.where_on_skin(self.rest.n_rings, self.rest.n_around, worst)
            coarse = diagnose.coarse_there(self.membrane, worst)
            where = f" near u = {u:.2f}, v = {v:.2f}" + (f" ({coarse}: a finer resolution there)" if coarse else "")
        return (f"the membrane found no equilibrium at {ratio:.4g} times its rest volume{where} "
                f"after {reached.volume / self.rest_volume:.4g} ({err})")

    def press(self, state: PressState, fingers: tuple[Finger, ...], volume: float, frame: int) -> PressState:
        """The pressed equilibrium at ``frame``: the fingers moved from ``state.fingers`` to
        ``fingers``, the gas at ``volume`` (the unpressed equilibrium's: it keeps its amount).
        A pure function of its arguments (each press starts its solver afresh).  A press the
        skin finds no equilibrium for raises a SolveError with ``frame`` and ``key`` ('depth')."""
        solver = self.press_solver
        # modified Newton across the frames of a press, as across unpressed frames: the
        # factorisation the last frame's press ended with goes on, rebuilt from ``state.warm``
        # unless the solver holds it still (a run resumed from the disk, or another run between)
        if state.eq.held is None:
            # a run's first press, from the unpressed chain's equilibrium: afresh, on the path
            # K takes there (past the pressure peak: the Schur path, ``VolumeSolver.start_from``)
            # (a tangent it still owes is made by a solver of the unpressed chain, as that would)
            solver.start_from(state.eq, self.solver if state.eq.refresh is not None else None)
        elif state.warm is None or solver.warm() is not state.warm:
            solver.resume(state.warm)
        try:
            eq = solver.press(state.eq, state.fingers, fingers, volume, keep=True)
        except SolveError as err:
            raise self._failure(frame, f"the finger's press on the membrane found no equilibrium ({err})",
                                "depth") from None
        return PressState(eq, fingers, solver.warm(), self.max_stretch(eq))

    def through(self, unpressed: Equilibrium, fingers: tuple[Finger, ...], touching: tuple[Finger, ...],
                frame: int) -> SolveError | None:
        """The error of fingers at ``fingers`` that would have to pass through the skin of
        ``unpressed`` (``touching``: where they just touch it), else None (``diagnose.finger_through``)."""
        cause = diagnose.finger_through(unpressed.x, fingers, touching)
        return None if cause is None else self._failure(frame, cause, "depth")

    def skin(self, equilibrium: Equilibrium) -> Surface:
        return self.rest.with_vertices(equilibrium.x)

    def max_stretch(self, equilibrium: Equilibrium) -> float:
        """The largest principal stretch of any element."""
        return self.peak(equilibrium.x)[0]

    def peak(self, vertices: np.ndarray) -> tuple[float, int]:
        """The largest principal stretch of any element of the skin at ``vertices`` and the
        vertex it tears at (the element's first corner): what a ``burst_stretch`` is held to."""
        stretch = self.membrane.principal_stretches(vertices)[:, 0]
        k = int(np.argmax(stretch))
        return float(stretch[k]), int(self.membrane.faces[k, 0])
