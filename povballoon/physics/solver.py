"""Quasi-static equilibrium of a membrane enclosing a prescribed gas volume.

The gas is a constraint: minimise the elastic energy E(x) subject to
V(x) = V*, whose Lagrange multiplier is the gauge pressure p.  Stationarity of
L = E - p (V - V*) is the system

    r_x = dE/dx - p dV/dx = 0,        r_p = V(x) - V* = 0,

solved by Newton's method on (x, p) with the sparse Lagrangian Hessian
K = d2E - p d2V (scipy.sparse, SuperLU; the bordered system eliminated
through solves with K):

    K a = r_x,   K b = dV,   dp = (dV . a - r_p) / (dV . b),   dx = -a + dp b.

Prescribing the volume rather than the pressure lets the solve walk through
the pressure peak a balloon blown by mouth goes over (the pressure-volume curve
is single-valued in V, not in p).  Rigid motions carry no energy: the base
pole (the neck held by the hand) is pinned, which removes translations, and
a tiny Levenberg term eps*D on the diagonal (raised on failure) removes the
remaining rotations without moving the equilibrium.  Elements not in biaxial
tension get their Hessian projected onto its positive part (projected Newton).  Each step is globalised by
a backtracking line search on the scaled residual norm, rejecting states where
an element collapses or a Gent skin passes its limit.  Consecutive targets are
warm-started from the polynomial in V* through the last solved states (or along
the path's tangent dx/dV* = b / (dV . b)), whichever has the smaller residual.

Factorising K is most of the cost, so the solver is a modified Newton: it keeps
the last factorisation with its border (dV, b) and reuses it, across iterations
and frames, for whole steps that shrink the residual norm by at least
CHORD_RATE; a step that does not is dropped and K is refactorised at the same
state.  Only the linear model is older: the convergence test is on the exact
residual, so the equilibrium meets the same tolerances as full Newton.

A finger pressed into the skin (:meth:`VolumeSolver.press`) is a rigid ball
that grips what it touches, as a fingertip grips rubber: the vertices it holds
move with it (pinned to it; their reaction is the finger's force), the rest
are solved for.  By active set: after each solve the vertices that went into a
finger are taken (put on its surface), and those the finger would have to pull
(the normal part of their reaction, lambda = n . r_x, negative) let go — the
skin peels off the finger's rim — until the set settles.  A frictionless ball
is no model for a balloon held only by its neck: pinched between two, it
squirts out sideways (the state becomes a saddle past a press of about a
fifth of its radius on a clamped sphere), and a single one tilts it away.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse.linalg import splu
from threadpoolctl import threadpool_limits

from ..errors import SolveError
from .membrane import Membrane

#: converged when |r_x|_inf <= FORCE_TOL * force scale and |r_p| <= VOLUME_TOL * V*; the force
#: scale is mu H L (a node's elastic force at unit strain), so the nodes sit within about
#: FORCE_TOL * L of their equilibrium
FORCE_TOL = 1e-7
VOLUME_TOL = 1e-9
MAX_ITERATIONS = 60
#: largest relative volume change of one continuation step (targets further apart are substepped)
MAX_VOLUME_STEP = 0.12
#: a step from a reused (older) factorisation is kept only if the residual norm shrinks to this share
CHORD_RATE = 0.5
#: earlier steps mixed into a reused factorisation's step (Anderson acceleration)
ANDERSON_DEPTH = 8
#: active-set rounds of a finger's contact (each takes the vertices the last solve pushed in
#: and lets go of those the finger pulls)
MAX_CONTACT_ROUNDS = 20
#: the farthest a finger moves in one continuation step of a press, times the mesh spacing
CONTACT_STEP = 0.5
#: the deepest a finger may sweep into free skin in one step (it is caught at the step's end),
#: times the mesh spacing; deeper, the step is halved
CATCH_DEPTH = 0.05
PREDICTOR_ORDER = 3


@dataclass(frozen=True)
class Equilibrium:
    """One solved state.

    x:          (n, 3) float — vertex positions
    pressure:   gauge pressure (units of the shear modulus)
    volume:     the enclosed volume (= the target, to tolerance)
    iterations: Newton iterations spent reaching it (all substeps)
    tangent:    (n, 3) float — dx/dV* at x (for the next warm start)
    past:       ((volume, x, pressure), ...) — up to two solved states before this one, newest
                first (the next warm start extrapolates through them)
    held:       (n,) int — for a pressed state, the finger holding each vertex (-1: none)
    """

    x: np.ndarray
    pressure: float
    volume: float
    iterations: int
    tangent: np.ndarray | None = None
    past: tuple = ()
    held: np.ndarray | None = None


@dataclass(frozen=True)
class Warm:
    """What a solver carries from one solve into the next besides its arguments: the
    state its kept factorisation was made at (modified Newton reuses it across frames).

    x: (n, 3) float, pressure, eps (the Levenberg shift then) and target (the volume the
    residual was taken at).  :meth:`VolumeSolver.resume` rebuilds the factorisation from
    it, so a chain of solves stored after any frame goes on with the same bits as one
    that never stopped."""

    x: np.ndarray
    pressure: float
    eps: float
    target: float


@dataclass(frozen=True)
class Finger:
    """A rigid ball pressed into the skin: centre (3,) float, radius."""

    centre: np.ndarray
    radius: float


def between(a: tuple[Finger, ...], b: tuple[Finger, ...], t: float) -> tuple[Finger, ...]:
    """The fingers a fraction t of the way from ``a`` to ``b`` (paired one to one)."""
    return tuple(Finger((1.0 - t) * fa.centre + t * fb.centre, (1.0 - t) * fa.radius + t * fb.radius)
                 for fa, fb in zip(a, b))


class VolumeSolver:
    """Newton solver for one membrane with pinned vertices ``fixed`` ((n,) bool)."""

    def __init__(self, membrane: Membrane, fixed: np.ndarray | None = None, *,
                 force_tol: float = FORCE_TOL, max_iterations: int = MAX_ITERATIONS):
        self.membrane = membrane
        self.force_tol, self.max_iterations = force_tol, max_iterations
        n = len(membrane.rest)
        fixed = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
        self.pinned = fixed                                         # (n,) bool
        self.free = np.repeat(~fixed, 3).astype(np.float64)          # (3n,) 1 free, 0 pinned
        edges = membrane.rest[membrane.faces[:, 1]] - membrane.rest[membrane.faces[:, 0]]
        self.length = float(np.mean(np.linalg.norm(edges, axis=1)))
        thickness = membrane.weight / membrane.rest_area
        self.force_scale = membrane.law.mu * float(np.mean(thickness)) * self.length
        # Levenberg scale: a vertex's share of the elastic stiffness mu H A / L^2
        vertex_weight = np.bincount(membrane.faces.ravel(), np.repeat(membrane.weight, 3), minlength=n) / 3.0
        self.diag = np.repeat(membrane.law.mu * vertex_weight / self.length ** 2, 3)
        self._lu = None              # the last factorisation (modified Newton reuses it) ...
        self._border = None          # ... and its volume gradient g, K^-1 g and g . K^-1 g
        self._warm: Warm | None = None   # ... and where it was made
        self.factorisations = 0

    def warm(self) -> Warm | None:
        """Where the kept factorisation was made (None: none kept; the next solve makes one)."""
        return self._warm if self._lu is not None else None

    def resume(self, warm: Warm | None) -> None:
        """Take up the kept factorisation of a solver whose :meth:`warm` gave ``warm``:
        the next solve then runs exactly as that solver's would have."""
        if warm is None:
            self._lu = None
            return
        with threadpool_limits(limits=1, user_api="blas"):
            self._lu = self._factor(warm.x, warm.pressure, warm.eps, project=True)
            rx, _, gv = self._residual(warm.x, warm.pressure, warm.target)
            a, b = self._lu(np.column_stack([rx, gv])).T
        self._border = (gv, b, float(np.dot(gv, b)))
        self._warm = warm

    def _residual(self, x: np.ndarray, p: float, target: float):
        m = self.membrane
        gv = m.volume_gradient(x).ravel() * self.free
        rx = (m.energy_gradient(x).ravel() * self.free) - p * gv
        return rx, m.volume(x) - target, gv

    def _merit(self, rx: np.ndarray, rp: float, target: float) -> float:
        return float(np.dot(rx, rx) / self.force_scale ** 2 + (rp / target) ** 2)

    def _converged(self, rx: np.ndarray, rp: float, target: float) -> bool:
        return np.max(np.abs(rx)) <= self.force_tol * self.force_scale and abs(rp) <= VOLUME_TOL * target

    def _factor(self, x: np.ndarray, p: float, eps: float, project: bool = False):
        """A solver for K (pinned dofs as identity, Levenberg shift eps*D): rhs (3n[, k]) -> (3n[, k]).

        The matrix comes in nested-dissection order; SuperLU keeps it (NATURAL,
        symmetric mode, diagonal pivots preferred) — its own orderings fill badly.
        """
        order = self.membrane.solve_order
        lu = splu(self.membrane.newton_matrix(x, p, self.free, eps * self.diag, project), permc_spec="NATURAL",
                  diag_pivot_thresh=0.0, options={"SymmetricMode": True})

        def solve(rhs: np.ndarray) -> np.ndarray:
            """rhs: (3n,) or (3n, k)."""
            out = np.empty_like(rhs)
            out[order] = lu.solve(np.ascontiguousarray(rhs[order]))
            return out
        return solve

    def solve(self, x: np.ndarray, p: float, target: float) -> Equilibrium:
        """Equilibrium at volume ``target`` starting from (x, p).

        Modified Newton: the factorisation of the last Newton matrix is kept (across calls)
        and reused while each step it gives still shrinks the residual by CHORD_RATE; when it
        does not, or its step is refused, K is assembled and factorised afresh at the current
        state.  The test for convergence is always on the exact residual, so the result meets
        the same tolerances as full Newton."""
        m = self.membrane
        x = np.array(x, dtype=np.float64)
        rx, rp, gv = self._residual(x, p, target)
        merit = self._merit(rx, rp, target)
        eps = 1e-9
        tangent = None
        history: list = []           # (state, step) pairs since the factorisation, for Anderson
        for iteration in range(1, self.max_iterations + 1):
            fresh = self._lu is None
            if fresh:
                # K and the volume gradient at this state: the Jacobian of (r_x, r_p)
                self._lu = self._factor(x, p, eps, project=True)
                self._warm = Warm(x, p, eps, target)
                self.factorisations += 1
                a, b = self._lu(np.column_stack([rx, gv])).T
                self._border = (gv, b, float(np.dot(gv, b)))
            else:
                a = self._lu(rx)
            # a reused factorisation keeps its own border too (a consistent older Jacobian)
            gv0, b, gb = self._border
            dp = (float(np.dot(gv0, a)) - rp) / gb
            dx = (dp * b - a).reshape(-1, 3)
            if not fresh:
                dx = dx * self.free.reshape(-1, 3)          # a press may have pinned more since
            tangent = (b / gb).reshape(-1, 3)
            step, accepted = 1.0, False
            if fresh:
                for _ in range(30):
                    xt, pt = x + step * dx, p + step * dp
                    if m.admissible(xt):
                        rxt, rpt, gvt = self._residual(xt, pt, target)
                        merit_t = self._merit(rxt, rpt, target)
                        if merit_t < (1.0 - 1e-4 * step) * merit or self._converged(rxt, rpt, target):
                            accepted = True
                            break
                    step *= 0.5
            else:
                # a reused factorisation's step is taken whole, and only if it contracts well;
                # Anderson mixing of the last steps corrects the older model (multisecant)
                history.append((np.append(x.ravel(), p), np.append(dx.ravel(), dp)))
                del history[:-ANDERSON_DEPTH - 1]
                z, d = history[-1]
                if len(history) > 1:
                    dz = np.stack([h[0] for h in history[1:]]) - np.stack([h[0] for h in history[:-1]])
                    dd = np.stack([h[1] for h in history[1:]]) - np.stack([h[1] for h in history[:-1]])
                    gamma = np.linalg.lstsq(dd[:, :-1].T, d[:-1], rcond=None)[0]
                    d = d - (dz + dd).T @ gamma
                xt, pt = x + d[:-1].reshape(-1, 3), p + d[-1]
                if m.admissible(xt):
                    rxt, rpt, gvt = self._residual(xt, pt, target)
                    merit_t = self._merit(rxt, rpt, target)
                    accepted = merit_t <= CHORD_RATE ** 2 * merit or self._converged(rxt, rpt, target)
            if fresh:
                history = [(np.append(x.ravel(), p), np.append(dx.ravel(), dp))]
            if not accepted:
                self._lu = None
                if fresh:
                    eps *= 100.0
                    if eps > 1e3:
                        raise SolveError(f"no descent at volume {target:.6g} after {iteration} iterations")
                continue
            x, p, rx, rp, gv, merit = xt, pt, rxt, rpt, gvt, merit_t
            if self._converged(rx, rp, target):
                return Equilibrium(x, p, m.volume(x), iteration, tangent)
            if fresh and step == 1.0:
                eps = max(eps * 0.1, 1e-12)
        raise SolveError(f"Newton did not converge at volume {target:.6g} in {self.max_iterations} iterations")

    def press(self, state: Equilibrium, before: tuple[Finger, ...], fingers: tuple[Finger, ...],
              volume: float) -> Equilibrium:
        """Equilibrium with ``fingers`` pressed into the skin and the gas at ``volume``, from
        ``state`` (solved with the fingers at ``before``, paired one to one; ``state.held`` says
        which vertices they hold, None: none yet).

        The gas keeps the amount it is given (the gauge pressure is small beside the
        atmosphere's, so the gas is as good as incompressible) and the pressure comes out.
        The fingers move in continuation steps of at most CONTACT_STEP mesh spacings, the
        volume along with them (geometrically); at each step the held vertices move with
        their finger, then the active-set rounds of the module docstring settle the contact.
        The result's vertices are on or outside every finger.
        """
        if len(before) != len(fingers):
            raise ValueError("press: before and fingers must pair one to one")
        moves = [np.linalg.norm(b.centre - f.centre) + abs(b.radius - f.radius) for b, f in zip(before, fingers)]
        steps = max(1, int(np.ceil(max(moves, default=0.0) / (CONTACT_STEP * self.length))),
                    int(np.ceil(abs(np.log(volume / state.volume)) / np.log1p(MAX_VOLUME_STEP))))
        held = np.full(len(state.x), -1) if state.held is None else state.held.copy()
        x, p, iterations = state.x, state.pressure, 0
        self._lu = None                  # each press starts afresh: a frame's press is a pure function
        start_volume = state.volume
        t, h = 0.0, 1.0 / steps
        with threadpool_limits(limits=1, user_api="blas"):
            while t < 1.0:
                h = min(h, 1.0 - t)
                last, now = between(before, fingers, t), between(before, fingers, t + h)
                moved = x.copy()
                for i, (a, b) in enumerate(zip(last, now)):
                    on = held == i                       # carried along, kept on the ball
                    moved[on] = b.centre + (moved[on] - a.centre) * (b.radius / a.radius)
                # skin the fingers swept over in this step is caught where the step ends, not
                # where it met them: halve the step while that misplaces it by more than CATCH_DEPTH
                free = (held < 0) & ~self.pinned
                swept = max((np.max(f.radius - np.linalg.norm(moved[free] - f.centre, axis=1), initial=0.0)
                             for f in now), default=0.0)
                if swept > CATCH_DEPTH * self.length and h * steps > 1.0 / 64:
                    h *= 0.5
                    continue
                target = volume if t + h >= 1.0 else start_volume * (volume / start_volume) ** (t + h)
                state = self._settle(moved, p, held, now, target)
                x, p, held = state.x, state.pressure, state.held
                iterations += state.iterations
                t, h = t + h, min(2.0 * h, 1.0 / steps)
        return replace(state, iterations=iterations)

    def _settle(self, x: np.ndarray, p: float, held: np.ndarray, fingers: tuple[Finger, ...],
                volume: float) -> Equilibrium:
        """Equilibrium at ``volume`` with the fingers where they are: the active-set rounds."""
        base = self.free
        iterations = 0
        held = held.copy()
        x = self._take(x, held, fingers, self.pinned, 0.0)
        try:
            for _ in range(MAX_CONTACT_ROUNDS):
                # the last factorisation stays (modified Newton): held vertices differ from it
                # in a few rows, the chord steps are masked, and a poor one refactorises
                self.free = base * np.repeat(held < 0, 3)
                solved = self.solve(x, p, volume)
                x, p = solved.x, solved.pressure
                iterations += solved.iterations
                pulled = self._pulled(x, p, held, fingers)
                before = held.copy()
                x = self._take(x, held, fingers, self.pinned, 1e-9)
                if not pulled.any() and np.array_equal(before, held):
                    return Equilibrium(x, p, self.membrane.volume(x), iterations, held=held)
                held[pulled] = -1
        finally:
            self.free = base
        raise SolveError(f"the finger's contact did not settle in {MAX_CONTACT_ROUNDS} rounds")

    @staticmethod
    def _take(x: np.ndarray, held: np.ndarray, fingers: tuple[Finger, ...], pinned: np.ndarray,
              tolerance: float) -> np.ndarray:
        """x with the free vertices deeper in a finger than ``tolerance`` (times its radius) put
        on its surface (radially) and marked in ``held`` (in place) as held by it."""
        x = x.copy()
        for i, finger in enumerate(fingers):
            w = x - finger.centre
            d = np.linalg.norm(w, axis=1)
            entering = (d < finger.radius * (1.0 - tolerance)) & (held < 0) & ~pinned
            x[entering] = finger.centre + w[entering] * (finger.radius / d[entering])[:, None]
            held[entering] = i
        return x

    def _pulled(self, x: np.ndarray, p: float, held: np.ndarray, fingers: tuple[Finger, ...]) -> np.ndarray:
        """(n,) bool: the held vertices whose finger pulls them (its force's normal part inward)."""
        m = self.membrane
        reaction = (m.energy_gradient(x) - p * m.volume_gradient(x))        # the finger's push = this
        out = np.zeros(len(x), dtype=bool)
        for i, finger in enumerate(fingers):
            on = np.flatnonzero(held == i)
            normal = x[on] - finger.centre
            normal /= np.linalg.norm(normal, axis=1, keepdims=True)
            out[on] = np.sum(normal * reaction[on], axis=1) < -FORCE_TOL * self.force_scale
        return out

    def rest_state(self) -> Equilibrium:
        m = self.membrane
        return Equilibrium(m.rest.copy(), 0.0, m.volume(m.rest), 0, None)

    def advance(self, state: Equilibrium, target: float) -> Equilibrium:
        """From a solved state to volume ``target``, in continuation substeps.

        Each substep changes the volume by at most MAX_VOLUME_STEP (relative) and
        starts from the best of the warm starts of ``_predictors``.
        """
        if abs(target - state.volume) <= VOLUME_TOL * target:
            return state
        # SuperLU's and numpy's small BLAS calls gain nothing from threads; idle BLAS threads
        # spinning between them cost as much CPU again (bench: 0.60 -> 0.38 CPU-s per frame)
        with threadpool_limits(limits=1, user_api="blas"):
            return self._advance(state, target)

    def _advance(self, state: Equilibrium, target: float) -> Equilibrium:
        steps = int(np.ceil(abs(np.log(target / state.volume)) / np.log1p(MAX_VOLUME_STEP)))
        volumes = state.volume * (target / state.volume) ** (np.arange(1, steps + 1) / steps)
        iterations = 0
        for v in volumes:
            past = ((state.volume, state.x, state.pressure),) + state.past[:PREDICTOR_ORDER - 1]
            state = replace(self._substep(state, float(v)), past=past)
            iterations += state.iterations
        return replace(state, iterations=iterations)

    def _substep(self, state: Equilibrium, target: float) -> Equilibrium:
        """One continuation step, from the best of the warm starts (smallest residual)."""
        m = self.membrane
        starts = []
        for guess, p in self._predictors(state, target):
            if m.admissible(guess):
                rx, rp, _ = self._residual(guess, p, target)
                starts.append((self._merit(rx, rp, target), len(starts), guess, p))
        starts.append((np.inf, len(starts), state.x, state.pressure))
        starts.sort(key=lambda start: start[:2])
        for k, (_, _, guess, p) in enumerate(starts):
            try:
                return self.solve(guess, p, target)
            except SolveError:
                if k == len(starts) - 1:
                    raise
                self._lu = None                  # and try the next warm start afresh

    def _predictors(self, state: Equilibrium, target: float):
        """Warm starts (x, p) for ``target``: the polynomial in volume through this state and
        the ones before it (Lagrange; error O(dV^(k+1)) for k past states), the tangent
        predictor, and from the rest state a uniform push along the vertex normals."""
        dv = target - state.volume
        if state.past:
            points = ((state.volume, state.x, state.pressure),) + state.past
            volumes = [v for v, _, _ in points]
            weights = [np.prod([(target - vj) / (vi - vj) for j, vj in enumerate(volumes) if j != i])
                       for i, vi in enumerate(volumes)]
            yield (sum(w * xi for w, (_, xi, _) in zip(weights, points)),
                   float(sum(w * pi for w, (_, _, pi) in zip(weights, points))))
        if state.tangent is not None:
            yield state.x + dv * state.tangent, state.pressure
        else:
            gv = self.membrane.volume_gradient(state.x) * self.free.reshape(-1, 3)
            normals = gv / np.maximum(np.linalg.norm(gv, axis=1, keepdims=True), 1e-300)
            yield state.x + normals * (dv / float(np.sum(gv * normals))), state.pressure
