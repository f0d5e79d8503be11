"""A modelling balloon under membrane physics: blown from the neck, twisted into bubbles, locked.

One skin (the rest tube of ``geometry/modelling.py``, the neck's rolled lip held by
the hand) solved frame after frame, each frame's equilibrium reached from the
frame before (frame 0 is the rest tube), so a frame is a deterministic function
of the storyboard and its number.  The gas and the skin's kinematics change with
the timeline:

Inflating.  An ``inflate`` track prescribes the gas volume.  A long latex tube
blown by volume first swells uniformly to its pressure peak; then a bulge forms
where the rubber gives first (the seed band behind the neck) and, as more gas
comes, the bulge runs along the tube at a constant pressure while the rest stays
a narrow tail: the Maxwell (equal-area) pressure of the closed tube's curve,
with the bulge's and the tail's stretches at its two crossings (Chater &
Hutchinson 1984; ``physics/laws.py``).  The bulge forms with a snap: past the
peak the volume along the path of equilibria turns back before it grows again
(the pressure drop lets the long uniform part give back gas), so the solve is
carried through it under control of the forming bulge's radius
(``chambers.Control``) and resumes at the frame's volume on the bulged side.

Bubbles.  A ``bubble`` track at arc length ``at`` takes the ring of the skin
nearest that arc length along the centre line (as the balloon stands at the
track's first frame).  At that frame the fingers close the passage: the gas
either side is sealed into two chambers with the volumes they have (each closed
by a fan over the ring), each kept by its own constraint from then on
(``chambers.py``: one Lagrange multiplier, one pressure, per chamber).  For the
first PINCH_SHARE of its frames the fingers pinch the ring shut: its vertices
keep the shape of the ring shrinking about its centre, to SHUT of its radius,
the ring moving as one (where the bubbles push it).  Then the ring is twisted
shut: its vertices become one point (the joint, free from then on), and the
elements between it and its neighbours collapsed there carry no energy (the
rubber gathered into the twist).  Over the rest of the frames the far side is
wound ``turns`` times round its own axis about the joint (a rigid turn of a part
hanging on one point costs no energy: the wound rubber is in the joint).

Why two turns.  The gas pushes a pinched twist open: the pressure on the two
bubbles' ends unwinds the rubber rope of the joint.  What holds it is the rope's
grip on itself, friction of rubber wound on rubber, which grows like a capstan's,
e^(mu * 2 pi * turns); balloon artists' rule (and the storyboard contract) is
that a twist of two turns holds.  The model takes the rule: a bubble of at
least HOLDING_TURNS turns is twisted shut; one of fewer is pinched and, from its
last frame on, pushed open again by the gas over UNWIND_FRAMES frames, its two
chambers one again (``povballoon check`` warns).

Locks.  A ``lock`` track brings two joints (counted from the neck among those
sealed when it starts) together: over its frames the one nearer the neck is held
where it stands (what hangs between it and the neck is not pulled) and the far one
is brought to it, and at its last frame they become one point, free from then on
(twisted together).  The bubbles between them fold into a loop.  A loop of two bubbles (ears,
a pair of legs: one joint between the lock's two) is then turned across the chain: over the
TURN_FRAMES frames after the lock the hands hold its two bubbles by their middle rings and turn
them a quarter turn about the axis from the knot to the loop's tip, the skin solved with its
contact at every step (the bubbles at the knot pushed aside by the barrier), then let it go.

Settling.  With a floor the made balloon is put down on it; under ``scene.dynamics`` it then
settles there under its weight (``physics/settling.py``): the hand lets go, its bubbles move as
rigid bodies by backward Euler with the rubber's mass, the floor a barrier, each joint a spring
(the gas pressing its two bubbles' ends on each other), until a step moves no vertex SETTLED_MOVE
mesh spacings; the later frames hold that pose.

Pressures and volumes are reported per chamber (``report``), counted from the neck.
The model and its tests: docs/twisting.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import SolveError, TwistError
from ..geometry.surface import Surface, grid_faces
from ..geometry.sweep import NECK_CAP_RINGS
from ..storyboard.actions import BubbleTrack, InflateTrack, LockTrack, lerp, progress
from ..storyboard.actions.bubble import HOLDING_TURNS, PINCH_SHARE, UNWIND_FRAMES
from ..storyboard.actions.lock import TURN_FRAMES, shut_before, turned
from ..storyboard.model import Balloon, Storyboard
from .balloon import rest_thickness
from .chambers import (ChamberMembrane, ChamberSolver, Control, State, Topology, grid_order, ring_radius,
                       ring_radius_gradient)
from .energies.gravity import Gravity as Weight
from .laws import Law, closed_tube_curve, maxwell_pressure
from .settling import (BALL, FLOOR_KAPPA, SETTLED_MOVE, SLIP, SPRING_RING, STEP, Floor, FloorFriction, Gravity,
                       JointSprings, RigidBubbles, Spring, joint_stiffness, relative_frame, rope_stretch, settle_rigid)
from .skin_contact import D_HAT, SkinContact

#: radius the pinch brings the ring to before it is twisted shut, times its radius at the start
SHUT = 0.05
#: largest relative change of a chamber's gas volume in one continuation step
MAX_VOLUME_STEP = 0.12
#: farthest a held vertex moves in one continuation step, times the rest mesh spacing (blowing the
#: straight tube; a twisted skin's pseudo-time steps, whose Newton steps CCD keeps free, take more)
MAX_PIN_STEP = 0.25
SETTLE_PIN_STEP = 1.0
#: a twisted skin's force tolerance (times the solver's force scale: the nodes sit within about
#: this many mesh spacings of their equilibrium), looser than a single balloon's: bubbles hang
#: on their joints as on hinges, which no force holds straight, and wrinkled rubber at a twist
#: carries no compression, so Newton converges only linearly there (as at a finger's press)
FORCE_TOL = 1e-5
#: a twisted skin is solved as a pseudo-dynamics (docs/twisting.md#the-solve): the proximal
#: stiffness of a pseudo-time step (times a vertex's share of the skin's stiffness), the steps per
#: continuation step and at a frame's end, the move (times the mesh spacing) below which a frame's
#: skin counts as settled, and each step's force tolerance (times the force scale)
SETTLE_STIFFNESS = 0.1
STEP_SETTLE = 1
SETTLE_STEPS = 8
SETTLE_MOVE = 0.01
SETTLE_FORCE_TOL = 1e-4
#: Newton iterations a continuation step may take before it is halved
STEP_ITERATIONS = 12
#: continuation steps are halved down to this share of a frame before the solve gives up
MIN_STEP = 1.0 / 512
#: radius growth per step of the control carrying the solve through a bulge's snap
SNAP_GROWTH = 1.03
#: how far the hands draw a lock's joints back from the side its chain folds to, at most, times
#: their distance when the lock begins
LOCK_BEND = 0.5
#: how far from the lock's point the hands draw the joint between a loop's two bubbles, times the
#: nearer one's length when the lock begins (the two bubbles lie side by side, bowed)
FOLD_REACH = 0.8
#: a twist goes no nearer than this many rings to another joint or to the ends of the tube
JOINT_CLEARANCE = 3
#: frames the hands take to put the made balloon down on the floor
PUT_DOWN = 4


@dataclass(frozen=True)
class Bulge:
    """A bulge propagating along a long closed tube of one rubber (Chater & Hutchinson 1984).

    pressure: the Maxwell (equal-area) pressure, in units of mu H / R (rest thickness over radius)
    tail:     (hoop, axial) stretches of the tube ahead of the bulge, at that pressure
    bulge:    (hoop, axial) stretches of the bulged tube behind its front
    """

    pressure: float
    tail: tuple[float, float]
    bulge: tuple[float, float]

    def volume_per_length(self, phase: tuple[float, float]) -> float:
        """Gas volume per rest length of a phase, over pi R^2: hoop^2 * axial."""
        return phase[0] ** 2 * phase[1]

    def tail_rest_length(self, volume: float, rest_length: float, rest_radius: float) -> float:
        """The rest length left as tail when ``volume`` of gas fills a uniform tube of
        ``rest_length`` and ``rest_radius``: the volume balance
        V = pi R^2 (b l_bulge + a l_tail), l_bulge + l_tail = L, a and b the phases' volumes per length."""
        a, b = self.volume_per_length(self.tail), self.volume_per_length(self.bulge)
        bulged = (volume / (np.pi * rest_radius ** 2) - a * rest_length) / (b - a)
        return rest_length - bulged


def propagating_bulge(law: Law, samples: int = 40000) -> Bulge:
    """The propagating bulge of ``law`` from the closed tube's curve (``laws.closed_tube_curve``):
    its equal-area pressure and the stretches of its two crossings (hoop sampled up to where a
    Gent rubber locks); None-free: raises ValueError for a law whose curve never rises again."""
    hoop = np.linspace(1.0001, 12.0, samples)
    with np.errstate(invalid="ignore", divide="ignore"):
        axial, pressure, volume = closed_tube_curve(law, hoop, 1.0)
    ok = np.isfinite(pressure)
    if law.model == "gent":
        ok &= hoop ** 2 + axial ** 2 + 1.0 / (hoop * axial) ** 2 - 3.0 < law.jm
    hoop, axial, pressure, volume = hoop[ok], axial[ok], pressure[ok], volume[ok]
    falls = np.flatnonzero(np.diff(pressure) < 0)
    if not len(falls) or np.argmin(pressure[falls[0]:]) + falls[0] == len(pressure) - 1:
        raise ValueError(f"a {law.model} tube's pressure never rises again: no bulge propagates")
    pm = maxwell_pressure(pressure, volume)
    crossings = np.flatnonzero(np.diff(np.sign(pressure - pm)))
    lo, hi = crossings[0], crossings[-1]

    def at(i: int) -> tuple[float, float]:                # linear between the samples either side
        f = (pm - pressure[i]) / (pressure[i + 1] - pressure[i])
        return (float(hoop[i] + f * (hoop[i + 1] - hoop[i])), float(axial[i] + f * (axial[i + 1] - axial[i])))
    return Bulge(float(pm), at(lo), at(hi))


def modelling_law(balloon: Balloon) -> Law:
    """The rubber of a modelling balloon: its Gent law, or Gent with the physics' jm where the
    law never stiffens (neo-Hookean, Mooney-Rivlin): no bulge would run along such a tube, it
    would balloon out at one place without bound (``povballoon check`` warns)."""
    physics = balloon.physics
    return Law("gent", physics.shear_modulus, jm=physics.jm)


@dataclass(frozen=True)
class Joint:
    """A bubble twist as the skin holds it (its track: the balloon's bubble track of the same index).

    ring: the grid ring twisted; centre (3,), start (A, 3), radius: where the ring stood
    when the twist began; holds: it has turns enough to seal."""

    ring: int
    centre: np.ndarray
    start: np.ndarray
    radius: float
    holds: bool


@dataclass(frozen=True)
class Frame:
    """The skin at one frame.

    state:   the solved positions and each chamber's pressure and volume, neck first
    sealed:  the joints whose ring separates two chambers (indices into the bubble tracks), in
             ring order: from a twist's first frame (the fingers close the passage at once)
    shut:    the sealed joints whose ring is twisted shut into one point
    merged:  groups of shut joints twisted together by locks
    gas:     the chambers' gas volumes (the constraint targets), neck first
    wound:   turns each shut joint has been wound so far
    nodes:   the locks' joints, by lock index (held while locking): (vertex, start position) of
             each, the side the chain between them folds to, and the fold's tip (vertex, where it
             starts, where the hands bring it), if the loop has one
    joints:  every bubble's joint begun by this frame, by bubble index
    placed:  (3, 4) the rigid move [rotation | translation] from the hand's frame (where the skin
             is solved, ``state.x``) to where the made balloon is put down on the floor
             (:meth:`TwistedBalloon._placement`); None: in the hand
    springs: settling under gravity (physics/settling.py), by shut joint: (its stiffness, the far
             bubble's frame in the near one's as put down (9,))
    settling: settling under gravity: (the steps this frame took, the last one's largest move over
             the rest mesh spacing; (0, 0.0) once at rest, the pose held); () otherwise
    """

    state: State
    sealed: tuple[int, ...] = ()
    shut: tuple[int, ...] = ()
    merged: tuple[tuple[int, ...], ...] = ()
    gas: tuple[float, ...] = ()
    wound: dict = field(default_factory=dict)
    nodes: dict = field(default_factory=dict)
    joints: dict = field(default_factory=dict)
    placed: np.ndarray | None = None
    springs: dict = field(default_factory=dict)
    settling: tuple = ()

    @property
    def x(self) -> np.ndarray:
        return self.state.x

    @property
    def shown(self) -> np.ndarray:
        """(n, 3) the skin where it is seen: ``x`` moved by ``placed``."""
        if self.placed is None:
            return self.state.x
        return self.state.x @ self.placed[:, :3].T + self.placed[:, 3]

    @property
    def pressures(self) -> np.ndarray:
        return self.state.pressures


@dataclass
class Hold:
    """What the hands hold: ``pins`` {vertex: position}; ``shapes`` {joint: (A, 3) its ring's
    vertices' offsets from its first vertex} (the ring moves as one, in the fingers' shape);
    ``locking``: the rings of the joints being brought together by locks."""

    pins: dict
    shapes: dict
    locking: tuple = ()

    def without(self, vertices=(), joint: int | None = None, rings=()) -> "Hold":
        return Hold({v: p for v, p in self.pins.items() if v not in set(vertices)},
                    {j: o for j, o in self.shapes.items() if j != joint},
                    tuple(k for k in self.locking if k not in set(rings)))


def twisting_tracks(storyboard: Storyboard, balloon_id: str) -> tuple:
    """The tracks a modelling balloon's skin reads: its inflate, bubble and lock tracks."""
    return tuple(t for t in storyboard.tracks_for(balloon_id) if isinstance(t, (InflateTrack, BubbleTrack, LockTrack)))


def tracks_by(tracks: tuple, frame: int) -> tuple:
    """What the step to ``frame`` reads of a modelling balloon's ``tracks``: those begun by then,
    and the first inflate (the frames before it hold its start volume).  A track that begins later
    is read by no earlier step, so an edit of it keeps the frames before it (scene/build.py)."""
    inflates = [t for t in tracks if isinstance(t, InflateTrack)]
    first = min(inflates, key=lambda t: t.first, default=None)
    return tuple(t for t in tracks if t.first <= frame or t is first)


class TwistedBalloon:
    """The skin of one modelling balloon and its memoised frames (module docstring)."""

    def __init__(self, balloon: Balloon, tracks: tuple, rest: Surface, floor: float | None = None,
                 gravity: Gravity | None = None):
        """balloon: its shape and physics; tracks: its inflate, bubble and lock tracks
        (:func:`twisting_tracks`); rest: its rest tube; floor: the scene's floor height (the
        made balloon is put down on it), None for none; gravity: under ``scene.dynamics``, what
        the made balloon settles on the floor under (physics/settling.py), None for none."""
        self.floor = floor
        self.gravity = gravity if floor is not None else None
        self.balloon_id = balloon.id
        self.rest = rest
        self.R, self.A = rest.n_rings, rest.n_around
        self.n = len(rest.vertices)
        self.faces = np.array(grid_faces(self.R, self.A))
        thickness = rest_thickness(balloon)
        self.face_thickness = thickness[self.faces].mean(axis=1)
        self.law = modelling_law(balloon)
        # the band of every face: -1 the base fan, i the quads between rings i and i + 1, R - 1 the top fan
        self.band = np.concatenate([np.full(self.A, -1), np.repeat(np.arange(self.R - 1), 2 * self.A),
                                    np.full(self.A, self.R - 1)])
        self.order = grid_order(rest.vertices, self.faces)
        neck = np.zeros(self.n, dtype=bool)
        neck[0] = True
        neck[1:1 + NECK_CAP_RINGS * self.A] = True        # the rolled lip, held by the hand
        self.neck = neck
        self.neck_ring = NECK_CAP_RINGS                    # the neck section's ring
        self.inflates = [t for t in tracks if isinstance(t, InflateTrack)]
        self.bubbles = sorted((t for t in tracks if isinstance(t, BubbleTrack)), key=lambda t: t.first)
        self.locks = sorted((t for t in tracks if isinstance(t, LockTrack)), key=lambda t: t.first)
        self.joints: dict[int, Joint] = {}    # the frame being solved's (from the frame before)
        self._bodies: dict[tuple, ChamberMembrane] = {}
        self._collapse: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._contacts: dict[tuple, SkinContact] = {}
        self.rest_volume = float(self._body((), (), ()).volumes(rest.vertices).sum())
        plain = ChamberSolver(self._body((), (), ()), self.neck)
        self.spacing = plain.length                       # the rest mesh spacing
        # vertices left out of the contact: the neck (in the hand) and those the rest skin already
        # has within the barrier's reach of a face of its own (the rolled lip, the nipple)
        self.untouched = self.neck.copy()
        self.force_scale = plain.force_scale
        self.untouched[SkinContact(rest.vertices, self.faces, self.spacing, self.force_scale).touching(rest.vertices)] = True
        self.factorisations = 0

    def __getstate__(self) -> dict:
        """What pickles (bench/settling.py --save): all but the contacts' cache, whose ipctk
        meshes do not pickle; :meth:`contact` makes them again on demand."""
        state = self.__dict__.copy()
        state["_contacts"] = {}
        return state

    # --- the timeline ----------------------------------------------------------

    def gas_volume(self, frame: int) -> float:
        """The inflate tracks' gas volume at ``frame`` (the timeline's rule: the most recently
        started track speaks; before the first, its start value)."""
        if not self.inflates:
            return self.rest_volume
        started = [t for t in self.inflates if t.first <= frame]
        track = max(started, key=lambda t: t.first) if started else min(self.inflates, key=lambda t: t.first)
        return lerp(track.volume, progress(track, frame)) * self.rest_volume

    def pinch_radius(self, j: int, frame: int) -> float | None:
        """The radius the fingers hold joint j's ring at, at ``frame``, while it is sealed and
        not shut; None: not held (not begun, shut, or pushed open again)."""
        joint, track = self.joints[j], self.bubbles[j]
        if frame < track.first:
            return None
        fract = progress(track, frame)
        shut = SHUT * joint.radius
        pinch = joint.radius + (shut - joint.radius) * min(fract / PINCH_SHARE, 1.0)
        if joint.holds or frame <= track.last:
            return pinch
        back = (frame - track.last) / UNWIND_FRAMES                  # pushed open again
        return None if back >= 1.0 else pinch + (joint.radius - pinch) * back

    def winding(self, j: int, frame: int) -> float:
        """Turns joint j has been wound by at ``frame`` (0 until it is shut)."""
        track = self.bubbles[j]
        if frame < track.first:
            return 0.0
        fract = progress(track, frame)
        return track.turns * max(0.0, (fract - PINCH_SHARE) / (1.0 - PINCH_SHARE))

    # --- the skin's topology -----------------------------------------------------

    def _ring(self, k: int) -> np.ndarray:
        """(A,) int: the vertices of grid ring k."""
        return 1 + k * self.A + np.arange(self.A)

    def _body(self, sealed: tuple[int, ...], shut: tuple[int, ...], merged: tuple[tuple[int, ...], ...],
              rigid: tuple[int, ...] = ()) -> ChamberMembrane:
        """The membrane with chambers parted at the ``sealed`` joints' rings, the ``shut`` ones'
        rings one point each, ``merged`` joints one point together and the ``rigid`` ones' rings
        moving as one, in the shape the fingers give them (cached)."""
        key = (sealed, shut, merged, rigid)
        if key not in self._bodies:
            rep = np.arange(self.n)
            for j in shut:
                ring = self._ring(self.joints[j].ring)
                rep[ring] = ring[0]
            for group in merged:
                first = self._ring(self.joints[group[0]].ring)[0]
                for j in group[1:]:
                    rep[self._ring(self.joints[j].ring)] = first
            faces = self.faces
            kept = np.flatnonzero((rep[faces[:, 0]] != rep[faces[:, 1]]) & (rep[faces[:, 1]] != rep[faces[:, 2]])
                                  & (rep[faces[:, 2]] != rep[faces[:, 0]]))
            collapse = rep.copy()
            for j in rigid:                                   # after the collapse test: not collapsed
                ring = self._ring(self.joints[j].ring)
                rep[ring] = ring[0]
            rings = np.sort([self.joints[j].ring for j in sealed])
            chamber = np.searchsorted(rings, self.band[kept], side="right")
            caps = tuple((self._ring(k), c) for c, k in enumerate(rings)
                         if not any(self.joints[j].ring == k for j in shut))
            topology = Topology(rep, faces[kept], chamber, len(rings) + 1, caps)
            self._bodies[key] = ChamberMembrane(self.rest.vertices, self.face_thickness[kept], self.law,
                                                topology, self.order)
            self._collapse[key] = (collapse, kept)
        return self._bodies[key]

    def contact_faces(self, sealed, shut, merged) -> np.ndarray:
        """(m, 3) int: the faces the bubbles touch each other by, in the collapsed numbering
        (physics/skin_contact.py): all that carry rubber but those of the untouched vertices and
        the two bands either side of a ring the fingers hold (being pinched).  A twist shut keeps
        its bands: its bubbles press on each other there (at a loop's fold, a lock's joints)."""
        key = (sealed, shut, merged, ())
        self._body(*key)
        collapse, kept = self._collapse[key]
        faces = self.faces[kept]
        rings = [self.joints[j].ring for j in sealed if j not in shut]
        near = np.isin(self.band[kept], [k + d for k in rings for d in (-1, 0)]) | self.untouched[faces].any(axis=1)
        return collapse[faces[~near]]

    def collapsed_faces(self, frame: "Frame") -> np.ndarray:
        """(m, 3) int: the skin's faces at ``frame`` that carry rubber, in the numbering where a
        ring twisted shut (and two locked joints) is one vertex: the skin the bubbles are."""
        return self._collapse[self._frame_body(frame)][0][self.faces[self._collapse[self._frame_body(frame)][1]]]

    def rubber_faces(self, frame: "Frame") -> np.ndarray:
        """(m, 3) int: the faces of :meth:`collapsed_faces`, in the full numbering of the grid."""
        return self.faces[self._collapse[self._frame_body(frame)][1]]

    def knots(self, frame: "Frame") -> list[tuple[np.ndarray, np.ndarray]]:
        """The locks' knots at ``frame``, locked or being locked: for each, the vertices of the
        knot at either joint (:meth:`knot`), in the full numbering."""
        self.joints = dict(frame.joints)
        rings = [tuple(self.joints[j].ring for j in group) for group in frame.merged]
        rings += [((a - 1) // self.A, (b - 1) // self.A) for (a, _), (b, _), _, _ in frame.nodes.values()]
        return [(self.knot(ka), self.knot(kb)) for ka, kb in rings]

    def collapsed_volumes(self, frame: "Frame") -> np.ndarray:
        """(k,) the chambers' volumes measured on the skin at ``frame``, neck first."""
        return self._bodies[self._frame_body(frame)].volumes(frame.x)

    def principal_stretches(self, frame: "Frame") -> np.ndarray:
        """(m,) the larger principal stretch of every element carrying rubber at ``frame``."""
        return self._bodies[self._frame_body(frame)].membrane.principal_stretches(frame.x)[:, 0]

    def _frame_body(self, frame: "Frame") -> tuple:
        self.joints = dict(frame.joints)
        key = (frame.sealed, frame.shut, frame.merged, ())
        self._body(*key)
        return key

    def _body_key(self, sealed: tuple, shut: tuple, merged: tuple) -> tuple:
        """The cached body's key for the chambers of ``sealed``, ``shut`` and ``merged`` joints."""
        key = (sealed, shut, merged, ())
        self._body(*key)
        return key

    def centreline(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ring centroids (R, 3), arc length of each from the neck section (R,))."""
        centres = x[1:-1].reshape(self.R, self.A, 3).mean(axis=1)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centres, axis=0), axis=1))])
        return centres, arc - arc[self.neck_ring]

    def _new_joint(self, j: int, x: np.ndarray, sealed: tuple[int, ...]) -> Joint:
        track = self.bubbles[j]
        centres, arc = self.centreline(x)
        lo, hi = self.neck_ring + JOINT_CLEARANCE, self.R - 1 - JOINT_CLEARANCE - 4
        if not arc[lo] <= track.at <= arc[hi]:
            raise TwistError(f"off balloon '{self.balloon_id}': {track.at:g} (expected within "
                             f"[{arc[lo]:.4g}, {arc[hi]:.4g}], the arc length from the neck to near the end as "
                             f"the balloon stands at frame {track.first})", loc=track.loc_of("at"),
                             path=f"{track.path}.at" if track.path else "at")
        k = int(np.argmin(np.abs(arc[lo:hi + 1] - track.at))) + lo
        if any(abs(k - self.joints[i].ring) < JOINT_CLEARANCE for i in sealed):
            raise TwistError(f"too near another twist of balloon '{self.balloon_id}': {track.at:g} (expected "
                             f"bubbles at least {JOINT_CLEARANCE} rings of its mesh long)", loc=track.loc_of("at"),
                             path=f"{track.path}.at" if track.path else "at")
        ring = x[self._ring(k)]
        centre = ring.mean(axis=0)
        radius = float(np.mean(np.linalg.norm(ring - centre, axis=1)))
        return Joint(k, centre, ring.copy(), radius, track.turns >= HOLDING_TURNS)

    def _by_ring(self, joints) -> tuple[int, ...]:
        return tuple(sorted(joints, key=lambda j: self.joints[j].ring))

    def _chamber_map(self, old: tuple[int, ...], new: tuple[int, ...]) -> np.ndarray:
        """For each chamber between the ``new`` sealed joints, the chamber between the ``old`` ones
        that holds its first band (a chamber split keeps its pressure on both sides)."""
        old_rings = [self.joints[j].ring for j in old]
        starts = [-1] + [self.joints[j].ring for j in new]
        return np.searchsorted(old_rings, starts, side="right")

    # --- frames --------------------------------------------------------------------

    def start(self) -> Frame:
        """Frame 0: the rest tube, its one chamber at the rest volume."""
        return Frame(State(self.rest.vertices.copy(), np.zeros(1), np.array([self.rest_volume])),
                     gas=(self.rest_volume,))

    def step(self, before: Frame, f: int) -> Frame:
        """Frame ``f`` from frame ``f - 1`` (a pure function of the two: the joints come with
        the frame, so a run resumes from any stored frame with the same bits)."""
        self.joints = dict(before.joints)
        try:
            return self._solve_frame(f, before)
        except SolveError as err:
            track = self.track_at(f)
            key = "volume" if isinstance(track, InflateTrack) else "frames"
            raise SolveError(f"balloon '{self.balloon_id}', frame {f}: the membrane solve failed ({err}); "
                             "try slower tracks (more frames) or a finer resolution",
                             loc=None if track is None else track.loc_of(key),
                             path=f"{track.path}.{key}" if track is not None and track.path else key) from None

    def track_at(self, f: int):
        """The track that asks for what the skin does at frame ``f``: of those under way then, the
        latest begun (a lock over the twist it follows); else the latest begun before; None before
        the first."""
        tracks = [t for t in (*self.inflates, *self.bubbles, *self.locks) if t.first <= f]
        under_way = [t for t in tracks if f <= t.last]
        return max(under_way or tracks, key=lambda t: t.first, default=None)

    def skin(self, frame: Frame) -> Surface:
        """The frame's skin where it is seen (put down on the floor once made: ``Frame.placed``)."""
        return self.rest.with_vertices(frame.shown)

    def _held(self, frame: int, sealed, shut, nodes: dict) -> Hold:
        """What the hands hold at ``frame`` besides the neck: the rings being pinched (or pushed
        open) in the shape of the fingers, and the joints being locked where they are brought."""
        hold = Hold({}, {})
        for j in sealed:
            if j in shut:
                continue
            joint = self.joints[j]
            radius = self.pinch_radius(j, frame)
            if radius is not None:
                hold.shapes[j] = (joint.start - joint.start[0]) * (radius / joint.radius)
        for i, lock in enumerate(self.locks):
            if i in nodes and lock.first <= frame:
                fract = progress(lock, frame)
                (a, pa), (b, pb), side, between = nodes[i]
                hold.pins[a] = pa.copy()
                hold.locking = hold.locking + tuple(sorted(((a - 1) // self.A, (b - 1) // self.A)))
                if between:
                    (v, pm, _), = between
                    hold.pins[v], hold.pins[b] = self._scissor(pa, pm, pb, side, fract)
                    continue
                # one hand holds the joint nearer the neck where it is (what hangs between it and the
                # neck is not pulled), the other brings the far one to it, drawn back from the side
                # the chain between them is to fold to: the chain bends that way instead of being
                # pushed straight along its length (a column under end load has no side to buckle to)
                back = LOCK_BEND * float(np.linalg.norm(pb - pa)) * np.sin(np.pi * fract)
                hold.pins[b] = pb + fract * (pa - pb) - back * side
        return hold

    @staticmethod
    def _scissor(pa: np.ndarray, pm: np.ndarray, pb: np.ndarray, side: np.ndarray, fract: float) -> tuple:
        """Where the hands hold a loop's tip and far joint ``fract`` of the way through its lock: the
        two bubbles (from ``pa`` to the tip ``pm``, from the tip to ``pb``) turned like a pair of
        scissors closing, the first to ``side``, the second back from it to ``pa``, each keeping its
        length (shortened only as the two come side by side, to FOLD_REACH, where they bow); the
        small difference of their lengths taken up by the far joint as it comes."""
        l1, l2 = float(np.linalg.norm(pm - pa)), float(np.linalg.norm(pb - pm))
        shrink = 1.0 - (1.0 - FOLD_REACH) * fract
        tip = pa + l1 * shrink * _slerp((pm - pa) / l1, side, fract)
        far = tip + l2 * shrink * _slerp((pb - pm) / l2, -side, fract) - fract * FOLD_REACH * (l1 - l2) * side
        return tip, far

    def _fold_tip(self, x: np.ndarray, a: int, b: int, shut: tuple, side: np.ndarray) -> tuple:
        """The joint between a lock's two when there is one (a loop of two bubbles: ears, legs):
        ((vertex, where it starts, where the hands bring it),), drawn out to ``side`` to FOLD_REACH
        of the nearer bubble's length from the lock's point; () for a longer or shorter chain
        (its joints follow the bubbles)."""
        ka, kb = self.joints[a].ring, self.joints[b].ring
        inside = [j for j in shut if ka < self.joints[j].ring < kb]
        if len(inside) != 1:
            return ()
        v = self._ring(self.joints[inside[0]].ring)[0]
        pa, pb, pm = x[self._ring(ka)[0]], x[self._ring(kb)[0]], x[v]
        return ((v, pm.copy(), self._scissor(pa, pm, pb, side, 1.0)[0]),)

    def _fold_side(self, x: np.ndarray, ka: int, kb: int) -> np.ndarray:
        """The unit vector a lock's chain between rings ka < kb folds towards: where its middle
        already stands off the line between its ends, else square to that line in the x-y plane."""
        centres, _ = self.centreline(x)
        pa, pb = centres[ka], centres[kb]
        u = (pb - pa) / np.linalg.norm(pb - pa)
        off = centres[(ka + kb) // 2] - pa
        off -= np.dot(off, u) * u
        if np.linalg.norm(off) > 0.05 * np.linalg.norm(pb - pa):
            return off / np.linalg.norm(off)
        side = np.cross([0.0, 0.0, 1.0], u)
        if np.linalg.norm(side) < 1e-6:
            side = np.cross([1.0, 0.0, 0.0], u)
        return side / np.linalg.norm(side)

    def _loops(self, shut: tuple, merged: tuple) -> list[tuple[int, int]]:
        """The locked loops, from the neck: of two bubbles (ears, a pair of legs) or of one folded
        back on itself (a sword's guard): (the lock's vertex, the tip's vertex: the joint between
        the two bubbles, or the one bubble's middle ring) of each."""
        loops = []
        for group in merged:
            rings = sorted(self.joints[j].ring for j in group)
            inside = [self.joints[j].ring for j in shut if rings[0] < self.joints[j].ring < rings[-1]]
            if len(rings) == 2 and len(inside) <= 1:
                tip = inside[0] if inside else (rings[0] + rings[1]) // 2
                loops.append((int(self._ring(rings[0])[0]), int(self._ring(tip)[0])))
        return sorted(loops)

    def _lock_side(self, x: np.ndarray, ka: int, kb: int, shut: tuple, merged: tuple) -> np.ndarray:
        """The side a lock's chain between rings ka < kb folds to.  The first loop from the neck is
        the head's (a dog's ears, standing up): it folds where the chain bends, else square to it
        (:meth:`_fold_side`); every later one is a pair of legs and folds the other way, down, in
        the plane of the body (the first loop's direction, turned back and made square to the chain)."""
        loops = self._loops(shut, merged)
        if loops:
            point, tip = loops[0]
            up = x[tip] - x[point]
            u = x[self._ring(kb)[0]] - x[self._ring(ka)[0]]
            u /= np.linalg.norm(u)
            down = np.dot(up, u) * u - up
            if np.linalg.norm(down) > 0.2 * np.linalg.norm(up):
                return down / np.linalg.norm(down)
        return self._fold_side(x, ka, kb)

    @staticmethod
    def made_by(track) -> int:
        """The last frame of what ``track`` does to the skin: a lock whose loop is turned across
        (storyboard/actions/lock.py ``turned``), the turn's last; any other twist or lock, its own."""
        turn = turned(track) if isinstance(track, LockTrack) else None
        return track.last if turn is None else turn[1]

    def _turning(self, f: int, x: np.ndarray) -> dict:
        """The hands' hold of the loops being turned across the chain at frame ``f``, by lock index:
        {vertex: position}.  Over the TURN_FRAMES frames after a lock of a loop of two bubbles the
        hands hold each of its two bubbles by its middle ring and turn both (smoothly, a quarter
        turn in all) about the axis from the knot to the loop's tip, the joint between them: the
        loop, which the lock folds in the plane of the chain, comes to stand across it (a dog's
        pair of legs left and right of the body, its ears either side of the head).  Each frame turns the rings
        from where the frame before left them about the axis as it stands then; the knot, the tip
        and the rest of the two bubbles follow, pushed by the barrier where they meet the chain's
        bubbles at the knot."""
        pins = {}
        for i, lock in enumerate(self.locks):
            turn = turned(lock)
            if turn is None or not turn[0] <= f <= turn[1]:
                continue
            order = shut_before(lock, self.bubbles)
            a, m, b = (self.joints[order[k - 1]].ring for k in (lock.joints[0], lock.joints[0] + 1, lock.joints[1]))
            knot, tip = x[self._ring(a)[0]], x[self._ring(m)[0]]
            axis = (tip - knot) / np.linalg.norm(tip - knot)

            def eased(k: int) -> float:
                s = (k - lock.last) / TURN_FRAMES
                return s * s * (3.0 - 2.0 * s)
            rotation = _rotation(axis, 0.5 * np.pi * (eased(f) - eased(f - 1)))
            held = np.concatenate([self._ring((a + m) // 2), self._ring((m + b) // 2)])
            pins[i] = {int(v): knot + (x[v] - knot) @ rotation.T for v in held}
        return pins

    def _placement(self, f: int, x: np.ndarray, sealed: tuple, shut: tuple, merged: tuple,
                   before: np.ndarray | None = None) -> np.ndarray | None:
        """Where frame ``f``'s skin is seen (``Frame.placed``): in the hand while it is being made
        (or with no floor, or no loop to stand on); from the making's end (the last frame of the
        twists and locks begun by ``f``: a frame reads no later track, tracks_by) the hands put it
        down on the floor over PUT_DOWN frames (a smooth turn and move), resting as :meth:`resting`
        gives.  (A twist begun after a pause takes it back into the hand.)"""
        made = max((self.made_by(t) for t in (*self.bubbles, *self.locks) if t.first <= f), default=None)
        if self.floor is None or made is None or f <= made:
            return None
        if before is not None and f - made > PUT_DOWN:
            # put down: it lies as it came to rest (``before``, the last frame's), on the floor as
            # the skin settles on in the hand's frame -- not set down afresh on whichever face of
            # its hull the settled skin would pick (it would turn over on the floor).  Settling
            # under gravity, the skin itself stands on the floor (its barrier): the move stays
            if self.gravity is not None:
                return before
            turn, at = before[:, :3], before[:, 3].copy()
            at[1] += self.floor - float(np.min(x @ turn[1] + at[1]))
            return np.column_stack([turn, at])
        rest = self.resting(x, sealed, shut, merged)
        if rest is None:
            return None
        rotation, centre = rest
        s = min((f - made) / PUT_DOWN, 1.0)
        s = s * s * (3.0 - 2.0 * s)
        from scipy.spatial.transform import Rotation, Slerp
        turn = Slerp([0.0, 1.0], Rotation.from_matrix([np.eye(3), rotation]))([s]).as_matrix()[0]
        lowest = float(np.min((x - centre) @ rotation[1]))
        # set straight down: on the floor, or, to settle under gravity, half the floor barrier's
        # reach above it (on it, the barrier is infinite)
        floor = self.floor + (0.5 * D_HAT * self.spacing if self.gravity is not None else 0.0)
        goal = np.array([centre[0], floor - lowest, centre[2]])
        at = centre + s * (goal - centre)
        at[1] = max(at[1], floor - float(np.min((x - centre) @ turn[1])))   # never through the floor
        return np.column_stack([turn, at - turn @ centre])

    def resting(self, x: np.ndarray, sealed: tuple, shut: tuple, merged: tuple) -> tuple[np.ndarray, np.ndarray] | None:
        """How the made balloon rests on a floor: (rotation (3, 3) about its centre of mass, the
        centre of mass (3,)), None with no locked loop.  It is set down with its legs down (the
        loops after the first: :meth:`_lock_side`; with one loop, that loop up) and the body between
        the first and last legs' locks along x, and comes to rest as a rigid body under gravity
        does: on the face of its convex hull that has the centre of mass above it (a stable
        support), the one of those nearest the way it was set down.  The rubber's weight sets the
        centre of mass (each element's rest area times its thickness, at its centroid now); the
        gas weighs what the air it displaces does, within its few kPa over the air's pressure."""
        from scipy.spatial import ConvexHull

        loops = self._loops(shut, merged)
        if not loops:
            return None
        dirs = [x[tip] - x[point] for point, tip in loops]
        down = np.sum(dirs[1:], axis=0) if len(dirs) > 1 else -dirs[0]
        down = down / np.linalg.norm(down)
        axis = x[loops[-1][0]] - x[loops[min(1, len(loops) - 1)][0]]
        axis = axis - np.dot(axis, down) * down
        if np.linalg.norm(axis) < 1e-9:
            axis = np.cross(down, [0.0, 0.0, 1.0]) if abs(down[2]) < 0.9 else np.cross(down, [1.0, 0.0, 0.0])
        axis = axis / np.linalg.norm(axis)
        set_down = np.array([axis, -down, np.cross(axis, -down)])
        key = self._body_key(sealed, shut, merged)
        kept = self._collapse[key][1]
        faces = self.faces[kept]
        rest = self.rest.vertices[faces]
        mass = 0.5 * np.linalg.norm(np.cross(rest[:, 1] - rest[:, 0], rest[:, 2] - rest[:, 0]), axis=1) \
            * self.face_thickness[kept]
        centre = (mass[:, None] * x[faces].mean(axis=1)).sum(axis=0) / mass.sum()
        points = (x - centre) @ set_down.T
        hull = ConvexHull(points)
        best, normal = -np.inf, None
        for simplex, (nx, ny, nz, d) in zip(hull.simplices, hull.equations):
            n = np.array([nx, ny, nz])
            if -ny <= best or not _above(points[simplex], -d * n):
                continue
            best, normal = -ny, n
        settle = _turn(normal, np.array([0.0, -1.0, 0.0]))
        return settle @ set_down, centre

    def _lock_joints(self, lock: LockTrack, shut: tuple[int, ...]) -> tuple[int, int]:
        """The bubble indices of a lock's joints (counted from the neck among the shut)."""
        by_ring = self._by_ring(shut)
        i, j = lock.joints
        if j > len(by_ring):
            raise TwistError(f"balloon '{self.balloon_id}' has {len(by_ring)} twists shut at frame {lock.first}: "
                             f"[{i}, {j}] (expected joints within [1, {len(by_ring)}], counted from the neck)",
                             loc=lock.loc_of("joints"), path=f"{lock.path}.joints" if lock.path else "joints")
        return by_ring[i - 1], by_ring[j - 1]

    def settles(self, f: int, before: Frame) -> bool:
        """Frame ``f`` is one of the made balloon settling on the floor under gravity: under
        ``scene.dynamics`` with a floor, after the put-down (PUT_DOWN frames after the making's end)."""
        if self.gravity is None or before.placed is None:
            return False
        made = max((self.made_by(t) for t in (*self.bubbles, *self.locks) if t.first <= f), default=None)
        return made is not None and f - made > PUT_DOWN

    def _springs(self, x: np.ndarray, pressures: np.ndarray, sealed: tuple, shut: tuple) -> dict:
        """The shut joints' springs (physics/settling.py) in the pose ``x``: {joint: (stiffness, the
        far bubble's frame in the near one's)}, each stiffness from its two bubbles' radii and the
        lower of their pressures."""
        rings = x[1:-1].reshape(self.R, self.A, 3)
        radii = np.linalg.norm(rings - rings.mean(axis=1, keepdims=True), axis=2).mean(axis=1)
        rest = self.rest.vertices[1:-1].reshape(self.R, self.A, 3)
        order = [self.joints[j].ring for j in self._by_ring(sealed)]
        bounds = [self.neck_ring] + order + [self.R - 1]
        out = {}
        for j in shut:
            k = self.joints[j].ring
            i = order.index(k)
            bubbles = (float(np.max(radii[bounds[i]:k])), float(np.max(radii[k + 1:bounds[i + 2] + 1])))
            centres = rest[[k - 1, k, k + 1]].mean(axis=1)
            bear, rope = joint_stiffness(float(min(pressures[i], pressures[i + 1])), bubbles, self.law.mu,
                                         float(np.mean(np.linalg.norm(rest[k] - centres[1], axis=1))),
                                         float(np.mean(self.face_thickness[self.band == k])),
                                         float(np.linalg.norm(centres[2] - centres[0])))
            spring = Spring(bear + rope, int(self._ring(k)[0]), self._ring(k - SPRING_RING),
                            self._ring(k + SPRING_RING), np.zeros(9))
            out[j] = (bear + rope, relative_frame(JointSprings([spring], self.n)._coordinates(x))[0])
        return out

    def _settle_frame(self, f: int, before: Frame, watch=None) -> Frame:
        """Frame ``f`` of the made balloon settling on the floor under gravity (physics/settling.py):
        the neck let go, its bubbles as rigid bodies on their joints' springs under their weight, on the
        floor's barrier, at most FRAME_STEPS steps of the rubber's mass (``watch``: ``settle_rigid``'s)."""
        if before.settling and before.settling[1] <= SETTLED_MOVE:
            return replace(before, settling=(0, 0.0))        # at rest by the settled rule: the pose holds
        sealed, shut, merged = before.sealed, before.shut, before.merged
        self.joints = dict(before.joints)
        topology = (sealed, shut, merged)
        body = self._body(*topology)
        springs = before.springs or self._springs(before.x, before.pressures, sealed, shut)
        turn, at = before.placed[:, :3], before.placed[:, 3]
        membrane = body.membrane
        rubber = np.bincount(body.rep[membrane.faces].ravel(), np.repeat(membrane.weight, 3), minlength=self.n) / 3.0
        mass = self.gravity.density * rubber                    # per storyboard unit cubed
        weight = Weight(mass * self.gravity.unit, turn.T @ np.asarray(self.gravity.g, dtype=float))
        used = np.unique(body.rep[body.topology.faces])
        floor = Floor(turn[1], float(at[1]) - self.floor, used, D_HAT * self.spacing,
                      FLOOR_KAPPA * float(np.linalg.norm(weight.gradient(before.x).sum(axis=0))))
        joints = JointSprings([Spring(k, int(self._ring(self.joints[j].ring)[0]),
                                      self._ring(self.joints[j].ring - SPRING_RING),
                                      self._ring(self.joints[j].ring + SPRING_RING), rest)
                               for j, (k, rest) in sorted(springs.items())], self.n)
        terms = (self.contact(topology), weight, floor, FloorFriction(floor, SLIP * self.spacing), joints)
        # the joints' ball springs: the wound rope's stretch, from the rest tube about the first shut joint
        k = self.joints[shut[0]].ring
        rest_rings = self.rest.vertices[1:-1].reshape(self.R, self.A, 3)
        centres = rest_rings[[k - 1, k, k + 1]].mean(axis=1)
        ball = BALL * rope_stretch(self.law.mu, float(np.mean(np.linalg.norm(rest_rings[k] - centres[1], axis=1))),
                            float(np.mean(self.face_thickness[self.band == k])),
                            float(np.linalg.norm(centres[2] - centres[0])))
        bubbles = RigidBubbles(before.x, body.rep, body.topology.faces, body.topology.chamber, mass, ball, terms,
                               mass * self.gravity.unit ** 2 / STEP ** 2, self.spacing)
        x, taken, move = settle_rigid(bubbles, D_HAT * self.spacing, watch=watch)
        state = State(x, before.pressures, body.volumes(x))
        return replace(before, state=state, joints=dict(self.joints), springs=springs, settling=(taken, move))

    def _solve_frame(self, f: int, before: Frame) -> Frame:
        if self.settles(f, before):
            return self._settle_frame(f, before)
        sealed, shut, merged = before.sealed, before.shut, before.merged
        wound, nodes = dict(before.wound), dict(before.nodes)
        state, gas = before.state, list(before.gas)
        # twists starting now: the fingers close the passage, the gas either side is sealed
        for j, track in enumerate(self.bubbles):
            if track.first == f:
                self.joints[j] = self._new_joint(j, state.x, sealed)
                new = self._by_ring(sealed + (j,))
                body = self._body(new, shut, merged)
                gas = [float(v) for v in body.volumes(state.x)]
                state = replace(state, pressures=state.pressures[self._chamber_map(sealed, new)],
                                volumes=np.array(gas))
                sealed = new
        for i, lock in enumerate(self.locks):                 # locks starting now: their joints' nodes
            if lock.first == f:
                a, b = self._lock_joints(lock, shut)
                na, nb = self._ring(self.joints[a].ring)[0], self._ring(self.joints[b].ring)[0]
                side = self._lock_side(state.x, self.joints[a].ring, self.joints[b].ring, shut, merged)
                nodes[i] = ((na, state.x[na].copy()), (nb, state.x[nb].copy()), side,
                            self._fold_tip(state.x, a, b, shut, side))
        start_gas = tuple(gas)
        gas[0] += self.gas_volume(f) - self.gas_volume(f - 1)
        held0, held = self._held(f - 1, sealed, shut, nodes), self._held(f, sealed, shut, nodes)
        turning = self._turning(f, state.x)                   # loops turned across after their lock
        for pins in turning.values():
            held.pins.update(pins)
        state = self._continue(state, held0, held, start_gas, tuple(gas), (sealed, shut, merged))
        # twists shut now: the ring becomes one point
        for j in self._by_ring(sealed):
            joint = self.joints[j]
            if joint.holds and j not in shut and progress(self.bubbles[j], f) >= PINCH_SHARE:
                ring = self._ring(joint.ring)
                x = state.x.copy()
                x[ring] = x[ring].mean(axis=0)
                shut = self._by_ring(shut + (j,))
                held = held.without(joint=j)
                state = self._solve(replace(state, x=x), held, tuple(gas), (sealed, shut, merged))
        # winding: the far side of each shut joint turns about the joint
        for j in shut:
            turns = self.winding(j, f)
            if turns != wound.get(j, 0.0):
                x = self._wind(state.x, j, turns - wound.get(j, 0.0), (sealed, shut, merged), held)
                wound[j] = turns
                state = self._solve(replace(state, x=x), held, tuple(gas), (sealed, shut, merged))
        # twists of too few turns pushed open: the chambers either side are one again
        for j in list(sealed):
            track = self.bubbles[j]
            if not self.joints[j].holds and f >= track.last + UNWIND_FRAMES:
                k = self._by_ring(sealed).index(j)
                new = tuple(i for i in self._by_ring(sealed) if i != j)
                gas = gas[:k] + [gas[k] + gas[k + 1]] + gas[k + 2:]
                state = replace(state, pressures=np.delete(state.pressures, k + 1))
                sealed = new
                held = held.without(joint=j)
                state = self._solve(state, held, tuple(gas), (sealed, shut, merged))
        # locks ending now: the two joints become one
        for i, lock in enumerate(self.locks):
            if lock.last == f and i in nodes:
                a, b = self._lock_joints(lock, shut)
                groups = [g for g in merged if a not in g and b not in g]
                joined = self._by_ring({a, b}.union(*[g for g in merged if a in g or b in g]))
                merged = tuple(sorted(groups + [joined]))
                (na, _), (nb, _), _, between = nodes.pop(i)
                held = held.without(vertices=(na, nb, *(v for v, _, _ in between)),
                                    rings=(self.joints[a].ring, self.joints[b].ring))
                state = self._solve(state, held, tuple(gas), (sealed, shut, merged))
        done = [v for i, pins in turning.items() if self.made_by(self.locks[i]) == f for v in pins]
        if done:                                              # a turn done: the hands let the loop go
            held = held.without(vertices=done)
            state = self._solve(state, held, tuple(gas), (sealed, shut, merged))
        placement = self._placement(f, state.x, sealed, shut, merged, before.placed)
        return Frame(state, sealed, shut, merged, tuple(gas), wound, nodes, dict(self.joints), placement)

    def _wind(self, x: np.ndarray, j: int, turns: float, topology: tuple, held: Hold) -> np.ndarray:
        """x with the far side of joint j (every ring past it) turned ``turns`` times about the axis
        from the joint through the next rings' centre, unless something holds the far side or a
        lock ties it to the near side."""
        k = self.joints[j].ring
        if any(v > self._ring(k)[-1] for v in held.pins) or any(self.joints[i].ring > k for i in held.shapes):
            return x                         # the far side is held somewhere: it cannot turn
        for group in topology[2]:
            rings = [self.joints[i].ring for i in group]
            if min(rings) <= k < max(rings):
                return x                     # a loop through this joint: nothing hangs free on it
        node = x[self._ring(k)[0]]
        axis = x[self._ring(min(k + 2, self.R - 1))].mean(axis=0) - node
        axis /= np.linalg.norm(axis)
        rotation = _rotation(axis, 2.0 * np.pi * turns)
        out = x.copy()
        far = np.arange(1 + (k + 1) * self.A, self.n)
        out[far] = node + (x[far] - node) @ rotation.T
        return x if self.contact(topology).intersects(out) else out     # (it would turn through the near side)

    # --- continuation ----------------------------------------------------------------

    def knot(self, ring: int) -> np.ndarray:
        """(3 A,) int: the vertices of a lock's knot at the joint of ``ring``: its ring and the two
        either side (the rubber of two twists wound into one, not resolved by the skin)."""
        return np.concatenate([self._ring(ring + d) for d in (-1, 0, 1)])

    def active_contacts(self, frame: Frame) -> int:
        """The contact pairs active in ``frame`` (its own joints: a frame read from the store was
        made by no step of this balloon)."""
        if not frame.sealed:
            return 0
        self.joints = dict(frame.joints)
        return self.contact((frame.sealed, frame.shut, frame.merged)).active(frame.x)

    def contact(self, topology: tuple, locking: tuple[int, ...] = ()) -> SkinContact:
        """The bubbles' contact for the chambers of ``topology`` (sealed, shut, merged), the rings
        of ``locking`` being brought together."""
        key = (topology, locking)
        if key not in self._contacts:
            # the ends of the bubbles at two joints a lock brings together meet at one point: two
            # twists' rubber wound into one knot, which the skin does not resolve.  The primitives
            # within a ring of one joint and those within a ring of the other are no contact pairs
            # (each joint keeps its own two bubbles apart; once twisted into one, the joints stay so)
            pairs = [tuple(self.joints[j].ring for j in group) for group in topology[2]]
            pairs += [locking[i:i + 2] for i in range(0, len(locking), 2)]
            apart = [[self.knot(k) for k in rings] for rings in pairs]
            self._contacts[key] = SkinContact(self.rest.vertices, self.contact_faces(*topology),
                                              self.spacing, self.force_scale, apart)
        return self._contacts[key]

    def _solver(self, topology: tuple, held: Hold) -> ChamberSolver:
        pinned = self.neck.copy()
        pinned[list(held.pins)] = True
        body = self._body(*topology, tuple(sorted(held.shapes)))
        # a tube blown straight from the neck touches nothing: the contact joins from the first twist
        terms = (self.contact(topology, held.locking),) if topology[0] else ()
        return ChamberSolver(body, pinned, terms, force_tol=FORCE_TOL, max_iterations=STEP_ITERATIONS)

    def _offsets(self, shapes: dict) -> np.ndarray | None:
        if not shapes:
            return None
        offsets = np.zeros((self.n, 3))
        for j, shape in shapes.items():
            offsets[self._ring(self.joints[j].ring)] = shape
        return offsets

    def _solve(self, start: State, held: Hold, gas: tuple, topology: tuple) -> State:
        solver = self._solver(topology, held)
        x = start.x.copy()
        if held.pins:
            x[list(held.pins)] = np.array(list(held.pins.values()))
        p = np.resize(start.pressures, len(gas))
        return self._timed(solver, x, p, gas, self._offsets(held.shapes), settle=SETTLE_STEPS if topology[0] else 0)

    def _continue(self, start: State, held0: Hold, held1: Hold, gas0, gas1, topology: tuple) -> State:
        """From ``start`` (held as ``held0``, the chambers at ``gas0``) to held as ``held1`` with
        the chambers at ``gas1``: continuation in steps small enough for Newton (at most
        MAX_VOLUME_STEP of any chamber's gas, MAX_PIN_STEP mesh spacings of any held vertex),
        halved where a step fails; a bulge's snap is crossed under control."""
        solver = self._solver(topology, held1)
        keys = list(held1.pins)
        end = np.array([held1.pins[v] for v in keys]).reshape(-1, 3)
        begin = np.array([held0.pins.get(v, start.x[v]) for v in keys]).reshape(-1, 3)
        shapes = sorted(held1.shapes)
        shape1 = {j: held1.shapes[j] for j in shapes}
        shape0 = {j: held0.shapes.get(j, start.x[self._ring(self.joints[j].ring)]
                                      - start.x[self._ring(self.joints[j].ring)[0]]) for j in shapes}
        g0, g1 = np.asarray(gas0, dtype=float), np.asarray(gas1, dtype=float)
        settling = bool(topology[0])
        moves = max([float(np.max(np.linalg.norm(end - begin, axis=1), initial=0.0))]
                    + [float(np.max(np.linalg.norm(shape1[j] - shape0[j], axis=1))) for j in shapes])
        steps = max(1, int(np.ceil(moves / solver.length / (SETTLE_PIN_STEP if settling else MAX_PIN_STEP))),
                    int(np.ceil(np.max(np.abs(np.log(g1 / g0))) / np.log1p(MAX_VOLUME_STEP))))
        t, h = 0.0, 1.0 / steps
        state = start
        past: list[tuple[float, np.ndarray]] = [(0.0, start.x)]
        while t < 1.0 - 1e-12:
            h = min(h, 1.0 - t)
            s = t + h
            x = state.x.copy()
            if len(past) >= 2:                                   # secant predictor in the step
                (ta, xa), (tb, xb) = past[-2], past[-1]
                x = xb + (s - tb) / (tb - ta) * (xb - xa)
            if keys:
                x[keys] = begin + s * (end - begin)
            offsets = self._offsets({j: shape0[j] + s * (shape1[j] - shape0[j]) for j in shapes})
            gas = tuple(g0 * (g1 / g0) ** s)
            x = self._free_start(solver, state.x, x, keys, begin + s * (end - begin), offsets)
            if x is None:                                        # the hands' move would pass a skin through
                if h > MIN_STEP:
                    h *= 0.5
                    continue
                raise SolveError("the twist or lock would pass a bubble through another")
            try:
                state = self._timed(solver, x, state.pressures, gas, offsets, settle=STEP_SETTLE if settling else 0,
                                    anchor=state.x)
            except SolveError:
                if h > MIN_STEP:
                    h *= 0.5
                    continue
                if len(gas) == 1 and not keys and not shapes and g1[0] > g0[0]:
                    state = self._snap(solver, state, gas[0])
                    past = [(s, state.x)]
                    t = s
                    continue
                raise
            past = past[-2:] + [(s, state.x)]
            t = s
            h = min(2.0 * h, 1.0 / steps)
        if settling:                                   # the frame's own time to settle in
            state = self._timed(solver, state.x, state.pressures, tuple(g1), self._offsets(shape1), settle=SETTLE_STEPS)
        return state

    def _free_start(self, solver: ChamberSolver, x0: np.ndarray, x: np.ndarray, keys, pins, offsets):
        """A start for the step from x0: the predictor ``x`` if the straight move to it passes no
        skin through another, else x0 with only the held vertices moved; None if that does too."""
        for start in (x, x0.copy()):
            if keys:
                start[keys] = pins
            start = solver.body.sync(start, offsets)
            if not solver.terms or solver.terms[0].free(x0, start):
                return start
        return None

    def _timed(self, solver: ChamberSolver, x, p, gas, offsets=None, settle: int = 0, anchor=None) -> State:
        """The equilibrium from (x, p) (``settle`` 0), or ``settle`` pseudo-time steps of the
        twisted skin (``ChamberSolver.settle``, the first about ``anchor``)."""
        before = solver.factorisations
        try:
            if settle:
                return solver.settle(x, p, gas, offsets, steps=settle, c=SETTLE_STIFFNESS, move_tol=SETTLE_MOVE,
                                     force_tol=SETTLE_FORCE_TOL, anchor=anchor)
            return solver.solve(x, p, gas, offsets)
        finally:
            self.factorisations += solver.factorisations - before

    def _snap(self, solver: ChamberSolver, state: State, target: float) -> State:
        """Through a bulge's snap to the gas volume ``target`` (module docstring): the radius of
        the widest ring grows by SNAP_GROWTH per step, the volume free, until the volume on the
        path has come back past the target; then the volume is prescribed again."""
        rings = state.x[1:-1].reshape(self.R, self.A, 3)
        radii = np.linalg.norm(rings - rings.mean(axis=1, keepdims=True), axis=2).mean(axis=1)
        k = int(np.argmax(radii))
        ring = self._ring(k)
        value, gradient = ring_radius(ring), ring_radius_gradient(ring, self.n)
        radius = float(radii[k])
        scale = float(np.mean(np.linalg.norm(self.rest.rings[k] - self.rest.rings[k].mean(axis=0), axis=1)))
        for _ in range(400):
            radius *= SNAP_GROWTH
            state = self._timed(solver, state.x, state.pressures, (Control(value, gradient, radius, scale),))
            if state.volumes[0] >= target:
                return self._timed(solver, state.x, state.pressures, (target,))
        raise SolveError(f"no bulged state at volume {target:.6g}")


def _slerp(u: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
    """The unit vector ``t`` of the way from unit ``u`` to unit ``v`` along the great circle."""
    angle = float(np.arccos(np.clip(np.dot(u, v), -1.0, 1.0)))
    if angle < 1e-9:
        return u.copy()
    return (np.sin((1.0 - t) * angle) * u + np.sin(t * angle) * v) / np.sin(angle)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) the turn by ``angle`` about unit ``axis`` (right-handed; Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return c * np.eye(3) + s * cross + (1.0 - c) * np.outer(axis, axis)


def _turn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the least rotation taking unit ``a`` to unit ``b`` (not opposite)."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -1.0 + 1e-12:                                  # opposite: half a turn about a square axis
        w = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        w /= np.linalg.norm(w)
        return 2.0 * np.outer(w, w) - np.eye(3)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def _above(triangle: np.ndarray, point: np.ndarray) -> bool:
    """``point`` (in the plane of ``triangle`` (3, 3)) lies within it, its edges included."""
    a, b, c = triangle
    n = np.cross(b - a, c - a)
    return all(np.dot(np.cross(q - p, point - p), n) >= -1e-12 * np.dot(n, n)
               for p, q in ((a, b), (b, c), (c, a)))


# --- frames on disk (the stage store's codec: scene/graph.py) ---------------------------------


def _ints(values) -> np.ndarray:
    return np.array(list(values), dtype=np.int64)


def encode(frame: Frame) -> dict:
    """A :class:`Frame` as named arrays, exact to the bit (:func:`decode` gives it back): a
    render, a report or the editor reads a balloon's solved frames from the stage store
    instead of solving them again (memo.py)."""
    joints = sorted(frame.joints)
    nodes = sorted(frame.nodes)
    between = [(i, *point) for i in nodes for point in frame.nodes[i][3]]
    around = len(frame.joints[joints[0]].start) if joints else 0          # a ring's vertices
    return {
        "x": frame.state.x, "pressures": frame.state.pressures, "volumes": frame.state.volumes,
        "iterations": np.int64(frame.state.iterations),
        "sealed": _ints(frame.sealed), "shut": _ints(frame.shut),
        "merged": _ints(j for group in frame.merged for j in group),
        "merged_sizes": _ints(len(group) for group in frame.merged),
        "gas": np.array(frame.gas, dtype=np.float64),
        "wound_joints": _ints(sorted(frame.wound)),
        "wound_turns": np.array([frame.wound[j] for j in sorted(frame.wound)], dtype=np.float64),
        "joints": _ints(joints), "joint_rings": _ints(frame.joints[j].ring for j in joints),
        "joint_centres": np.array([frame.joints[j].centre for j in joints], dtype=np.float64).reshape(-1, 3),
        "joint_starts": np.array([frame.joints[j].start for j in joints],
                                 dtype=np.float64).reshape(len(joints), around, 3),
        "joint_radii": np.array([frame.joints[j].radius for j in joints], dtype=np.float64),
        "joint_holds": np.array([frame.joints[j].holds for j in joints], dtype=bool),
        "locks": _ints(nodes),
        "lock_vertices": _ints(v for i in nodes for v in (frame.nodes[i][0][0], frame.nodes[i][1][0])).reshape(-1, 2),
        "lock_starts": np.array([[frame.nodes[i][0][1], frame.nodes[i][1][1]] for i in nodes],
                                dtype=np.float64).reshape(-1, 2, 3),
        "lock_sides": np.array([frame.nodes[i][2] for i in nodes], dtype=np.float64).reshape(-1, 3),
        "fold_locks": _ints(b[0] for b in between), "fold_vertices": _ints(b[1] for b in between),
        "fold_starts": np.array([b[2] for b in between], dtype=np.float64).reshape(-1, 3),
        "fold_ends": np.array([b[3] for b in between], dtype=np.float64).reshape(-1, 3),
        "placed": np.zeros((0, 4)) if frame.placed is None else frame.placed,
        "spring_joints": _ints(sorted(frame.springs)),
        "spring_k": np.array([frame.springs[j][0] for j in sorted(frame.springs)], dtype=np.float64),
        "spring_rest": np.array([frame.springs[j][1] for j in sorted(frame.springs)], dtype=np.float64).reshape(-1, 9),
        "settling": np.array(frame.settling, dtype=np.float64),
    }


def decode(data: dict) -> Frame:
    """The :class:`Frame` :func:`encode` wrote (plain ints and floats where the solve made them)."""
    state = State(data["x"], data["pressures"], data["volumes"], int(data["iterations"]))
    groups, at = [], 0
    for size in data["merged_sizes"]:
        groups.append(tuple(int(j) for j in data["merged"][at:at + size]))
        at += int(size)
    joints = {int(j): Joint(int(ring), centre, start, float(radius), bool(holds)) for j, ring, centre, start, radius, holds
              in zip(data["joints"], data["joint_rings"], data["joint_centres"], data["joint_starts"],
                     data["joint_radii"], data["joint_holds"])}
    nodes = {}
    for i, (va, vb), (pa, pb), side in zip(data["locks"], data["lock_vertices"], data["lock_starts"], data["lock_sides"]):
        fold = tuple((int(v), start, end) for k, v, start, end in zip(data["fold_locks"], data["fold_vertices"],
                                                                        data["fold_starts"], data["fold_ends"]) if k == i)
        nodes[int(i)] = ((int(va), pa), (int(vb), pb), side, fold)
    wound = {int(j): float(t) for j, t in zip(data["wound_joints"], data["wound_turns"])}
    springs = {int(j): (float(k), rest) for j, k, rest in zip(data["spring_joints"], data["spring_k"], data["spring_rest"])}
    settling = tuple(data["settling"])
    return Frame(state, tuple(int(j) for j in data["sealed"]), tuple(int(j) for j in data["shut"]), tuple(groups),
                 tuple(float(v) for v in data["gas"]), wound, nodes, joints,
                 data["placed"] if len(data["placed"]) else None, springs,
                 (int(settling[0]), float(settling[1])) if len(settling) else ())
