"""Contact of a twisted skin with itself: the bubbles press on each other, never through.

A twisted modelling balloon is one skin folded on itself: its bubbles touch at
their joints, a lock's loop presses its two bubbles together, a pair of legs
lies side by side.  The chamber solve (``physics/chambers.py``) takes the IPC
barrier of the dynamics engine (``physics/energies/contact.py``: ipctk's
barrier and continuous collision detection) as one more energy of the skin, so
each Newton step is cut where a skin would touch another, and the barrier's
force keeps them apart: from an intersection-free start no step passes one
bubble through another or through itself.

The collision mesh is the skin's faces in the twist's own numbering: a ring
twisted shut is one vertex (its copies carry no faces), two locked joints are
one.  The faces touching a twist's ring (the two bands either side of it) are
left out: there the rubber is gathered into the twist, the bubbles' ends meet at
one point by construction, and a ring held in the fingers' shape cannot give
way to a barrier.  The barrier acts within D_HAT of the rest mesh spacing,
its stiffness from the skin's force scale (:data:`KAPPA`).  The neck, in the hand,
is left out too, and so is what the rest skin already holds within the barrier's
reach of itself (the rolled lip, the nipple).
"""

from __future__ import annotations

import ipctk
import numpy as np

from .energies.contact import Contact
from ..lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)

#: the barrier's reach, times the rest mesh spacing (faces of one smooth skin that share no
#: vertex are about a spacing apart: a reach of a spacing would hold the skin against itself)
D_HAT = 0.25
#: the barrier's force at half its reach, times the skin's force scale (mu H times the rest spacing)
KAPPA = 10.0


class SkinContact:
    """The IPC barrier over ``faces`` ((m, 3) int, the skin's full numbering, collapsed vertices
    already mapped onto their one vertex) of a skin of ``n`` vertices, as a term of the chamber
    solve: value, gradient (n, 3), Hessian (3n, 3n) and the collision-free share of a step.

    spacing: the rest mesh spacing; force_scale: the skin's (``ChamberSolver.force_scale``);
    apart: groups of vertex sets ((k,) int arrays, full numbering) of which no two sets of one
    group touch each other (a primitive of one and a primitive of another are no pair)."""

    def __init__(self, x: np.ndarray, faces: np.ndarray, spacing: float, force_scale: float, apart=()):
        self.n = len(x)
        self.used = np.unique(faces)
        local = np.full(self.n, -1, dtype=np.int64)
        local[self.used] = np.arange(len(self.used))
        self.contact = Contact(x[self.used], local[faces], len(self.used), d_hat=D_HAT * spacing)
        d_hat = self.contact.d_hat
        # ipctk's barrier in squared distances, b = -(d^2 - dh^2)^2 ln(d^2 / dh^2): its force at
        # d = dh / 2 is 4.33 kappa dh^3
        self.contact.kappa = KAPPA * force_scale / (4.33 * d_hat ** 3)
        # the exact Hessian: the chamber solve's Newton minimises the residual's norm, which the
        # exact Newton direction always decreases (a clamped barrier Hessian slows it to linear)
        self.contact.projection = ipctk.PSDProjectionMethod.NONE
        self._dofs = (3 * self.used[:, None] + np.arange(3)).ravel()
        if apart:
            group, member = [0] * len(self.used), [0] * len(self.used)
            for g, sets in enumerate(apart, start=1):
                for m, vertices in enumerate(sets, start=1):
                    for v in local[np.asarray(vertices)]:
                        if v >= 0:
                            group[v], member[v] = g, m

            def can_collide(i: int, j: int) -> bool:
                return group[i] == 0 or group[i] != group[j] or member[i] == member[j]
            self.contact.mesh.can_collide = can_collide

    def value(self, x: np.ndarray) -> float:
        return self.contact.value(x[self.used])

    def gradient(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n, 3))
        out[self.used] = self.contact.gradient(x[self.used])
        return out

    def hessian(self, x: np.ndarray) -> sp.csr_matrix:
        h = self.contact.hessian(x[self.used]).tocoo()
        return sp.csr_matrix((h.data, (self._dofs[h.row], self._dofs[h.col])), shape=(3 * self.n, 3 * self.n))

    def max_step(self, x: np.ndarray, dx: np.ndarray) -> float:
        """The share of the move x -> x + dx (dx: every vertex's own move) free of collisions."""
        return self.contact.max_step(x[self.used], dx[self.used])

    def free(self, x0: np.ndarray, x1: np.ndarray) -> bool:
        """Is the straight move x0 -> x1 free of collisions?  (The line search's conservative CCD
        first; where it stops short, which it may by design, ipctk's exact CCD decides.)"""
        if self.max_step(x0, x1 - x0) >= 1.0:
            return True
        c = self.contact
        return ipctk.compute_collision_free_stepsize(c.mesh, c.full(x0[self.used]), c.full(x1[self.used])) >= 1.0

    def touching(self, x: np.ndarray) -> np.ndarray:
        """(k,) int: the vertices of the primitives within the barrier's reach of another at x."""
        collisions = self.contact.collisions(x[self.used])
        local = {int(v) for c in collisions for v in c.vertex_ids(self.contact.mesh.edges, self.contact.mesh.faces)
                 if v >= 0}
        return self.used[sorted(local)]

    def active(self, x: np.ndarray) -> int:
        return self.contact.active(x[self.used])

    def intersects(self, x: np.ndarray) -> bool:
        return self.contact.intersects(x[self.used])
