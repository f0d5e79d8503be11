"""Equilibrium of one membrane holding its gas in several sealed chambers.

A twisted modelling balloon (``physics/twisting.py``) is one skin whose gas the
twists have shut into chambers, each with its own amount of gas.  The skin's
equilibrium minimises the elastic energy E(x) (plus any further energies: the
contact barrier) subject to one volume constraint per chamber, V_k(x) = V_k*,
whose Lagrange multipliers are the chambers' gauge pressures p_k:

    r_x = dE/dx - sum_k p_k dV_k/dx = 0,        h_k = V_k(x) - V_k* = 0.

Newton on (x, p) with the sparse Lagrangian Hessian K = d2E - sum_k p_k d2V_k
(each face's volume Hessian weighted by its own chamber's pressure), the k
constraints forming a border of k columns G = [dV_1 .. dV_k] eliminated through
solves with K (a Schur complement of size k):

    K a = r_x,   K B = G,   (H^T B) dp = H^T a - h,   dx = -a + B dp,

where H holds the constraints' gradients (= G for volume constraints).  A
constraint may instead prescribe another scalar of the skin (``Control``): the
radius of one ring, which carries the solve through the snap of a bulge forming
in a long tube, where the volume turns back along the path while the bulge's
radius keeps growing (displacement control, Riks).  With k = 1 and volume
constraints this is ``solver.py``'s bordered Newton; the border of k columns is
its generalisation.

Kinematics the twists need, in the full vertex numbering of the skin's grid:

* ``pinned`` vertices take the positions they are given (the hand holding the
  neck, a ring being pinched by the fingers, joints being brought together);
* ``merged`` vertices follow another one (``rep``) at a given offset, x_i = x_rep + o_i:
  a ring twisted shut is one point (offsets 0), every vertex of it the same
  unknown; a ring being pinched keeps the shape the fingers give it and moves
  as one (offsets from its first vertex).  The elements that a merge into one
  point collapses (two corners on the shut ring) carry no energy and are left
  out (the rubber gathered into the twist); the others are assembled onto the
  representatives' dofs (K_reduced = P^T K P, P the 0/1 map of the merge: the
  offsets are constant, so they change neither the Hessian nor the reduction).

Elements not in biaxial tension get their Hessian projected onto its positive
part (projected Newton, as ``membrane.py``), a Levenberg term eps*D removes the
zero-energy motions (a bubble turning freely about its joint), and each step is
globalised by a backtracking line search on the scaled residual norm, limited by
any energy's largest safe step (continuous collision detection of a contact).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from ..geometry.surface import cross3
from .laws import Law
from .linear import merged_entries, one_blas_thread
from .membrane import Membrane, _Pattern, positive_part
from .ordering import dof_order, nested_dissection
from .solver import FORCE_TOL, VOLUME_TOL, SolveError
from ..lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)

MAX_ITERATIONS = 80
#: elements whose smaller principal stretch is below this are slack (their Hessian projected)
SLACK_STRETCH = 1.0 + 1e-3
#: SuperLU threshold pivoting (the exact Lagrangian Hessian is indefinite)
PIVOT = 0.1
#: the relaxation (ChamberSolver._relax): its first proximal stiffness (times the Levenberg scale
#: D, a vertex's share of the skin's stiffness), how it eases after a converged step and stiffens
#: after a failed one, where it ends, its bounds in steps and in stiffness, and the Newton
#: iterations each step may take.  (It eased by 0.3, 0.09 after a step of three iterations: the
#: settling test's tube, blown through its bulge's snap (tests/test_twisting.py ``standing``, frame 2),
#: then ran 20 times over one cycle -- 0.09 too far, 12 iterations failed, 10 times as stiff -- for
#: a net 0.9, 324 of the frame's 688 Newton steps failed; easing by 0.5 (0.25) it takes 539, to the
#: same equilibria within 1e-8 spacings over the test's 36 frames)
RELAX_START = 1.0
RELAX_EASE = 0.5
RELAX_STIFFEN = 10.0
RELAX_END = 1e-4
RELAX_MAX = 1e6
RELAX_STEPS = 60
RELAX_ITERATIONS = 12
#: a brisk Newton (ChamberSolver._newton) gives up after this many halvings without descent, or
#: after two steps running cut below this share
BRISK_BACKTRACKS = 8
BRISK_STEP = 1.0 / 16


class Term(Protocol):
    """A further energy of the positions x (n, 3): value, gradient (n, 3), Hessian (3n, 3n),
    and the largest fraction of a step dx it allows (1: any)."""

    def value(self, x: np.ndarray) -> float: ...
    def gradient(self, x: np.ndarray) -> np.ndarray: ...
    def hessian(self, x: np.ndarray) -> sp.spmatrix: ...
    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float: ...


@dataclass(frozen=True)
class Control:
    """A scalar of the skin prescribed instead of a chamber's volume: g(x) = target.

    g(x) -> float and its gradient (n, 3); ``scale`` makes the residual dimensionless."""

    value: Callable[[np.ndarray], float]
    gradient: Callable[[np.ndarray], np.ndarray]
    target: float
    scale: float


def ring_radius(ring: np.ndarray) -> Callable[[np.ndarray], float]:
    """g(x) = the mean distance of the ring's vertices from their centroid."""
    def value(x: np.ndarray) -> float:
        p = x[ring]
        return float(np.mean(np.linalg.norm(p - p.mean(axis=0), axis=1)))
    return value


def ring_radius_gradient(ring: np.ndarray, n: int) -> Callable[[np.ndarray], np.ndarray]:
    """dg/dx of :func:`ring_radius` (the centroid's own motion cancels: sum of unit vectors / k)."""
    def gradient(x: np.ndarray) -> np.ndarray:
        p = x[ring]
        d = p - p.mean(axis=0)
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        u -= u.mean(axis=0)
        out = np.zeros((n, 3))
        out[ring] = u / len(ring)
        return out
    return gradient


@dataclass(frozen=True)
class Topology:
    """Which vertices are one (merged), which faces carry energy, and their chambers.

    rep:      (n,) int — the vertex each vertex follows (itself unless merged)
    faces:    (m, 3) int — the faces that carry energy (none collapsed by a merge), full numbering
    chamber:  (m,) int — the chamber of each face (0 .. k-1)
    caps:     ((ring (A,) int, chamber), ...) — open rings closing two chambers: a fan from the
              ring's centroid over its edges closes ``chamber`` (outward for the fan
              (centroid, ring[j], ring[j + 1])) and, reversed, ``chamber + 1``
    """

    rep: np.ndarray
    faces: np.ndarray
    chamber: np.ndarray
    n_chambers: int
    caps: tuple = ()

    @property
    def merged(self) -> np.ndarray:
        """(n,) bool: vertices that follow another."""
        return self.rep != np.arange(len(self.rep))


@dataclass(frozen=True)
class State:
    """One solved state: positions (n, 3) (merged vertices at their representative's),
    the chambers' pressures and volumes (k,), the iterations it took."""

    x: np.ndarray
    pressures: np.ndarray
    volumes: np.ndarray
    iterations: int = 0


class ChamberMembrane:
    """A membrane on a :class:`Topology`: energy, forces, Newton matrix, chamber volumes."""

    def __init__(self, rest: np.ndarray, thickness: np.ndarray, law: Law, topology: Topology,
                 order: np.ndarray):
        self.topology = topology
        self.n = len(rest)
        self.membrane = Membrane(rest, topology.faces, thickness, law)
        self.rep = topology.rep
        faces = topology.faces
        self.dofs = (3 * self.rep[faces][:, :, None] + np.arange(3)).reshape(-1, 9)    # (m, 9), merged
        self._rows = np.repeat(self.dofs, 9, axis=1).ravel()
        self._cols = np.tile(self.dofs, (1, 9)).ravel()
        self.order = order                                  # (3n,) dof elimination order
        self._gradients: tuple | None = None
        self._any_merged = bool(topology.merged.any())

    def sync(self, x: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
        """x with every merged vertex at its representative (plus its offset, (n, 3), if given)."""
        return x[self.rep] if offsets is None else x[self.rep] + offsets

    def reduce(self, g: np.ndarray) -> np.ndarray:
        """Per-vertex vectors (n, 3) summed onto the representatives (merged rows 0)."""
        if not self._any_merged:
            return g
        return np.stack([np.bincount(self.rep, g[:, i], minlength=self.n) for i in range(3)], axis=1)

    def volumes(self, x: np.ndarray) -> np.ndarray:
        """(k,) the chambers' volumes (each chamber's faces, and the caps of its open rings)."""
        a, b, c = (x[self.topology.faces[:, i]] for i in range(3))
        per_face = np.einsum("mi,mi->m", a, cross3(b, c)) / 6.0
        out = np.bincount(self.topology.chamber, per_face, minlength=self.topology.n_chambers)
        for ring, k in self.topology.caps:
            r = x[ring]
            cap = float(np.einsum("i,ji->", r.mean(axis=0), np.cross(r, np.roll(r, -1, axis=0)))) / 6.0
            out[k] += cap
            out[k + 1] -= cap
        return out

    def volume_gradients(self, x: np.ndarray) -> np.ndarray:
        """(k, n, 3): dV_k/dx, reduced onto the representatives (memoised for the last x)."""
        if self._gradients is not None and self._gradients[0] is x:
            return self._gradients[1]
        faces = self.topology.faces
        a, b, c = (x[faces[:, i]] for i in range(3))
        corner = np.stack([cross3(b, c), cross3(c, a), cross3(a, b)], axis=1) / 6.0   # (m, 3, 3)
        k_of = np.repeat(self.topology.chamber, 3)
        slot = (k_of * self.n + self.rep[faces].ravel())                             # (3m,)
        size = self.topology.n_chambers * self.n
        flat = corner.reshape(-1, 3)
        out = np.stack([np.bincount(slot, flat[:, i], minlength=size) for i in range(3)], axis=1)
        out = out.reshape(self.topology.n_chambers, self.n, 3)
        for ring, k in self.topology.caps:
            # cap = sum_j o . (r_j x r_j+1) / 6, o the centroid: d/dr_j = (r_j+1 x o + o x r_j-1
            # + sum_i r_i x r_i+1 / A) / 6
            r = x[ring]
            o = r.mean(axis=0)
            after, before = np.roll(r, -1, axis=0), np.roll(r, 1, axis=0)
            g = (np.cross(after, o) + np.cross(o, before) + np.cross(r, after).sum(axis=0) / len(r)) / 6.0
            np.add.at(out[k], self.rep[ring], g)
            np.add.at(out[k + 1], self.rep[ring], -g)
        self._gradients = (x, out)
        return out

    def energy_gradient(self, x: np.ndarray) -> np.ndarray:
        return self.reduce(self.membrane.energy_gradient(x))

    @functools.cached_property
    def pattern(self) -> _Pattern:
        """The element blocks' sparsity on the merged dofs in the solve order (``membrane.py``'s),
        found at the first matrix and kept for every Newton step after: each entry summed in the
        order scipy's COO -> CSR conversion summed it when every step made its matrix so (the
        same matrices, to the bit)."""
        return _Pattern(self.dofs, self.order, _coo_summing_order(self._rows, self._cols, 3 * self.n))

    def newton_matrix(self, x: np.ndarray, pressures: np.ndarray, free: np.ndarray, shift: np.ndarray,
                      project: bool = False, extra: tuple = ()) -> sp.csc_matrix:
        """d2(E - sum p_k V_k) (+ each of ``extra``, (3n, 3n) in the merged dofs: the further terms') in
        the solve order (row/column k is dof order[k]), the rows and columns of the held dofs
        (free == 0) the identity's, ``shift`` (3n,) on the free diagonal, no zero entries kept;
        ``project``: slack elements' Hessians projected onto their positive part."""
        m = self.membrane
        blocks = m.element_hessians(x)
        slack = np.flatnonzero(m.principal_stretches(x)[:, 1] < SLACK_STRETCH) if project else []
        if len(slack):
            blocks[slack] = positive_part(blocks[slack])      # (the elastic blocks alone: 6 x 6)
        blocks -= pressures[self.topology.chamber][:, None, None] * m.element_volume_hessians(x)
        if extra:
            return self._with_terms(self.pattern.matrix(blocks, csc=True).data, extra, free, shift)
        k = self.pattern.matrix(blocks, free, shift, csc=True).copy()     # (its index arrays are the pattern's)
        k.eliminate_zeros()
        return k

    @functools.cached_property
    def _keys(self) -> tuple[np.ndarray, np.ndarray]:
        """(the pattern's entries as keys column * 3n + row, ascending: its CSC order; each dof's
        place in the solve order)."""
        p = self.pattern
        position = np.empty(p.n, dtype=np.int64)
        position[self.order] = np.arange(p.n)
        return np.repeat(np.arange(p.n, dtype=np.int64), np.diff(p.indptr)) * p.n + p.indices, position

    def _with_terms(self, data: np.ndarray, extra: tuple, free: np.ndarray, shift: np.ndarray) -> sp.csc_matrix:
        """The element sums ``data`` (the pattern's CSC entries) plus each term of ``extra`` in turn
        (its entries where the pattern has none), the held rows and columns zeroed, then the
        diagonal ((1 - free) + shift) added, in the solve order, zeros dropped: the additions
        scipy's sparse sums (A + B, D A D + diag) made in turn, on the arrays (their pattern
        changes with the contacts)."""
        n = 3 * self.n
        keys, position = self._keys
        for term in extra:
            t = term.tocoo()                                  # (one entry a place: a summed matrix)
            at_keys = position[t.col] * n + position[t.row]
            by_key = np.argsort(at_keys)
            at_keys, values = at_keys[by_key], t.data[by_key]
            keys, data = merged_entries(keys, data, at_keys, values)
        rows, cols = keys % n, keys // n
        kept = free[self.order]
        data *= kept[rows] * kept[cols]
        diagonal = np.flatnonzero(rows == cols)
        data[diagonal] += ((1.0 - free) + shift)[self.order][rows[diagonal]]
        nonzero = data != 0.0
        return sp.csc_matrix((data[nonzero], rows[nonzero].astype(np.int32),
                              np.searchsorted(cols[nonzero], np.arange(n + 1)).astype(np.int32)), shape=(n, n))


class ChamberSolver:
    """Newton on (x, p) for a :class:`ChamberMembrane` (module docstring).

    pinned: (n,) bool — vertices held where they are given (merged vertices are held by
    their representative and need not be listed)."""

    def __init__(self, body: ChamberMembrane, pinned: np.ndarray, terms: tuple[Term, ...] = (), *,
                 force_tol: float = FORCE_TOL, max_iterations: int = MAX_ITERATIONS):
        self.body = body
        self.offsets: np.ndarray | None = None         # (n, 3): merged vertices' offsets, or None
        self.terms = terms
        self.force_tol, self.max_iterations = force_tol, max_iterations
        n = body.n
        held = np.asarray(pinned, dtype=bool) | body.topology.merged
        self.free = np.repeat(~held, 3).astype(np.float64)
        m = body.membrane
        edges = m.rest[m.faces[:, 1]] - m.rest[m.faces[:, 0]]
        self.length = float(np.mean(np.linalg.norm(edges, axis=1)))
        thickness = m.weight / m.rest_area
        self.force_scale = m.law.mu * float(np.mean(thickness)) * self.length
        vertex_weight = np.bincount(body.rep[m.faces].ravel(), np.repeat(m.weight, 3), minlength=n) / 3.0
        self.diag = np.repeat(m.law.mu * vertex_weight / self.length ** 2, 3)
        self.factorisations = 0

    # --- residuals ------------------------------------------------------------

    def _forces(self, x: np.ndarray, p: np.ndarray, anchor: np.ndarray | None = None, c: float = 0.0):
        """(r_x (3n,), G (3n, k)) at x: the reduced, masked residual and volume gradients; with an
        ``anchor`` the proximal term c D (x - anchor) is part of the residual."""
        g = self.body.energy_gradient(x)
        for term in self.terms:
            g = g + self.body.reduce(term.gradient(x))
        gv = self.body.volume_gradients(x).reshape(len(p), -1) * self.free
        r = g.ravel() * self.free - gv.T @ p
        if anchor is not None:
            r = r + c * self.diag * self.free * (x - anchor).ravel()
        return r, gv.T

    def _constraints(self, x: np.ndarray, targets: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(h (k,), H (3n, k), scales (k,)): each chamber's volume or its control."""
        volumes = self.body.volumes(x)
        gv = None
        h, scales, columns = np.empty(len(targets)), np.empty(len(targets)), []
        for k, target in enumerate(targets):
            if isinstance(target, Control):
                h[k], scales[k] = target.value(x) - target.target, target.scale
                columns.append(self.body.reduce(target.gradient(x)).ravel() * self.free)
            else:
                if gv is None:
                    gv = self.body.volume_gradients(x).reshape(len(targets), -1) * self.free
                h[k], scales[k] = volumes[k] - target, target
                columns.append(gv[k])
        return h, np.stack(columns, axis=1), scales

    def _merit(self, rx: np.ndarray, h: np.ndarray, scales: np.ndarray) -> float:
        return float(np.dot(rx, rx) / self.force_scale ** 2 + np.sum((h / scales) ** 2))

    def _converged(self, rx: np.ndarray, h: np.ndarray, scales: np.ndarray, force_tol: float | None = None) -> bool:
        tol = self.force_tol if force_tol is None else force_tol
        return bool(np.max(np.abs(rx)) <= tol * self.force_scale
                    and np.all(np.abs(h) <= VOLUME_TOL * scales))

    def _factor(self, x: np.ndarray, p: np.ndarray, shift: float, project: bool):
        """A solver for the Newton matrix with ``shift`` D on the free diagonal."""
        body = self.body
        extra = tuple(_reduced(term.hessian(x), body.rep) for term in self.terms)
        f = self.free
        k = body.newton_matrix(x, p, f, shift * self.diag * f, project, extra)
        order = body.order
        from scipy.sparse.linalg import splu   # here: a command that only reads states does not import it
        lu = splu(k, permc_spec="NATURAL", diag_pivot_thresh=PIVOT, options={"SymmetricMode": True})
        self.factorisations += 1

        def solve(rhs: np.ndarray) -> np.ndarray:
            out = np.empty_like(rhs)
            out[order] = lu.solve(np.ascontiguousarray(rhs[order]))
            return out
        return solve

    # --- Newton ---------------------------------------------------------------

    def solve(self, x: np.ndarray, p: np.ndarray, targets: tuple, offsets: np.ndarray | None = None) -> State:
        """The equilibrium with each chamber at its target (a volume, or a :class:`Control`),
        from (x, p); pinned vertices stay where x has them, merged ones at their representative
        plus ``offsets`` ((n, 3); None: zero).

        Newton first; where it does not converge (a snap: the state it started from has no
        equilibrium near it, or one it cannot tell from a bifurcation), the relaxation of
        :meth:`_relax` carries the skin to the equilibrium it falls into."""
        self.offsets = offsets
        x = self.body.sync(np.array(x, dtype=np.float64), offsets)
        p = np.array(p, dtype=np.float64)
        with one_blas_thread():                  # (linear.py): SuperLU's and the projection's small eigh
            try:
                return self._newton(x, p, targets, offsets, self.max_iterations)
            except SolveError:
                return self._relax(x, p, targets, offsets)

    def _relax(self, x: np.ndarray, p: np.ndarray, targets: tuple, offsets) -> State:
        """Proximal-point relaxation: each step the equilibrium of the energy plus c/2 |x - a|_D^2
        about the last state a (c D a stiffness of the order of the skin's own, so every step's
        Newton matrix is positive on what the constraints leave free); c falls by RELAX_EASE after a
        step that converges and rises by RELAX_STIFFEN after one that does not.  The path is that of
        a heavily damped motion: it runs down into a stable equilibrium, never up to a saddle.
        Ends with a plain Newton solve once c is small."""
        c, iterations = RELAX_START, 0
        for _ in range(RELAX_STEPS):
            try:
                state = self._newton(x, p, targets, offsets, RELAX_ITERATIONS, anchor=x.copy(), c=c)
            except SolveError as err:
                c *= RELAX_STIFFEN
                if c > RELAX_MAX:
                    break
                continue
            iterations += state.iterations
            x, p = state.x, state.pressures
            if c <= RELAX_END:
                try:
                    final = self._newton(x, p, targets, offsets, self.max_iterations)
                    return State(final.x, final.pressures, final.volumes, iterations + final.iterations)
                except SolveError:
                    pass
            # a step that converged at once eases fast (the skin is near its equilibrium)
            c = max(c * (RELAX_EASE ** 2 if state.iterations <= 3 else RELAX_EASE), RELAX_END * RELAX_EASE)
        raise SolveError(f"the relaxation found no equilibrium in {RELAX_STEPS} steps")

    def settle(self, x: np.ndarray, p: np.ndarray, targets: tuple, offsets: np.ndarray | None = None, *,
               steps: int, c: float, move_tol: float, force_tol: float, anchor: np.ndarray | None = None) -> State:
        """Pseudo-dynamics: at most ``steps`` proximal steps from (x, p), each the equilibrium of the
        energy plus c/2 |x - a|_D^2 about the state a before it (the first about ``anchor`` if given,
        x being then a predicted start) (backward Euler of a motion whose
        inertia is c D per pseudo-time step squared, every velocity damped away at once), its
        forces (proximal term included) within ``force_tol`` of the force scale and every chamber's
        volume met (VOLUME_TOL).  Stops early once a step moves no vertex ``move_tol`` mesh
        spacings; a step whose Newton fails is taken again four times as stiff.  Ends where the
        steps leave the skin: where the stiff motions (the rubber's stretch, the gas) have settled
        and the soft ones (a bubble turning on its joint) have moved as far as their forces carried
        them in the time, not necessarily at an equilibrium (there may be none to Newton's
        tolerance where bubbles hang on joints as on hinges)."""
        self.offsets = offsets
        x = self.body.sync(np.array(x, dtype=np.float64), offsets)
        p = np.array(p, dtype=np.float64)
        iterations, taken, stiffness = 0, 0, c
        state = None
        a = x.copy() if anchor is None else self.body.sync(np.array(anchor, dtype=np.float64), offsets)
        with one_blas_thread():                  # (linear.py)
            while taken < steps:
                try:
                    state = self._newton(x, p, targets, offsets, RELAX_ITERATIONS, anchor=a, c=stiffness,
                                         force_tol=force_tol, brisk=True)
                except SolveError:
                    stiffness *= 4.0
                    if stiffness > RELAX_MAX:
                        raise SolveError(f"no pseudo-time step settles (stiffness {stiffness:.3g})") from None
                    continue
                iterations += state.iterations
                taken += 1
                move = float(np.max(np.linalg.norm(state.x - a, axis=1)))
                x, p, a = state.x, state.pressures, state.x.copy()
                stiffness = max(c, stiffness / 4.0)
                if move <= move_tol * self.length:
                    break
        if state is None:                                    # (steps == 0)
            return State(x, p, self.body.volumes(x), 0)
        return State(x, p, state.volumes, iterations)

    def _step(self, x: np.ndarray, p: np.ndarray, rx: np.ndarray, G: np.ndarray, h: np.ndarray,
              H: np.ndarray, shift: float, project: bool) -> tuple[np.ndarray, np.ndarray]:
        """The Newton step (dx (n, 3), dp) at (x, p) for the forces ``rx``, the chambers' volume
        gradients ``G`` and the constraints' residuals ``h`` and gradients ``H``: K + shift D
        factorised (``project``: its projected Hessian), the pressures by the Schur complement
        H^T K^-1 G (least squares where singular)."""
        solve = self._factor(x, p, shift, project)
        sol = solve(np.column_stack([rx, G]))
        a, B = sol[:, 0], sol[:, 1:]
        schur = H.T @ B
        try:
            dp = np.linalg.solve(schur, H.T @ a - h)
        except np.linalg.LinAlgError:
            dp = np.linalg.lstsq(schur, H.T @ a - h, rcond=None)[0]
        return (B @ dp - a).reshape(-1, 3), dp

    def _longest(self, x: np.ndarray, dx: np.ndarray, offsets) -> float:
        """The longest share of the step ``dx`` the terms allow (a barrier's collision-free bound),
        on every vertex's own move (merged ones follow theirs)."""
        if not self.terms:
            return 1.0
        move = self.body.sync(x + dx, offsets) - x
        return min([1.0] + [term.max_step(x, move) for term in self.terms])

    def _newton(self, x: np.ndarray, p: np.ndarray, targets: tuple, offsets, max_iterations: int,
                anchor: np.ndarray | None = None, c: float = 0.0, force_tol: float | None = None,
                brisk: bool = False, least: int = 0) -> State:
        """Newton on (x, p) (module docstring), with the proximal term about ``anchor`` if given,
        to ``force_tol`` (default the solver's); ``brisk``: give up at the first sign of a stall
        (BRISK_BACKTRACKS halvings find no descent, or two steps running are cut below
        BRISK_STEP), for a caller with a cheaper way on (a stiffer pseudo-time step); ``least``: the
        iterations taken even from a start within the tolerance (a settling step must move)."""
        body = self.body
        if not body.membrane.admissible(x):
            # a start past a Gent rubber's limit (a predictor run on too far) has no energy to descend:
            # the caller takes a shorter step (its law is not evaluated there: undefined, not large)
            raise SolveError("the start is past the rubber's stretch limit")
        rx, _ = self._forces(x, p, anchor, c)
        h, H, scales = self._constraints(x, targets)
        merit = self._merit(rx, h, scales)
        eps = 1e-9
        project = False
        short = 0
        for iteration in range(1, max_iterations + 1):
            if iteration > least and self._converged(rx, h, scales, force_tol):
                return State(x, p, body.volumes(x), iteration - 1)
            _, G = self._forces(x, p)
            dx, dp = self._step(x, p, rx, G, h, H, eps + c, project)
            step = self._longest(x, dx, offsets)
            accepted = False
            for _ in range(BRISK_BACKTRACKS if brisk else 30):
                xt, pt = body.sync(x + step * dx, offsets), p + step * dp
                if body.membrane.admissible(xt):
                    rxt, _ = self._forces(xt, pt, anchor, c)
                    ht, Ht, _ = self._constraints(xt, targets)
                    merit_t = self._merit(rxt, ht, scales)
                    if merit_t < (1.0 - 1e-4 * step) * merit or self._converged(rxt, ht, scales, force_tol):
                        accepted = True
                        break
                step *= 0.5
            if not accepted:
                if brisk:
                    raise SolveError(f"no descent after {iteration} iterations")
                if not project:
                    project = True               # the exact Newton step failed: the projected one
                    continue
                eps *= 100.0
                if eps > 1e3:
                    raise SolveError(f"no descent after {iteration} iterations")
                continue
            project = step < 0.25
            short = short + 1 if step < BRISK_STEP else 0
            if brisk and short >= 2:
                raise SolveError(f"Newton stalls after {iteration} iterations")
            x, p, rx, h, H, merit = xt, pt, rxt, ht, Ht, merit_t
            if step == 1.0:
                eps = max(eps * 0.1, 1e-12)
        if self._converged(rx, h, scales, force_tol):
            return State(x, p, body.volumes(x), max_iterations)
        raise SolveError(f"Newton did not converge in {max_iterations} iterations")


def _coo_summing_order(rows: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """The entries (rows, cols) of an (n, n) COO matrix in the order its conversion to CSR sums
    each entry's duplicates: bucketed by row in turn, then each row sorted by column
    (scipy's csr_sort_indices, a std::sort: not stable, but the same moves for the same columns),
    found by converting the entries' numbers."""
    by_row = np.argsort(rows, kind="stable")
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=n))])
    numbered = sp.csr_matrix((by_row.astype(np.float64), cols[by_row], indptr), shape=(n, n))
    numbered.has_sorted_indices = False
    numbered.sort_indices()
    return numbered.data.astype(np.int64)


def _reduced(k: sp.spmatrix, rep: np.ndarray) -> sp.csr_matrix:
    """P^T k P for the merge map ``rep`` (vertex i -> rep[i]) on dofs 3 v + c."""
    k = k.tocoo()
    dof_rep = (3 * rep[:, None] + np.arange(3)).ravel()
    return sp.csr_matrix((k.data, (dof_rep[k.row], dof_rep[k.col])), shape=k.shape)


def grid_order(rest: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(3n,) the dof elimination order of a skin (nested dissection of its rest mesh)."""
    return dof_order(nested_dissection(rest, faces))
