"""Time: one implicit step of every moving skin of a scene as the minimum of incremental
potentials, and the substeps that carry the scene from one frame to the next.

The integrator: TR-BDF2 (Bank et al. 1985; Hosea & Shampine 1996), a one-step,
second-order, L-stable composite.  A step of length h is two implicit stages,
each the minimum of an incremental potential over the end positions x:

  1. the trapezoidal rule over gamma h (gamma = 2 - sqrt 2), every conservative
     force f = -dE/dx (membrane, gas, gravity, buoyancy, contact barrier, string,
     a prescribed volume's pressure) at both ends, the dissipative ones
     f = -dP/dv (drag, the rubber's viscosity, friction) at the end:

         x1 = x0 + h/2 (v0 + v1),  M v1 = M v0 + h/2 (f(x0) + f(x1)) + h f_d(v1)
         Phi(x) = (1/h^2)|x - x_hat|_M^2 + E(x)/2 + (h/2) P(v(x)),
         x_hat = x0 + h v0 + h^2/4 M^-1 f(x0),   v(x) = (2/h)(x - x0) - v0;

  2. BDF2 through t, t + gamma h and t + h, which is backward Euler of length
     k = h (1 - gamma)/(2 - gamma) from the virtual state X = c1 x_g - c0 x0,
     W = c1 v_g - c0 v0 (c1 = 1/(gamma (2 - gamma)), c0 = (1 - gamma)^2 c1):

         Phi(x) = (1/(2k^2))|x - (X + k W)|_M^2 + E(x) + k P(v(x)),   v(x) = (x - X)/k.

(E the potentials, P the dissipation potentials: ``energies``.)  Why this rule.
A balloon is a stiff system: its sealed gas is nearly incompressible (the
breathing mode of a 30 cm balloon rings at ~10^4 rad/s), its contacts are
barriers, its friction static; at 24 fps these modes have omega h in the
hundreds.  The trapezoidal rule alone keeps every such mode ringing at full
amplitude for ever (the volume and pressure flicker from step to step), and
backward Euler, which kills them, also bleeds a swing's energy at a rate ~
omega^2 h (half of a pendulum's in 2 s at 24 fps).  TR-BDF2 is L-stable — the
stiff modes are gone within a step — yet second order with a small error
constant: a string pendulum (omega = 3/s) keeps its energy to 1e-4 over 2 s at
24 fps, a 10 Hz wobble loses a fifth of it at 96 steps per second (the
balloon's own wobbles are much faster and are damped as rubber damps them).
BDF2 alone loses 60 times more of the swing's energy.  Both stages put the
positions where the contact barrier and the CCD see them (no midpoint
extrapolation past an obstacle), so "never intersecting" holds at every state.

Each stage is Newton's method on Phi (the sealed gases' rank-one parts by
Sherman-Morrison-Woodbury; a prescribed volume by an augmented Lagrangian whose
multiplier is the gauge pressure), each Newton step cut to the part that
continuous collision detection (and the string's own limit) proves free of
collisions, then backtracked on Phi.  Its matrix is projected on demand
(Longva et al. 2023): the exact Hessian wherever CHOLMOD's L L^T finds it
positive definite, else the projected one (slack membrane elements and barrier
pairs clamped to their positive parts); friction's curvature along a
pair's slip is the majorising one where the slip turned back (energies/contact.py
``Friction.power_hessian``).  Projecting where it is not needed slows
Newton to a linear crawl: the sum of clamped element Hessians is stiffer than the
system, and a skin leaving the floor took twice the iterations with it.  The barrier's
stiffness starts and adapts as IPC's does.  Converged when the Newton step moves
no vertex faster than VELOCITY_TOL times the system's size per second and every
prescribed volume is met.  After a small whole step, convergence is tested first on
the last factorised matrix, and in a contact's crawling tail the next step
is taken on it (chord steps, CHORD_STEPS).

Substeps.  A frame of length T is walked in substeps T/2^k: k grows when a
step fails (Newton does not converge, an obstacle's move cannot be made without
a collision) or its error estimate is over ACCURACY (by as many halvings as an
estimate falling as h^2 asks to come REFINE_MARGIN under it; a step whose first stage alone
is already over is refused before its second), and shrinks after steps well inside it.  The estimate is the jerk of each body's motion as a whole:
h^2/6 |a - a_prev|, a a body's mean acceleration over a step (its momentum's
change over its mass), against ACCURACY times the system's size — a contact,
a string snapping taut, the hand letting go refine the steps around them.
Everything is deterministic (ipctk runs on one thread): the same start gives
the same bits.

Units: SI throughout (metres, seconds, kilograms, pascals); the scene converts.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import ipctk
import numpy as np

from .energies import (Contact, Drag, Elastic, Gravity, Inertia, Obstacle, SealedGas, Tether, Velocity, Viscosity,
                       PrescribedVolume, VolumeMoment)
from .energies.base import block_indices
from .energies.contact import PARKED, Friction
from .energies.elastic import Skins, joined
from .energies.drag import facing_weights
from .energies.tether import stiffness_for
from .linear import Factoriser, key_positions, merged_entries, one_blas_thread
from .membrane import Membrane
from .solver import SolveError
from ..lazy import lazy_module

sp = lazy_module("scipy.sparse")   # at the first matrix (povballoon/lazy.py)

#: Newton has converged when its step moves no vertex faster than this share of the system's size
#: per second (0.6 mm/s in a 30 cm scene: 0.03 mm a frame).  A step dx = H^-1 g with H ~ M/h^2
#: moves a vertex at dx/h ~ h g/m, the speed a force g left over would give it within the step:
#: the tolerance is on the residual force, scaled by the masses and the step.
VELOCITY_TOL = 2e-3
#: a prescribed volume is met to this share of it
VOLUME_TOL = 1e-6
MAX_NEWTON = 40
#: chord steps: in Newton's tail where a skin touches something (the last step a full one, under
#: CHORD_SIZE times the tolerance, the contacts the same) the next step reuses the last factorised
#: matrix, up to CHORD_STEPS in a row while each shrinks the step by CHORD_RATE or more (the line
#: search still guards descent).  There the tail crawls (the step shrinking by 0.2-0.6 an iteration:
#: the barrier's and friction's lagged, projected parts), and a chord step costs ~9 ms of a fresh
#: one's ~23 (specs/drop.yaml frames 26-27: 16% less CPU, docs/dynamics.md 'Cost'); without
#: contact Newton converges as Newton does, and chord steps there took 25% more iterations
CHORD_STEPS = 3
CHORD_SIZE = 30.0
CHORD_RATE = 0.5
#: the augmented Lagrangian's penalty on a prescribed volume: rho = PENALTY p_atm / V*
PENALTY = 10
#: the substeps' local error (of the bodies' motion as a whole) stays below this share of the system's size
ACCURACY = 1e-3
#: the same share where a skin touches something (the floor, a prop, another skin): a contact's
#: force jumps as it is made, and resolving that jump to ACCURACY takes a bounce to steps of a
#: 64th of a frame.  Measured on specs/drop.yaml, frames 22-40 (docs/dynamics.md 'Cost'): at
#: 1e-3 the bounce rises 166.9 mm in 49.7 CPU s; at 3e-3 163.3 mm (2% lower) in 39.3 s; at 1e-2
#: 141.9 mm (15% lower, visibly: the L-stable steps damp the impact) in 25.0 s
CONTACT_ACCURACY = 3e-3
#: the weight of the shape's error estimate (module docstring) beside the motion's as a whole
SHAPE_WEIGHT = 0.5
#: a refused substep is refined as far as its estimate falling as h^2 would put this many times
#: under the allowed (:func:`_refined`)
REFINE_MARGIN = 2.0
#: substeps are T / 2^k for k up to this
MAX_LEVEL = 12
#: IPC's activation distance d_hat of the contact barrier (m), at most; smaller where the rest
#: skins have primitives closer than twice it (a rolled neck lip)
CONTACT_DISTANCE = 1e-3
#: the barrier's stiffness doubles whenever a contact comes closer than this share of d_hat
CLOSE = 1e-2
#: IPC's starting barrier stiffness has a floor that grows with the square of the scene's bounding
#: box's diagonal (``ipctk.initial_barrier_stiffness``); a plane has no box, and the floor's
#: stiffness was found with the plane a still triangle whose inscribed circle's radius was 20 times
#: the system's size (at least 20 m), its box's diagonal sqrt(21) times that: a scene with a plane
#: keeps that diagonal (specs/drop.yaml: 91.7 m, kappa 2.1e8 through the impact; from the skin's
#: 0.47 m it would be ~5e5, and a tenth of 2.1e8 did not finish frame 26 in ten minutes)
PLANE_DIAGONAL = 20.0 * math.sqrt(21.0)
#: a body gone (burst) is parked this far (m) from the obstacles out of play and from the next one
PARK_SPACING = 100.0
#: the string's barrier acts on the last this many metres of its slack
TETHER_SLACK = 1e-3
#: Coulomb friction of rubber on the floor, props, fingers and rubber; the slip speed (m/s) below
#: which it holds smoothly (IPC's eps_v: a skin resting under a small tangential load F creeps at
#: ~STATIC_SPEED F / (2 mu N), at STATIC_SPEED under the full mu N).  It was 1e-3: over a step of h its static
#: zone is eps_v h of slip (1.5 micrometres at an eighth of a frame), and the Newton steps of a skin
#: squashed on the floor, ~0.1 mm, went to and fro across it -- the friction's rise over the step
#: outweighed the rest's fall and the line search cut the step to 1/8-1/32, stage after stage
#: (specs/drop.yaml frame 26: at 3e-3, 165 -> 137 Newton iterations)
FRICTION = 0.5
STATIC_SPEED = 3e-3
#: TR-BDF2's intermediate time (Bank et al. 1985): the trapezoidal stage covers gamma h
GAMMA = 2.0 - math.sqrt(2.0)
#: gas densities at 101325 Pa, 20 C (kg/m^3), and the reference pressure
GAS_DENSITY = {"air": 1.204, "helium": 0.1664}
REFERENCE_PRESSURE = 101325.0


@dataclass
class Work:
    """What a :class:`Dynamics` has done so far, refused substeps' work included: substeps tried
    and refused, Newton iterations, matrices factorised (each call of CHOLMOD's numeric
    factorisation: a positive-definite attempt that fails counts, a chord step does not), the line
    search's halvings, and the Newton steps CCD cut short (the collision-free share under 1)."""

    substeps: int = 0
    refused: int = 0
    iterations: int = 0
    factorisations: int = 0
    halvings: int = 0
    ccd_cuts: int = 0

    def copy(self) -> "Work":
        return replace(self)

    def since(self, before: "Work") -> "Work":
        return Work(**{k: getattr(self, k) - getattr(before, k) for k in self.__dataclass_fields__})


class _StepFailed(Exception):
    """A substep could not be taken at this size (the driver halves it)."""


class _TooCoarse(Exception):
    """A substep's first stage alone is already over the local error allowed: args[0] is by how
    many times (the driver refines as for a whole step's estimate, without the second stage)."""


@dataclass(frozen=True)
class Body:
    """One balloon of the system, SI.

    membrane:    its skin (rest in m, thickness in m, the law's mu in Pa)
    density:     rubber density (kg/m^3)
    gas_density: the gas's density at REFERENCE_PRESSURE (kg/m^3)
    gamma:       the sealed gas's exponent (1.4 air, 1.66 helium, 1 isothermal)
    drag:        drag coefficient C_d
    damping:     the rubber's retardation time tau (s, ``energies/damping.py``)
    held:        (n,) bool — the vertices the hand holds while it holds the balloon
    neck:        the vertex a string is tied to
    """

    membrane: Membrane
    density: float
    gas_density: float
    gamma: float
    drag: float = 0.0
    damping: float = 0.0
    held: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    neck: int = 0

    @property
    def n(self) -> int:
        return len(self.membrane.rest)

    def rubber_masses(self) -> np.ndarray:
        """(n,) kg: density x thickness x area, a third of each face to each corner."""
        m = self.membrane
        per_face = self.density * m.weight / 3.0
        return np.bincount(m.faces.ravel(), np.repeat(per_face, 3), minlength=self.n)

    @classmethod
    def scaled(cls, membrane: Membrane, unit: float, held: np.ndarray, **keys) -> "Body":
        """A body from a membrane in storyboard units (lengths x ``unit`` metres; the law's mu
        is already in Pa under dynamics) with the vertices ``held`` by the hand."""
        thickness = membrane.weight / membrane.rest_area
        si = Membrane(membrane.rest * unit, membrane.faces, thickness * unit, membrane.law)
        return cls(si, held=np.asarray(held, dtype=bool), **keys)

    def area_shares(self) -> np.ndarray:
        """(n,) float summing to 1: each vertex's share of the rest area (the gas's mass goes so)."""
        m = self.membrane
        share = np.bincount(m.faces.ravel(), np.repeat(m.rest_area / 3.0, 3), minlength=self.n)
        return share / share.sum()


@dataclass(frozen=True)
class Tie:
    """A string from a body's neck to ``anchor`` (3,) m, ``length`` m."""

    anchor: np.ndarray
    length: float


@dataclass(frozen=True)
class World:
    """What surrounds the bodies, SI: gravity (3,), air density, outside pressure, planes
    ((normal, point) pairs), still meshes ((Obstacle, (k, 3) vertices) pairs: props),
    obstacles (triangle meshes the scene moves), friction."""

    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, -9.81, 0.0]))
    air_density: float = 1.2
    air_pressure: float = 101325.0
    planes: tuple = ()
    meshes: tuple = ()
    obstacles: tuple[Obstacle, ...] = ()
    friction: float = FRICTION


@dataclass(frozen=True)
class Controls:
    """What the scene prescribes at one instant, per body: the gas volume (m^3, None: sealed),
    whether the hand holds it and where its held vertices are ((h, 3) or None: where they
    rest), its string (or None); where the obstacles' vertices are ((K, 3)); and per body whether
    it is gone (burst: out of the integration, :meth:`Dynamics.park`; () none)."""

    volumes: tuple
    held: tuple
    hands: tuple
    ties: tuple
    obstacles: np.ndarray
    gone: tuple = ()


@dataclass(frozen=True)
class State:
    """The system at time t (s): positions and velocities (N, 3), per body the gauge pressure
    (Pa) and, once sealed, its gas (absolute pressure, volume) at sealing; the obstacles'
    positions; the substep level the next frame starts with; the work done so far."""

    t: float
    x: np.ndarray
    v: np.ndarray
    pressure: tuple
    sealed: tuple
    obstacles: np.ndarray
    level: int = 0
    substeps: int = 0
    newton: int = 0
    accelerations: tuple | None = None


class Dynamics:
    """The moving skins of a scene (``bodies``, one after the other in x) in ``world``."""

    def __init__(self, bodies: tuple[Body, ...], world: World):
        self.bodies, self.world = tuple(bodies), world
        self.starts = np.concatenate([[0], np.cumsum([b.n for b in bodies])]).astype(int)
        self.n = int(self.starts[-1])
        self.faces = np.concatenate([b.membrane.faces + s for b, s in zip(bodies, self.starts)])
        self.rest = np.concatenate([b.membrane.rest for b in bodies])
        self.rubber = np.concatenate([b.rubber_masses() for b in bodies])
        self.shares = [b.area_shares() for b in bodies]
        self.order = np.concatenate([b.membrane.solve_order + 3 * s for b, s in zip(bodies, self.starts)])
        self.position = np.empty_like(self.order)
        self.position[self.order] = np.arange(len(self.order))
        self.size = float(np.linalg.norm(self.rest.max(axis=0) - self.rest.min(axis=0)))
        # the planes are the contact's own (energies/contact.py); the still meshes are obstacles,
        # before the ones the scene moves
        still = [(o, np.asarray(v, dtype=np.float64)) for o, v in world.meshes]
        self.still = np.vstack([pos for _, pos in still]) if still else np.zeros((0, 3))
        obstacles = tuple(o for o, _ in still) + tuple(world.obstacles)
        moving = np.zeros((sum(o.n_vertices for o in world.obstacles), 3))
        rest_all = np.vstack([self.rest, self.still, moving])
        d_hat = min(CONTACT_DISTANCE, 0.5 * _closest_rest_distance(self))
        self.contact = Contact(rest_all, self.faces, self.n, obstacles, tuple(world.planes), d_hat=d_hat)
        self.contact.extent = PLANE_DIAGONAL * max(1.0, self.size) if world.planes else 0.0
        self.linear = _Linear(self)
        self._started = False                       # the first advance checks its start (_check_start)
        #: the work done by this object, that of steps refused and retried smaller too (State.newton
        #: counts the kept steps' iterations only): what the bench reports (:class:`Work`)
        self.work = Work()
        self._kappa_max = None
        self._joined: dict = {}                     # (first, stop) -> a run of bodies' joined membrane
        self._all_runs: list | None = None          # every body's runs (:meth:`admissible`)

    # --- the state ------------------------------------------------------------------

    def rest_state(self, controls: Controls) -> State:
        x = self.rest.copy()
        return State(0.0, x, np.zeros_like(x), tuple(0.0 for _ in self.bodies), tuple(None for _ in self.bodies),
                     self.obstacles(controls))

    def obstacles(self, controls: Controls) -> np.ndarray:
        """(K, 3): every obstacle vertex at ``controls`` — the planes', then the moving ones'."""
        return np.vstack([self.still, np.asarray(controls.obstacles, dtype=np.float64).reshape(-1, 3)])

    def body_slice(self, i: int) -> slice:
        return slice(int(self.starts[i]), int(self.starts[i + 1]))

    def masses(self, state: State, controls: Controls) -> np.ndarray:
        """(N,) kg: rubber, and each body's gas spread by rest area."""
        mass = self.rubber.copy()
        for i, body in enumerate(self.bodies):
            mass[self.body_slice(i)] += self.gas_mass(i, state, controls) * self.shares[i]
        return mass

    def gas_mass(self, i: int, state: State, controls: Controls) -> float:
        body = self.bodies[i]
        if state.sealed[i] is not None:
            p0, v0 = state.sealed[i]
            return body.gas_density * p0 / REFERENCE_PRESSURE * v0
        volume = body.membrane.volume(state.x[self.body_slice(i)])
        return body.gas_density * (self.world.air_pressure + state.pressure[i]) / REFERENCE_PRESSURE * volume

    def pinned(self, controls: Controls, hands_only: bool = False) -> np.ndarray:
        """(N,) bool: the vertices held by a hand, and (unless ``hands_only``) every vertex of a
        body gone."""
        out = np.zeros(self.n, dtype=bool)
        for i, body in enumerate(self.bodies):
            if self.gone(controls, i) and not hands_only:
                out[self.body_slice(i)] = True
            elif controls.held[i] and len(body.held):
                out[self.body_slice(i)] = body.held
        return out

    @staticmethod
    def gone(controls: Controls, i: int) -> bool:
        """Is body i out of the integration (burst) at ``controls``?"""
        return bool(controls.gone) and bool(controls.gone[i])

    def park(self, state: State, controls: Controls) -> State:
        """``state`` with every body gone at ``controls`` (a burst balloon: its shreds are drawn
        from its skin's motion at the burst, deform/burst.py) parked: its skin moved as it is,
        still, PARK_SPACING apart beside the obstacles out of play (energies/contact.py PARKED),
        where no broad phase finds it; pinned there and without its energies (:meth:`conservative`),
        it holds nothing off and weighs nothing."""
        if not any(controls.gone):
            return state
        x, v = state.x.copy(), state.v.copy()
        accelerations = None if state.accelerations is None else list(state.accelerations)
        for i in range(len(self.bodies)):
            sl = self.body_slice(i)
            if self.gone(controls, i) and x[sl, 1].mean() > 0.5 * PARKED[1]:
                x[sl] = x[sl] - x[sl].mean(axis=0) + PARKED + np.array([(i + 1) * PARK_SPACING, 0.0, 0.0])
                v[sl] = 0.0
                if accelerations is not None:
                    accelerations[i] = np.zeros(3)
        return replace(state, x=x, v=v, accelerations=None if accelerations is None else tuple(accelerations))

    def sealed_for(self, state: State, controls: Controls) -> tuple:
        """Each body's sealed gas for a step to ``controls``: sealed where the volume is no longer
        prescribed, at the pressure and volume it has now."""
        out = []
        for i, body in enumerate(self.bodies):
            if controls.volumes[i] is not None:
                out.append(None)
            elif state.sealed[i] is not None:
                out.append(state.sealed[i])
            else:
                volume = body.membrane.volume(state.x[self.body_slice(i)])
                out.append((self.world.air_pressure + state.pressure[i], volume))
        return tuple(out)

    # --- energies ---------------------------------------------------------------------

    def conservative(self, mass: np.ndarray, sealed: tuple, controls: Controls | None = None) -> list:
        """The smooth conservative terms E_A: membranes, sealed gases, gravity, buoyancy (of the
        bodies not gone at ``controls``)."""
        w = self.world
        here = [controls is None or not self.gone(controls, i) for i in range(len(self.bodies))]
        terms: list = [self._elastic(first, stop) for first, stop in self._runs(here)]
        for i, (body, s) in enumerate(zip(self.bodies, self.starts)):
            if sealed[i] is not None and here[i]:
                terms.append(SealedGas(body.membrane, int(s), self.n, sealed[i][0], sealed[i][1], body.gamma,
                                       w.air_pressure))
        if all(here):
            terms.append(Gravity(mass, w.gravity))
            if w.air_density > 0.0:
                terms.append(VolumeMoment(self.faces, self.n, w.air_density, w.gravity))
            return terms
        weighed = np.concatenate([np.full(b.n, float(k)) for b, k in zip(self.bodies, here)])
        terms.append(Gravity(mass * weighed, w.gravity))
        if w.air_density > 0.0:
            faces = [b.membrane.faces + s for b, s, k in zip(self.bodies, self.starts, here) if k]
            if faces:
                terms.append(VolumeMoment(np.concatenate(faces), self.n, w.air_density, w.gravity))
        return terms

    def _runs(self, here: list) -> list[tuple[int, int]]:
        """The bodies ``here`` in runs (first, stop) of neighbours in x whose skins share a law
        (one :class:`Skins` term each, :meth:`_elastic`)."""
        runs: list = []
        for i, k in enumerate(here):
            if not k:
                continue
            m = self.bodies[i].membrane
            if runs and runs[-1][1] == i and self.bodies[runs[-1][0]].membrane.law == m.law \
                    and self.bodies[runs[-1][0]].membrane.relaxed == m.relaxed:
                runs[-1] = (runs[-1][0], i + 1)
            else:
                runs.append((i, i + 1))
        return runs

    def _elastic(self, first: int, stop: int):
        """The strain energy of the bodies first..stop - 1: one skin's :class:`Elastic`, or several
        skins' :class:`Skins` (one pass over all their triangles: specs/crowd.yaml's six skins, an
        evaluation per skin cost about one of a 704-triangle skin, the numpy calls' own cost)."""
        if stop - first == 1:
            return Elastic(self.bodies[first].membrane, int(self.starts[first]), self.n)
        return Skins(*self._membrane(first, stop), int(self.starts[first]), self.n)

    def _membrane(self, first: int, stop: int) -> tuple:
        """(the membrane of the bodies first..stop - 1, joined where several: energies/elastic.py
        ``joined``, made once; per skin its vertex start and triangles there)."""
        if stop - first == 1:
            return self.bodies[first].membrane, None
        if (first, stop) not in self._joined:
            self._joined[first, stop] = joined(tuple(b.membrane for b in self.bodies[first:stop]))
        return self._joined[first, stop]

    def admissible(self, x: np.ndarray) -> bool:
        """Is every skin's law defined at x (``Membrane.admissible``), the gone ones' too?  One
        pass per run of skins of one law (:meth:`_runs`)."""
        if self._all_runs is None:
            self._all_runs = self._runs([True] * len(self.bodies))
        return all(self._membrane(first, stop)[0].admissible(x[self.starts[first]:self.starts[stop]])
                   for first, stop in self._all_runs)

    def strings(self, controls: Controls, mass: np.ndarray) -> list[Tether]:
        """The strings tied at ``controls``, each barrier as stiff as its body's weight and
        buoyancy need (energies/tether.py)."""
        w = self.world
        g = float(np.linalg.norm(w.gravity))
        out = []
        for i, body in enumerate(self.bodies):
            tie = controls.ties[i]
            if tie is not None and not self.gone(controls, i):
                sl = self.body_slice(i)
                load = float(mass[sl].sum()) * g + w.air_density * body.membrane.volume(body.membrane.rest) * g
                out.append(Tether(int(self.starts[i]) + body.neck, tie.anchor, tie.length, TETHER_SLACK,
                                  stiffness_for(max(load, 1e-9), TETHER_SLACK), self.n))
        return out

    def energy(self, state: State, controls: Controls) -> dict[str, float]:
        """The system's energies (J): kinetic, elastic (from the rest skins), gas (the sealed gases'
        potential from their sealing), gravity (of the masses, from y = 0), buoyancy and the
        strings' barriers; 'total' their sum."""
        mass = self.masses(state, controls)
        sealed = self.sealed_for(state, controls)
        out = {"kinetic": 0.5 * float(np.dot(mass, np.einsum("ni,ni->n", state.v, state.v)))}
        names = {Elastic: "elastic", Skins: "elastic", SealedGas: "gas", Gravity: "gravity", VolumeMoment: "buoyancy",
                 Tether: "string"}
        for term in self.conservative(mass, sealed, controls) + self.strings(controls, mass):
            key = names[type(term)]
            out[key] = out.get(key, 0.0) + term.value(state.x)
        out["total"] = sum(out.values())
        return out

    # --- one step ---------------------------------------------------------------------

    def step(self, state: State, h: float, controls_at, early: bool = False) -> State:
        """The state h seconds on by one TR-BDF2 step (module docstring); ``controls_at(t)`` is
        what the scene prescribes at time t.  _StepFailed where this step size cannot make it
        (the caller halves it); ``early``: _TooCoarse where the first stage's motion alone is
        already over the local error allowed (:meth:`allowed_error`), before the second stage."""
        mid, end = controls_at(state.t + GAMMA * h), controls_at(state.t + h)
        sealed = self.sealed_for(state, end)
        mass = self.masses(state, end)
        # stage 1: the trapezoidal rule over gamma h
        x_mid, v_mid, p_mid, n1 = self._stage(state.x, state.v, state.pressure, state.obstacles, GAMMA * h, mid,
                                              sealed, mass, trapezoidal=True)
        if early and state.accelerations is not None:
            # the jerk the first stage shows, scaled to the whole step: a skin meeting the floor
            # within it already shows the impact's (specs/drop.yaml frame 26, a whole frame's step:
            # 12 times the allowed after the first stage, 14 after both), and the second stage of
            # a step that will be refused is its dearer half (it presses the skin into the floor)
            reached = self.mean_accelerations(state, replace(state, t=state.t + GAMMA * h, x=x_mid, v=v_mid), mid)
            over = self.local_error(state.accelerations, reached, h) / self.allowed_error(state.x, x_mid)
            if over > 1.0:
                raise _TooCoarse(over)
        # stage 2: BDF2 through t, t + gamma h, t + h, i.e. backward Euler of a h from (X, W)
        c1, c0 = 1.0 / (GAMMA * (2.0 - GAMMA)), (1.0 - GAMMA) ** 2 / (GAMMA * (2.0 - GAMMA))
        k = (1.0 - GAMMA) / (2.0 - GAMMA) * h
        X, W = c1 * x_mid - c0 * state.x, c1 * v_mid - c0 * state.v
        # Newton's start: the quadratic through x0 (with v0) and the stage-1 end, extrapolated to
        # t + h (where the shape's error estimate measures x1 from, below; exact in free fall).  It
        # was x_mid + k v(x_mid), a line: specs/drop.yaml frames 2-45 took 1078 -> 939 Newton
        # iterations, frames 26-27 210 -> 190, the bounce's top 139.21 -> 139.27 mm (docs/dynamics.md)
        curve = (x_mid - state.x - GAMMA * h * state.v) / (GAMMA * h) ** 2
        extrapolated = state.x + h * state.v + curve * h * h
        x1, v1, p1, n2 = self._stage(x_mid, W, p_mid, self.obstacles(mid),
                                     k, end, sealed, mass, trapezoidal=False, base=X, guess=extrapolated)
        pinned = self.pinned(end)
        v1 = np.where(pinned[:, None], (x1 - state.x) / h, v1)
        pressure = list(p1)
        for i, body in enumerate(self.bodies):
            if sealed[i] is not None:
                p0, v_seal = sealed[i]
                pressure[i] = p0 * (v_seal / body.membrane.volume(x1[self.body_slice(i)])) ** body.gamma \
                    - self.world.air_pressure
        # the shape's local error: x1 against the quadratic through x0 (with v0) and the stage-1 end,
        # extrapolated to t + h; both are second order, their difference O(h^3)
        departure = np.where(pinned[:, None], 0.0, x1 - extrapolated)
        self.last_shape_error = float(np.sqrt(np.mean(np.einsum("ni,ni->n", departure, departure))))
        return State(state.t + h, x1, v1, tuple(pressure), sealed, self.obstacles(end), state.level,
                     state.substeps + 1, state.newton + n1 + n2, state.accelerations)

    def _stage(self, x0: np.ndarray, v0: np.ndarray, pressure0: tuple, obstacles0: np.ndarray, h: float,
               controls: Controls, sealed: tuple, mass: np.ndarray, trapezoidal: bool, base: np.ndarray | None = None,
               guess: np.ndarray | None = None):
        """One implicit stage of length h from positions x0 (velocities v0) to ``controls``:
        the trapezoidal rule (forces at both ends), or backward Euler from the virtual start
        (base, v0) (x0 is then only where Newton starts, the stage-1 end).  ``guess``: where
        Newton heads from x0 (as far as CCD lets it), x0 + h v(x0) if None.  Returns (x, v,
        pressures, Newton iterations)."""
        w = self.world
        start_x = x0
        if base is None:
            base = x0
        pinned = self.pinned(controls)
        free = np.repeat(~pinned, 3).astype(np.float64)
        freev = ~pinned

        conservative = self.conservative(mass, sealed, controls)
        ties = self.strings(controls, mass)
        for tether in ties:
            if tether.slack(start_x) <= 0.0:
                raise SolveError(f"a string of length {tether.length:.4g} m is tied to a neck "
                                 f"{tether.length - tether.slack(start_x):.4g} m from its anchor")
        constrained = [i for i in range(len(self.bodies))
                       if controls.volumes[i] is not None and not self.gone(controls, i)]
        constraints = [PrescribedVolume(self.bodies[i].membrane, int(self.starts[i]), self.n, controls.volumes[i],
                                        pressure0[i], PENALTY * w.air_pressure / controls.volumes[i])
                       for i in constrained]
        contact = self.contact
        contact.place_obstacles(obstacles0)

        if trapezoidal:
            # Phi = (1/h^2)|x - x_hat|_M^2 + E(x)/2 + (h/2) P(v(x)),  v = (2/h)(x - x0) - v0
            force0 = -sum(t.gradient(x0) for t in conservative)
            for c in constraints:
                force0 = force0 + c.mu * c.volume_gradient(x0)
            coefficient, weight, dissipation_weight = 2.0 / (h * h), 0.5, 0.5 * h
            velocity = Velocity(2.0 / h, x0, v0)
            smooth_predictor = x0 + h * v0 + 0.25 * h * h * force0 / mass[:, None]
        else:
            # Phi = (1/(2h^2))|x - (X + h W)|_M^2 + E(x) + h P(v(x)),  v = (x - X)/h
            coefficient, weight, dissipation_weight = 1.0 / (h * h), 1.0, h
            velocity = Velocity(1.0 / h, base, np.zeros_like(v0))
            smooth_predictor = base + h * v0

        # the barrier's stiffness, as IPC starts it: balanced against the other forces at the start
        smooth = Inertia(mass, smooth_predictor, coefficient)
        others = (smooth.gradient(start_x) + weight * sum(t.gradient(start_x) for t in conservative)) * freev[:, None]
        kappa, kappa_max = contact.initial_stiffness(start_x, others, float(np.mean(mass)))
        contact.kappa = kappa
        if trapezoidal:
            force0 = force0 - contact.gradient(x0) - sum(t.gradient(x0) for t in ties)
            accel0 = np.where(freev[:, None], force0 / mass[:, None], 0.0)
            inertia = Inertia(mass, x0 + h * v0 + 0.25 * h * h * accel0, coefficient)
        else:
            inertia = smooth
        dissipations: list = []
        if w.friction > 0.0 and contact.active(start_x) > 0:
            obstacle_velocity = (self.obstacles(controls) - obstacles0) / h
            friction = contact.friction(start_x, w.friction, STATIC_SPEED, velocity, dissipation_weight,
                                        obstacle_velocity)
            if len(friction):
                dissipations.append(friction)

        # Newton's start: the hand's vertices where it holds them, the obstacles moved to the end
        start = start_x.copy()
        for i, body in enumerate(self.bodies):
            if controls.held[i] and len(body.held) and controls.hands[i] is not None:
                start[self.body_slice(i)][body.held] = controls.hands[i]
        obstacles1 = self.obstacles(controls)
        moving = None
        if guess is None:
            guess = start_x + h * (v0 if trapezoidal else velocity(start_x))
        guess = np.where(freev[:, None], guess, start)
        if not self.pinned(controls, hands_only=True).any() and np.array_equal(obstacles0, obstacles1):
            # nothing moved by the scene: Newton starts as far along the guess as the line search's
            # CCD lets a step go (a skin falling onto the floor starts at it, not a step above it;
            # the exact CCD, ~40 times dearer, is not needed to start from a free state)
            move = guess - start_x
            start = start_x + min([1.0, contact.max_step(start_x, move)] + [t.max_step(start_x, move) for t in ties]) \
                * move
        elif all(t.slack(guess) > 0 for t in ties) and contact.obstacle_move_is_free(start_x, guess, obstacles0,
                                                                                       obstacles1):
            start = guess
        elif not contact.obstacle_move_is_free(start_x, start, obstacles0, obstacles1):
            if np.array_equal(obstacles0, obstacles1) or not contact.obstacle_move_is_free(start_x, start, obstacles0,
                                                                                            obstacles0):
                raise _StepFailed("the hand's move would pass a skin through something")
            moving = (obstacles0, obstacles1)       # a finger pressing a skin: moved within Newton
        contact.place_obstacles(obstacles1 if moving is None else obstacles0)

        # the dissipations at the stage's end, lagged at its start
        here = [not self.gone(controls, i) for i in range(len(self.bodies))]
        drag_faces = [(b, s) for b, s, k in zip(self.bodies, self.starts, here) if b.drag > 0.0 and k]
        v_start = v0 if trapezoidal else velocity(start_x)
        if w.air_density > 0.0 and drag_faces:
            faces = np.concatenate([b.membrane.faces + s for b, s in drag_faces])
            cd = np.concatenate([np.full(len(b.membrane.faces), b.drag) for b, _ in drag_faces])
            weights = facing_weights(start_x, v_start, faces, 0.5 * w.air_density) * cd
            dissipations.append(Drag(faces, self.n, weights, velocity, dissipation_weight))
        for body, s, k in zip(self.bodies, self.starts, here):
            if body.damping > 0.0 and k:
                dissipations.append(Viscosity(body.membrane, int(s), self.n, body.damping, start_x, velocity,
                                              dissipation_weight))

        problem = _Problem(self, inertia, conservative + ties + [contact], dissipations, constraints, free, weight)
        x, iterations = problem.minimise(start, h, kappa_max, moving)
        pressure = list(pressure0)
        for i, c in zip(constrained, constraints):
            pressure[i] = float(c.mu)
        return x, velocity(x), tuple(pressure), iterations

    def mean_accelerations(self, before: State, after: State, controls: Controls) -> tuple:
        """Each body's mean acceleration over the step (m/s^2): the change of its momentum
        over its mass, over h (every force that moves it as a whole: gravity, buoyancy, the
        floor, props and fingers, drag, the string, the hand)."""
        h = after.t - before.t
        mass = self.masses(after, controls)
        out = []
        for i in range(len(self.bodies)):
            sl = self.body_slice(i)
            m = mass[sl]
            out.append((m @ after.v[sl] - m @ before.v[sl]) / (float(m.sum()) * h))
        return tuple(out)

    def allowed_error(self, before: np.ndarray, after: np.ndarray) -> float:
        """The local error (m) a substep from skins ``before`` to ``after`` may make: ACCURACY of
        the system's size, CONTACT_ACCURACY where a skin touches something at either end."""
        touching = self.contact.active(after) or self.contact.active(before)
        return (CONTACT_ACCURACY if touching else ACCURACY) * self.size

    def _impact_level(self, state: State, h: float, controls: Controls) -> int:
        """The level a whole frame's step from ``state`` starts at where its free flight meets
        something it does not touch yet (0: it does not): the first level whose step ends before the
        contact (CCD's collision-free share s of the move h v: T / 2^k <= s T).  Without it such a step's first stage
        was solved to the end and then refused by its error (specs/drop.yaml frame 26: 13 Newton
        iterations, CCD cutting 8 of them as the skin reached the floor, refused at 12 times the
        allowed and refined to an eighth, the level this gives).  Only from whole frames: from the
        finer steps after it the contact is within reach again and again (each would refine the next),
        and the error rule takes over there.  Not where the scene moves an obstacle or the hand."""
        contact = self.contact
        if self.pinned(controls, hands_only=True).any() or not np.array_equal(state.obstacles,
                                                                               self.obstacles(controls)):
            return 0
        contact.place_obstacles(state.obstacles)
        if contact.active(state.x):
            return 0
        move = np.where(self.pinned(controls)[:, None], 0.0, h * state.v)
        share = contact.max_step(state.x, move)
        if share >= 1.0:
            return 0
        return min(MAX_LEVEL, max(1, math.ceil(math.log2(1.0 / max(share, 2.0 ** -MAX_LEVEL)))))

    def local_error(self, previous: tuple | None, current: tuple, h: float) -> float:
        """The local error of the bodies' motion as a whole (m): h^2/6 |a - a_prev|, the change
        of each body's mean acceleration from the last step to this one (its jerk times h),
        largest over the bodies.  The skin's own ripples, which the rubber's viscosity damps
        and the trapezoidal rule keeps bounded, are not what a frame's accuracy is about."""
        if previous is None:
            return 0.0
        return max((h * h / 6.0 * float(np.linalg.norm(a - b)) for a, b in zip(current, previous)), default=0.0)

    # --- frames -------------------------------------------------------------------------

    def advance(self, state: State, duration: float, controls_at) -> State:
        """The state ``duration`` seconds on, in substeps duration/2^k (module docstring);
        ``controls_at(t)`` is what the scene prescribes at time t (s)."""
        with one_blas_thread():                    # (linear.py)
            return self._advance(state, duration, controls_at)

    def _advance(self, state: State, duration: float, controls_at) -> State:
        if not self._started:
            _check_start(self, state.x)
            self._started = True
        state = self.park(state, controls_at(state.t + duration))
        t0, level = state.t, state.level
        done = 0                                   # substeps of size duration/2^MAX_LEVEL walked
        whole = 1 << MAX_LEVEL
        while done < whole:
            size = 1 << (MAX_LEVEL - level)
            if done % size:                        # align with this level's grid (finer steps first)
                level += 1
                continue
            h = duration * size / whole
            controls = controls_at(t0 + duration * (done + size) / whole)
            if level == 0 and state.accelerations is not None:
                ahead = self._impact_level(state, h, controls)
                if ahead:                          # a whole frame's step would meet something
                    level = ahead
                    continue
            self.work.substeps += 1
            try:
                after = self.step(state, h, controls_at, early=level < MAX_LEVEL)
                accelerations = self.mean_accelerations(state, after, controls)
                error = max(self.local_error(state.accelerations, accelerations, h), SHAPE_WEIGHT * self.last_shape_error)
            except _TooCoarse as err:
                self.work.refused += 1
                level = _refined(level, err.args[0])
                continue
            except (_StepFailed, SolveError) as err:
                self.work.refused += 1
                if level >= MAX_LEVEL:
                    raise SolveError(f"at t = {state.t:.4f} s the dynamics could not take a step of "
                                     f"{h:.3g} s ({err})") from None
                level += 1
                continue
            # a contact's jolt asks only for the steps a bounce needs (CONTACT_ACCURACY)
            allowed = self.allowed_error(state.x, after.x)
            if error > allowed and level < MAX_LEVEL:
                self.work.refused += 1
                level = _refined(level, error / allowed)
                continue
            state = replace(after, t=t0 + duration * (done + size) / whole, accelerations=accelerations)
            done += size
            if error < allowed / 8.0 and level > 0 and done % (2 * size) == 0:
                level -= 1
        return replace(state, level=level)


class _Problem:
    """Phi of one step (module docstring) and its minimisation."""

    def __init__(self, dynamics: Dynamics, inertia: Inertia, conservative: list, dissipations: list,
                 constraints: list, free: np.ndarray, weight: float):
        self.d, self.weight = dynamics, weight
        self.inertia, self.conservative = inertia, conservative
        self.dissipations, self.constraints, self.free = dissipations, constraints, free
        self.tethers = [t for t in conservative if isinstance(t, Tether)]
        self.contact = dynamics.contact
        self._hessians: tuple | None = None          # (x's bytes, {term index: its Hessian at x})
        self._factored: tuple | None = None          # (solve, A, active pairs) of the last matrix factorised
        self._value: tuple | None = None             # (what Phi depends on, Phi) of the last value asked
        self._indices: dict = {}                      # id(dofs) -> (dofs, their block_indices)

    def terms(self):
        yield 1.0, self.inertia
        for t in self.conservative:
            yield self.weight, t
        for t in self.dissipations:
            yield 1.0, t
        for t in self.constraints:
            yield self.weight, t

    def value(self, x: np.ndarray) -> float:
        """Phi(x).  The last value is kept with what it depends on besides x (the barrier's
        stiffness, the obstacles' places, the multipliers): a line search's accepted trial is the
        next iteration's start, whose value it needs again (specs/drop.yaml frames 26-27: 414
        evaluations for 223 iterations)."""
        key = (x.tobytes(), self.contact.kappa, self.contact.obstacles.tobytes(),
               tuple(float(c.mu) for c in self.constraints))
        if self._value is not None and self._value[0] == key:
            return self._value[1]
        # (several skins' strain energies one term, each skin's value added in turn as its own term's was)
        value = float(sum(w * v for w, t in self.terms() for v in (t.values(x) if isinstance(t, Skins)
                                                                    else (t.value(x),))))
        self._value = (key, value)
        return value

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return sum(w * t.gradient(x) for w, t in self.terms())

    def admissible(self, x: np.ndarray) -> bool:
        return self.d.admissible(x)

    def minimise(self, x: np.ndarray, h: float, kappa_max: float, moving: tuple | None = None):
        """Newton with the CCD-filtered line search, the prescribed volumes' multipliers updated
        whenever Newton has converged for them (augmented Lagrangian); (x, iterations).

        ``moving``: (from, to) of obstacles (fingers) whose move cannot be made before Newton
        with the skins standing still (they touch): their move is then part of Newton's steps,
        as IPC moves its kinematic boundaries.  While the obstacles are short of ``to``, each
        step prescribes the rest of their move, the skins' part answers it through the barrier's
        coupling (H_so, the skins' rows of the obstacles' columns: dx = -H^-1 (g + H_so dx_o)),
        and CCD cuts both together; once they are there, Newton goes on as usual."""
        freev = self.free.reshape(-1, 3)
        contact = self.contact
        previous_distance = contact.min_distance(x)
        shift = 0.0
        tolerance = VELOCITY_TOL * self.d.size * h
        lag, lagged = False, 0                           # reuse the last factorisation (chord step)?
        probe = False
        for iteration in range(1, MAX_NEWTON + 1):
            self.d.work.iterations += 1
            grad = self.gradient(x) * freev
            if moving is not None:
                x, moving, shift = self._move_obstacles(x, grad, moving, shift)
                previous_distance = contact.min_distance(x)
                continue
            if probe and not lag:
                # after a whole step under CHORD_SIZE times the tolerance (the contacts the same),
                # converged already by the step on the last factorised matrix?  Else the fresh
                # step, as if not asked: a stage's last iteration was mostly a whole matrix and
                # factorisation made only to find its step small (specs/drop.yaml frames 2-30:
                # 1685 -> 1460 factorisations for the same iterations, docs/dynamics.md 'Cost')
                dx, curvature = self._direction(x, grad, shift, lag=True)
                if float(np.max(np.abs(dx), initial=0.0)) <= tolerance and not any(
                        abs(c.residual(x)) > VOLUME_TOL * c.target for c in self.constraints):
                    return x, iteration
            dx, curvature = self._direction(x, grad, shift, lag=lag)
            lagged = lagged + 1 if lag else 0
            step = float(np.max(np.abs(dx), initial=0.0))
            if step <= tolerance:
                unmet = [c for c in self.constraints if abs(c.residual(x)) > VOLUME_TOL * c.target]
                if not unmet:
                    return x, iteration
                for c in unmet:                          # the next multiplier, and on from here
                    c.update(x)
                grad = self.gradient(x) * freev
                dx, curvature = self._direction(x, grad, shift)
                step, lagged = float(np.max(np.abs(dx), initial=0.0)), 0
            slope = float(np.sum(grad * dx))
            if curvature <= 0.0 or slope >= 0.0:
                shift = max(4.0 * shift, 1e-6)                 # not a descent direction: regularise
                lag = False
                if shift > 1e6:
                    raise _StepFailed("no descent direction")
                continue
            free_share = contact.max_step(x, dx)
            self.d.work.ccd_cuts += free_share < 1.0
            alpha = min([1.0, free_share] + [t.max_step(x, dx) for t in self.tethers])
            if alpha <= 0.0:
                raise _StepFailed("the collision-free step is empty")
            phi0 = self.value(x)
            for halvings in range(40):
                trial = x + alpha * dx
                if self.admissible(trial) and self.value(trial) <= phi0 + 1e-4 * alpha * slope:
                    break
                alpha *= 0.5
            else:
                raise _StepFailed("the line search found no decrease")
            self.d.work.halvings += halvings
            x = trial
            # the next step on this one's matrix where Newton crawls in a contact's tail: a full
            # step, small, the contacts the same (and some), and if lagged itself shrinking by
            # CHORD_RATE or more (:data:`CHORD_STEPS`)
            probe = (alpha >= 1.0 and shift == 0.0 and step <= CHORD_SIZE * tolerance and self._factored is not None
                     and contact.active(x) == self._factored[2])
            lag = (probe and CHORD_STEPS > lagged and (not lagged or step <= CHORD_RATE * previous_step)
                   and self._factored[2] > 0)
            previous_step = step
            shift = shift * 0.25 if shift > 1e-6 else 0.0
            distance = contact.min_distance(x)
            if distance < CLOSE * contact.d_hat:
                contact.kappa *= 2.0                      # too soft for the load: the gap closes
            elif math.isfinite(distance):
                contact.kappa = float(_update_kappa(previous_distance, distance, kappa_max, contact.kappa,
                                                    self.d.size))
            previous_distance = distance
        raise _StepFailed(f"Newton did not converge in {MAX_NEWTON} iterations")

    def _move_obstacles(self, x: np.ndarray, grad: np.ndarray, moving: tuple, shift: float):
        """One Newton step that carries the obstacles on from ``moving`` = (where, target)
        (:meth:`minimise`): (x, the rest of the move or None once made, shift)."""
        contact, freev = self.contact, self.free.reshape(-1, 3)
        where, target = moving
        rest = target - where
        dx, curvature = self._direction(x, grad + contact.coupling(x, rest) * freev, shift)
        alpha = min([1.0, contact.max_step(x, dx, where, target)] + [t.max_step(x, dx) for t in self.tethers])
        if alpha <= 0.0:
            raise _StepFailed("the collision-free step of an obstacle's move is empty")
        # no energy to backtrack on while the obstacles move (Phi changes with them): the step is
        # cut instead until the closest gap keeps at least half of itself (or of CLOSE d_hat), so
        # that CCD's cuts do not close it by nine tenths at each step, down to rounding
        gap = contact.min_distance(x)
        floor = 0.5 * min(gap, CLOSE * contact.d_hat)
        for _ in range(40):
            trial = x + alpha * dx
            contact.place_obstacles(target if alpha >= 1.0 else where + alpha * rest)
            if self.admissible(trial) and contact.min_distance(trial) >= floor:
                break
            alpha *= 0.5
        else:
            contact.place_obstacles(where)
            raise _StepFailed("an obstacle's move finds no step that keeps the skins off it")
        if alpha >= 1.0:
            return trial, None, shift
        if contact.min_distance(trial) < CLOSE * contact.d_hat:
            contact.kappa *= 2.0                      # the finger closes the gap: stiffer
        return trial, (where + alpha * rest, target), shift

    def _direction(self, x, grad, shift, lag: bool = False):
        """The Newton step dx (N, 3) and its curvature dx^T H dx: H's sparse part factorised
        (:class:`_Linear`), its rank-one parts c g g^T by Woodbury; ``lag``: H's sparse part the
        one factorised last (a chord step, :data:`CHORD_STEPS`)."""
        free = self.free
        n3 = len(free)
        low_rank: list[tuple[float, np.ndarray]] = []
        for w, t in self.terms():
            low_rank.extend((w * c, g.ravel() * free) for c, g in t.rank_one(x))
        # project on demand (Longva et al. 2023): the exact Hessian where it is positive definite
        # (then Newton converges as Newton does), the projected one where it is not
        solve = None
        if lag:
            solve, A, _ = self._factored
        elif shift == 0.0 and self.d.linear.factoriser.backend == "cholmod":
            A = self._matrix(x, free, shift, project=False)
            solve = self.d.linear.factor(A, definite_only=True)
            self.d.work.factorisations += 1
        if solve is None:
            A = self._matrix(x, free, shift, project=True)
            solve = self.d.linear.factor(A)
            self.d.work.factorisations += 1
        if not lag:
            self._factored = (solve, A, self.contact.active(x))

        g = grad.ravel()
        if low_rank:
            # (A + U C U^T)^-1 g = a - B (C^-1 + U^T B)^-1 U^T a,   A a = g,  A B = U
            U = np.column_stack([u for _, u in low_rank])
            C = np.array([c for c, _ in low_rank])
            sol = solve(np.column_stack([g, U]))
            a, B = sol[:, 0], sol[:, 1:]
            dx = -(a - B @ np.linalg.solve(np.diag(1.0 / C) + U.T @ B, U.T @ a))
        else:
            dx = -solve(g)
            U, C = np.zeros((n3, 0)), np.zeros(0)
        curvature = float(dx @ (A @ dx)) + float(np.sum(C * (U.T @ dx) ** 2))
        return dx.reshape(-1, 3) * free.reshape(-1, 3), curvature

    def _matrix(self, x, free, shift, project: bool) -> sp.csc_matrix:
        """H's sparse part (:meth:`_Linear.matrix`); ``project``: the membranes' slack elements
        and the barrier's pairs clamped to their positive parts (projected Newton), else exact.
        The terms made of element blocks (``element_blocks``: the membranes, gases, buoyancy,
        drag, viscosity) and the inertia's diagonal go to the assembly as arrays, no sparse
        matrix made of them; the others' (contacts, friction, strings) as sparse matrices."""
        fixed: list = []
        varying: list = []
        # the terms that have no projection are the same at the same x (and multipliers): the
        # exact matrix found indefinite, the projected one is made next from them again
        key = (x.tobytes(), tuple(float(c.mu) for c in self.constraints))
        if self._hessians is None or self._hessians[0] != key:
            self._hessians = (key, {})
        made = self._hessians[1]
        n3 = len(free)
        for k, (w, t) in enumerate(self.terms()):
            if isinstance(t, Inertia):
                if k not in made:
                    made[k] = (*_diagonal_indices(n3), t.diagonal())
                fixed.append((w, *made[k]))
                continue
            if isinstance(t, Gravity):
                continue                                  # (linear in x: no Hessian)
            if isinstance(t, Skins):                      # (per skin: its own term's groups)
                fixed.extend((w, *self._block_indices(dofs, n3), blocks.ravel())
                             for dofs, blocks in t.parts(x, project))
                continue
            if isinstance(t, Elastic):
                dofs, blocks = t.element_blocks(x, project)
                fixed.append((w, *self._block_indices(dofs, n3), blocks.ravel()))
                continue
            if isinstance(t, Contact):
                m = t.skins_hessian(x, project)
            else:
                if k not in made:
                    blocks = t.element_blocks(x)
                    made[k] = t.hessian(x) if blocks is None else (*self._block_indices(blocks[0], n3),
                                                                   blocks[1].ravel())
                m = made[k]
                if isinstance(m, tuple):
                    fixed.append((w, *m))
                    continue
            if m.nnz:
                varying.append((w, m))
        return self.d.linear.matrix(fixed, varying, free, shift * self.inertia.mass.repeat(3))

    def _block_indices(self, dofs: np.ndarray, n3: int) -> tuple[np.ndarray, np.ndarray]:
        """energies/base.py ``block_indices`` of a term's dofs array, known again by identity (a
        term's own, made once: no 50 kB key hashed at every matrix)."""
        known = self._indices.get(id(dofs))
        if known is None or known[0] is not dofs:
            known = self._indices[id(dofs)] = (dofs, block_indices(dofs, n3))
        return known[1]


#: the terms whose Hessian's pattern changes from one Newton iteration to the next (the contacts
#: found, the string taut or slack); every other term's is its skins' triangles', fixed
VARYING = (Contact, Friction, Tether)


class _Linear:
    """The Newton matrices of one system: assembled and factorised, their sparsity remembered.

    Every term but the contacts and strings has the pattern of its skins' triangles, the same
    at every iteration of every step: its COO parts over the same index arrays are summed as
    arrays, then into CSC by a scatter map found once (a sort) and reused (one ``bincount`` per
    skin) while the parts' indices stay the same.  (It summed every part's entries by one
    ``bincount`` over their concatenation, weighted by the free dofs' mask each time: 17.8 ms an
    assembly of specs/drop.yaml's 354 vertices, now 3.5 ms.)  The contacts' and strings' small
    matrices are added to it.  The sum is factorised by CHOLMOD (``physics/linear.py``'s
    ``small`` path: simplicial L D L^T on an AMD order, definite where every pivot is positive;
    it was the supernodal L L^T on METIS's order, 35% dearer at this size), whose symbolic analysis is
    redone only when the sum's pattern changes -- a contact made or lost -- or by SuperLU where
    CHOLMOD is not installed.  (Factorising every matrix on the union of the patterns seen, so
    that the analysis is redone only for entries never seen before, was tried: frames 2-30 of
    specs/drop.yaml took 15 analyses instead of 59 but 6% more CPU, the union's fill costing
    more at each factorisation than the analyses it saved.)"""

    def __init__(self, dynamics: "Dynamics"):
        self.n3 = 3 * dynamics.n
        self.order, self.position = dynamics.order, dynamics.position
        self.factoriser = Factoriser(small=True)
        self._map: tuple | None = None
        self._keep: tuple | None = None
        self._pattern: tuple | None = None
        self.analyses = 0

    def matrix(self, fixed: list, varying: list, free: np.ndarray, shift: np.ndarray) -> sp.csc_matrix:
        """The sum of w H over the terms (natural dof order), the pinned dofs' rows and columns
        replaced by the identity, ``shift`` (n3,) added to the free diagonal.

        ``fixed``: (w, rows, cols, values) of the terms of a fixed pattern -- element blocks over
        the same index arrays (the membrane's, the gas's, the buoyancy's, the viscosity's and the
        drag's: one pair per skin, energies/base.py ``block_indices``) and the inertia's diagonal
        -- summed as arrays first (into buffers kept with the map, a weight of 1 and a mask of
        nothing pinned not multiplied: the same numbers), each group scattered once by its map;
        ``varying``: (w, sparse matrix) of the others, added (:meth:`_add_varying`)."""
        if self._map is None or not self._fits(fixed):
            self._map = self._scatter_map(fixed)
            self._keep = None
        groups, belongs, inverses, diagonal, indices, indptr, keys, unique_at, buffers = self._map
        if self._keep is None or not np.array_equal(self._keep[0], free):
            # the pinned dofs' rows and columns out: each group's entries weighted by free x free
            # (nothing pinned: no weights, x 1 being x)
            self._keep = (free.copy(), None if free.all() else [free[r] * free[c] for r, c in groups])
        masks = self._keep[1]
        sums: list = [None] * len(groups)
        for (w, _, _, values), g in zip(fixed, belongs):
            total = sums[g]
            if total is None:
                # w * values, or values itself where w is 1 (read only: not written to here)
                sums[g] = values if w == 1.0 else np.multiply(values, w, out=buffers[g][0])
                continue
            if total is not buffers[g][0]:            # (a term's own values: into the buffer)
                np.copyto(buffers[g][0], total)
                total = buffers[g][0]
            np.add(total, values if w == 1.0 else np.multiply(values, w, out=buffers[g][1]), out=total)
            sums[g] = total
        data = None
        for g, total in enumerate(sums):
            if total is None:
                continue
            if masks is not None:
                total = total * masks[g]
            if unique_at[g]:                          # (the diagonal's: one entry a place, + as bincount's)
                if data is None:
                    data = np.zeros(len(indices))
                data[inverses[g]] += total
            elif data is None:                        # (bincount's sums from 0: 0 + s is s, never -0)
                data = np.bincount(inverses[g], weights=total, minlength=len(indices))
            else:
                data += np.bincount(inverses[g], weights=total, minlength=len(indices))
        if data is None:
            data = np.zeros(len(indices))
        data[diagonal] += (1.0 - free) + shift * free
        if varying:
            if masks is None:
                return self._add_varying(data, indices, indptr, keys, varying)
            extra = sum(w * m for w, m in varying)
            mask = sp.diags(free)
            extra = mask @ extra @ mask
            A = sp.csc_matrix((data, indices, indptr), shape=(self.n3, self.n3)) + extra.tocsc()
            A.sort_indices()
            return A
        return sp.csc_matrix((data, indices, indptr), shape=(self.n3, self.n3))

    def _add_varying(self, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, keys: np.ndarray,
                     varying: list) -> sp.csc_matrix:
        """The fixed part (CSC ``data`` over the map's pattern, ``keys`` its entries' col * n3 + row,
        sorted) plus sum(w m) of the varying terms, nothing pinned: the numbers and the pattern
        scipy's ``A + sum(w m)`` made (each binary sum a + b entry by entry, a lone entry as it is,
        exact zeros dropped after each), merged by the entries' keys instead of four sparse
        operations (sum, CSR -> CSC, the sum with the fixed part, its sort)."""
        n3 = self.n3
        ekeys, evalues = None, None
        for w, m in varying:
            k, v = _csc_entries(m, n3)
            v = v * w
            if ekeys is None:
                ekeys, evalues = k, v
                continue
            ekeys, evalues = merged_entries(ekeys, evalues, k, v)
            nonzero = evalues != 0.0
            if not nonzero.all():
                ekeys, evalues = ekeys[nonzero], evalues[nonzero]
        at, found = key_positions(keys, ekeys)
        if found.all():
            data[at] += evalues
        else:
            data[at[found]] += evalues[found]
            new = ~found
            # the new entries in their places (sorted keys: CSC's order), their values 0 + e = e
            place = at[new]
            data = np.insert(data, place, evalues[new])
            indices = np.insert(indices, place, (ekeys[new] % n3).astype(indices.dtype))
            per_column = np.bincount(ekeys[new] // n3, minlength=n3)
            indptr = indptr + np.concatenate([[0], np.cumsum(per_column)]).astype(indptr.dtype)
        zero = data == 0.0
        if zero.any():                              # (scipy's sum keeps no zeros)
            keep = ~zero
            counts = np.diff(indptr) - np.bincount(np.repeat(np.arange(n3), np.diff(indptr))[zero], minlength=n3)
            data, indices = data[keep], indices[keep]
            indptr = np.concatenate([[0], np.cumsum(counts)]).astype(indptr.dtype)
        A = sp.csc_matrix((data, indices, indptr), shape=(n3, n3))
        A.has_sorted_indices = True
        return A

    def _fits(self, fixed: list) -> bool:
        """Do the parts have the index arrays the scatter map was made for (the same objects, or
        equal ones)?"""
        groups, belongs = self._map[0], self._map[1]
        if len(fixed) != len(belongs):
            return False
        return all(_same_indices(rows, cols, *groups[g]) for (_, rows, cols, _), g in zip(fixed, belongs))

    def _scatter_map(self, fixed: list) -> tuple:
        """(groups: the distinct (row, col) pairs, belongs: each part's group, inverses: each
        group's entries' places in the CSC data, the diagonal's places, indices, indptr, the
        entries' keys col * n3 + row (sorted), whether each group puts one entry a place, each
        group's two buffers for its sum)."""
        n3 = self.n3
        groups: list = []
        belongs = []
        for _, rows, cols, _ in fixed:
            for g, group in enumerate(groups):
                if _same_indices(rows, cols, *group):
                    belongs.append(g)
                    break
            else:
                groups.append((rows, cols))
                belongs.append(len(groups) - 1)
        diagonal = np.arange(n3)
        keys = np.concatenate([c.astype(np.int64) * n3 + r for r, c in groups] + [diagonal * (n3 + 1)])
        unique, inverse = np.unique(keys, return_inverse=True)
        inverse = inverse.ravel()
        bounds = np.cumsum([0] + [len(r) for r, _ in groups])
        inverses = [inverse[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
        indptr = np.searchsorted(unique // n3, np.arange(n3 + 1)).astype(np.int32)
        unique_at = [len(np.unique(i)) == len(i) for i in inverses]
        buffers = [(np.empty(len(r)), np.empty(len(r))) for r, _ in groups]
        return (groups, belongs, inverses, inverse[bounds[-1]:], (unique % n3).astype(np.int32), indptr, unique,
                unique_at, buffers)

    def factor(self, A: sp.csc_matrix, definite_only: bool = False):
        """A solve(rhs) in the natural dof order; ``definite_only`` (CHOLMOD): L L^T, None where
        A is not positive definite."""
        if self.factoriser.backend == "superlu":
            permuted = A[self.order][:, self.order].tocsc()
            factor = self.factoriser.factor(permuted, self.order)
        else:
            pattern = (A.indptr, A.indices)
            if self._pattern is None or not (len(pattern[1]) == len(self._pattern[1])
                                             and np.array_equal(pattern[0], self._pattern[0])
                                             and np.array_equal(pattern[1], self._pattern[1])):
                self.factoriser.forget()
                self._pattern = (pattern[0].copy(), pattern[1].copy())
                self.analyses += 1
            factor = self.factoriser.definite(A) if definite_only else self.factoriser.factor(A)
        if factor is None:
            if definite_only:
                return None
            raise _StepFailed("the Newton matrix is singular")
        return factor


def _same_indices(rows: np.ndarray, cols: np.ndarray, rows_of: np.ndarray, cols_of: np.ndarray) -> bool:
    """Are these index arrays those of a group (the same objects, energies/base.py
    ``block_indices``' shared ones, or equal ones)?"""
    return (rows is rows_of or np.array_equal(rows, rows_of)) and (cols is cols_of or np.array_equal(cols, cols_of))


def _csc_entries(m, n3: int) -> tuple[np.ndarray, np.ndarray]:
    """A sparse matrix's entries as (keys col * n3 + row, sorted; values), its explicit zeros
    kept (a CSR or CSC one without duplicates, as the terms give; else by scipy's CSC)."""
    if isinstance(m, sp.csr_matrix) and m.has_canonical_format:
        rows = np.repeat(np.arange(m.shape[0], dtype=np.int64), np.diff(m.indptr))
        k = m.indices.astype(np.int64) * n3 + rows
        order = np.argsort(k, kind="stable")
        return k[order], m.data[order]
    if not (isinstance(m, sp.csc_matrix) and m.has_canonical_format):
        m = m.tocsc()
        m.sum_duplicates()
    cols = np.repeat(np.arange(m.shape[1], dtype=np.int64), np.diff(m.indptr))
    return cols * n3 + m.indices, m.data


@functools.lru_cache(maxsize=8)
def _diagonal_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The (row, col) arrays of an (n, n) diagonal's entries (one read-only object, shared)."""
    rows = np.arange(n, dtype=np.int32)
    rows.flags.writeable = False
    return rows, rows


def _refined(level: int, over: float) -> int:
    """The substep level after a step refused with its error ``over`` times the allowed.  The
    estimates fall at least as h^2: halve as often as that asks at once, aiming at REFINE_MARGIN
    below the allowed (each step tried on the way is a whole Newton solve; a contact made within a
    full frame's step asks for an eighth of it, and where its impact lies within the smaller step
    too the estimate falls slower than h^2: specs/drop.yaml frame 26, 14 times the allowed at a
    frame, 1.7 times at a quarter, 0.5 at an eighth)."""
    return min(MAX_LEVEL, level + max(1, math.ceil(0.5 * math.log2(REFINE_MARGIN * over))))


def _update_kappa(previous: float, current: float, kappa_max: float, kappa: float, diagonal: float) -> float:
    """IPC's barrier stiffness update: doubled while the closest distance keeps falling below
    a tiny share (1e-9) of the scene's size.  ``previous`` and ``current`` are distances (m);
    ipctk.update_barrier_stiffness takes them squared (it squares its own threshold,
    ``(1e-9 * diagonal)**2``, and compares: the IPC Toolkit's barrier/adaptive_stiffness.cpp)."""
    return ipctk.update_barrier_stiffness(previous * previous, current * current, kappa_max, kappa, diagonal)


def _closest_rest_distance(dynamics: Dynamics) -> float:
    """The smallest distance between two non-adjacent primitives of one rest skin (m): a
    neck's rolled lip.  Each skin on its own -- two skins close together at the start are a
    contact the barrier holds apart, not a reason to shrink it (and two that touch or cross
    cannot be started at all: :func:`_check_start`)."""
    closest = 4 * CONTACT_DISTANCE
    for body in dynamics.bodies:
        m = body.membrane
        probe = Contact(m.rest, m.faces, body.n, (), (), d_hat=4 * CONTACT_DISTANCE)
        distance = probe.min_distance(m.rest)
        if math.isfinite(distance):
            closest = min(closest, distance)
    return closest


def _check_start(dynamics: Dynamics, x: np.ndarray) -> None:
    """SolveError where the skins at x, the first state advanced, cross each other or
    themselves: no barrier can part them, and Newton would only stall (the storyboard says so
    at the balloon before, ``scene/build.py``; this is the library's own guard, e.g. for a
    script that places bodies by hand)."""
    probe = Contact(x, dynamics.faces, dynamics.n)
    if probe.intersects(x):
        raise SolveError("the skins intersect at the start: no contact can part skins that already cross")
