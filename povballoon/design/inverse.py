"""Design one balloon: first guess, Levenberg-Marquardt rounds, keyframes added where it misses.

The first guess is the target's own keyframes shrunk by R^(-1/3) about the base
(its neck kept), so its volume is about the target's over R.  Each round runs
the optimiser (``optimise.py``) until it stalls; if the fit is not yet good, a
keyframe is added in the middle of each of the (at most two) keyframe intervals
whose rubber carries the largest share of the misfit — its points cut from the
current rest skin, so the shape does not change, only its freedom grows — and
the next round starts from that shape, inflated afresh from rest (the rings of
the sweep move to make room for the new keyframe).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import SolveError
from ..geometry.surface import grid_faces
from ..geometry.sweep import sweep
from ..storyboard.model import Balloon, Resolution
from .optimise import MAX_ITERATIONS, Designer, Fit, Progress
from .shape import RestShape, inserted, neck_keyframes, scaled_copy
from .target import MeshSurface

#: good enough to stop refining: RMS and largest distance, as shares of the target's diagonal
GOAL_RMS, GOAL_MAX = 0.002, 0.006
#: outer iterations per round, and rounds of refinement
ROUND_ITERATIONS = 12
MAX_ROUNDS = 5
#: targets finer than this (around, along) are designed on this mesh first, then polished
#: at their own in POLISH_ROUNDS rounds
COARSE = (32, 28)
POLISH_ROUNDS = 2
#: an interval is refined when its share of the misfit is this many times the mean share
REFINE_SHARE = 1.5
#: ... and it is at least this many of the skin's ring spacings long
REFINE_RINGS = 3.0


@dataclass
class Design:
    """The designed rest shape and how well it does."""

    shape: RestShape
    fit: Fit
    target: MeshSurface
    iterations: int

    @property
    def balloon(self) -> Balloon:
        return self.shape.balloon_at(self.fit.theta)


def target_surface(balloon: Balloon) -> MeshSurface:
    skin = sweep(balloon)
    return MeshSurface(np.array(skin.vertices), grid_faces(skin.n_rings, skin.n_around))


def design(target: Balloon, ratio: float, progress: Progress | None = None,
           goal: tuple[float, float] = (GOAL_RMS, GOAL_MAX), rounds: int = MAX_ROUNDS,
           iterations: int = ROUND_ITERATIONS, budget: int = MAX_ITERATIONS, frames: int | None = None) -> Design:
    """The rest keyframes of ``target`` (a physics balloon drawn inflated) that inflate
    into it at ``ratio`` times their rest volume, in at most ``budget`` outer iterations;
    ``frames``: the storyboard's, over which the designed inflate track blows it up (each
    trial is inflated through them, as the render will).

    A target finer than COARSE is designed on a coarse copy of its mesh first (the
    keyframes do not depend on the mesh; a coarse membrane solves many times faster),
    then polished at its own resolution."""
    progress = progress or Progress()
    neck = neck_keyframes(target)
    sections = scaled_copy(target, ratio ** (-1.0 / 3.0), neck)
    iterations_done = 0
    coarse = coarse_resolution(target.resolution)
    if coarse is not None:
        rough = replace(target, resolution=coarse)
        progress(f"design: on a {coarse.around} x {coarse.along} mesh first")
        first = _rounds(RestShape(rough, sections, neck), target_surface(rough), ratio, progress, goal, rounds,
                        iterations, budget=budget, frames=frames)
        sections = first.shape.rebased(first.fit.theta).sections
        iterations_done = first.iterations
        progress(f"design: at the balloon's own {target.resolution.around} x {target.resolution.along} mesh")
        rounds = POLISH_ROUNDS
    out = _rounds(RestShape(target, sections, neck), target_surface(target), ratio, progress, goal, rounds,
                  iterations, iterations_done, budget, frames)
    return out


def coarse_resolution(resolution: Resolution) -> Resolution | None:
    """The coarse mesh a fine target is designed on first, or None (it is coarse already)."""
    if resolution.around <= COARSE[0] and resolution.along <= COARSE[1]:
        return None
    return replace(resolution, around=min(resolution.around, COARSE[0]), along=min(resolution.along, COARSE[1]))


def _rounds(shape: RestShape, surface: MeshSurface, ratio: float, progress: Progress, goal, rounds: int,
            iterations: int, done: int = 0, budget: int = MAX_ITERATIONS, frames: int | None = None) -> Design:
    target, neck = shape.balloon, shape.neck
    designer = Designer(shape, surface, ratio, progress, frames)
    designer.iterations, designer.budget = done, budget
    fit = designer.evaluate(np.zeros(shape.n_params))
    for round_ in range(rounds):
        fit = designer.run(fit, iterations, goal[0])
        if (fit.rms <= goal[0] and fit.max_distance() <= goal[1] * surface.diagonal or round_ == rounds - 1
                or designer.iterations >= budget):
            break
        shares = designer.interval_errors(fit)
        sections = designer.shape.current(fit.theta)
        ats = np.array([s.at for s in sections])
        spacing = (ats[-1] - ats[0]) / target.resolution.along
        free = np.arange(len(shares)) >= neck - 1          # intervals inside the held neck stay
        order = [int(k) for k in np.argsort(-shares) if free[k]]
        worst = [k for k in order[:2]
                 if shares[k] >= REFINE_SHARE / len(shares) and ats[k + 1] - ats[k] >= REFINE_RINGS * spacing]
        if not worst:
            break
        before, theta = designer.shape, fit.theta
        shape = before
        for k in sorted(worst, reverse=True):
            shape = inserted(shape, theta, 0.5 * (ats[k] + ats[k + 1]))
            theta = np.zeros(shape.n_params)
        designer.shape = shape
        try:
            refined = designer.evaluate(theta)
        except SolveError:                  # the refined skin does not blow up: keep the last design
            designer.shape = before
            break
        designer.reset()
        designer.progress(f"design: keyframes added at {', '.join(f'{0.5 * (ats[k] + ats[k + 1]):.3g}' for k in worst)}"
                          f" ({len(shape.sections)} keyframes)")
        fit = refined
    return Design(designer.shape, fit, surface, designer.iterations)
