"""What every term of the incremental potential is, and the step's velocity map."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ...lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)


class Last:
    """One value kept with the bytes of the array it was made of (read only): a Newton step asks
    for the gradient and the Hessian at one x, and the line search's accepted trial is the next
    iteration's start."""

    __slots__ = ("_key", "_value")

    def __init__(self):
        self._key: bytes | None = None
        self._value = None

    def of(self, a: np.ndarray, make):
        """The value made of ``a``: ``make()``'s, made again only where ``a`` is not the last."""
        key = a.tobytes()
        if key != self._key:
            self._key, self._value = key, make()
        return self._value


class Energy:
    """One term of the incremental potential, over positions x: (N, 3) float (metres)."""

    def value(self, x: np.ndarray) -> float:
        raise NotImplementedError

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """(N, 3) float."""
        raise NotImplementedError

    def hessian(self, x: np.ndarray) -> sp.spmatrix:
        """(3N, 3N) sparse; positive semi-definite where the term's docstring says so."""
        raise NotImplementedError

    def element_blocks(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The Hessian as element blocks: (dofs (m, k) int, blocks (m, k, k)), the matrix
        :func:`block_matrix` makes of them; None where it is not made so (the step's assembly
        sums the blocks of terms over the same dofs and scatters them once, ``physics/step.py``)."""
        return None

    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float:
        """The largest share of the step dx the term allows (a barrier's collision-free bound; 1:
        any), as the chamber solve's terms say (``physics/chambers.py`` Term)."""
        return 1.0

    def rank_one(self, x: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """Parts c g g^T of the Hessian kept out of :meth:`hessian`: [(c, g (N, 3))]."""
        return []


@dataclass(frozen=True)
class Velocity:
    """The step's end velocity as a function of its end positions: v(x) = rate (x - x0) - v0.

    The trapezoidal rule (``physics/step.py``) has x1 = x0 + h/2 (v0 + v1), so
    v1 = (2/h)(x1 - x0) - v0: rate = 2/h; backward Euler has rate 1/h and no v0.
    ``rate`` is one number, or (N, 1) float: one per vertex (bodies integrated each
    by its own rule)."""

    rate: float | np.ndarray
    x0: np.ndarray
    v0: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.rate * (x - self.x0) - self.v0

    def chain(self, hessian: sp.spmatrix, weight: float = 1.0) -> sp.spmatrix:
        """weight R H R, R = diag(rate): a Hessian in v as one in x (one sparse matrix made,
        the same numbers as scaling by rate^2 and then by weight)."""
        if np.ndim(self.rate) == 0:
            data = (self.rate ** 2) * hessian.data * weight
            if isinstance(hessian, sp.coo_matrix):     # the same index arrays (no copy): see block_matrix
                return sp.coo_matrix((data, (hessian.row, hessian.col)), shape=hessian.shape)
            if isinstance(hessian, (sp.csr_matrix, sp.csc_matrix)):
                return type(hessian)((data, hessian.indices, hessian.indptr), shape=hessian.shape)
            return weight * ((self.rate ** 2) * hessian)
        r = sp.diags(np.repeat(np.ravel(self.rate), 3))
        return weight * (r @ hessian @ r)


class Dissipation(Energy):
    """A dissipative force f = -dP/dv taken at the step's end velocity, as a term of x:

        weight * P(v(x)),   gradient = weight * rate * dP/dv,   Hessian = weight * rate^2 * d2P/dv2

    (the step chooses the weight so that the term's force enters its balance whole)."""

    def __init__(self, velocity: Velocity, weight: float):
        self.velocity, self.weight = velocity, weight

    def power(self, v: np.ndarray) -> float:
        raise NotImplementedError

    def power_gradient(self, v: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def power_hessian(self, v: np.ndarray) -> sp.spmatrix:
        raise NotImplementedError

    def power_blocks(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """:meth:`power_hessian` as element blocks (:meth:`Energy.element_blocks`), or None."""
        return None

    def force(self, v: np.ndarray) -> np.ndarray:
        """The force (N, 3) at velocity v."""
        return -self.power_gradient(v)

    def value(self, x):
        return self.weight * self.power(self.velocity(x))

    def gradient(self, x):
        return self.weight * self.velocity.rate * self.power_gradient(self.velocity(x))

    def hessian(self, x):
        return self.velocity.chain(self.power_hessian(self.velocity(x)), self.weight)

    def element_blocks(self, x):
        """weight rate^2 d2P/dv2's blocks (:meth:`power_blocks`; the numbers of :meth:`hessian`'s
        :meth:`Velocity.chain`), where the rate is one number."""
        if np.ndim(self.velocity.rate) != 0:
            return None
        made = self.power_blocks(self.velocity(x))
        if made is None:
            return None
        dofs, blocks = made
        return dofs, (self.velocity.rate ** 2) * blocks * self.weight


def embed(local: sp.spmatrix, start: int, n_total: int) -> sp.csr_matrix:
    """A body's (3n, 3n) block placed at vertex ``start`` of an (3N, 3N) system matrix."""
    local = sp.coo_matrix(local)
    offset = 3 * start
    return sp.csr_matrix((local.data, (local.row + offset, local.col + offset)), shape=(3 * n_total, 3 * n_total))


def block_matrix(blocks: np.ndarray, dofs: np.ndarray, n_dofs: int) -> sp.coo_matrix:
    """Element blocks (m, k, k) over their dofs (m, k) as an (n_dofs, n_dofs) matrix (COO: the
    duplicates are summed when the step assembles all its terms at once).  Terms over the same
    dofs share one pair of index arrays (:func:`_block_indices`), which the step's assembly
    knows again by identity."""
    rows, cols = block_indices(dofs, n_dofs)
    return sp.coo_matrix((blocks.ravel(), (rows, cols)), shape=(n_dofs, n_dofs))


def element_matrix(made: tuple[np.ndarray, np.ndarray], n_dofs: int) -> sp.coo_matrix:
    """The matrix of an ``element_blocks`` result (dofs, blocks): :func:`block_matrix`'s."""
    dofs, blocks = made
    return block_matrix(blocks, dofs, n_dofs)


def block_indices(dofs: np.ndarray, n_dofs: int) -> tuple[np.ndarray, np.ndarray]:
    """The (row, col) arrays of :func:`block_matrix`'s entries for blocks over ``dofs`` ((m, k)):
    the same two (read-only) objects for equal dofs."""
    return _block_indices(np.ascontiguousarray(dofs, dtype=np.int64).tobytes(), dofs.shape, n_dofs)


@functools.lru_cache(maxsize=64)
def _block_indices(key: bytes, shape: tuple, n_dofs: int) -> tuple[np.ndarray, np.ndarray]:
    """The (row, col) arrays of blocks over the dofs ``key`` (their bytes, (m, k) int64), read
    only, in the index type scipy keeps as it is (no copy)."""
    dofs = np.frombuffer(key, dtype=np.int64).reshape(shape)
    k = shape[1]
    kind = np.int32 if n_dofs < 2 ** 31 else np.int64
    rows = np.repeat(dofs, k, axis=1).ravel().astype(kind)
    cols = np.tile(dofs, (1, k)).ravel().astype(kind)
    rows.flags.writeable = cols.flags.writeable = False
    return rows, cols


def scatter_rows(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """(n, 3): row i the sum of the ``values`` rows ((k, 3)) whose ``index`` is i, added in
    their order (np.add.at's sums, the same bits, by one ``bincount`` a coordinate: 5 times
    faster at a skin's size)."""
    return np.stack([np.bincount(index, values[:, k], minlength=n) for k in range(3)], axis=1)


def corner_dofs(faces: np.ndarray) -> np.ndarray:
    """(m, 9) int: the dofs of each triangle's corners, 3*vertex + coordinate."""
    return (3 * faces[:, :, None] + np.arange(3)).reshape(-1, 9)
