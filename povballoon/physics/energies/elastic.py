"""The membrane's strain energy as a term of the step (``physics/membrane.py``).

Elements not in biaxial tension get their Hessian clamped to its positive part
(projected Newton, as the quasi-static solver does): a membrane has no bending
stiffness, so slack skin would otherwise turn Newton's step uphill.
"""

from __future__ import annotations

import numpy as np

from ..membrane import Membrane
from .base import Energy, Last, corner_dofs, element_matrix

#: an element whose smaller principal stretch is below this is not in biaxial tension
SLACK_STRETCH = 1.0 + 1e-3


class Elastic(Energy):
    """The strain energy of ``membrane`` (SI: Pa, metres) on vertices [start, start + n) of N."""

    def __init__(self, membrane: Membrane, start: int, n_total: int, project: bool = True):
        self.membrane, self.start, self.n_total, self.project = membrane, start, n_total, project
        self.stop = start + len(membrane.rest)
        self._dofs = corner_dofs(membrane.faces + start)
        self._exact = Last()                          # the exact element blocks of the last x

    def value(self, x):
        return self.membrane.energy(x[self.start:self.stop])

    def gradient(self, x):
        g = np.zeros((self.n_total, 3))
        g[self.start:self.stop] = self.membrane.energy_gradient(x[self.start:self.stop])
        return g

    def hessian(self, x, project: bool | None = None):
        return element_matrix(self.element_blocks(x, project), 3 * self.n_total)

    def element_blocks(self, x, project: bool | None = None):
        return self._dofs, self.element_hessians(x, self.project if project is None else project)

    def element_hessians(self, x: np.ndarray, project: bool = True) -> np.ndarray:
        """(m, 9, 9) float; with ``project``, slack elements' clamped to their positive part.
        The exact blocks of the last x are kept: a step that finds the exact matrix indefinite
        asks for the projected one at the same x next (physics/step.py); where none is projected, they are
        those kept (read only)."""
        local = x[self.start:self.stop]
        blocks = self._exact.of(local, lambda: _read_only(self.membrane.element_hessians(local)))
        if not project:
            return blocks
        slack = np.flatnonzero(self.membrane.principal_stretches(local)[:, 1] < SLACK_STRETCH)
        if not len(slack):
            return blocks
        blocks = blocks.copy()
        w, v = np.linalg.eigh(blocks[slack])
        blocks[slack] = np.matmul(v * np.maximum(w, 0.0)[:, None, :], np.transpose(v, (0, 2, 1)))
        return blocks

    def stretches(self, x: np.ndarray) -> np.ndarray:
        return self.membrane.principal_stretches(x[self.start:self.stop])


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a
