"""Sparse factorisations of the membrane's Newton matrix K = d2E - p d2V (+ a Levenberg shift).

Two back ends, one interface (:class:`Factorisation`: ``solve`` and the count of
negative pivots, the inertia the solver reads):

    cholmod   CHOLMOD (SuiteSparse, through scikit-sparse), METIS-ordered.  Where K is
              positive definite -- a skin in tension before its pressure peak, every
              pressed state with the gas held -- a supernodal Cholesky L L^T.  Past the
              peak of its pressure curve, K of a balloon blown by volume has one negative
              eigenvalue (the blowing mode: under a prescribed pressure the state would run
              away; the prescribed volume holds it), and L L^T stops at a negative pivot;
              then a simplicial L D L^T, which has no trouble with it and counts it.  Which
              one K needs is remembered, so a chain of frames past the peak does not try
              L L^T every time.  The symbolic analysis (ordering, elimination tree) depends
              only on the mesh, and is done once per pattern for each kind.
    superlu   scipy's SuperLU on the nested-dissection order of ``ordering.py`` (NATURAL,
              symmetric mode): LU, no inertia.  Always available; the reference the bench
              measures CHOLMOD against.

The volume constraint is not in the matrix: the solver borders K with the volume
gradient and eliminates the border through solves with K (a Schur complement, in
``solver.py``), which keeps the factorised matrix sparse.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

try:                                   # CHOLMOD: scikit-sparse over Debian's libsuitesparse-dev
    from sksparse.cholmod import CholmodNotPositiveDefiniteError, CholmodWarning, analyze
except ImportError:                    # pragma: no cover - the Makefile installs it
    analyze = None

#: a pivot this small against the largest counts as zero in the inertia
NULL_PIVOT = 1e-9

#: the back ends, best first
BACKENDS = ("cholmod", "superlu")


def available() -> tuple[str, ...]:
    return BACKENDS if analyze is not None else ("superlu",)


def default_backend() -> str:
    return available()[0]


class Factorisation:
    """A factorised K: ``solve(rhs)`` for rhs (n,) or (n, k); ``negative``: the number of its
    negative eigenvalues (Sylvester's law of inertia on the pivots), None if unknown."""

    def __init__(self, solve, negative: int | None, kind: str):
        self.solve = solve
        self.negative = negative
        self.kind = kind

    def __call__(self, rhs: np.ndarray) -> np.ndarray:
        return self.solve(rhs)


class Factoriser:
    """Factorises the Newton matrices of one membrane (one sparsity pattern) by one back end."""

    def __init__(self, backend: str | None = None):
        backend = backend or default_backend()
        if backend not in available():
            raise ValueError(f"linear solver {backend!r} is not available here (have {', '.join(available())})")
        self.backend = backend
        self._symbolic: dict[str, object] = {}
        self._indefinite = False        # the last K needed L D L^T (past the pressure peak)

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
        if not self._indefinite:
            factor = self._cholmod(matrix, "supernodal")
            if factor is not None or definite_only:
                return factor
        factor = self._cholmod(matrix, "simplicial")
        # one negative eigenvalue is the blowing mode past the peak, there to stay for a while;
        # more are a passing state (a far warm start), after which L L^T is tried again
        self._indefinite = factor is not None and factor.negative == 1
        return factor

    def _cholmod(self, matrix: sp.csc_matrix, mode: str) -> Factorisation | None:
        if mode not in self._symbolic:
            self._symbolic[mode] = analyze(matrix, mode=mode, ordering_method="metis")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", CholmodWarning)
                factor = self._symbolic[mode].cholesky(matrix)
        except (CholmodNotPositiveDefiniteError, CholmodWarning):
            return None
        if mode == "supernodal":
            negative = 0
        else:
            d = factor.D()
            if not np.all(np.isfinite(d)) or np.min(np.abs(d)) == 0.0:
                return None
            # pivots within rounding of zero are null directions (a turn about a pinned point
            # costs nothing), not a negative curvature
            negative = int(np.sum(d < -NULL_PIVOT * np.max(np.abs(d))))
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
