"""The membrane's strain energy as a term of the step (``physics/membrane.py``).

Elements not in biaxial tension get their Hessian clamped to its positive part
(projected Newton, as the quasi-static solver does): a membrane has no bending
stiffness, so slack skin would otherwise turn Newton's step uphill.
"""

from __future__ import annotations

import numpy as np

from ..membrane import Membrane, positive_part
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
        blocks[slack] = positive_part(blocks[slack])
        return blocks

    def stretches(self, x: np.ndarray) -> np.ndarray:
        return self.membrane.principal_stretches(x[self.start:self.stop])


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


class Skins(Elastic):
    """The strain energies of several skins of one law, one after the other in x (a scene's
    balloons), as one term: one membrane of all their triangles (:func:`joined`), so that each
    evaluation is one pass over them, not one per skin.  A skin's pass costs about the numpy
    calls' own cost at a balloon's size (specs/crowd.yaml's six 320-triangle skins: the exact
    element blocks 6.7 ms per skin for 4.2 ms at once, Phi's value 1.8 for 0.5, the gradient 1.9
    for 0.6).  Every skin's numbers are its own term's, to the bit: the values per skin
    (:meth:`values`, summed in order by the step), the element blocks per skin over its own dofs
    (:meth:`parts`, the assembly's groups), the gradient's rows each from its skin's triangles."""

    def __init__(self, membrane: Membrane, skins: tuple, start: int, n_total: int, project: bool = True):
        super().__init__(membrane, start, n_total, project)
        #: per skin: (its vertices' start in x, its first and last triangle + 1 in ``membrane``)
        self.skins = skins
        self._parts = [self._dofs[a:b] for _, a, b in skins]

    def values(self, x) -> list[float]:
        """Each skin's strain energy, in order (what its own :class:`Elastic` gives)."""
        psi, _ = self.membrane._energy_terms(x[self.start:self.stop])
        weight = self.membrane.weight
        return [float(np.dot(weight[a:b], psi[a:b])) for _, a, b in self.skins]

    def value(self, x):
        return sum(self.values(x))

    def parts(self, x, project: bool | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """(dofs, blocks) per skin: :meth:`element_blocks` split at the skins."""
        blocks = self.element_hessians(x, self.project if project is None else project)
        return [(dofs, blocks[a:b]) for dofs, (_, a, b) in zip(self._parts, self.skins)]


def joined(membranes: tuple[Membrane, ...]) -> tuple[Membrane, tuple]:
    """One membrane of ``membranes`` (one law, relaxed alike), their vertices one after the other,
    and per membrane (its first vertex, its first and last triangle + 1); each triangle's rest
    constants copied from its own membrane (the same bits)."""
    law, relaxed = membranes[0].law, membranes[0].relaxed
    assert all(m.law == law and m.relaxed == relaxed for m in membranes)
    vertex = np.cumsum([0] + [len(m.rest) for m in membranes])
    face = np.cumsum([0] + [len(m.faces) for m in membranes])
    rest = np.concatenate([m.rest for m in membranes])
    faces = np.concatenate([m.faces + v for m, v in zip(membranes, vertex)])
    out = Membrane(rest, faces, np.ones(len(faces)), law, relaxed=relaxed)
    out.G = np.concatenate([m.G for m in membranes])
    out.rest_area = np.concatenate([m.rest_area for m in membranes])
    out.weight = np.concatenate([m.weight for m in membranes])
    return out, tuple((int(v), int(a), int(b)) for v, a, b in zip(vertex[:-1], face[:-1], face[1:]))
