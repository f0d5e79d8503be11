"""Contact that never interpenetrates: the IPC barrier, CCD and lagged friction, by ipctk.

Incremental Potential Contact (Li et al. 2020), through the IPC Toolkit's
Python bindings (``ipctk``): every pair of surface primitives closer than
d_hat (vertex-face, edge-edge, and vertex-plane for the floor and planar props)
adds kappa b(d), a log barrier that grows without bound as the distance d goes
to 0; the step's line search takes only the part of each Newton step that
continuous collision detection (``ipctk.compute_collision_free_stepsize``)
proves free of collisions on the straight path.  So from an intersection-free
start no two skins, and no skin and itself or an obstacle, ever intersect:
by construction, not by a tolerance.

The collision mesh holds the N moving skin vertices first, then the K vertices
of the obstacles (props, fingers: triangle meshes whose positions the scene
prescribes; they are not unknowns).  Obstacles do not collide with each
other (``ipctk.make_static_obstacle_filter``).  Planes (the floor, planar props)
are ipctk's plane-vertex pairs (``ipctk.PlaneVertexCandidate``), added to the
candidates here for the skins' vertices (:meth:`Contact._add_planes`): a
vertex's distance n . x + c, its barrier's Hessian along n alone, its CCD along
a straight step a division.  (They were one still triangle 20 times the
scene's size: its point-triangle pairs, a 91.7 m box in the barrier's stiffness,
and the triangle's corners' share of the barrier's gradient in it.)

Friction is IPC's lagged smooth Coulomb friction: the normal forces and the
tangent bases are taken at the step's start (``ipctk.TangentialCollisions``),
and the friction is a dissipation in the velocities (``ipctk.FrictionPotential``,
eps_v the slip speed below which it is static, smoothly).

The barrier is IPC's original one, each contact pair weighted alike (the
convergent formulation's area weights would weigh a prop's few large triangles,
whose vertices stand far from the skin, against its small ones), its stiffness kappa
started from the balance of forces and raised while contacts come closer than
a small share of d_hat (``physics/step.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import ipctk
import numpy as np

from .base import Dissipation, Energy, Velocity
from ...lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)

#: ipctk's own log (its CCD reports an interval overflow it then handles conservatively, as an
#: 'error' on stderr, which a user would take for ours): off
ipctk.set_logger_level(ipctk.LoggerLevel.off)

#: the contact solve is one deterministic thread: the same scene gives the same bits on every worker
ipctk.set_num_threads(1)

#: the narrow phase of the line search's CCD: additive CCD (Li et al. 2021, conservative: the
#: time it returns is never past the first contact).  Tight-inclusion CCD, ipctk's default, spends
#: ~40 times longer on a skin above a plane's few huge triangles (measured on specs/drop.yaml:
#: 0.1 s against 2.4 ms a call), and the line search's CCD was a third of the whole step's time.
NARROW_PHASE = ipctk.AdditiveCCD()

#: where an obstacle out of play stands (a finger before its squash track, or after the next one
#: takes over): this far from any skin (m), found by no broad phase, and left out of the scene's
#: extent that scales the barrier's stiffness
PARKED = np.array([0.0, -1.0e6, 0.0])


def _in_play(x: np.ndarray) -> np.ndarray:
    """(n,) bool: which of the points ((n, 3)) are not parked (:data:`PARKED`)."""
    return np.abs(x[:, 1] - PARKED[1]) > 0.5 * abs(PARKED[1])


@dataclass(frozen=True)
class Obstacle:
    """A triangle mesh the scene moves (or keeps still): faces (k, 3) int, local indices."""

    faces: np.ndarray
    n_vertices: int


def _mesh(rest: np.ndarray, faces: np.ndarray, n_dynamic: int) -> ipctk.CollisionMesh:
    faces = np.ascontiguousarray(faces, dtype=np.int32)
    edges = ipctk.edges(faces)
    mesh = ipctk.CollisionMesh(np.asfortranarray(rest), np.asfortranarray(edges), np.asfortranarray(faces))
    if len(rest) > n_dynamic:
        mesh.can_collide = ipctk.make_static_obstacle_filter(n_dynamic)
    return mesh


class Contact(Energy):
    """The barrier over the skins ``faces`` ((m, 3) int, system vertex indices, N moving
    vertices), the ``obstacles`` after them, and ``planes`` ((normal, point) pairs, the
    normal pointing to the free side).  ``rest``: (N + K, 3) positions at rest (m)."""

    def __init__(self, rest: np.ndarray, faces: np.ndarray, n_dynamic: int, obstacles: tuple[Obstacle, ...] = (),
                 planes: tuple = (), d_hat: float = 1e-3):
        self.n_dynamic = n_dynamic
        offsets = np.cumsum([n_dynamic] + [o.n_vertices for o in obstacles])
        all_faces = [np.asarray(faces)] + [o.faces + offsets[i] for i, o in enumerate(obstacles)]
        self.faces = np.concatenate(all_faces).astype(np.int64) if all_faces else np.zeros((0, 3), np.int64)
        self.mesh = _mesh(np.asarray(rest, dtype=np.float64), self.faces, n_dynamic)
        #: the planes, unit normal n and offset c (a point y is n . y + c above it), and ipctk's
        #: (:meth:`_add_planes`: their pairs with the skins' vertices only, not the obstacles')
        self.normals = np.array([np.asarray(n, np.float64) / np.linalg.norm(n) for n, _ in planes]).reshape(-1, 3)
        self.offsets = np.array([-float(m @ np.asarray(q, np.float64)) for m, (_, q) in zip(self.normals, planes)])
        self._planes = [ipctk.Hyperplane(m, -c * m) for m, c in zip(self.normals, self.offsets)]
        self._pv: list | None = None                  # each plane's pair with each skin vertex, made once
        self.d_hat = d_hat
        self.kappa = 1.0
        #: the least bounding-box diagonal IPC's starting stiffness is scaled by (m; :meth:`initial_stiffness`)
        self.extent = 0.0
        #: the barrier's Hessian clamped to its positive part (tests read the exact one: NONE)
        self.projection = ipctk.PSDProjectionMethod.CLAMP
        self.obstacles = np.asarray(rest, dtype=np.float64)[n_dynamic:].copy()   # where they stand now
        self._cache: tuple[bytes, ipctk.NormalCollisions] | None = None
        #: the last step's swept candidates (lower corners, upper corners, candidates): the pairs
        #: that can come within d_hat anywhere along it (:meth:`collisions`)
        self._swept: tuple[np.ndarray, np.ndarray, ipctk.Candidates] | None = None

    # --- positions ------------------------------------------------------------------

    def place_obstacles(self, positions: np.ndarray) -> None:
        """Move the obstacles' vertices ((K, 3), m) for the coming evaluations."""
        self.obstacles = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        self._cache = None
        self._swept = None

    def full(self, x: np.ndarray, obstacles: np.ndarray | None = None) -> np.ndarray:
        """The collision mesh's vertices: the skins' x, then the obstacles'."""
        others = self.obstacles if obstacles is None else obstacles
        if not len(others):                           # (no obstacles: x's copy, no stack)
            return np.array(x, dtype=np.float64, order="F")
        return np.asfortranarray(np.vstack([x, others]))

    def potential(self) -> ipctk.BarrierPotential:
        return ipctk.BarrierPotential(self.d_hat, self.kappa)

    def collisions(self, x: np.ndarray) -> ipctk.NormalCollisions:
        """The pairs within d_hat at x.  Where every vertex of x lies in the box its move over
        the last :meth:`max_step`'s step swept (the line search's trials along it), from that
        step's candidates: a pair within d_hat at x has its boxes within d_hat of each other,
        and the swept ones were inflated by d_hat / 2 each (the broad phase, ~1.5 ms, skipped:
        specs/drop.yaml's 704 triangles, ~0.7 ms from the candidates)."""
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            c = ipctk.NormalCollisions()
            swept = self._swept
            if swept is not None and np.all(x >= swept[0]) and np.all(x <= swept[1]):
                c.build(swept[2], self.mesh, self.full(x), self.d_hat)
            elif self._planes:
                candidates = ipctk.Candidates()
                candidates.build(self.mesh, self.full(x), 0.5 * self.d_hat)   # as c.build(mesh, ...) does
                self._add_planes(candidates, x, x)
                c.build(candidates, self.mesh, self.full(x), self.d_hat)
            else:
                c.build(self.mesh, self.full(x), self.d_hat)
            self._cache = (key, c)
        return self._cache[1]

    def _add_planes(self, candidates: ipctk.Candidates, low: np.ndarray, high: np.ndarray) -> None:
        """Add to ``candidates`` a plane-vertex pair for each plane and each skin vertex whose box
        (corners ``low``, ``high``, (N, 3)) comes within d_hat of it, but a parked one's (PARKED:
        a burst skin, under the floor).  ipctk finds a mesh's planes' pairs itself, but with every
        vertex, the obstacles' too (a finger's tip under the floor would stop it), and within the
        inflation, not d_hat, so they are found here; a plane is then no mesh: the distance
        n . x + c, its CCD along a straight step a division."""
        pairs = []
        play = _in_play(low)
        if self._pv is None:                          # (each pair made once: ~1 us a pair a call)
            self._pv = [[ipctk.PlaneVertexCandidate(plane, i) for i in range(self.n_dynamic)] for plane in self._planes]
        for made, n, c in zip(self._pv, self.normals, self.offsets):
            lowest = np.minimum(low * n, high * n).sum(axis=1) + c
            pairs += [made[i] for i in np.flatnonzero((lowest < self.d_hat) & play).tolist()]
        candidates.pv_candidates = pairs

    def heights(self, x: np.ndarray) -> np.ndarray:
        """(P, n): each skin vertex's signed distance to each plane (m; positive on its free side),
        the parked ones' left out."""
        x = np.asarray(x, dtype=np.float64)
        return self.normals @ x[_in_play(x)].T + self.offsets[:, None]

    # --- the barrier as a term -------------------------------------------------------

    def value(self, x):
        return float(self.potential()(self.collisions(x), self.mesh, self.full(x)))

    def gradient(self, x):
        g = self.potential().gradient(self.collisions(x), self.mesh, self.full(x))
        return g[:3 * self.n_dynamic].reshape(-1, 3)

    def hessian(self, x, project: bool | None = None):
        return sp.csr_matrix(self.skins_hessian(x, project))

    def skins_hessian(self, x, project: bool | None = None):
        """:meth:`hessian`'s numbers in ipctk's own format (CSC), the skins' rows and columns (the
        step's assembly merges the entries by their keys: no CSR made, ``physics/step.py``)."""
        method = self.projection if project is None or project else ipctk.PSDProjectionMethod.NONE
        h = self.potential().hessian(self.collisions(x), self.mesh, self.full(x), method)
        n = 3 * self.n_dynamic
        return sp.csr_matrix(h)[:n, :n] if h.shape[0] > n else h

    def active(self, x: np.ndarray) -> int:
        return len(self.collisions(x))

    def min_distance(self, x: np.ndarray) -> float:
        """The smallest distance between any two primitives within d_hat (inf: none)."""
        c = self.collisions(x)
        return float(np.sqrt(c.compute_minimum_distance(self.mesh, self.full(x)))) if len(c) else np.inf

    # --- what the step needs besides ---------------------------------------------------

    def coupling(self, x: np.ndarray, obstacle_step: np.ndarray) -> np.ndarray:
        """(N, 3): the barrier's Hessian's skin rows of the obstacles' columns times a step of the
        obstacles ((K, 3)): how the barrier's gradient on the skins changes as they move.  The
        exact Hessian's: a pair's projection onto its positive part changes its off-diagonal
        blocks, and with the projected coupling a skin held at its neck did not answer a finger's
        edge meeting one of its own (the gap halved at each step, the step falling below 1e-11
        of the move: a squash track's finger on a held balloon, tests/test_motion.py)."""
        full = self.potential().hessian(self.collisions(x), self.mesh, self.full(x), ipctk.PSDProjectionMethod.NONE)
        n = 3 * self.n_dynamic
        return (sp.csr_matrix(full)[:n, n:] @ np.asarray(obstacle_step, dtype=np.float64).ravel()).reshape(-1, 3)

    def max_step(self, x: np.ndarray, dx: np.ndarray, obstacles_from: np.ndarray | None = None,
                 obstacles_to: np.ndarray | None = None) -> float:
        """The largest fraction of the step x -> x + dx (and of the obstacles' move from
        ``obstacles_from`` to ``obstacles_to``, if given; else they stand) that no collision
        interrupts (CCD): the candidates are the pairs whose boxes swept along the step come
        within d_hat of each other (one broad phase), each tested by additive CCD
        (:data:`NARROW_PHASE`)."""
        end = x + dx
        v0, v1 = self.full(x, obstacles_from), self.full(end, obstacles_to)
        candidates = ipctk.Candidates()
        # each box inflated by d_hat / 2: two primitives within d_hat anywhere along the step have
        # overlapping boxes (ipctk's own inflation for the pairs at one state), and CCD needs none
        # (by d_hat: specs/drop.yaml frame 26, 6,400 candidates for 4,800, CCD 2.3 ms for 1.7)
        candidates.build(self.mesh, v0, v1, 0.5 * self.d_hat)
        if self._planes:
            self._add_planes(candidates, np.minimum(x, end), np.maximum(x, end))
        # the obstacles standing where they are, the trials along the step find their pairs here
        self._swept = (np.minimum(x, end), np.maximum(x, end), candidates) \
            if obstacles_from is None and obstacles_to is None else None
        return float(candidates.compute_collision_free_stepsize(self.mesh, v0, v1, 0.0, NARROW_PHASE))

    def obstacle_move_is_free(self, x0: np.ndarray, x1: np.ndarray, before: np.ndarray, after: np.ndarray) -> bool:
        """Is the straight move of skins x0 -> x1 and obstacles before -> after free of collisions?
        (Additive CCD first; where it finds a contact on the way, which it reports early by
        design, the exact tight-inclusion CCD decides.)"""
        if len(self._planes) and self.heights(x1).min(initial=np.inf) <= 0.0:
            return False                            # (planes do not move: a straight move is above
        v0, v1 = self.full(x0, before), self.full(x1, after)   # one where its ends are)
        if ipctk.compute_collision_free_stepsize(self.mesh, v0, v1, 0.0, None, NARROW_PHASE) >= 1.0:
            return True
        return ipctk.compute_collision_free_stepsize(self.mesh, v0, v1) >= 1.0

    def intersects(self, x: np.ndarray) -> bool:
        """An exact test (robust predicates): does any edge pierce any triangle, or any skin vertex
        lie on or under a plane?"""
        if len(self._planes) and self.heights(x).min(initial=np.inf) <= 0.0:
            return True
        return bool(ipctk.has_intersections(self.mesh, self.full(x)))

    def initial_stiffness(self, x: np.ndarray, energy_gradient: np.ndarray, mass: float) -> tuple[float, float]:
        """IPC's starting kappa (and its cap) for the state x: one that balances the other
        forces' gradient against the barrier's (``ipctk.initial_barrier_stiffness``), over every
        vertex of the collision mesh, the obstacles' too, and each plane's reaction (the sum of its
        pairs' barrier forces, on the plane as on a rigid obstacle: when the floor was a triangle its
        corners took it; left out, kappa rose to 1.1 times its floor in the squashed stages of
        specs/drop.yaml's frame 26, 3% more iterations and a bounce 1% lower)."""
        full = self.full(x)
        here = full[_in_play(full)]                                            # not the parked ones
        diagonal = max(self.extent, float(np.linalg.norm(here.max(axis=0) - here.min(axis=0))) if len(here) else 1.0)
        c = self.collisions(x)
        unit = ipctk.BarrierPotential(self.d_hat, 1.0)
        barrier_gradient = unit.gradient(c, self.mesh, full)
        grad = np.concatenate([energy_gradient.ravel(), np.zeros(3 * (len(full) - self.n_dynamic))])
        planes: dict = {}
        if len(self._planes) == 1:                    # (one plane: every pair its own, no ~50 us a pair
            if len(c.pv_collisions):                  # reading each pair's plane back out of ipctk)
                planes[0] = c.pv_collisions
        else:
            for pair in c.pv_collisions:
                planes.setdefault((*pair.plane.normal(), pair.plane.offset()), []).append(pair)
        for pairs in planes.values():
            own = ipctk.NormalCollisions()
            own.pv_collisions = pairs
            reaction = -unit.gradient(own, self.mesh, full).reshape(-1, 3).sum(axis=0)
            barrier_gradient = np.concatenate([barrier_gradient, reaction])
            grad = np.concatenate([grad, np.zeros(3)])
        return ipctk.initial_barrier_stiffness(diagonal, self.potential().barrier, self.d_hat, mass,
                                               grad, barrier_gradient)

    def friction(self, x0: np.ndarray, mu: float, eps_v: float, velocity: Velocity, weight: float,
                 obstacle_velocity: np.ndarray) -> "Friction":
        """Lagged friction of the contacts at x0 (their normal forces and tangents)."""
        return Friction(self, x0, mu, eps_v, velocity, weight, obstacle_velocity)


class Friction(Dissipation):
    """IPC's lagged friction (module docstring) as a dissipation of the step's end velocities;
    the obstacles slide at ``obstacle_velocity`` ((K, 3), m/s)."""

    def __init__(self, contact: Contact, x0: np.ndarray, mu: float, eps_v: float, velocity: Velocity,
                 weight: float, obstacle_velocity: np.ndarray):
        super().__init__(velocity, weight)
        self.contact = contact
        self.potential = ipctk.FrictionPotential(eps_v)
        self.tangential = ipctk.TangentialCollisions()
        normal = contact.collisions(x0)
        if len(normal):
            self.tangential.build(contact.mesh, contact.full(x0), normal, contact.potential(), mu)
        self.obstacle_velocity = obstacle_velocity
        self._stencil = None
        self._majorant_parts = None
        #: the velocities of power_hessian's first call, then each pair's slip u at its last
        self._last: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.tangential)

    def _full(self, v):
        return self.contact.full(v, self.obstacle_velocity)

    def power(self, v):
        if not len(self):
            return 0.0
        return float(self.potential(self.tangential, self.contact.mesh, self._full(v)))

    def power_gradient(self, v):
        if not len(self):
            return np.zeros_like(v)
        g = self.potential.gradient(self.tangential, self.contact.mesh, self._full(v))
        return g[:3 * self.contact.n_dynamic].reshape(-1, 3)

    def slips(self, v: np.ndarray) -> np.ndarray:
        """(K, 2): each pair's tangential relative velocity u = B v at the velocities v."""
        ids, B, _ = self._stencils()
        return np.einsum("kij,kj->ki", B, self._full(v)[ids].reshape(len(ids), -1))

    def power_hessian(self, v):
        """The Hessian of the friction's power: at the step's first call ipctk's (exact: a pair's is
        positive semi-definite), then each pair's w mu N B^T (c_r u u^T / y^2 + (f1(y)/y)
        (I - u u^T / y^2)) B, B = T^T Gamma its tangential relative velocity's matrix (u = B v,
        y = |u|): across the slip the exact curvature f1(y)/y, along it c_r the exact f1'(y) (0 where
        the pair slides, y >= eps_v), but f1(y)/y (the majorising quadratic's, IRLS: f0 is concave in
        y^2, so it lies above the power) for a pair whose slip has turned back since the last call
        (u . u_last <= 0).  The exact Hessian's model, flat along a sliding pair's slip, aims a pair
        that comes to rest past it, where the power rises again: the line search halved such steps
        (specs/drop.yaml frames 26-27: 99 halvings in 223 iterations).  The majorising one for every
        pair (it was, from a stage's first halving on: 26 halvings) is stiffer than the power along
        the slip of every pair that goes on sliding, and Newton's tail crawled on it (the step
        shrinking by 0.8-0.95 an iteration).  Only the pairs that turn back: frames 26-27, 38-40,
        47-48 from stored states 487 -> 441 Newton iterations, 427 -> 402 factorisations
        (docs/dynamics.md 'Cost').  The same gradient, the same minimum."""
        n = 3 * self.contact.n_dynamic
        if not len(self):
            return sp.csr_matrix((n, n))
        if self._last is None:                    # (the first: no slip to compare, no stencils made)
            self._last = np.array(v, dtype=np.float64)
            h = self.potential.hessian(self.tangential, self.contact.mesh, self._full(v), self.contact.projection)
            return sp.csr_matrix(h)[:n, :n] if h.shape[0] > n else h      # (ipctk's CSC where it is the skins')
        ids, B, coefficient, BtB, rows, cols, inside = self._majorant()
        u = self.slips(v)
        last = self._last if self._last.shape == u.shape else self.slips(self._last)
        self._last = u
        y = np.linalg.norm(u, axis=1)
        eps = self.potential.eps_v
        static = y < eps
        across = np.where(static, 2.0 / eps - y / eps ** 2, 1.0 / np.maximum(y, eps))      # f1(y) / y
        along = np.where(static, 2.0 / eps - 2.0 * y / eps ** 2, 0.0)                       # f1'(y)
        along = np.where(np.einsum("ki,ki->k", u, last) <= 0.0, across, along)
        # B^T (along P + across (I - P)) B = across B^T B + (along - across) (B^T u/y)(B^T u/y)^T
        radial = np.einsum("kai,ka->ki", B, u / np.maximum(y, np.finfo(float).tiny)[:, None])
        blocks = (coefficient[:, None, None] * (across[:, None, None] * BtB + (along - across)[:, None, None]
                                                 * np.einsum("ki,kj->kij", radial, radial))).ravel()
        keep = inside & (blocks != 0.0)
        return sp.coo_matrix((blocks[keep], (rows[keep], cols[keep])), shape=(n, n)).tocsr()

    def _majorant(self):
        """:meth:`_stencils` and what the majorising Hessian makes of them the same at every
        call of the step (lagged): B^T B (K, 12, 12), its entries' rows and columns and which of
        them are the skins' (not the obstacles')."""
        if self._majorant_parts is None:
            n = 3 * self.contact.n_dynamic
            ids, B, coefficient = self._stencils()
            BtB = np.einsum("kai,kaj->kij", B, B)
            dofs = (3 * ids[:, :, None] + np.arange(3)).reshape(len(ids), -1)
            rows, cols = np.repeat(dofs, dofs.shape[1], axis=1).ravel(), np.tile(dofs, (1, dofs.shape[1])).ravel()
            self._majorant_parts = ids, B, coefficient, BtB, rows, cols, (rows < n) & (cols < n)
        return self._majorant_parts

    def _stencils(self):
        """Each pair's vertices (K, 4; a pair of fewer padded with vertex 0 and zero columns),
        B = T^T Gamma (K, 2, 12) and w mu N (K,): lagged, fixed over the step."""
        if self._stencil is None:
            mesh = self.contact.mesh
            ids = np.zeros((len(self), 4), np.int64)
            B = np.zeros((len(self), 2, 12))
            coefficient = np.zeros(len(self))
            edges, faces = mesh.edges, mesh.faces      # (each a copy out of ipctk: once, not per pair)
            for k, c in enumerate(self.tangential):
                # (a plane's pair has its one vertex: read alone, a quarter of vertex_ids' cost)
                vertices = [c.vertex_id] if isinstance(c, ipctk.PlaneVertexTangentialCollision) else \
                    [i for i in c.vertex_ids(edges, faces) if i >= 0]
                ids[k, :len(vertices)] = vertices
                B[k, :, :3 * len(vertices)] = c.tangent_basis.T @ c.relative_velocity_jacobian()
                coefficient[k] = c.weight * c.mu_k * c.normal_force_magnitude
            self._stencil = ids, B, coefficient
        return self._stencil
