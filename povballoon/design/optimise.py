"""The outer loop: Levenberg-Marquardt on the rest keyframes through the inflation.

Objective.  The skin inflated to R times its rest volume (the equilibrium of
``physics/solver.py``) should lie on the target surface and cover it: with d(.)
the distance to a surface,

    Phi = 1/2 (sum_i a_i d(x_i, T)^2 / sum a  +  sum_j b_j d(y_j, S(x))^2 / sum b) / (2 D^2)

over the inflated vertices x_i (weights a: their share of the target's area at the
closest point ... here their share of the inflated area) and the target vertices
y_j (weights b: their area on the target), D the target's bounding-box diagonal;
sqrt(2 Phi) is the RMS distance in units of D, what :class:`Fit` reports.

Each distance is linearised point-to-plane at its closest point (ICP's
Gauss-Newton: r = n . (x - c), n the normal of the face the closest point lies
on), so the residual's Jacobian in the parameters is n^T dx/dtheta with

    dx/dtheta = (dx/dX) (dX/dtheta),

dX/dtheta the sweep's (``shape.py``) and dx/dX the equilibrium's tangent
(``sensitivity.py``).  The gradient J^T r of Phi is computed by the adjoint
(one solve, :meth:`Sensitivity.gradient`); the Gauss-Newton matrix J^T J needs
the tangent's columns (one solve each with the same factorisation).  A step
solves (J^T J + lam diag(J^T J)) dtheta = -J^T r; it is tried by blowing the
new rest shape up from rest in volume steps, as a render does (a rest shape the
solve cannot take off rest is refused, and past a pressure peak the path picks
the branch a render gets), kept if Phi falls (lam shrinks) and refused
otherwise (lam grows), and refused too if the rest shape stops being one a
balloon can have (:meth:`Designer.feasible`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..geometry.surface import grid_faces
from ..physics.balloon import BalloonPhysics
from ..errors import SolveError
from ..physics.solver import Equilibrium, VolumeSolver
from ..storyboard.checks import section_problems
from .sensitivity import Sensitivity
from .shape import RestShape, roughness, size
from .target import Closest, MeshSurface

#: Newton iterations a trial step's equilibrium may take from the tangent's prediction
TRIAL_ITERATIONS = 25
TRIAL_FORCE_TOL = 1e-5
#: the smallest continuation step a trial blown up from rest halves down to (relative volume):
#: a trial is only a trial, and one the solve cannot take in steps this short is refused
#: (the render halves further, down to physics/solver.py's MIN_VOLUME_STEP, so what a trial
#: reaches the render reaches)
TRIAL_MIN_VOLUME_STEP = 0.01
#: weight of the regulariser: a second difference of the offsets of D costs as much as an
#: RMS misfit of D times sqrt(REGULARISER)
REGULARISER = 1e-4
#: outer iterations of a whole design, unless told otherwise (``--max-iterations``)
MAX_ITERATIONS = 80
#: fixed-point iterations (:meth:`Designer.settle`) before Levenberg-Marquardt, at most
SETTLE_ITERATIONS = 8
#: a round ends when two iterations in a row shrink the objective by less than this share
STALL = 0.02
#: outer iterations between two finite-difference Jacobians of the sweep
SWEEP_REFRESH = 4
#: the closest two keyframes may come, as a share of the balloon's length
MIN_GAP = 0.01
#: the smallest a rest triangle may shrink to, as a share of its area in the first guess
MIN_AREA_SHARE = 0.05


@dataclass
class Fit:
    """One evaluated design: parameters, rest and inflated skins, the two closest-point sets."""

    theta: np.ndarray
    rest: np.ndarray                       # (n, 3) rest vertices
    physics: BalloonPhysics
    state: Equilibrium                     # the inflated equilibrium
    forward: Closest                       # inflated vertices -> target
    backward: Closest                      # target vertices -> inflated skin
    weights: tuple[np.ndarray, np.ndarray]  # (n,), (n_target,): a / (2 sum a D^2), b / (2 sum b D^2)

    @property
    def phi(self) -> float:
        return 0.5 * float(np.dot(self.weights[0], self.forward.distance ** 2)
                           + np.dot(self.weights[1], self.backward.distance ** 2))

    @property
    def rms(self) -> float:
        """RMS distance (both ways), in units of the target's diagonal."""
        return float(np.sqrt(2.0 * self.phi))

    def max_distance(self) -> float:
        return float(max(self.forward.distance.max(), self.backward.distance.max()))


@dataclass
class Progress:
    """What the loop reports: a callback per outer iteration."""

    report: Callable[[str], None] = lambda line: None
    started: float = field(default_factory=time.monotonic)

    def __call__(self, line: str) -> None:
        self.report(f"{line}, {time.monotonic() - self.started:.1f} s")


class Designer:
    """Designs the rest keyframes of ``shape``'s balloon so that, inflated to ``ratio``
    times its rest volume, it matches ``target`` (a :class:`MeshSurface`)."""

    def __init__(self, shape: RestShape, target: MeshSurface, ratio: float, progress: Progress | None = None,
                 frames: int | None = None):
        self.shape = shape
        self.target = target
        self.ratio = float(ratio)
        # the gas of each frame of the inflate track DESIGNED.yaml gets (volume [1, R] over all
        # frames, linear): a trial is blown up from rest through exactly these, as a render
        # blows it up (None: in the solver's own continuation steps)
        self.volumes = (None if frames is None or frames < 2
                        else [1.0 + (self.ratio - 1.0) * (f - 1) / (frames - 1) for f in range(2, frames + 1)])
        self.progress = progress or Progress()
        self.step = 1e-6 * target.diagonal                 # finite-difference step of the sweep
        # no part of the body may rest narrower than the neck's narrowest section (the rubber
        # there would be a second, tighter neck: a pinch that no longer inflates at all)
        self._narrowest = min((size(s) for s in shape.sections[:shape.neck] if not s.pole), default=0.0)
        self._first_area: np.ndarray | None = None
        self.iterations = 0
        self.budget = MAX_ITERATIONS          # outer iterations in all, across rounds

    def reset(self) -> None:
        """Forget the rest shape's first triangles (after keyframes were added)."""
        self._first_area = None

    # --- one design --------------------------------------------------------------

    def evaluate(self, theta: np.ndarray, warm: tuple[np.ndarray, float] | None = None) -> Fit:
        """Sweep, inflate (from ``warm`` = (x, p), else by continuation from rest) and measure."""
        theta = np.asarray(theta, dtype=np.float64)
        balloon = self.shape.balloon_at(theta)
        skin = self.shape.skin(theta)
        physics = BalloonPhysics(balloon, skin)
        target_volume = self.ratio * physics.rest_volume
        if warm is None and self.volumes is None:
            state = physics.solver.advance(physics.solver.rest_state(), target_volume)
        elif warm is None:
            # frame by frame (``physics/balloon.py``, the render's own path): near rest a dented
            # shape's solve depends on the path (its notch pops out through hoop compression), and
            # a design another path reaches may be one the render cannot take off rest
            chain = physics.rest_state()
            solver = VolumeSolver(physics.membrane, physics.fixed, min_volume_step=TRIAL_MIN_VOLUME_STEP)
            for frame, volume in enumerate(self.volumes, start=2):
                chain, solver = physics.advance(chain, volume, frame, solver)
            state = chain.eq
        else:
            # a trial step: Newton from the tangent's prediction, on a budget (a step that
            # needs more is too long: the loop shortens it)
            x, p = warm
            x = np.array(x)
            x[physics.fixed] = skin.vertices[physics.fixed]
            solver = VolumeSolver(physics.membrane, physics.fixed, force_tol=TRIAL_FORCE_TOL, max_iterations=TRIAL_ITERATIONS)
            state = solver.solve(x, p, target_volume)
        return self.measure(theta, np.array(skin.vertices), physics, state)

    def measure(self, theta, rest, physics: BalloonPhysics, state: Equilibrium) -> Fit:
        faces = physics.membrane.faces
        inflated = MeshSurface(state.x, faces)
        forward = self.target.closest(state.x)
        backward = inflated.closest(self.target.vertices)
        d2 = self.target.diagonal ** 2
        # both ways weighted by the target's areas (the skins share the sweep's vertex order, so
        # vertex i of the design stands for the target's vertex i): a ring of the design that
        # shrinks keeps its say (the design's own areas would let a pinched waist go unseen)
        a = b = self.target.vertex_area
        weights = (a / (2.0 * a.sum() * d2), b / (2.0 * b.sum() * d2))
        return Fit(theta, rest, physics, state, forward, backward, weights)

    def feasible(self, fit: Fit) -> bool:
        """A rest shape a balloon can have: keyframes in order, no section crossing itself
        or narrower than the neck, no rest triangle collapsed or turned over (against the
        first guess)."""
        sections = self.shape.current(fit.theta)
        ats = np.array([s.at for s in sections])
        if np.any(np.diff(ats) < MIN_GAP * (ats[-1] - ats[0])):
            return False
        for s in sections[self.shape.neck:]:
            if s.pole:
                continue
            if size(s) < self._narrowest or any(True for _ in section_problems(s.points)):
                return False
        m = fit.physics.membrane
        a, b, c = (fit.rest[m.faces[:, k]] for k in range(3))
        cross = np.cross(b - a, c - a)
        if self._first_area is None:
            self._first_area = cross
            return True
        share = np.einsum("mi,mi->m", cross, self._first_area) / np.einsum("mi,mi->m", self._first_area,
                                                                              self._first_area)
        return bool(np.all(share > MIN_AREA_SHARE))

    # --- linearisation -----------------------------------------------------------

    def residuals(self, fit: Fit) -> np.ndarray:
        """Point-to-plane residuals (forward, backward), sqrt(weight) n . (p - closest)."""
        x = fit.state.x
        fwd = np.sqrt(fit.weights[0]) * np.einsum("qi,qi->q", fit.forward.normals, x - fit.forward.points)
        bwd = np.sqrt(fit.weights[1]) * np.einsum("qi,qi->q", fit.backward.normals,
                                                  self.target.vertices - fit.backward.points)
        return np.concatenate([fwd, bwd])

    def objective_gradient_x(self, fit: Fit) -> np.ndarray:
        """dPhi/dx (3n,) of the point-to-plane Phi at the fit (the closest points held)."""
        r = self.residuals(fit)
        n = len(fit.state.x)
        fwd, bwd = r[:n], r[n:]
        out = (np.sqrt(fit.weights[0]) * fwd)[:, None] * fit.forward.normals
        faces = fit.physics.membrane.faces[fit.backward.faces]                        # (q, 3)
        push = -(np.sqrt(fit.weights[1]) * bwd)[:, None, None] * fit.backward.weights[:, :, None] \
            * fit.backward.normals[:, None, :]                                        # (q, 3, 3)
        for k in range(3):
            np.add.at(out, faces[:, k], push[:, k])
        return out.ravel()

    def jacobian(self, fit: Fit, sens: Sensitivity, sweep_j: np.ndarray):
        """(n_residuals, n_params) d residuals / d theta, and dx / d theta (3n, n_params),
        from the sweep's Jacobian ``sweep_j`` (3n, n_params)."""
        dx = sens.tangent(sweep_j).reshape(len(fit.state.x), 3, -1)        # (n, 3, p)
        fwd = np.sqrt(fit.weights[0])[:, None] * np.einsum("qi,qip->qp", fit.forward.normals, dx)
        faces = fit.physics.membrane.faces[fit.backward.faces]
        moved = np.einsum("qk,qkip->qip", fit.backward.weights, dx[faces])
        bwd = -np.sqrt(fit.weights[1])[:, None] * np.einsum("qi,qip->qp", fit.backward.normals, moved)
        return np.vstack([fwd, bwd]), dx.reshape(-1, dx.shape[2])

    def sensitivity(self, fit: Fit) -> Sensitivity:
        return Sensitivity(fit.physics.membrane, fit.physics.fixed, fit.state.x, fit.state.pressure, self.ratio)

    def gradient(self, fit: Fit, sens: Sensitivity | None = None) -> np.ndarray:
        """dPhi/dtheta by the adjoint of the equilibrium, chained through the sweep."""
        sens = sens or self.sensitivity(fit)
        return self.shape.jacobian(fit.theta, self.step).T @ sens.gradient(self.objective_gradient_x(fit))

    # --- the loop ----------------------------------------------------------------

    def penalty(self, theta: np.ndarray) -> float:
        """The regulariser: 1/2 REGULARISER |L theta|^2 / D^2 (``shape.roughness``)."""
        return 0.5 * REGULARISER * float(np.sum((self._rough @ theta) ** 2)) / self.target.diagonal ** 2

    def settle(self, fit: Fit, max_iterations: int) -> Fit:
        """Fixed-point steps before Levenberg-Marquardt: move the rest skin by the inflated
        skin's miss, shrunk by the local stretch (dX = (c - x) / l, l the square root of
        the inflated over the rest vertex area; the inverse of inflating a patch), fitted
        to the keyframes by least squares through the sweep's Jacobian.  The equilibrium's
        own Jacobian is replaced by that local one: cheap, and far from the target it
        points the right way when Gauss-Newton's local model does not."""
        faces = fit.physics.membrane.faces
        sweep_j = self.shape.jacobian(fit.theta, self.step)
        weight = np.sqrt(REGULARISER) / self.target.diagonal
        # the same weights as the objective's: sqrt(w_i) per vertex, the regulariser's rows
        root = np.repeat(np.sqrt(fit.weights[0]), 3)[:, None]
        for _ in range(max_iterations):
            if self.iterations >= self.budget:
                break
            stretch = np.sqrt(np.maximum(MeshSurface(fit.state.x, faces).vertex_area, 1e-300)
                              / np.maximum(MeshSurface(fit.rest, faces).vertex_area, 1e-300))
            miss = (fit.forward.points - fit.state.x) / stretch[:, None]
            rows = np.vstack([root * sweep_j, weight * self._rough])
            rhs = np.concatenate([root[:, 0] * miss.ravel(), -weight * (self._rough @ fit.theta)])
            delta = np.linalg.lstsq(rows, rhs, rcond=None)[0]
            for scale in (1.0, 0.5, 0.25):
                # inflated from rest, as a render inflates it: a long step may carry a warm
                # start onto another branch (two bulbs past their pressure peak share the gas
                # unevenly when blown from rest, evenly when moved there)
                try:
                    trial = self.evaluate(fit.theta + scale * delta, None)
                except SolveError:
                    continue
                if trial.phi < fit.phi and self.feasible(trial):
                    break
            else:
                return fit
            gain = trial.phi / fit.phi
            moved = (trial.rest - fit.rest).ravel()
            step = scale * delta
            sweep_j += np.outer(moved - sweep_j @ step, step) / float(step @ step)
            fit = trial
            self.iterations += 1
            self.progress(f"design: iteration {self.iterations} (fixed point): RMS {100 * fit.rms:.3f}%, "
                          f"max {100 * fit.max_distance() / self.target.diagonal:.3f}% of the target's size")
            if gain > 0.8:
                break
        return fit

    def run(self, fit: Fit, max_iterations: int, goal: float, lam: float = 0.1) -> Fit:
        """Levenberg-Marquardt from ``fit`` until Phi stalls, ``goal`` (RMS, units of D) is
        met or ``max_iterations`` outer iterations are spent.

        The sweep's Jacobian is recomputed every SWEEP_REFRESH iterations and kept up to
        date in between by Broyden's secant update along each step taken (the rest skin
        of the step is swept anyway): the sweep is nearly linear in the offsets, and its
        finite differences are most of an iteration's cost."""
        self.feasible(fit)
        self._rough = roughness(self.shape)
        fit = self.settle(fit, SETTLE_ITERATIONS)
        weight = np.sqrt(REGULARISER) / self.target.diagonal
        sweep_j, age, slow = None, SWEEP_REFRESH, 0
        for _ in range(max_iterations):
            if fit.rms <= goal or self.iterations >= self.budget:
                break
            if age >= SWEEP_REFRESH:
                sweep_j, age = self.shape.jacobian(fit.theta, self.step), 0
            sens = self.sensitivity(fit)
            jac, dx = self.jacobian(fit, sens, sweep_j)
            r = self.residuals(fit)
            jac = np.vstack([jac, weight * self._rough])
            r = np.concatenate([r, weight * (self._rough @ fit.theta)])
            grad = jac.T @ r              # the misfit's part is self.gradient(fit, sens), the adjoint
            jtj = jac.T @ jac
            scale = np.diag(jtj).copy() + 1e-12 * np.trace(jtj)
            current = fit.phi + self.penalty(fit.theta)
            improved = False
            for _ in range(8):
                delta = np.linalg.solve(jtj + lam * np.diag(scale), -grad)
                # blown up from rest, the way a render blows it up: a design whose rest shape
                # the solve cannot take off rest (slack rubber at a dent) is refused here, not
                # found out by the render; and past a pressure peak the path picks the branch
                try:
                    trial = self.evaluate(fit.theta + delta, None)
                except SolveError:
                    lam *= 4.0
                    continue
                if trial.phi + self.penalty(trial.theta) < current and self.feasible(trial):
                    moved = (trial.rest - fit.rest).ravel()
                    sweep_j += np.outer(moved - sweep_j @ delta, delta) / float(delta @ delta)
                    fit, improved = trial, True
                    lam = max(lam / 3.0, 1e-9)
                    break
                lam *= 4.0
            self.iterations += 1
            age += 1
            self.progress(f"design: iteration {self.iterations}: RMS {100 * fit.rms:.3f}%, "
                          f"max {100 * fit.max_distance() / self.target.diagonal:.3f}% of the target's size")
            now = fit.phi + self.penalty(fit.theta)
            slow = slow + 1 if improved and now > (1.0 - STALL) * current else 0
            if slow >= 2:                    # creeping: more freedom (a keyframe) helps more
                break
            if not improved:
                if age > 1:                  # an older Jacobian may be why: retry with a fresh one
                    age = SWEEP_REFRESH
                    continue
                break
        return fit

    # --- refinement --------------------------------------------------------------

    def interval_errors(self, fit: Fit) -> np.ndarray:
        """(K - 1,) float: each keyframe interval's share of Phi, by where its rubber rests
        (the forward distances at their vertices, the backward ones spread over the
        corners of the face they land on)."""
        from .shape import section_coordinates

        ats = np.array([s.at for s in self.shape.current(fit.theta)])
        rest_s = section_coordinates(self.shape.balloon_at(fit.theta), fit.physics.rest)[:, 2]
        per_vertex = fit.weights[0] * fit.forward.distance ** 2
        faces = fit.physics.membrane.faces[fit.backward.faces]
        back = (fit.weights[1] * fit.backward.distance ** 2)[:, None] * fit.backward.weights
        per_vertex = per_vertex + np.bincount(faces.ravel(), back.ravel(), minlength=len(per_vertex))
        which = np.clip(np.searchsorted(ats, rest_s) - 1, 0, len(ats) - 2)
        return np.bincount(which, per_vertex, minlength=len(ats) - 1) / max(per_vertex.sum(), 1e-300)
