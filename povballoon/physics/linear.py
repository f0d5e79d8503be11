"""Sparse factorisations of the membrane's Newton matrix K = d2E - p d2V (+ a Levenberg shift).

Two back ends, one interface (:class:`Factorisation`: ``solve`` and the count of
negative pivots, the inertia the solver reads):

    cholmod   CHOLMOD (SuiteSparse, through scikit-sparse), METIS-ordered.  Where K is
              positive definite -- a skin in tension before its pressure peak, every
              pressed state with the gas held -- a supernodal Cholesky L L^T.  Past the
              peak of its pressure curve, K of a balloon blown by volume has one negative
              eigenvalue (the blowing mode: under a prescribed pressure the state would run
              away; the prescribed volume holds it), and L L^T stops at a negative pivot;
              then (``schur``, the membrane's statics) a supernodal L L^T of K with a few
              vertices' dofs S held (their rows and columns as the identity) and the
              exact Schur complement C = K_SS - K_SF K_FF^-1 K_FS on them (3 |S| solves,
              a dense 3|S| x 3|S| block): the blowing mode is a swelling of the whole body,
              and held at a vertex where it moves the skin cannot swell that way, so K_FF
              is positive definite, and K's inertia is K_FF's (none negative) plus C's
              (Haynsworth).  The vertices are where the negative curvature lives: the
              direction P^T L^-T e_j of the negative pivot j of one simplicial L D L^T
              (d_j = y^T K y < 0), kept while they serve.  Else that L D L^T itself, which
              has no trouble with an indefinite K and counts its negative pivots, at two to
              three times the cost of L L^T.  Which path K needs is remembered, so a chain
              of frames past the peak does not try plain L L^T every time.  The symbolic
              analysis (ordering, elimination tree) depends only on the mesh, and is done
              once per pattern for each kind (the held dofs keep the pattern: their entries
              are zeroed, not dropped).
    superlu   scipy's SuperLU on the nested-dissection order of ``ordering.py`` (NATURAL,
              symmetric mode): LU, no inertia.  Always available; the reference the bench
              measures CHOLMOD against.

The volume constraint is not in the matrix: the solver borders K with the volume
gradient and eliminates the border through solves with K (a Schur complement, in
``solver.py``), which keeps the factorised matrix sparse.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

from ..lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)


@functools.cache
def _cholmod_module():
    """scikit-sparse's CHOLMOD (over Debian's libsuitesparse-dev), or None; imported at the first
    factorisation (it imports scipy.sparse: a command that only reads states does not)."""
    try:
        from sksparse import cholmod
    except ImportError:                # pragma: no cover - the Makefile installs it
        return None
    return cholmod


@functools.cache
def _blas_controller():
    """threadpoolctl's view of the BLAS libraries loaded, made once (a scan of the process's
    libraries costs 4-7 ms; it was made at every frame), after CHOLMOD's is loaded."""
    from threadpoolctl import ThreadpoolController
    _cholmod_module()
    return ThreadpoolController()


def one_blas_thread():
    """A context in which BLAS runs on one thread: SuperLU's, CHOLMOD's and numpy's small BLAS
    calls gain nothing from threads, and idle threads spinning between them cost as much CPU
    again (bench: 0.60 -> 0.38 CPU-s per frame)."""
    return _blas_controller().limit(limits=1, user_api="blas")


#: a pivot this small against the largest counts as zero in the inertia
NULL_PIVOT = 1e-9

#: the back ends, best first
BACKENDS = ("cholmod", "superlu")
#: vertices held for the Schur path past the pressure peak (their 3 dofs each)
SCHUR_VERTICES = 4


def available() -> tuple[str, ...]:
    return BACKENDS if _cholmod_module() is not None else ("superlu",)


def default_backend() -> str:
    return available()[0]


def key_positions(keys: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each of the sorted ``query`` keys is, or would go, in the sorted ``keys``, and
    whether it is there."""
    at = np.searchsorted(keys, query)
    found = at < len(keys)
    found[found] = keys[at[found]] == query[found]
    return at, found


def merged_entries(ka: np.ndarray, va: np.ndarray, kb: np.ndarray, vb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two sorted sparse entry lists' sum (keys, values; a new values array): a + b where both
    have a key, else the lone value in its place (the dynamics' and the chambers' Newton
    matrices: a varying term's entries into a fixed pattern's)."""
    at, found = key_positions(ka, kb)
    values = va.copy()
    values[at[found]] += vb[found]
    if found.all():
        return ka, values
    new = ~found
    return np.insert(ka, at[new], kb[new]), np.insert(values, at[new], vb[new])


class Factorisation:
    """A factorised K: ``solve(rhs)`` for rhs (n,) or (n, k); ``negative``: the number of its
    negative eigenvalues (Sylvester's law of inertia on the pivots), None if unknown."""

    def __init__(self, solve, negative: int | None, kind: str, held: np.ndarray | None = None):
        self.solve = solve
        self.negative = negative
        self.kind = kind
        self.held = held                # the Schur path's dofs S (None: a plain factorisation)

    def __call__(self, rhs: np.ndarray) -> np.ndarray:
        return self.solve(rhs)


class Factoriser:
    """Factorises the Newton matrices of one membrane (one sparsity pattern) by one back end."""

    def __init__(self, backend: str | None = None, schur: bool = False, small: bool = False):
        self._asked = backend
        self.schur = schur              # an indefinite K by L L^T of K_FF and a Schur complement
        #: ``small``: CHOLMOD's simplicial L D L^T on an AMD order for every matrix, definite or
        #: not (the definite test: every pivot positive).  On the dynamics' ~1000-dof matrices
        #: (specs/drop.yaml's contact frames) 1.9 ms a factorisation and 0.1 ms a solve against
        #: the supernodal L L^T on METIS's order's 3.0 and 0.19, its analysis 0.4 ms for 1.2, the
        #: same verdicts; METIS's supernodes pay off on the statics' larger meshes
        self.small = small
        self._symbolic: dict[str, object] = {}
        self._indefinite = False        # the last K was indefinite (past the pressure peak)
        self._held: np.ndarray | None = None   # the Schur path's dofs S, while they serve

    @functools.cached_property
    def backend(self) -> str:
        """The back end asked for, else the best one here; settled at the first use (looking
        for CHOLMOD imports scipy.sparse, which a membrane that only reads states never needs)."""
        backend = self._asked or default_backend()
        if backend not in available():
            raise ValueError(f"linear solver {backend!r} is not available here (have {', '.join(available())})")
        return backend

    def forget(self) -> None:
        """Drop the symbolic analyses: the next matrix has another sparsity pattern (the
        dynamics' contacts come and go; the statics' pattern never changes)."""
        self._symbolic.clear()

    @property
    def natural_order(self) -> bool:
        """True: the matrix comes in the natural dof order (CHOLMOD orders it itself);
        False: in the membrane's nested-dissection solve order (SuperLU keeps it)."""
        return self.backend == "cholmod"

    def factor(self, matrix: sp.csc_matrix, order: np.ndarray | None = None,
               definite_only: bool = False) -> Factorisation | None:
        """``matrix``: K in the natural dof order (cholmod) or in ``order`` (superlu: row k is
        dof order[k]); the result solves in the natural dof order either way.  None: K has a
        zero pivot (singular to working precision; the solver shifts it and tries again).
        ``definite_only``: None too where CHOLMOD's L L^T fails and K is not known to be past
        the pressure peak (no L D L^T tried: the solver tries another start first)."""
        if self.backend == "superlu":
            return self._superlu(matrix, order)
        if self._indefinite and self._held is not None:
            factor = self._schur(matrix, self._held)
            if factor is not None:
                # kept while it holds, through a K made definite for a step (a raised Levenberg
                # shift) too: plain L L^T would save only the 12 solves, and fail again after
                self._indefinite = factor.negative <= 1
                return factor
            self._held = None            # they no longer hold K_FF definite: L L^T, or find others
        if self.small:
            return self.definite(matrix) if definite_only else self._cholmod(matrix, "simplicial")
        if not self._indefinite:
            factor = self._cholmod(matrix, "supernodal")
            if factor is not None or definite_only:
                return factor
        factor = self._cholmod(matrix, "simplicial", negative_directions=self.schur)
        # one negative eigenvalue is the blowing mode past the peak, there to stay for a while;
        # more are a passing state (a far warm start), after which L L^T is tried again
        self._indefinite = factor is not None and factor.negative == 1
        if self._indefinite and self.schur:
            # the Schur path at once, on the dofs this L D L^T found: every K of the chain past
            # the peak is then solved one way, whichever frame a run started from (``held``)
            held = self._held_dofs(factor.directions)
            schur = self._schur(matrix, held)
            if schur is not None:
                self._held = held
                return schur
        return factor

    @property
    def held(self) -> np.ndarray | None:
        """The Schur path's dofs the next factorisation starts from (None: plain L L^T first)."""
        return self._held if self._indefinite else None

    @property
    def indefinite(self) -> bool:
        """Was the last K indefinite (the next factorisation skips plain L L^T)?"""
        return self._indefinite

    def carry(self, held: np.ndarray | None, indefinite: bool | None = None) -> None:
        """Start from the Schur path on ``held`` (a kept factorisation's ``held``), as the
        factoriser that made it did: the same matrix is then factorised the same way.
        ``indefinite``: that factoriser's :attr:`indefinite` where it is known (None: held is
        not None; True with no ``held``: L D L^T first)."""
        self._held = None if held is None else np.asarray(held, dtype=np.int64)
        self._indefinite = held is not None if indefinite is None else bool(indefinite)

    def expect_indefinite(self, direction: np.ndarray) -> None:
        """The next K is past the pressure peak, its negative curvature about along ``direction``
        ((n,), zero on pinned dofs): start on the Schur path, held at the vertices it moves most
        (no L L^T tried and failed, no L D L^T to find them).  Where they do not hold K_FF
        definite, ``factor`` goes on to L D L^T as it would have."""
        self._held = self._held_dofs(np.asarray(direction, dtype=np.float64)[:, None])
        self._indefinite = True

    @staticmethod
    def _held_dofs(directions: np.ndarray) -> np.ndarray:
        """The dofs of the SCHUR_VERTICES free vertices (dofs 3i..3i+2: the membrane's
        layout) that the negative-curvature ``directions`` ((n, k)) move most."""
        n = directions.shape[0]
        amount = np.linalg.norm(directions.reshape(n // 3, 3, -1), axis=(1, 2))
        held = np.argsort(-amount, kind="stable")[:SCHUR_VERTICES]
        return np.sort((3 * held[:, None] + np.arange(3)).ravel())

    def _schur(self, matrix: sp.csc_matrix, held: np.ndarray) -> Factorisation | None:
        """K solved through L L^T of K with the dofs ``held`` (S) as the identity and the
        Schur complement C on S (module docstring); None where K_FF is not positive definite
        or C is singular."""
        n = matrix.shape[0]
        keep = np.ones(n)
        keep[held] = 0.0
        coo = matrix.tocoo()
        inner = sp.csc_matrix((coo.data * keep[coo.row] * keep[coo.col] + np.where(
            (coo.row == coo.col) & (keep[coo.row] == 0.0), 1.0, 0.0), (coo.row, coo.col)), shape=matrix.shape)
        inner.sort_indices()
        factor = self._cholmod(inner, "supernodal")
        if factor is None:
            return None
        columns = matrix[:, held].toarray()              # (n, s): K_FS over K_SS
        corner = columns[held].copy()                    # K_SS
        columns[held] = 0.0                              # K_FS, zero on S
        z = factor(columns)                              # K_FF^-1 K_FS (zero on S)
        schur = corner - columns.T @ z
        schur = 0.5 * (schur + schur.T)
        w = np.linalg.eigvalsh(schur)
        scale = max(float(np.max(np.abs(matrix.diagonal()))), 1e-300)
        if not np.all(np.isfinite(w)) or np.min(np.abs(w)) <= NULL_PIVOT * 1e-3 * scale:
            return None
        inverse = np.linalg.inv(schur)
        negative = int(np.sum(w < -NULL_PIVOT * scale))

        def solve(rhs: np.ndarray) -> np.ndarray:
            outer = rhs.copy()
            outer[held] = 0.0
            u = factor(outer)                           # K_FF^-1 r_F (zero on S)
            y_s = inverse @ (rhs[held] - columns.T @ u)
            out = u - z @ y_s
            out[held] = y_s
            return out
        return Factorisation(solve, negative, "cholmod-schur", held)

    def definite(self, matrix: sp.csc_matrix) -> Factorisation | None:
        """CHOLMOD's L L^T of ``matrix`` (natural dof order), or None where it is not positive
        definite (a negative or zero pivot): the test of a Newton matrix built without
        projection (the dynamics' project-on-demand step, ``physics/step.py``)."""
        if not self.small:
            return self._cholmod(matrix, "supernodal")
        factor = self._cholmod(matrix, "simplicial", definite=True)
        return factor if factor is not None and factor.negative == 0 else None

    def _cholmod(self, matrix: sp.csc_matrix, mode: str, negative_directions: bool = False,
                 definite: bool = False) -> Factorisation | None:
        """``definite`` (simplicial): None unless every pivot is positive."""
        cholmod = _cholmod_module()
        if mode not in self._symbolic:
            self._symbolic[mode] = cholmod.analyze(matrix, mode=mode, ordering_method="amd" if self.small else "metis")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", cholmod.CholmodWarning)
                factor = self._symbolic[mode].cholesky(matrix)
        except (cholmod.CholmodNotPositiveDefiniteError, cholmod.CholmodWarning):
            return None
        if mode == "supernodal":
            negative = 0
        else:
            d = factor.D()
            if not np.all(np.isfinite(d)) or np.min(np.abs(d)) == 0.0 or (definite and np.min(d) <= 0.0):
                return None
            # pivots within rounding of zero are null directions (a turn about a pinned point
            # costs nothing), not a negative curvature
            negative = int(np.sum(d < -NULL_PIVOT * np.max(np.abs(d))))
            if negative_directions and negative:
                # y = P^T L^-T e_j has y^T K y = d_j: the directions of K's negative curvature
                pivots = np.flatnonzero(d < -NULL_PIVOT * np.max(np.abs(d)))
                unit = np.zeros((len(d), len(pivots)))
                unit[pivots, np.arange(len(pivots))] = 1.0
                result = Factorisation(factor.solve_A, negative, f"cholmod-{mode}")
                result.directions = factor.apply_Pt(factor.solve_Lt(unit, use_LDLt_decomposition=True))
                return result
        return Factorisation(factor.solve_A, negative, f"cholmod-{mode}")

    @staticmethod
    def _superlu(matrix: sp.csc_matrix, order: np.ndarray) -> Factorisation | None:
        try:
            from scipy.sparse.linalg import splu     # here: a command that solves nothing does not import it
            lu = splu(matrix, permc_spec="NATURAL", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        except RuntimeError:                    # "Factor is exactly singular"
            return None

        def solve(rhs: np.ndarray) -> np.ndarray:
            out = np.empty_like(rhs)
            out[order] = lu.solve(np.ascontiguousarray(rhs[order]))
            return out
        return Factorisation(solve, None, "superlu")
