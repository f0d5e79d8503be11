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
CHORD_RATE, or that contract more slowly where the steps still needed at their
rate cost less than a factorisation and its steps (``_chord_kept``); a step
that does not is dropped and K is refactorised at the same state.  Only the
linear model is older: the convergence test is on the exact residual and,
after a reused factorisation's step, on the distance left to the equilibrium
(rho / (1 - rho) times the last step, for steps contracting at rho), so the
equilibrium meets the same tolerances as full Newton whatever path reached it.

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

from ..errors import NotDefinite, SolveError
from .diagnose import LOCK_SHARE, lock_share
from .linear import Factorisation, Factoriser, one_blas_thread
from .membrane import Membrane

#: converged when |r_x|_inf <= FORCE_TOL * force scale and |r_p| <= VOLUME_TOL * V*; the force
#: scale is mu H L (a node's elastic force at unit strain), so the nodes sit within about
#: FORCE_TOL * L of their equilibrium
FORCE_TOL = 1e-7
VOLUME_TOL = 1e-9
MAX_ITERATIONS = 60
#: largest relative volume change of one continuation step (targets further apart are substepped)
MAX_VOLUME_STEP = 0.12
#: the smallest step the adaptive continuation halves down to before it gives up (relative volume)
MIN_VOLUME_STEP = 1e-3
#: warm starts tried for one continuation step before it is halved
MAX_STARTS = 2
#: a step from a reused (older) factorisation is kept if the residual norm shrinks to this share ...
CHORD_RATE = 0.5
#: ... or if it contracts at all (rate rho < CHORD_LIMIT) and the chord steps still needed at that
#: rate, log(tolerance / |r_x|) / log(rho), cost less than a fresh factorisation and its Newton step:
#: one factorisation costs about this many chord steps (a back-substitution with the kept factor, a
#: residual, an energy).  Measured (CHOLMOD, specs/membrane.yaml frames 1-8, 2026-12-18, load 0.2-1.8):
#: 96 x 72 a factorisation 0.17-0.19 s against a chord step's 5 + 2.3 ms, 192 x 144 0.74-0.82 s
#: against 22 + 8 ms: 24-26 steps on both (nested dissection's factor and solve grow alike here)
FACTOR_CHORDS = 25
CHORD_LIMIT = 0.9
#: the rate the chord steps after a fresh factorisation contract at (measured on the same frames:
#: 0.03-0.35), for the steps a refactorisation would still need
FRESH_RATE = 0.3
#: a chord step's convergence is declared on the estimated distance to the equilibrium, not on the
#: residual alone: for a fixed-point iteration contracting at rho the distance left is at most
#: rho / (1 - rho) times the last step, and it must be within this share of the mesh spacing
POSITION_TOL = 1e-6
#: earlier steps mixed into a reused factorisation's step (Anderson acceleration)
ANDERSON_DEPTH = 8
#: a mixing direction whose share of the scaled history's Gram matrix is below this is dropped
#: (``_mixing``: the history's steps within 1e-6 of a combination of the others)
MIX_RCOND = 1e-12
#: active-set rounds of a finger's contact (each takes the vertices the last solve pushed in
#: and lets go of those the finger pulls)
MAX_CONTACT_ROUNDS = 20
#: the farthest a finger moves in one continuation step of a press, times the mesh spacing
CONTACT_STEP = 0.5
#: Equilibrium.held of a free vertex a finger let go of in the press's last step (the rim)
PEELED = -2
#: the deepest a finger may sweep into free skin in one step (it is caught at the step's end),
#: times the mesh spacing; deeper, the step is halved
CATCH_DEPTH = 0.05
PREDICTOR_ORDER = 3
#: the Levenberg shift a factorisation starts from (times the vertex stiffness D), and the least a
#: run of whole steps lowers it to (Newton's quadratic convergence in the last steps)
EPS_START = 1e-9
EPS_FLOOR = 1e-12
#: halvings of a Newton step before the shift is raised, and Armijo's share of the slope
MAX_BACKTRACKS = 12
ARMIJO = 1e-4
#: a Newton step the line search cuts below this share raises the Levenberg shift
SHORT_STEP = 0.2
#: a warm start this close to its volume (relative) is put on it before the first step
RESTORE_SHARE = 1e-3
#: the polynomial warm start's pressure is fitted to its forces where the pressure still rises
#: at least this steeply with the volume (d ln p / d ln V between the last two states)
FIT_SLOPE = 0.5


def _mixing(dd: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The Anderson weights: gamma minimising |d - dd^T gamma| for the k step differences dd
    ((k, n), n >> k), by the k x k normal equations of dd's rows scaled to unit length (the
    solution is the same as unscaled where they are independent), eigen-decomposed, and the
    directions below MIX_RCOND of the largest eigenvalue dropped.

    numpy's lstsq (an SVD through a QR of the n x k matrix) reads the history some ten times
    over and was most of the mixing's cost: 8 steps deep 2.5 ms at 96 x 72 and 9.7 ms at
    192 x 144, where the history no longer fits the cache (the chord solve is 5 and 23 ms);
    the Gram matrix reads it once.  Its squared condition is harmless here: the rows are
    scaled, the directions it drops are those lstsq would have made huge weights of, and a
    mixed step is kept only on its exact residual (``_chord_kept``).  The same iterations and
    factorisations on specs/membrane.yaml frames 1-8 at both meshes and its squash's pressed
    frames 25-32; the states within 3e-9 of lstsq's."""
    gram = dd @ dd.T
    scale = np.sqrt(np.diag(gram))
    scale = np.where(scale > 0.0, scale, 1.0)
    w, v = np.linalg.eigh(gram / np.outer(scale, scale))
    kept = w > MIX_RCOND * w[-1]
    return (v[:, kept] @ ((v[:, kept].T @ ((dd @ d) / scale)) / w[kept])) / scale


def _same_refresh(a: "Refresh", b: "Refresh") -> bool:
    return (a.eps == b.eps and a.target == b.target and a.indefinite == b.indefinite
            and (a.held is None) == (b.held is None) and (a.held is None or np.array_equal(a.held, b.held)))


def _stalled(message: str, x: np.ndarray, p: float, residual: np.ndarray) -> SolveError:
    """A SolveError that keeps where it stopped: ``state`` (x, p) and ``residual`` ((n, 3), the
    force left on each vertex), for the diagnosis (``diagnose.py``)."""
    err = SolveError(message)
    err.state, err.residual = (x, p), residual
    return err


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
    held:       (n,) int — for a pressed state, the finger holding each vertex (-1: none;
                PEELED: none, let go of in the press's last step)
    refresh:    a factorisation at x still to be made (:class:`Refresh`), and ``tangent`` the
                solve's own until it is: :meth:`VolumeSolver.refreshed` makes both (the next
                solve from this state does); None: nothing owed
    """

    x: np.ndarray
    pressure: float
    volume: float
    iterations: int
    tangent: np.ndarray | None = None
    past: tuple = ()
    held: np.ndarray | None = None
    refresh: "Refresh | None" = None


@dataclass(frozen=True)
class Refresh:
    """The factorisation of K at an equilibrium that a solve from a far start owes the next
    solve (``VolumeSolver._refreshed``), not made yet: made when that solve first needs it,
    so a frame rendered alone never pays it.  eps: the Levenberg shift; target: the volume
    the residual is taken at; held and indefinite: the factoriser's path then (the Schur
    path's dofs, None: none; the last K indefinite, ``Factoriser.carry``)."""

    eps: float
    target: float
    held: np.ndarray | None = None
    indefinite: bool = False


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
    free: np.ndarray | None = None      # (3n,) the dofs free then (a press's held vertices pinned); None: all
    held: np.ndarray | None = None      # the dofs the factorisation's Schur path held (``linear.py``); None: none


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
                 force_tol: float = FORCE_TOL, max_iterations: int = MAX_ITERATIONS, linear: str | None = None,
                 min_volume_step: float = MIN_VOLUME_STEP):
        self.membrane = membrane
        self.min_volume_step = min_volume_step      # the continuation's smallest step (relative volume)
        self.factoriser = Factoriser(linear, schur=True)
        self.force_tol, self.max_iterations = force_tol, max_iterations
        n = len(membrane.rest)
        fixed = np.zeros(n, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
        self.pinned = fixed                                         # (n,) bool
        self.free = np.repeat(~fixed, 3).astype(np.float64)          # (3n,) 1 free, 0 pinned
        self._base_free = self.free                                  # (a press pins more meanwhile)
        edges = membrane.rest[membrane.faces[:, 1]] - membrane.rest[membrane.faces[:, 0]]
        self.length = float(np.mean(np.linalg.norm(edges, axis=1)))
        thickness = membrane.weight / membrane.rest_area
        self.force_scale = membrane.law.mu * float(np.mean(thickness)) * self.length
        # Levenberg scale: a vertex's share of the elastic stiffness mu H A / L^2
        vertex_weight = np.bincount(membrane.faces.ravel(), np.repeat(membrane.weight, 3), minlength=n) / 3.0
        self.diag = np.repeat(membrane.law.mu * vertex_weight / self.length ** 2, 3)
        # energy differences below this are rounding (the energy of the whole skin at unit strain)
        self.energy_noise = 1e-13 * membrane.law.mu * float(np.sum(membrane.weight))
        self._lu = None              # the last factorisation (modified Newton reuses it) ...
        self._border = None          # ... and its volume gradient g, K^-1 g and g . K^-1 g
        self._warm: Warm | None = None   # ... and where it was made
        #: the refresh owed at an equilibrium this solver returned, (x, Refresh), and the Warm to
        #: resume should it fail where no factorisation is at hand (a chain resumed from a store)
        self._pending: tuple | None = None
        self._fallback: Warm | None = None
        self.factorisations = 0
        self.last_inertia: bool | None = None    # the last K positive on the volume surface's tangents?

    def warm(self) -> Warm | None:
        """Where the kept factorisation was made (None: none kept; the next solve makes one)."""
        return self._warm if self._lu is not None else None

    def resume(self, warm: Warm | None, state: Equilibrium | None = None) -> None:
        """Take up the kept factorisation of a solver whose :meth:`warm` gave ``warm``:
        the next solve then runs exactly as that solver's would have.  ``state``: the
        equilibrium that solver returned last; where it still owes its refresh
        (``Equilibrium.refresh``) nothing is factorised here: the refresh is made when the
        next solve needs it, as that solver would have made it (``warm`` only if it fails)."""
        self._pending = self._fallback = None
        if state is not None and state.refresh is not None:
            self._lu = None
            self.factoriser.carry(state.refresh.held, state.refresh.indefinite)
            self._pending, self._fallback = (state.x, state.refresh), warm
            return
        if warm is None:
            self._lu = None
            return
        base = self.free
        try:
            with one_blas_thread():
                if warm.free is not None:
                    self.free = warm.free
                self.factoriser.carry(warm.held)
                self._lu = self._factor(warm.x, warm.pressure, warm.eps)
                rx, _, gv = self._residual(warm.x, warm.pressure, warm.target)
                a, b = self._rigid_free(self._lu(np.column_stack([rx, gv])), warm.x).T
        finally:
            self.free = base
        self._border = (gv, b, float(np.dot(gv, b)))
        self._warm = warm
        self.last_inertia = self._reduced_positive(self._lu, self._border[2])

    def start_from(self, state: Equilibrium, chain: "VolumeSolver | None" = None) -> None:
        """Solve next from ``state``, an equilibrium of another solver (a press's start: the
        unpressed chain's), with no factorisation kept.  Past the pressure peak (the pressure
        falls as the volume grows, the newest of ``state.past`` to ``state``) K has one negative
        eigenvalue, the blowing mode, and the path's tangent dx/dV* = K^-1 g / (g . K^-1 g) is
        about along it (g . K^-1 g is dominated by that small eigenvalue): the factoriser starts
        on the Schur path held where the tangent moves most (``linear.py``; the secant from
        that past state where the solve kept no tangent, one that needed no step).  ``chain``:
        a solver of the chain ``state`` is from, which makes a tangent the state still owes
        (``Equilibrium.refresh``; None: this one's pinned vertices are that chain's)."""
        self._lu = None
        self.factoriser.carry(None)
        if self.factoriser.backend != "cholmod":
            return
        before = next((past for past in state.past if past[0] != state.volume), None)
        if before is not None and (state.pressure - before[2]) / (state.volume - before[0]) < 0.0:
            if state.refresh is not None:          # its tangent, made by (a solver of) its chain
                state = (chain or self).refreshed(state)
            tangent = state.tangent if state.tangent is not None else (state.x - before[1]) / (state.volume - before[0])
            self.factoriser.expect_indefinite(tangent.ravel() * self.free)

    def _residual(self, x: np.ndarray, p: float, target: float):
        m = self.membrane
        gv = m.volume_gradient(x).ravel() * self.free
        rx = (m.energy_gradient(x).ravel() * self.free) - p * gv
        return rx, m.volume(x) - target, gv

    def _merit(self, rx: np.ndarray, rp: float, target: float) -> float:
        return float(np.dot(rx, rx) / self.force_scale ** 2 + (rp / target) ** 2)

    def _converged(self, rx: np.ndarray, rp: float, target: float) -> bool:
        return np.max(np.abs(rx)) <= self.force_tol * self.force_scale and abs(rp) <= VOLUME_TOL * target

    def _free_turns(self, x: np.ndarray):
        """(centre, axes) of the rigid turns the pinned vertices leave free, or None.

        Held at one point a balloon turns about it (three axes), held along a line about it
        (one), at no cost: E and V do not see a rigid turn, so K's Levenberg shift alone bounds
        a step along one, and which way rounding turned the skin would show in the picture."""
        pinned = self.free[0::3] == 0.0
        points = x[pinned]
        if len(points) == 0 or len(points) == len(x):
            return None
        centre = points.mean(axis=0)
        spread = np.linalg.svd(points - centre, compute_uv=False) if len(points) > 1 else np.zeros(1)
        if spread[0] <= 1e-9 * self.length:                  # a point: three turns
            return centre, np.eye(3)
        if len(spread) < 2 or spread[1] <= 1e-9 * self.length:  # a line: the turn about it
            return centre, np.linalg.svd(points - centre)[2][:1]
        return None

    def _rigid_free(self, v: np.ndarray, x: np.ndarray) -> np.ndarray:
        """v ((3n,) or (3n, k)) without its part along the free rigid turns (``_free_turns``):
        the Newton steps leave them alone (a turn is no part of the equilibrium)."""
        turns = self._free_turns(x)
        if turns is None:
            return v
        centre, axes = turns
        arm = x - centre
        modes = np.stack([np.cross(a, arm) for a in axes]).reshape(len(axes), -1) * self.free
        q, _ = np.linalg.qr(modes.T)                          # (3n, k) orthonormal
        return v - q @ (q.T @ v)

    def _unturned(self, x: np.ndarray) -> np.ndarray:
        """x turned rigidly about the pinned point (or line) to sit as close as it can to the
        rest shape (least squares, Kabsch): an equilibrium turned so is one too, and the one
        the storyboard means -- the hand that holds the neck does not turn the balloon (the
        warm starts and the steps' rounding otherwise leave it turned by whatever they did)."""
        turns = self._free_turns(x)
        if turns is None:
            return x
        centre, axes = turns
        a, r = x - centre, self.membrane.rest - centre
        if len(axes) == 3:
            u, _, vt = np.linalg.svd(a.T @ r)
            turn = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt   # a (no mirror)
            return centre + a @ turn
        axis = axes[0]
        angle = np.arctan2(np.sum(axis * np.cross(a, r)), np.sum(a * r) - np.sum((a @ axis) * (r @ axis)))
        c, s_ = np.cos(angle), np.sin(angle)
        along = np.outer(a @ axis, axis)
        across = a - along
        return centre + along + c * across + s_ * np.cross(axis, across)

    def _factor(self, x: np.ndarray, p: float, eps: float, definite_only: bool = False) -> Factorisation | None:
        """K factorised (pinned dofs as identity, Levenberg shift eps*D): its ``solve`` takes rhs
        (3n[, k]) in the natural dof order (``linear.py``; SuperLU gets the nested-dissection
        order, CHOLMOD orders it itself); None if K is singular."""
        m = self.membrane
        matrix = m.newton_matrix(x, p, self.free, eps * self.diag, project=True,
                                 natural=self.factoriser.natural_order)
        self.factorisations += 1
        # (the nested-dissection order is SuperLU's alone: CHOLMOD orders K itself, and the
        # order costs as much as a factorisation to make)
        return self.factoriser.factor(matrix, None if self.factoriser.natural_order else m.solve_order,
                                      definite_only)

    def _keep(self, factor: Factorisation, border: tuple, x: np.ndarray, p: float, eps: float,
              target: float) -> None:
        """Keep ``factor`` (made at (x, p) with shift eps) and its border (g, K^-1 g, g . K^-1 g)
        for the chord steps to come, and where it was made (:meth:`warm`)."""
        self._lu, self._border = factor, border
        pinned_more = not np.array_equal(self.free, self._base_free)
        self._warm = Warm(x, p, eps, target, self.free.copy() if pinned_more else None, factor.held)
        self.last_inertia = self._reduced_positive(factor, border[2])

    @staticmethod
    def _reduced_positive(factor: Factorisation, gb: float) -> bool | None:
        """Is K positive definite on the volume constraint's tangent space (the state a
        minimum of E at its volume, the Newton step downhill)?  Haynsworth's inertia of the
        bordered matrix [[K, g], [g^T, 0]] = inertia(K) + inertia(-g^T K^-1 g) must be
        (n, 1, 0): K positive definite, or one negative eigenvalue (past the pressure peak)
        that the constraint holds, g^T K^-1 g < 0.  None when the back end cannot tell."""
        if factor.negative is None:
            return None
        return (factor.negative == 0 and gb > 0.0) or (factor.negative == 1 and gb < 0.0)

    def _onto_volume(self, x, p, direction, target, otherwise):
        """x put on the volume surface along ``direction`` (_restore) and its residual
        (x, rx, rp, gv); ``otherwise`` where that fails or leaves an inadmissible skin."""
        back = self._restore(x, direction.reshape(-1, 3), target)
        if back is None or not self.membrane.admissible(back):
            return otherwise
        return (back, *self._residual(back, p, target))

    def _restore(self, x: np.ndarray, direction: np.ndarray, target: float) -> np.ndarray | None:
        """x moved along ``direction`` to the volume ``target`` (the root nearest 0 of the
        exact cubic V(x + s direction) = target, by Newton from s = 0), None if none is near."""
        c0, c1, c2, c3 = self.membrane.volume_along(x, direction)
        if c1 == 0.0:
            return None
        s = 0.0
        for _ in range(30):
            f = c0 + s * (c1 + s * (c2 + s * c3)) - target
            df = c1 + s * (2.0 * c2 + 3.0 * s * c3)
            if df == 0.0:
                return None
            step = f / df
            s -= step
            if abs(step) <= 1e-15 * max(1.0, abs(s)):
                break
        if not np.isfinite(s) or abs(s * c1) > 0.5 * target:     # no root near: not a correction
            return None
        return x + s * direction

    def solve(self, x: np.ndarray, p: float, target: float, probe: bool = False, polish: bool = True) -> Equilibrium:
        """Equilibrium at volume ``target`` starting from (x, p): the minimum of E on the
        surface V(x) = target, by Newton's method on (x, p) (module docstring).

        Globalised on the energy itself: every trial state is put back on the volume
        surface (along K^-1 g, the exact cubic in the step), and kept if it lowers E enough
        (Armijo); a Newton step that does not go downhill there, or a K that is not positive
        on the surface's tangent space (its inertia, ``_reduced_positive``), raises the
        Levenberg shift.  Modified Newton: the factorisation of the last Newton matrix is
        kept (across calls) and reused while each step it gives still shrinks the residual by
        CHORD_RATE, or contracts cheaply enough (``_chord_kept``); when it does not, K is
        assembled and factorised afresh at the current state.  The test for convergence is on
        the exact residual and, after a reused factorisation's step, on the estimated distance
        left (``_chord_kept``), so the result meets the same tolerances as full Newton.

        ``probe``: a warm start that another may replace -- where its first Newton matrix is
        not positive definite (and not known to be past the pressure peak), raise
        :class:`NotDefinite` rather than pay for L D L^T there (``_substep``).  ``polish``: the
        converged state gets ``_polish``'s extra step (False: a press's state on the way, which
        the next step starts from)."""
        m = self.membrane
        x = np.array(x, dtype=np.float64)
        rx, rp, gv = self._residual(x, p, target)
        if VOLUME_TOL * target < abs(rp) <= RESTORE_SHARE * target:     # onto the volume surface first
            x, rx, rp, gv = self._onto_volume(x, p, gv, target, (x, rx, rp, gv))
        merit = self._merit(rx, rp, target)
        energy = m.energy(x)
        eps = EPS_START
        tangent = None
        # for Anderson: the last (state, step) pair since the factorisation, and the differences of
        # consecutive pairs (the step's, and the state's plus the step's), made once each
        last, differences = None, []
        # the distance to the equilibrium from x, the state (``_chord_kept``'s estimate of the chord
        # step that reached it: 0 after a Newton step, whose convergence is quadratic, and at the
        # start, where the test is the residual's alone; a refused step leaves it as it is, so a
        # state a chord step left short of the tolerance is not returned as converged) and the last
        # chord step's length (None: no chord step since the factorisation)
        estimate, chord_step = 0.0, None
        self.last_iterations = 0
        for iteration in range(1, self.max_iterations + 1):
            self.last_iterations = iteration
            if self._converged(rx, rp, target) and estimate <= POSITION_TOL * self.length:
                if polish:
                    x, p = self._polish(x, p, rx, rp, merit, target)
                return Equilibrium(self._unturned(x), p, m.volume(x), iteration - 1, tangent)
            fresh = self._lu is None
            if fresh:
                # K and the volume gradient at this state: the Jacobian of (r_x, r_p)
                factor = self._factor(x, p, eps, definite_only=probe)
                if factor is None and probe and self.factoriser.backend == "cholmod":
                    raise NotDefinite(f"no L L^T at the warm start for volume {target:.6g}")
                probe = False
                if factor is None:
                    eps = self._raise(eps, target, iteration)
                    continue
                a, b = self._rigid_free(factor(np.column_stack([rx, gv])), x).T
                gb = float(np.dot(gv, b))
                if gb == 0.0 or not np.isfinite(gb):
                    eps = self._raise(eps, target, iteration)
                    continue
                self._keep(factor, (gv, b, gb), x, p, eps, target)
            else:
                a = self._rigid_free(self._lu(rx), x)
            # a reused factorisation keeps its own border too (a consistent older Jacobian)
            gv0, b, gb = self._border
            dp = (float(np.dot(gv0, a)) - rp) / gb
            dx = (dp * b - a).reshape(-1, 3)
            if not fresh:
                dx = dx * self.free.reshape(-1, 3)          # a press may have pinned more since
            tangent = (b / gb).reshape(-1, 3)
            accepted = False
            if fresh:
                # Downhill on the energy where the step goes downhill on the volume surface (the
                # merit is the Lagrangian at the current pressure, phi = E - p (V - V*), E on the
                # surface; its slope along the step is r_x . dx); else -- off the surface, or a K
                # not positive on its tangent space (``_reduced_positive``) giving a step uphill --
                # a root-finding step, kept if it shrinks the residual (Newton's own merit)
                slope = float(np.dot(rx, dx.ravel()))
                feasible = abs(rp) <= 10.0 * VOLUME_TOL * target
                accepted, step = False, 1.0
                if feasible and slope < -self.energy_noise:
                    accepted, step, trial = self._line_search(x, p, dx, dp, b.reshape(-1, 3), target,
                                                              merit, energy - p * rp, slope)
                if not accepted:
                    accepted, step, trial = self._line_search(x, p, dx, dp, None, target, merit)
                if accepted:
                    xt, pt, rxt, rpt, gvt, merit_t = trial
                last, differences = (np.append(x.ravel(), p), np.append(dx.ravel(), dp)), []
                reached, chord_step = 0.0, None
            else:
                # a reused factorisation's step is taken whole, and only if it contracts well;
                # Anderson mixing of the last steps corrects the older model (multisecant)
                # (each difference made once, not the whole history restacked and differenced at
                # every step; the weights by ``_mixing``)
                z, d = np.append(x.ravel(), p), np.append(dx.ravel(), dp)
                if last is not None:
                    dd = d - last[1]
                    differences.append((dd, (z - last[0]) + dd))
                    del differences[:-ANDERSON_DEPTH]
                last = (z, d)
                if differences:
                    dd = np.stack([step for step, _ in differences])
                    gamma = _mixing(dd[:, :-1], d[:-1])
                    d = d - np.stack([both for _, both in differences]).T @ gamma
                xt, pt = x + d[:-1].reshape(-1, 3), p + d[-1]
                if m.admissible(xt):
                    rxt, rpt, gvt = self._residual(xt, pt, target)
                    merit_t = self._merit(rxt, rpt, target)
                    downhill = m.energy(xt) - p * rpt <= energy - p * rp + self.energy_noise
                    accepted, reached = self._chord_kept(rxt, merit, merit_t, d, chord_step, downhill)
                    chord_step = float(np.max(np.abs(d[:-1])))
            if not accepted:
                self._lu = None
                chord_step = None
                if fresh and self._converged(rx, rp, target):
                    estimate = 0.0        # Newton's own step no better than x, at its noise: x it is
                if fresh:
                    eps = self._raise(eps, target, iteration)
                continue
            x, p, rx, rp, gv, merit, estimate = xt, pt, rxt, rpt, gvt, merit_t, reached
            if fresh and not feasible:
                # a step from off the volume surface (the rest state, a far warm start) lands
                # near it: put it on it, along the step's own K^-1 g
                restored = self._onto_volume(x, p, b, target, None)
                if restored is not None:
                    x, rx, rp, gv = restored
                    merit = self._merit(rx, rp, target)
            energy = m.energy(x)
            if fresh:
                # Levenberg's shift as a trust region: a whole step lowers it, a step the line
                # search had to cut far raises it for the next factorisation
                if step == 1.0:
                    eps = max(eps * 0.1, EPS_FLOOR)
                elif step < SHORT_STEP:
                    eps *= 10.0
        if self._converged(rx, rp, target) and estimate <= POSITION_TOL * self.length:
            return Equilibrium(self._unturned(x), p, m.volume(x), self.max_iterations, tangent)
        raise _stalled(f"Newton did not converge at volume {target:.6g} in {self.max_iterations} iterations",
                       x, p, rx.reshape(-1, 3))

    def _chord_kept(self, rxt, merit, merit_t, step, last_step, downhill):
        """Is a chord step (``step``: (dx, dp) from the kept factorisation, taking the residual
        to ``rxt`` and the merit from ``merit`` to ``merit_t``) kept, and the distance it leaves
        to the equilibrium (an estimate; inf where it gives none), for ``solve``'s test.

        The chord iteration is a fixed-point iteration with an older matrix: near an
        equilibrium it contracts linearly, at the rate rho of the mode the older K misjudges
        most (a slack skin's soft modes, whose stiffness moves most).  Two rates: the
        residual's contraction, and the iterate's, rho = |dx| against the last chord step's.
        Kept while both contract by CHORD_RATE; or, contracting more slowly (< CHORD_LIMIT),
        while the steps still needed at those rates, log(tol / |r_x|) / log(rate) for the
        residual and as many as bring the estimate below POSITION_TOL, cost less than a
        factorisation, its Newton step and the chord steps after it (FACTOR_CHORDS + 1 chord
        steps and as many as that share takes at FRESH_RATE).  The distance left
        after a step contracting at rho is at most rho / (1 - rho) |dx| (the a-posteriori bound
        of a contraction): ``solve`` declares convergence where that is within POSITION_TOL of
        the mesh spacing as well as the residual within its tolerance, so the answer is within
        tolerance of the equilibrium whichever path of steps reached it."""
        length = float(np.max(np.abs(step[:-1])))
        rate = float(np.sqrt(merit_t / merit)) if merit > 0.0 else 0.0       # the residual's
        # the iterate's (the first chord step after a factorisation has no step before it: the
        # residual's rate stands in)
        moved = rate if last_step is None else length / last_step if last_step > 0.0 else np.inf
        if not (downhill and rate < CHORD_LIMIT and moved < CHORD_LIMIT):
            return False, np.inf
        estimate = moved / (1.0 - moved) * length
        if rate <= CHORD_RATE and moved <= CHORD_RATE:
            return True, estimate
        # the steps still needed at these rates, for the residual's share still to go and the
        # distance's, against a factorisation, its Newton step and its own chord steps (those
        # shares at FRESH_RATE)
        left, tolerance = float(np.max(np.abs(rxt))), self.force_tol * self.force_scale
        force = min(1.0, tolerance / left) if left > 0.0 else 1.0
        distance = min(1.0, POSITION_TOL * self.length / estimate) if estimate > 0.0 else 1.0
        needed = max(np.log(force) / np.log(rate) if rate > 0.0 else 0.0, np.log(distance) / np.log(moved))
        return bool(needed <= FACTOR_CHORDS + 1 + np.log(min(force, distance)) / np.log(FRESH_RATE)), estimate

    def _polish(self, x, p, rx, rp, merit, target):
        """One more step from the factorisation at hand, kept if it shrinks the residual: a
        converged state's residual is then about the square of the tolerance, as Newton's
        last step leaves it (two solves of one problem agree far below the tolerance)."""
        if self._lu is None:
            return x, p
        gv0, b, gb = self._border
        a = self._rigid_free(self._lu(rx), x)
        dp = (float(np.dot(gv0, a)) - rp) / gb
        xt = x + ((dp * b - a) * self.free).reshape(-1, 3)
        if not self.membrane.admissible(xt):
            return x, p
        rxt, rpt, _ = self._residual(xt, p + dp, target)
        if self._merit(rxt, rpt, target) < merit and self._converged(rxt, rpt, target):
            return xt, p + dp
        return x, p

    def _line_search(self, x, p, dx, dp, along, target, merit, phi=None, slope=None):
        """Backtracking along (dx, dp): with ``along`` (K^-1 g) each trial is put back on the
        volume surface and kept by Armijo on phi (or, within rounding of phi, by a smaller
        residual); without, kept if the residual merit shrinks.  (accepted, step, trial state)."""
        m = self.membrane
        step = 1.0
        for _ in range(MAX_BACKTRACKS):
            xt, pt = x + step * dx, p + step * dp
            if along is not None:
                back = self._restore(xt, along, target)
                xt = back if back is not None else xt
            if m.admissible(xt):
                rxt, rpt, gvt = self._residual(xt, pt, target)
                merit_t = self._merit(rxt, rpt, target)
                if along is not None:
                    phi_t = m.energy(xt) - p * rpt
                    ok = (phi_t <= phi + ARMIJO * step * slope
                          or (phi_t <= phi + self.energy_noise and merit_t < merit))
                else:
                    ok = merit_t < (1.0 - 1e-4 * step) * merit
                if ok or self._converged(rxt, rpt, target):
                    return True, step, (xt, pt, rxt, rpt, gvt, merit_t)
            step *= 0.5
        return False, step, None

    def _raise(self, eps: float, target: float, iteration: int) -> float:
        """The Levenberg shift after a refused step: a hundred times more (a failure past 1e3)."""
        self._lu = None
        eps *= 100.0
        if eps > 1e3:
            raise SolveError(f"no descent at volume {target:.6g} after {iteration} iterations")
        return eps

    def press(self, state: Equilibrium, before: tuple[Finger, ...], fingers: tuple[Finger, ...],
              volume: float, keep: bool = False) -> Equilibrium:
        """Equilibrium with ``fingers`` pressed into the skin and the gas at ``volume``, from
        ``state`` (solved with the fingers at ``before``, paired one to one; ``state.held`` says
        which vertices they hold, None: none yet).

        The gas keeps the amount it is given (the gauge pressure is small beside the
        atmosphere's, so the gas is as good as incompressible) and the pressure comes out.
        The fingers move in continuation steps of at most CONTACT_STEP mesh spacings, the
        volume along with them (geometrically); at each step the held vertices move with
        their finger, then the active-set rounds of the module docstring settle the contact.
        The result's vertices are on or outside every finger.  ``keep``: go on from the
        factorisation at hand (the caller has made it the one ``state`` was solved with,
        :meth:`resume`); otherwise the press starts afresh.
        """
        if len(before) != len(fingers):
            raise ValueError("press: before and fingers must pair one to one")
        moves = [np.linalg.norm(b.centre - f.centre) + abs(b.radius - f.radius) for b, f in zip(before, fingers)]
        steps = max(1, int(np.ceil(max(moves, default=0.0) / (CONTACT_STEP * self.length))),
                    int(np.ceil(abs(np.log(volume / state.volume)) / np.log1p(MAX_VOLUME_STEP))))
        held = np.full(len(state.x), -1) if state.held is None else state.held.copy()
        peeled = held == PEELED                          # let go by a finger in the last step
        held[peeled] = -1
        x, p, iterations = state.x, state.pressure, 0
        if not keep:
            self._lu = None              # afresh: a frame's press is a pure function of its arguments
        start_volume = state.volume
        t, h = 0.0, 1.0 / steps
        with one_blas_thread():
            while t < 1.0:
                h = min(h, 1.0 - t)
                last, now = between(before, fingers, t), between(before, fingers, t + h)
                moved = x.copy()
                for i, (a, b) in enumerate(zip(last, now)):
                    on = held == i                       # carried along, kept on the ball
                    moved[on] = b.centre + (moved[on] - a.centre) * (b.radius / a.radius)
                # skin the fingers swept over in this step is caught where the step ends, not
                # where it met them: halve the step while that misplaces it by more than CATCH_DEPTH
                # (skin peeled off a finger in the last step is not swept: it lies on the finger
                # and is put back on it, not caught, ``_settle``)
                free = (held < 0) & ~self.pinned & ~peeled
                swept = max((np.max(f.radius - np.linalg.norm(moved[free] - f.centre, axis=1), initial=0.0)
                             for f in now), default=0.0)
                if swept > CATCH_DEPTH * self.length and h * steps > 1.0 / 64:
                    h *= 0.5
                    continue
                target = volume if t + h >= 1.0 else start_volume * (volume / start_volume) ** (t + h)
                state, peeled = self._settle(moved, p, held, now, target, peeled, final=t + h >= 1.0)
                x, p, held = state.x, state.pressure, state.held
                iterations += state.iterations
                t, h = t + h, min(2.0 * h, 1.0 / steps)
        held = state.held.copy()
        held[peeled] = PEELED                            # (the next frame's press reads it)
        return replace(state, iterations=iterations, held=held)

    def _settle(self, x: np.ndarray, p: float, held: np.ndarray, fingers: tuple[Finger, ...],
                volume: float, peeled: np.ndarray | None = None,
                final: bool = True) -> tuple[Equilibrium, np.ndarray]:
        """Equilibrium at ``volume`` with the fingers where they are: the active-set rounds
        (``final``: the press's last step, whose state is polished; the others are its way),
        and the vertices they let go of.

        ``peeled``: the vertices the last step's rounds let go of -- the rim, where the skin
        leaves the finger.  A finger moving on finds them inside it again; caught, its next
        round would let them go again (the finger would pull them), so they are put back on
        its surface free, and caught only if the solve takes them in (a round saved a step)."""
        base = self.free
        iterations = 0
        held = held.copy()
        if peeled is not None and peeled.any():
            x = self._take(x, held.copy(), fingers, self.pinned | ~peeled, 0.0)   # onto the finger, free
        x = self._take(x, held, fingers, self.pinned | (peeled if peeled is not None else False), 0.0)
        released = np.zeros(len(x), dtype=bool)
        try:
            for _ in range(MAX_CONTACT_ROUNDS):
                # the last factorisation stays (modified Newton): held vertices differ from it
                # in a few rows, the chord steps are masked, and a poor one refactorises
                self.free = base * np.repeat(held < 0, 3)
                solved = self.solve(x, p, volume, polish=final)
                x, p = solved.x, solved.pressure
                iterations += solved.iterations
                pulled = self._pulled(x, p, held, fingers)
                before = held.copy()
                x = self._take(x, held, fingers, self.pinned, 1e-9)
                if not pulled.any() and np.array_equal(before, held):
                    return Equilibrium(x, p, self.membrane.volume(x), iterations, held=held), released & (held < 0)
                held[pulled] = -1
                released |= pulled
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

    def advance(self, state: Equilibrium, target: float, start: tuple | None = None,
                tangent: bool = True) -> Equilibrium:
        """From a solved state to volume ``target``, in continuation substeps.

        Each substep changes the volume by at most MAX_VOLUME_STEP (relative) and
        starts from the best of the warm starts of ``_predictors``.  ``start``: (x, p), a
        guess at the equilibrium at ``target`` itself (the same balloon solved on a coarser
        mesh, ``balloon.py``), solved from at once; the continuation only if that fails.
        ``tangent``: after a solve from ``start``, make the result's tangent (and the kept
        factorisation) at its equilibrium (``_refreshed``); False where the result is itself
        only a start (the coarse twin's).
        """
        if abs(target - state.volume) <= VOLUME_TOL * target:
            return state
        with one_blas_thread():                    # (linear.py)
            if state.refresh is not None:
                state = self.refreshed(state)
            if start is not None and self.membrane.admissible(start[0]):
                try:
                    solved = self.solve(start[0], start[1], target)
                except SolveError:
                    self._lu = None
                else:
                    # (the rest state stays in the past: the next frame's polynomial warm start
                    # runs through it, as after the continuation)
                    if tangent:
                        solved = self._owe_refresh(solved, target)
                    return replace(solved, past=((state.volume, state.x, state.pressure),) + state.past[:PREDICTOR_ORDER - 1])
            return self._advance(state, target)

    def _owe_refresh(self, solved: Equilibrium, target: float) -> Equilibrium:
        """``solved`` owing its refresh (``_refreshed``): what it needs is kept here and in the
        state (``Equilibrium.refresh``), the factorisation is made by the next solve from it."""
        refresh = Refresh(self._warm.eps if self._warm is not None else EPS_START, target,
                          self.factoriser.held, self.factoriser.indefinite)
        self._pending, self._fallback = (solved.x, refresh), None
        return replace(solved, refresh=refresh)

    def refreshed(self, state: Equilibrium) -> Equilibrium:
        """``state`` with the refresh it owes made (``_refreshed``): its tangent at its own
        state, and, where this solver returned it (or resumed from it), that factorisation kept
        for the chord steps to come.  Another solver's state gets its tangent from a solver of
        its own (the same bits as the solver that owes it would make) and this one keeps what
        it has."""
        if state.refresh is None:
            return state
        pending = self._pending
        own = (pending is not None and np.array_equal(pending[0], state.x)
               and _same_refresh(pending[1], state.refresh))
        if not own:
            helper = VolumeSolver(self.membrane, self.pinned, force_tol=self.force_tol,
                                  max_iterations=self.max_iterations, linear=self.factoriser.backend,
                                  min_volume_step=self.min_volume_step)
            helper.resume(None, state)
            return helper.refreshed(state)
        self._pending, fallback = None, self._fallback
        self._fallback = None
        with one_blas_thread():
            done = self._refreshed(state, state.refresh.eps, state.refresh.target)
            if done is None:
                if self._lu is None and fallback is not None:
                    self.resume(fallback)          # (resumed from a store: the solve's own, as it kept it)
                return replace(state, refresh=None)
        return done

    def _refreshed(self, solved: Equilibrium, eps: float, target: float) -> Equilibrium | None:
        """``solved`` with its tangent dx/dV* = K^-1 g / (g . K^-1 g) from K at its own state, and
        that factorisation kept (the next frame's chord steps reuse it); None where K has no
        L L^T there (the tangent and the factorisation kept stay the solve's).

        A solve from a far start (the coarse twin's, ``balloon.py``) makes its one factorisation
        at that start and converges on chord steps, so the tangent it returns is the start's.
        The next frame's warm starts were then both poor: the tangent one (merit 0.011 at frame 3
        of specs/membrane.yaml, 1e-4 from a tangent at the equilibrium) and the polynomial through
        the rest state, whose K is indefinite along the balloon's tilt about its neck (a pair of
        eigenvalues -1e-6 of the Levenberg scale, +1e-6 at the equilibrium): its L L^T failed
        and the tangent start took two factorisations more.  One factorisation here (where the
        solve converged; L L^T only, else the tangent stays the start's) spares those two
        (bench/solver.py).  It is owed, not made, when the solve returns (``_owe_refresh``): the
        next solve from the state makes it first thing, with the same bits as if it had been
        made then, and a frame rendered alone (or a scrub to it) never pays it."""
        factor = self._factor(solved.x, solved.pressure, eps, definite_only=True)
        if factor is None:
            return None
        _, _, gv = self._residual(solved.x, solved.pressure, target)
        b = self._rigid_free(factor(gv), solved.x)
        gb = float(np.dot(gv, b))
        if gb == 0.0 or not np.isfinite(gb):
            return None
        self._keep(factor, (gv, b, gb), solved.x, solved.pressure, eps, target)
        return replace(solved, tangent=(b / gb).reshape(-1, 3), refresh=None)

    def _advance(self, state: Equilibrium, target: float) -> Equilibrium:
        """Continuation in volume with adaptive steps: at most MAX_VOLUME_STEP (relative) each;
        a step whose solve fails is halved (down to min_volume_step, MIN_VOLUME_STEP unless told), and
        after a success the next one may double again."""
        start = state.volume
        total = np.log(target / start)
        if total == 0.0:
            return state
        h = 1.0 / np.ceil(abs(total) / np.log1p(MAX_VOLUME_STEP))   # share of the way (in log volume)
        h_max = h
        done, iterations = 0.0, 0
        while done < 1.0:
            h = min(h, 1.0 - done)
            v = target if done + h >= 1.0 else float(start * np.exp(total * (done + h)))
            past = ((state.volume, state.x, state.pressure),) + state.past[:PREDICTOR_ORDER - 1]
            try:
                solved = self._substep(state, v)
            except SolveError as err:
                self._lu = None
                # a Gent skin at its lock gains nothing from smaller steps: say so at once
                locked = lock_share(self.membrane, state.x) > LOCK_SHARE
                if locked or h * abs(total) <= np.log1p(self.min_volume_step):
                    err.reached = replace(state, past=past)        # the last state solved
                    raise
                h *= 0.5
                continue
            iterations += solved.iterations
            state = replace(solved, past=past)
            done += h
            h = min(2.0 * h, h_max)
        return replace(state, iterations=iterations)

    def _substep(self, state: Equilibrium, target: float) -> Equilibrium:
        """One continuation step, from the best of the warm starts (smallest residual)."""
        m = self.membrane
        starts = []
        predicted = list(self._predictors(state, target))
        # the first (the polynomial, usually the best) weighed last: the membrane keeps the last
        # state's energy terms, so the solve from it does not make them again (same choice: the
        # order of the predictors still breaks ties)
        for index in reversed(range(len(predicted))):
            guess, p, fitted = predicted[index]
            # the held vertices stay where they are held: a solve never moves them (its steps are
            # zero there), so a start that did would carry its extrapolation's error on to every
            # state after it (the deflate of tests/fixtures/physics/deflate.yaml: 2e-5 m by frame 12)
            guess = np.where(self.pinned[:, None], state.x, guess)
            if m.admissible(guess):
                rx, rp, gv = self._residual(guess, p, target)
                if fitted:
                    # the pressure that best balances the start's own elastic forces (least
                    # squares: p + r_x . g / g . g), for the one extrapolated with it
                    shift = float(np.dot(rx, gv) / np.dot(gv, gv))
                    rx, p = rx - shift * gv, p + shift
                starts.append((self._merit(rx, rp, target), index, guess, p))
        starts.append((np.inf, len(predicted), state.x, state.pressure))
        starts.sort(key=lambda start: start[:2])
        tried = starts[:MAX_STARTS]
        refused = []                 # probed starts whose K was not positive definite
        for k, (_, _, guess, p) in enumerate(tried):
            last = k == len(tried) - 1
            try:
                # all but the last start are probed: a warm start extrapolated into a state whose
                # K is not positive definite (several negative eigenvalues, before the peak) costs
                # an L D L^T three times an L L^T; the next start usually does not
                return self.solve(guess, p, target, probe=not last)
            except NotDefinite:
                refused.append((guess, p))
            except SolveError:
                if last and not refused:
                    raise
            self._lu = None                      # and try the next warm start afresh
        for k, (guess, p) in enumerate(refused):  # ... then the refused ones, L D L^T and all
            try:
                return self.solve(guess, p, target)
            except SolveError:
                if k == len(refused) - 1:
                    raise
                self._lu = None

    def _predictors(self, state: Equilibrium, target: float):
        """Warm starts (x, p, fitted) for ``target``: the polynomial in volume through this state
        and the ones before it (Lagrange; error O(dV^(k+1)) for k past states; the rest state
        left out where two loaded states remain), the tangent
        predictor, and from the rest state a uniform push along the vertex normals.

        ``fitted``: the start's pressure is to be fitted to its forces (``_substep``).  The
        polynomial's, where the pressure still rises steeply (``_rising``): the pressure
        extrapolated with the shape overshoots where it levels off, and the kept or new K
        made with it is the worse model (frames 3-16 of specs/membrane.yaml: 6 -> 5
        factorisations).  Not near the pressure peak: the fitted pressure is nearer the true
        one, where K stops being definite, so the probe fails and the next start is far worse
        (fitted there, a 16 x 10 ball blown to 4 times its volume, tests/test_physics_downstream.py,
        took 12 -> 54 iterations at frame 3).  Not the tangent's (fitted, a sphere held at a pole,
        tests/test_physics.py's reuse test, took 11 -> 25 factorisations), nor the push's, whose
        even swelling is no balloon's shape (its fitted pressure makes K indefinite)."""
        dv = target - state.volume
        if state.past:
            points = ((state.volume, state.x, state.pressure),)
            # (a flow may come back to a volume it passed): states closer than the smallest
            # continuation step are one state to the polynomial -- two solves of one volume differ
            # by their tolerances, 1e-10 relative, and through both the weights were 3e9
            for past in state.past:
                if all(abs(past[0] - v) > MIN_VOLUME_STEP * abs(v) for v, _, _ in points):
                    points += (past,)
            # the rest state (pressure 0: its stress-free shape) only while there are not two
            # loaded states: the path bends hardest leaving it, and a polynomial through it
            # carries that bend on (frame 4 of specs/membrane.yaml, through frames 3, 2 and the
            # rest state: merit 9.7e-3 and its first chord step uphill; through frames 3 and 2:
            # 5.7e-4, its first chord steps downhill and frame 5's refactorisation spared -- frame 4
            # still refactorises, where a later chord step on frame 2's factor stops contracting)
            loaded = tuple(point for point in points if point[2] != 0.0)
            if len(loaded) >= 2:
                points = loaded
            yield self._polynomial(points, target) + (self._rising(state),)
        if state.tangent is not None:
            yield state.x + dv * state.tangent, state.pressure, False
        else:
            gv = self.membrane.volume_gradient(state.x) * self.free.reshape(-1, 3)
            normals = gv / np.maximum(np.linalg.norm(gv, axis=1, keepdims=True), 1e-300)
            yield state.x + normals * (dv / float(np.sum(gv * normals))), state.pressure, False

    @staticmethod
    def _polynomial(points: tuple, target: float) -> tuple[np.ndarray, float]:
        """The Lagrange polynomial in volume through ``points`` ((V, x, p) each) at ``target``:
        its shape and pressure."""
        volumes = [v for v, _, _ in points]
        weights = [np.prod([(target - vj) / (vi - vj) for j, vj in enumerate(volumes) if j != i])
                   for i, vi in enumerate(volumes)]
        return (sum(w * xi for w, (_, xi, _) in zip(weights, points)),
                float(sum(w * pi for w, (_, _, pi) in zip(weights, points))))

    @staticmethod
    def _rising(state: Equilibrium) -> bool:
        """Does the pressure still rise steeply at ``state``: d ln p / d ln V > FIT_SLOPE from the
        newest state before it (a balloon's is about 4 early in the blowing, 0.1 near its peak)?"""
        if not state.past:
            return False
        volume, _, pressure = state.past[0]
        if pressure <= 0.0 or state.pressure <= 0.0 or volume == state.volume:
            return False
        return np.log(state.pressure / pressure) / np.log(state.volume / volume) > FIT_SLOPE
