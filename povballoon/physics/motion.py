"""A storyboard's scene under ``scene.dynamics``: every physics balloon as one moving system.

Frame f is the state after f - 1 frames of integration (``physics/step.py``)
from the storyboard's start, t = (f - 1) / fps seconds:

* frame 1 is each balloon at its frame-1 gas volume, still (the quasi-static
  membrane at that volume: ``BalloonPhysics.advance`` from the rest shape);
* until its ``release`` frame r the hand holds the balloon's neck (the base
  pole and its rolled lip, as the quasi-static solve holds them) where it
  stands, and its gas volume is the timeline's (inflate tracks), linear in time
  between frames; from frame r on (t > (r - 1)/fps) the neck is free, the gas
  sealed at the pressure and volume it has then;
* a ``tether`` ties the neck to its anchor from its first frame to its last;
* a ``squash`` track's finger (two with ``mirror``) is an obstacle moving on its track
  (:class:`FingerSpec`): at the track's first frame the chain places it from its own state,
  a hair off the skin where the press line -- the balloon's axis point at ``at`` and the
  side ``direction``, carried with the balloon as its neck and top have moved since rest --
  meets the skin; then it moves along that line in the world by the track's depth since its
  first frame, pushing whatever is there, and after the track's last frame stands where it
  ended, until the balloon's next squash track takes over;
* the floor and plane props are planes; box, sphere and cylinder props still
  triangle meshes (:func:`prop_mesh`: a box exactly, a sphere and a cylinder by
  polyhedra a little outside them, so that a skin touching one never dips into the
  round shape POV-Ray draws).

The chain's step (frame f - 1 -> f) is a pure function of the previous state and
:class:`FrameInput`, the storyboard's say over that interval; the state holds
every array the next step reads, so a chain stored after any frame resumes with
the same bits anywhere.  Lengths are storyboard units outside, metres inside
(``scene.dynamics.unit``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import ipctk
import numpy as np

from ..deform.squash import press_direction, press_hit, press_line
from ..errors import SolveError
from ..geometry.surface import Surface, grid_faces
from ..geometry.sweep import spine_of
from ..storyboard.actions import BurstTrack, ReleaseTrack, SquashTrack, TetherTrack, lerp, progress
from ..storyboard.model import Dynamics as DynamicsKeys, Storyboard
from .balloon import BalloonPhysics
from .energies import Contact, Obstacle
from .energies.contact import PARKED
from .step import GAS_DENSITY, Body, Controls, Dynamics, State, Tie, World

#: the exponent of a sealed gas where ``physics.gamma`` is null (adiabatic, diatomic / monatomic)
GAMMA = {"air": 1.4, "helium": 1.66}
#: ``physics.damping`` is the share of critical damping of a wobble at this frequency (Hz)
DAMPING_FREQUENCY = 10.0


@dataclass(frozen=True)
class Scene:
    """What the dynamics reads of a storyboard (a projection: an edit elsewhere keeps its key):
    the dynamics keys, fps, the floor's height, the plane props, and per physics balloon its id,
    physics and tracks that move it (inflate volumes per frame are inputs, not here) and its
    ``burst_stretch`` (None: none; the chain finds a burst by it in its own skins)."""

    dynamics: DynamicsKeys
    fps: float
    floor: float | None
    planes: tuple                    # ((normal, distance), ...) storyboard units
    solids: tuple                    # the box, sphere and cylinder props (storyboard Props)
    ids: tuple[str, ...]
    physics: tuple                   # the balloons' Physics
    fingers: tuple = ()              # the squash tracks' fingers (FingerSpec)
    burst_stretch: tuple = ()        # per balloon its stretch limit (None: none)


@dataclass(frozen=True)
class FingerSpec:
    """A squash track's finger under dynamics (with ``mirror`` one of two, the second from the
    other side): the balloon it presses (its index among the moving ones), its radius, its press
    line on the balloon as it was swept (storyboard units: the axis point at ``indenter.at`` and
    the unit direction the finger comes from, across the axis), and the frames it is in play:
    from its track's first frame to ``until`` (the frame before the balloon's next squash track
    speaks; None: to the end)."""

    body: int
    radius: float
    point: tuple
    direction: tuple
    first: int
    until: int | None


@dataclass(frozen=True)
class FrameInput:
    """The storyboard's say over one frame interval, per balloon: gas volume ratio at its end
    (None: released, sealed), held at its end, its string at its end ((anchor, length) in
    storyboard units, or None); per finger (:class:`FingerSpec`) how far it has travelled along
    its line at the interval's end since its track's first frame (storyboard units; None: not in
    play); per balloon whether it has burst before the interval (an explicit ``burst`` track's
    frame: from there its skin is out of the integration, docs/dynamics.md)."""

    volumes: tuple
    held: tuple
    ties: tuple
    travels: tuple = ()
    gone: tuple = ()


def moving(balloon) -> bool:
    """A balloon the dynamics moves (under ``scene.dynamics``): a membrane balloon, not a
    modelling one (twisted by its own solve, physics/twisting.py)."""
    return balloon.physics is not None and balloon.modelling is None


def scene_of(storyboard: Storyboard) -> Scene:
    balloons = [b for b in storyboard.balloons if moving(b)]
    sc = storyboard.scene
    planes = tuple((p.plane.normal, p.plane.distance) for p in sc.props if p.plane is not None)
    solids = tuple(replace(p, material=None) for p in sc.props if p.plane is None)
    return Scene(sc.dynamics, storyboard.output.fps, None if sc.floor is None else sc.floor.height, planes,
                 solids, tuple(b.id for b in balloons), tuple(b.physics for b in balloons),
                 tuple(spec for spec, _ in finger_tracks(storyboard)), tuple(b.burst_stretch for b in balloons))


def finger_tracks(storyboard: Storyboard) -> list[tuple[FingerSpec, SquashTrack]]:
    """Every finger of the moving balloons' squash tracks with its track, balloon after
    balloon, each balloon's tracks by their first frame: (spec, track).  A track speaks until
    the balloon's next squash track starts (storyboard/actions/base.py ``speaking``), so its
    fingers are in play until the frame before."""
    out = []
    for i, balloon in enumerate(b for b in storyboard.balloons if moving(b)):
        tracks = sorted((t for t in storyboard.tracks_for(balloon.id) if isinstance(t, SquashTrack)
                         and t.indenter is not None), key=lambda t: t.first)
        for k, track in enumerate(tracks):
            until = tracks[k + 1].first - 1 if k + 1 < len(tracks) else None
            ind = track.indenter
            base, tangent = press_line(ind.at, balloon.axis.base, balloon.axis.direction, spine_of(balloon.axis))
            point = base + float(ind.at) * tangent
            u = press_direction(ind.direction, tangent)
            for side in ((u, -u) if track.mirror else (u,)):
                out.append((FingerSpec(i, float(ind.radius), tuple(float(c) for c in point),
                                       tuple(float(c) for c in side), track.first, until), track))
    return out


def travel(track: SquashTrack, frame: int) -> float:
    """How far a squash's finger has moved along its line at ``frame`` since its track's
    first frame (storyboard units): the depth then less the depth at the first frame -- a
    finger under dynamics starts off the skin as it stands, whatever ``depth`` starts at."""
    return lerp(track.depth, progress(track, frame)) - lerp(track.depth, progress(track, track.first))


#: a sphere or cylinder prop's polyhedron: this many segments around (and a sphere's subdivisions)
ROUND_SEGMENTS = 24
SPHERE_SUBDIVISIONS = 2


def prop_mesh(prop, unit: float) -> tuple[Obstacle, np.ndarray]:
    """A box, sphere or cylinder prop as a closed triangle mesh in metres: (obstacle, vertices).
    A sphere's and a cylinder's polyhedra circumscribe them (their faces' planes touch the round
    surface), so a skin kept off the mesh is off the shape POV-Ray draws."""
    if prop.box is not None:
        lo = np.minimum(prop.box.corner1, prop.box.corner2)
        hi = np.maximum(prop.box.corner1, prop.box.corner2)
        corners = np.array([[(hi if (k >> a) & 1 else lo)[a] for a in range(3)] for k in range(8)])
        faces = np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4],
                          [2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]])
        return Obstacle(faces, 8), corners * unit
    if prop.sphere is not None:
        obstacle, points = sphere_mesh(prop.sphere.center, prop.sphere.radius)
        return obstacle, points * unit
    cyl = prop.cylinder
    base, cap = np.asarray(cyl.base, dtype=np.float64), np.asarray(cyl.cap, dtype=np.float64)
    axis = (cap - base) / np.linalg.norm(cap - base)
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    w = np.cross(axis, u)
    k = ROUND_SEGMENTS
    angle = 2.0 * np.pi * np.arange(k) / k
    radius = cyl.radius / np.cos(np.pi / k)                  # the polygon's sides touch the circle
    ring = radius * (np.cos(angle)[:, None] * u + np.sin(angle)[:, None] * w)
    vertices = np.vstack([base + ring, cap + ring, base, cap])
    i, j = np.arange(k), (np.arange(k) + 1) % k
    faces = np.concatenate([np.stack([i, j, k + j], 1), np.stack([i, k + j, k + i], 1),
                            np.stack([np.full(k, 2 * k), j, i], 1), np.stack([np.full(k, 2 * k + 1), k + i, k + j], 1)])
    return Obstacle(faces, len(vertices)), vertices * unit


def sphere_mesh(center, radius: float, subdivisions: int = SPHERE_SUBDIVISIONS) -> tuple[Obstacle, np.ndarray]:
    """A sphere as a closed polyhedron that circumscribes it (its faces' planes touch the sphere,
    so a skin kept off the mesh is off the sphere): (obstacle, vertices), in the units given.
    A sphere prop's, and a finger's under dynamics."""
    vertices, faces = _icosphere(subdivisions)
    # the inscribed sphere of the polyhedron: its faces' nearest distance from the centre
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    inner = float(np.min(np.abs(np.einsum("ij,ij->i", normal, a)) / np.linalg.norm(normal, axis=1)))
    return Obstacle(faces, len(vertices)), np.asarray(center, dtype=np.float64) + vertices * (radius / inner)


def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit icosahedron subdivided ``subdivisions`` times, its vertices on the unit sphere."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
         [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11],
         [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    vertices = [np.array(p, dtype=np.float64) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(subdivisions):
        middle: dict = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in middle:
                p = vertices[a] + vertices[b]
                vertices.append(p / np.linalg.norm(p))
                middle[key] = len(vertices) - 1
            return middle[key]
        faces = [g for a, b, c in faces for g in ([a, mid(a, b), mid(c, a)], [b, mid(b, c), mid(a, b)],
                                                  [c, mid(c, a), mid(b, c)], [mid(a, b), mid(b, c), mid(c, a)])]
    return np.array(vertices), np.array(faces)


def frame_input(storyboard: Storyboard, frame: int, volume_of) -> FrameInput:
    """What the storyboard says at ``frame`` (the end of the interval frame-1 -> frame);
    ``volume_of(id, f)``: the gas volume ratio of a balloon at frame f (its inflate tracks)."""
    volumes, held, ties, gone = [], [], [], []
    for b in storyboard.balloons:
        if not moving(b):
            continue
        burst = min((t.first for t in storyboard.tracks_for(b.id) if isinstance(t, BurstTrack)), default=None)
        gone.append(burst is not None and burst < frame)
        release = next((t.first for t in storyboard.tracks_for(b.id) if isinstance(t, ReleaseTrack)), None)
        holding = release is None or frame < release
        held.append(holding)
        volumes.append(float(volume_of(b.id, frame)) if holding else None)
        tie = next((t for t in storyboard.tracks_for(b.id) if isinstance(t, TetherTrack)
                    and t.first <= frame <= t.last), None)
        ties.append(None if tie is None else (tuple(tie.anchor), float(tie.length)))
    travels = tuple(travel(track, frame) if spec.first <= frame and (spec.until is None or frame <= spec.until)
                    else None for spec, track in finger_tracks(storyboard))
    return FrameInput(tuple(volumes), tuple(held), tuple(ties), travels, tuple(gone))


class SceneMotion:
    """The moving system of a :class:`Scene` and the membranes of its balloons."""

    def __init__(self, scene: Scene, membranes: tuple[BalloonPhysics, ...]):
        self.scene, self.membranes = scene, tuple(membranes)
        dyn = scene.dynamics
        self.unit = dyn.unit
        bodies = []
        for physics, phys in zip(membranes, scene.physics):
            bodies.append(Body.scaled(physics.membrane, dyn.unit, physics.fixed, density=phys.density,
                                      gas_density=GAS_DENSITY[phys.gas],
                                      gamma=phys.gamma if phys.gamma is not None else GAMMA[phys.gas],
                                      drag=phys.drag, damping=phys.damping / (np.pi * DAMPING_FREQUENCY)))
        planes = []
        if scene.floor is not None:
            planes.append((np.array([0.0, 1.0, 0.0]), np.array([0.0, scene.floor * dyn.unit, 0.0])))
        for normal, distance in scene.planes:
            n = np.asarray(normal, dtype=np.float64)
            n = n / np.linalg.norm(n)
            planes.append((n, n * distance * dyn.unit))
        # each finger a polyhedron about the origin (metres), moved by its centre
        fingers = [sphere_mesh((0.0, 0.0, 0.0), spec.radius * dyn.unit) for spec in scene.fingers]
        self.finger_points = tuple(points for _, points in fingers)
        world = World(gravity=np.asarray(dyn.gravity, dtype=np.float64), air_density=dyn.air_density,
                      air_pressure=dyn.air_pressure, planes=tuple(planes),
                      meshes=tuple(prop_mesh(p, dyn.unit) for p in scene.solids),
                      obstacles=tuple(obstacle for obstacle, _ in fingers))
        self.dynamics = Dynamics(tuple(bodies), world)
        # each body's top: the rest vertex farthest from its neck (the press line is carried with
        # the chord from the neck to it)
        self.tops = tuple(int(np.argmax(np.linalg.norm(b.membrane.rest - b.membrane.rest[b.neck], axis=1)))
                          for b in self.dynamics.bodies)

    @property
    def fps(self) -> float:
        return self.scene.fps

    def controls(self, start: FrameInput, end: FrameInput, t0: float, placed: np.ndarray | None = None):
        """controls_at(t) over one frame interval from ``t0``: volumes linear between the
        frames' (metres^3), the hand and the strings as at the interval's end, the fingers
        placed (``placed``, :meth:`place`) moved along their lines linearly between the
        frames' travels."""
        d = self.dynamics
        h = 1.0 / self.fps
        rests = [b.membrane.volume(b.membrane.rest) for b in d.bodies]
        ties = tuple(None if tie is None else Tie(np.asarray(tie[0], dtype=np.float64) * self.unit,
                                                  tie[1] * self.unit) for tie in end.ties)
        if placed is None:
            placed = self.unplaced()

        def at(t: float) -> Controls:
            s = min(max((t - t0) / h, 0.0), 1.0)
            volumes = []
            for i, rest in enumerate(rests):
                if end.volumes[i] is None:
                    volumes.append(None)
                else:
                    v0 = start.volumes[i] if start.volumes[i] is not None else end.volumes[i]
                    volumes.append(rest * (v0 + (end.volumes[i] - v0) * s))
            return Controls(tuple(volumes), end.held, tuple(None for _ in rests), ties,
                            self.finger_positions(placed, start, end, s), end.gone)
        return at

    # --- the fingers ---------------------------------------------------------------------

    def unplaced(self) -> np.ndarray:
        """(F, 6): no finger placed (NaN rows; a placed one is its centre, m, and unit direction)."""
        return np.full((len(self.scene.fingers), 6), np.nan)

    def finger_positions(self, placed: np.ndarray, start: FrameInput, end: FrameInput, s: float) -> np.ndarray:
        """(K, 3) m: every finger's vertices at share ``s`` of the interval from ``start`` to
        ``end``: a placed one at its centre less its travel (linear between the frames') along
        its direction, one not placed where no skin is (PARKED)."""
        out = []
        for k, points in enumerate(self.finger_points):
            if np.isnan(placed[k, 0]):
                out.append(points + PARKED)
                continue
            a = start.travels[k] if start.travels and start.travels[k] is not None else 0.0
            b = end.travels[k] if end.travels[k] is not None else a          # out of play: it stands
            out.append(points + placed[k, :3] - (a + (b - a) * s) * self.unit * placed[k, 3:])
        return np.vstack(out) if out else np.zeros((0, 3))

    def place(self, x: np.ndarray, k: int) -> np.ndarray:
        """(6,): finger k's centre (m) and unit direction placed on the skins at x (N, 3) m, or
        NaN where its press line misses its balloon's skin.

        The press line is the spec's, carried as the balloon has moved: by the neck's move and
        the turn of the chord from the neck to the top since rest (the identity for a balloon
        held still, so the line is the storyboard's own).  The finger goes on it where it
        meets the skin, its centre a radius out and farther till no skin is within twice
        d_hat of it (the barrier holds nothing yet; a skin curving away under it is not
        caught inside the polyhedron)."""
        spec, d = self.scene.fingers[k], self.dynamics
        body, sl = d.bodies[spec.body], d.body_slice(spec.body)
        rest, skin = body.membrane.rest, x[sl]
        neck, top = body.neck, self.tops[spec.body]
        turn = _turn(rest[top] - rest[neck], skin[top] - skin[neck])
        point = skin[neck] + turn @ (np.asarray(spec.point) * self.unit - rest[neck])
        u = turn @ np.asarray(spec.direction)
        hit = press_hit(skin, body.membrane.faces, point, u)
        if hit is None:
            return np.full(6, np.nan)
        gap = 2.0 * d.contact.d_hat
        probe = _FingerProbe(x, d.faces, self.finger_points[k], d.world.obstacles[k], gap)
        reach, step = spec.radius * self.unit + gap, gap
        for _ in range(64):
            centre = point + (hit + reach) * u
            if probe.clear(centre):
                return np.concatenate([centre, u])
            reach, step = reach + step, 1.5 * step
        return np.full(6, np.nan)

    def _placed_after(self, state: State, placed: np.ndarray, frame: int, end: FrameInput) -> tuple[State, np.ndarray]:
        """The state of ``frame`` with the fingers out of play from it parked and those whose
        track starts at it placed on the skins as they stand; (state, placed)."""
        placed = placed.copy()
        changed = False
        for k, spec in enumerate(self.scene.fingers):
            if spec.until is not None and spec.until < frame and not np.isnan(placed[k, 0]):
                placed[k], changed = np.nan, True
            if spec.first == frame:
                placed[k], changed = self.place(state.x, k), True
        if not changed:
            return state, placed
        obstacles = np.vstack([self.dynamics.still, self.finger_positions(placed, end, end, 1.0)])
        return replace(state, obstacles=obstacles), placed

    def fingers(self, state: "MotionState") -> list[tuple[int, np.ndarray, np.ndarray]]:
        """The fingers in play at this state: (finger index, centre, unit direction), the
        centre in storyboard units."""
        out = []
        for k, row in enumerate(state.fingers):
            travel_now = state.input.travels[k] if state.input.travels else None
            if np.isnan(row[0]):
                continue
            if travel_now is None:               # out of play this frame (parked at the next state)
                continue
            out.append((k, (row[:3] - travel_now * self.unit * row[3:]) / self.unit, row[3:].copy()))
        return out

    def start(self, first: FrameInput) -> "MotionState":
        """Frame 1: each balloon at its frame-1 volume, quasi-statically, still; the fingers of
        squash tracks starting at frame 1 placed on it."""
        xs = []
        pressures = []
        for physics, ratio in zip(self.membranes, first.volumes):
            state = physics.rest_state()
            if ratio is not None and abs(ratio - 1.0) > 1e-12:
                state, _ = physics.advance(state, ratio, 1)
            xs.append(state.eq.x * self.unit)
            pressures.append(state.eq.pressure)          # in Pa under dynamics (shear_modulus in Pa)
        x = np.concatenate(xs) if xs else np.zeros((0, 3))
        d = self.dynamics
        controls = self.controls(first, first, 0.0)(0.0)
        s = replace(d.rest_state(controls), x=x, pressure=tuple(pressures))
        s, placed = self._placed_after(s, self.unplaced(), 1, first)
        return MotionState(s, first, placed, self._bursts(s, (), 1, first.gone))

    def step(self, state: "MotionState", end: FrameInput, frame: int) -> "MotionState":
        """Frame ``frame`` from frame - 1's state."""
        t0 = (frame - 2) / self.fps
        gone = self.gone(state, end)
        controls_at = self.controls(state.input, replace(end, gone=gone), t0, state.fingers)
        try:
            moved = self.dynamics.advance(replace(state.state, t=t0), 1.0 / self.fps, controls_at)
        except SolveError as err:
            raise SolveError(f"scene dynamics, frame {frame}: {err}") from None
        moved, placed = self._placed_after(moved, state.fingers, frame, end)
        return MotionState(moved, end, placed, self._bursts(moved, state.burst, frame, gone))

    # --- a burst ---------------------------------------------------------------------------

    def gone(self, state: "MotionState", end: FrameInput) -> tuple:
        """Per balloon: out of the integration over the interval from ``state`` to the frame of
        ``end`` -- burst by a ``burst`` track before that frame (``end.gone``) or by its own
        stretch at or before ``state``'s frame (``state.burst``)."""
        if not any(state.burst):
            return end.gone
        track = end.gone or tuple(False for _ in self.scene.ids)
        return tuple(bool(t) or bool(b) for t, b in zip(track, state.burst))

    def _bursts(self, moved: State, before: tuple, frame: int, gone: tuple) -> tuple:
        """Per balloon the frame its skin's largest principal stretch first went over its
        ``burst_stretch`` (0: not by ``frame``): ``before``'s, else ``frame`` where the skin at
        ``moved`` is over it -- the burst scan's own test on the same skin (scene/graph.py
        ``_burst_step``, :meth:`BalloonPhysics.peak`), so the build's burst frame is this one."""
        limits = self.scene.burst_stretch or tuple(None for _ in self.scene.ids)
        out = []
        for i, limit in enumerate(limits):
            was = before[i] if before else 0
            if was or limit is None or (gone and gone[i]):
                out.append(was)
                continue
            value, _ = self.membranes[i].peak(moved.x[self.dynamics.body_slice(i)] / self.unit)
            out.append(frame if value > limit else 0)
        return tuple(out)

    def frame_of(self, state: "MotionState") -> int:
        """The frame ``state`` is (frame 1 at t = 0)."""
        return int(round(state.state.t * self.fps)) + 1

    # --- reading a state -------------------------------------------------------------------

    def index(self, balloon_id: str) -> int:
        return self.scene.ids.index(balloon_id)

    def positions(self, state: "MotionState", balloon_id: str) -> np.ndarray:
        """(n, 3) the balloon's vertices in storyboard units."""
        i = self.index(balloon_id)
        return state.state.x[self.dynamics.body_slice(i)] / self.unit

    def velocities(self, state: "MotionState", balloon_id: str) -> np.ndarray:
        """(n, 3) the balloon's vertex velocities in storyboard units per second."""
        return state.state.v[self.dynamics.body_slice(self.index(balloon_id))] / self.unit

    def skin(self, state: "MotionState", balloon_id: str) -> Surface:
        return self.membranes[self.index(balloon_id)].rest.with_vertices(self.positions(state, balloon_id))

    def centroid(self, state: "MotionState", balloon_id: str) -> tuple[np.ndarray, np.ndarray]:
        """(the mean of the balloon's vertices, its velocity): storyboard units, and per second."""
        sl = self.dynamics.body_slice(self.index(balloon_id))
        return state.state.x[sl].mean(axis=0) / self.unit, state.state.v[sl].mean(axis=0) / self.unit

    def strings(self, state: "MotionState") -> list[tuple[str, np.ndarray]]:
        """The strings tied at this frame, as (balloon id, (k, 3) points from the anchor to the
        neck, storyboard units): :func:`string_curve` under the scene's gravity, lying on the
        floor where it would hang below it.  A balloon burst has no neck to tie it to: none."""
        frame = self.frame_of(state)
        g = np.asarray(self.scene.dynamics.gravity, dtype=np.float64)
        down = g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, -1.0, 0.0])
        out = []
        for i, (balloon_id, tie) in enumerate(zip(self.scene.ids, state.input.ties)):
            burst = state.burst[i] if state.burst else 0
            if tie is not None and not (state.input.gone and state.input.gone[i]) and not 0 < burst < frame:
                neck = self.positions(state, balloon_id)[self.dynamics.bodies[i].neck]
                points = string_curve(np.asarray(tie[0], dtype=np.float64), neck, tie[1], down)
                if self.scene.floor is not None:          # what would hang below the floor lies on it
                    points[:, 1] = np.maximum(points[:, 1], self.scene.floor)
                out.append((balloon_id, points))
        return out

    def pressure(self, state: "MotionState", balloon_id: str) -> float:
        """Gauge pressure, Pa."""
        return float(state.state.pressure[self.index(balloon_id)])


#: a drawn string's points from anchor to neck
STRING_POINTS = 17


def string_curve(anchor: np.ndarray, neck: np.ndarray, length: float, down: np.ndarray) -> np.ndarray:
    """(STRING_POINTS, 3): a string ``length`` long from ``anchor`` to ``neck`` as drawn.  Taut
    (the neck at its length from the anchor: the string's barrier holds it within a hair of it)
    a straight line; slack, a parabola sagging along ``down`` (gravity's direction, made
    perpendicular to the chord) whose arc length is the string's -- the shape of a hanging
    string (a catenary) to within the drawing's needs, and as long as the string is, so a
    string about to go taut is drawn nearly straight and a loose one hangs in a U."""
    chord = neck - anchor
    span = float(np.linalg.norm(chord))
    t = np.linspace(0.0, 1.0, STRING_POINTS)[:, None]
    line = anchor + t * chord
    if length <= span * (1.0 + 1e-6) or length <= 0.0:
        return line
    axis = chord / span if span > 0.0 else np.zeros(3)
    sag_dir = down - np.dot(down, axis) * axis
    if np.linalg.norm(sag_dir) < 1e-9:                # a vertical chord: it sags to one side
        sag_dir = np.cross(axis, [0.0, 0.0, 1.0])
        if np.linalg.norm(sag_dir) < 1e-9:
            sag_dir = np.array([1.0, 0.0, 0.0])
    sag_dir = sag_dir / np.linalg.norm(sag_dir)
    bump = 4.0 * t * (1.0 - t) * sag_dir

    def arc(sag: float) -> float:
        fine = np.linspace(0.0, 1.0, 129)[:, None]
        points = anchor + fine * chord + sag * 4.0 * fine * (1.0 - fine) * sag_dir
        return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    low, high = 0.0, float(length)                    # arc(0) = span < length <= arc(length)
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if arc(mid) < length else (low, mid)
    return line + 0.5 * (low + high) * bump


@dataclass(frozen=True)
class MotionState:
    """One frame of the scene: the system's state, what the storyboard said at that frame
    (the next interval starts from its volumes), and where the fingers were placed ((F, 6):
    centre in m and unit direction, NaN rows for those not placed: :meth:`SceneMotion.place`)."""

    state: State
    input: FrameInput
    fingers: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    burst: tuple = ()                # per balloon the frame its stretch burst it (0: not by now)


def _turn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3): the smallest rotation taking the direction of ``a`` to that of ``b`` (Rodrigues)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    sin, cos = float(np.linalg.norm(axis)), float(np.dot(a, b))
    if sin < 1e-12:
        if cos > 0.0:
            return np.eye(3)
        other = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis, sin, cos = other / np.linalg.norm(other), 0.0, -1.0
    else:
        axis = axis / sin
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + sin * k + (1.0 - cos) * (k @ k)


class _FingerProbe:
    """Is a finger clear of every skin by ``gap``?  The skins and one finger's polyhedron in one
    collision mesh whose only pairs are the finger's with a skin's (ipctk's ``can_collide``), so
    the skins' own close primitives (a neck's lip) and the finger's do not count."""

    def __init__(self, x: np.ndarray, faces: np.ndarray, points: np.ndarray, obstacle: Obstacle, gap: float):
        self.x, self.points, self.gap, n = x, points, gap, len(x)
        all_faces = np.ascontiguousarray(np.vstack([faces, obstacle.faces + n]), dtype=np.int32)
        vertices = np.asfortranarray(np.vstack([x, points]))
        self.mesh = ipctk.CollisionMesh(vertices, np.asfortranarray(ipctk.edges(all_faces)), np.asfortranarray(all_faces))
        self.mesh.can_collide = lambda i, j: (i < n) != (j < n)

    def clear(self, centre: np.ndarray) -> bool:
        vertices = np.asfortranarray(np.vstack([self.x, self.points + centre]))
        found = ipctk.NormalCollisions()
        found.build(self.mesh, vertices, self.gap)
        return len(found) == 0 and not ipctk.has_intersections(self.mesh, vertices)


# --- the chain's codec: a state to arrays and back, exact -----------------------------------------


def encode(m: MotionState) -> dict:
    s = m.state
    n = len(s.pressure)
    sealed = np.array([[np.nan, np.nan] if q is None else q for q in s.sealed], dtype=np.float64).reshape(n, 2)
    out = {"t": np.float64(s.t), "x": s.x, "v": s.v, "pressure": np.array(s.pressure, dtype=np.float64),
           "sealed": sealed, "obstacles": s.obstacles, "level": np.int64(s.level),
           "substeps": np.int64(s.substeps), "newton": np.int64(s.newton),
           "volumes": np.array([np.nan if v is None else v for v in m.input.volumes], dtype=np.float64),
           "held": np.array(m.input.held, dtype=bool), "fingers": np.asarray(m.fingers, dtype=np.float64),
           "travels": np.array([np.nan if t is None else t for t in m.input.travels], dtype=np.float64),
           "gone": np.array(m.input.gone, dtype=bool), "burst": np.array(m.burst, dtype=np.int64)}
    if s.accelerations is not None:
        out["accelerations"] = np.array(s.accelerations, dtype=np.float64).reshape(n, 3)
    ties = np.array([[np.nan] * 4 if t is None else [*t[0], t[1]] for t in m.input.ties], dtype=np.float64)
    out["ties"] = ties.reshape(n, 4)
    return out


def decode(data: dict) -> MotionState:
    sealed = tuple(None if np.isnan(row[0]) else (float(row[0]), float(row[1])) for row in data["sealed"])
    acc = data.get("accelerations")
    state = State(float(data["t"]), data["x"], data["v"], tuple(float(p) for p in data["pressure"]), sealed,
                  data["obstacles"], int(data["level"]), int(data["substeps"]), int(data["newton"]),
                  None if acc is None else tuple(np.array(a) for a in acc))
    ties = tuple(None if np.isnan(row[0]) else ((float(row[0]), float(row[1]), float(row[2])), float(row[3]))
                 for row in data["ties"])
    fi = FrameInput(tuple(None if np.isnan(v) else float(v) for v in data["volumes"]),
                    tuple(bool(h) for h in data["held"]), ties,
                    tuple(None if np.isnan(t) else float(t) for t in data.get("travels", ())),
                    tuple(bool(g) for g in data.get("gone", ())))
    return MotionState(state, fi, data.get("fingers", np.zeros((0, 6))), tuple(int(b) for b in data.get("burst", ())))


# --- skins through each other -----------------------------------------------------------------


def intersecting_pairs(skins: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[int, int]]:
    """The pairs (i, j), i < j, of skins ((vertices, faces) each) that pass through each other:
    an edge of one pierces a triangle of the other (ipctk's exact predicates), among those
    whose boxes meet; a skin's folds through itself are not counted."""
    boxes = [(v.min(axis=0), v.max(axis=0)) for v, _ in skins]
    alone: dict[int, bool] = {}

    def crossed(vertices, faces) -> bool:
        return Contact(vertices, faces, len(vertices)).intersects(vertices)
    out = []
    for i in range(len(skins)):
        for j in range(i + 1, len(skins)):
            if np.any(boxes[i][1] < boxes[j][0]) or np.any(boxes[j][1] < boxes[i][0]):
                continue
            (vi, fi), (vj, fj) = skins[i], skins[j]
            if crossed(np.vstack([vi, vj]), np.vstack([fi, fj + len(vi)])):
                for k in (i, j):
                    if k not in alone:
                        alone[k] = crossed(*skins[k])
                if not (alone[i] or alone[j]):
                    out.append((i, j))
    return out
