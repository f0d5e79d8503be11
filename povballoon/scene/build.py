"""A frame is a pure function of (storyboard, frame number).

:class:`FrameBuilder` holds a storyboard and caches what does not change from
frame to frame (each balloon's smooth swept skin, its burst frame — found once
by a deterministic scan of the frames — and the pieces its skin tears into);
everything else is computed afresh for each frame by the stage functions:
timeline → sweep → deformation (fill → puff or membrane physics → twist → squash, then burst) →
emission.  Under membrane physics the squash's fingers press the membrane
itself (a contact in the solve, before the twist); elsewhere the squash is the
thesis' kinematic dent, after the twist.
"""

from __future__ import annotations

import numpy as np

from ..deform.scan import Burst, find_burst
from ..deform import Dent, cut_pieces, dents, fill, puff, seed_for, shreds_at, squash, twist
from ..deform.burst import Pieces, Shreds
from ..deform.squash import press_line
from ..errors import BurstError
from ..look.appearance import SkinAppearance, skin_appearance, skin_areas, skin_thickness, thinning_of
from ..look.decal import PrintPlacement, place_print
from .emit import BalloonView, balloon_view, finger_view, frame_text, scene_include
from ..geometry.surface import Surface, TriMesh, triangulate
from ..geometry.sweep import spine_of, sweep
from ..physics.balloon import BalloonPhysics, rest_thickness
from ..physics.join import Gas
from ..physics.solver import Equilibrium, Finger
from ..storyboard.model import Balloon, Storyboard
from ..storyboard.timeline import BalloonState, balloon_state, camera_at


class FrameBuilder:
    """Builds the scene of any frame of one storyboard."""

    def __init__(self, storyboard: Storyboard):
        self.storyboard = storyboard
        self._rest: dict[str, Surface] = {}
        self._rest_areas: dict[str, np.ndarray] = {}
        self._burst: dict[str, Burst | None] = {}
        self._clear: dict[str, int] = {}          # frames 1..n scanned and found intact (burst not yet known)
        self._pieces: dict[str, tuple[Surface, Pieces]] = {}
        self._assets: dict[str, bytes] | None = None
        self._dents_of: dict[tuple[str, int], list[Dent]] = {}
        self._physics: dict[str, BalloonPhysics] = {}
        self._rest_thickness: dict[str, np.ndarray] = {}
        self._gas: Gas | None = None
        self._placements: dict[str, PrintPlacement] = {}

    def rest_surface(self, balloon: Balloon) -> Surface:
        """The smooth, unpressurised skin swept from the keyframes (cached)."""
        if balloon.id not in self._rest:
            self._rest[balloon.id] = sweep(balloon)
        return self._rest[balloon.id]

    def state(self, balloon: Balloon, frame: int) -> BalloonState:
        return balloon_state(self.storyboard, balloon.id, frame)

    def physics(self, balloon: Balloon) -> BalloonPhysics:
        """The balloon's membrane (``physics:`` balloons only), built once; it memoises its frames."""
        if balloon.id not in self._physics:
            self._physics[balloon.id] = BalloonPhysics(balloon, self.rest_surface(balloon))
        return self._physics[balloon.id]

    def equilibrium(self, balloon: Balloon, frame: int) -> Equilibrium:
        """The membrane's equilibrium at ``frame``: frames 1..frame solved in order, each once
        (the gas volume of its inflate tracks, or of a join's flow: physics/join.py)."""
        return self.gas().equilibrium(balloon.id, frame)

    def gas(self) -> Gas:
        """Every physics balloon's gas volume per frame (its inflate tracks and joins), built once."""
        if self._gas is None:
            self._gas = Gas(self.storyboard, lambda balloon_id: self.physics(self.storyboard.balloon(balloon_id)))
        return self._gas

    def membrane_state(self, balloon: Balloon, frame: int) -> Equilibrium:
        """The membrane's equilibrium as ``frame`` shows it: pressed by the squash's fingers
        while they press it (:meth:`BalloonPhysics.pressed`), else :meth:`equilibrium`."""
        if not self._presses_membrane(balloon, self.state(balloon, frame)):
            return self.equilibrium(balloon, frame)
        return self.physics(balloon).pressed(frame, lambda f: self.equilibrium(balloon, f),
                                             lambda f: self._membrane_fingers(balloon, f))

    def _presses_membrane(self, balloon: Balloon, state: BalloonState) -> bool:
        """A finger presses the membrane (not the limp skin of a fill) at this state."""
        return (balloon.physics is not None and state.squeeze is not None and state.squeeze.depth > 0.0
                and state.fill >= 1.0)

    def _membrane_fingers(self, balloon: Balloon, frame: int) -> tuple[tuple[Finger, ...], tuple[Finger, ...]]:
        """(where the fingers are, where they would just touch) at ``frame``: their dents on
        the unpressed membrane; empty where no finger presses the membrane."""
        if not self._presses_membrane(balloon, self.state(balloon, frame)):
            return (), ()
        dent_list = self.dents_at(balloon, frame)
        return (tuple(Finger(d.centre, d.radius) for d in dent_list),
                tuple(Finger(d.centre + d.depth * d.direction, d.radius) for d in dent_list))

    def blown_skin(self, balloon: Balloon, frame: int) -> Surface:
        """The skin at ``frame`` before puff and twist: the rest skin, the fill's limp one
        (fill < 1), or a physics balloon's unpressed membrane."""
        state = self.state(balloon, frame)
        axis = balloon.axis
        surface = self.rest_surface(balloon)
        if state.fill < 1.0:                      # only a fill track makes it so
            track = state.fill_track
            return fill(surface, state.fill, axis.base, axis.direction,
                        seed=seed_for(balloon.id) if track.seed is None else track.seed,
                        creases=track.creases, spine=spine_of(axis))
        if balloon.physics is not None:
            return self.physics(balloon).skin(self.equilibrium(balloon, frame))
        return surface

    def _turned(self, balloon: Balloon, state: BalloonState, surface: Surface) -> Surface:
        """Puff, then twist (P = 0 and a zero angle leave the skin as it is)."""
        axis = balloon.axis
        surface = puff(surface, state.pressure)
        return twist(surface, state.twist, axis.base, axis.direction, spine=spine_of(axis))

    def unpressed_skin(self, balloon: Balloon, frame: int) -> Surface:
        """The skin at ``frame`` before any finger presses it: fill → puff → twist.

        A balloon with membrane physics takes its blown skin from the solver
        (the gas volume of its inflate tracks) instead of the atan puff; while a
        fill track still has it limp (fill < 1) it is the fill's skin.
        """
        return self._turned(balloon, self.state(balloon, frame), self.blown_skin(balloon, frame))

    def intact_skin(self, balloon: Balloon, frame: int) -> Surface:
        """The skin at ``frame`` as if it never burst: fill → puff → twist → squash.

        The order is the contract's (docs/contract.md#the-order-of-deformations); the finger presses the
        balloon as it stands in the world, after the twist.  Under membrane
        physics the fingers press the membrane in the solve instead (the gas
        keeps its amount, the pressure rises), and the twist turns the pressed skin.
        """
        state = self.state(balloon, frame)
        if self._presses_membrane(balloon, state):
            pressed = self.physics(balloon).skin(self.membrane_state(balloon, frame))
            return self._turned(balloon, state, pressed)
        surface = self.unpressed_skin(balloon, frame)
        if state.squeeze is not None:
            dent_list = self._dents(balloon, state, surface)
            surface = squash(surface, dent_list, conserve_volume=state.squeeze.track.conserve_volume)
        return surface

    def dents_at(self, balloon: Balloon, frame: int) -> list[Dent]:
        """Where the squash's fingers press at ``frame`` ([] without one): on the skin before
        the squeeze — under membrane physics the unpressed membrane, before the twist."""
        state = self.state(balloon, frame)
        if state.squeeze is None:
            return []
        if (balloon.id, frame) not in self._dents_of:
            surface = (self.blown_skin(balloon, frame) if self._presses_membrane(balloon, state)
                       else self.unpressed_skin(balloon, frame))
            self._dents(balloon, state, surface)
        return self._dents_of[balloon.id, frame]

    def _dents(self, balloon: Balloon, state: BalloonState, surface: Surface) -> list[Dent]:
        """Where the finger(s) of ``state.squeeze`` press ``surface`` (the skin before the
        squeeze); kept per frame, so a frame's fingers cost no second search."""
        key = (balloon.id, state.frame)
        if key not in self._dents_of:
            sq = state.squeeze
            base, direction = press_line(sq.indenter.at, balloon.axis.base, balloon.axis.direction,
                                         spine_of(balloon.axis))
            self._dents_of[key] = dents(surface, sq.indenter.radius, sq.indenter.direction,
                                        sq.indenter.at, sq.depth, sq.mirror, base, direction)
        return self._dents_of[key]

    def fingers(self, frame: int) -> list[tuple[str, Dent]]:
        """The fingers to draw at ``frame``, as (balloon id, dent): shown from their
        squash track's first frame on (before it the finger has not arrived).  A finger
        pressing a twisted membrane turns with the skin it presses."""
        out = []
        for balloon in self.storyboard.balloons:
            state = self.state(balloon, frame)
            sq = state.squeeze
            if sq is None or not sq.indenter.show or frame < sq.track.first:
                continue
            dent_list = self.dents_at(balloon, frame)
            if self._presses_membrane(balloon, state) and state.twist != 0.0:
                dent_list = self._turned_dents(balloon, frame, dent_list)
            out.extend((balloon.id, dent) for dent in dent_list)
        return out

    def _turned_dents(self, balloon: Balloon, frame: int, dent_list: list[Dent]) -> list[Dent]:
        """The dents moved as the twist moves the pressed skin at their contact points."""
        before = self.physics(balloon).skin(self.membrane_state(balloon, frame))
        after = self.intact_skin(balloon, frame)
        out = []
        for dent in dent_list:
            i = int(np.argmin(np.linalg.norm(before.vertices - dent.contact, axis=1)))
            rotation = _rotation_between(before, after, i)
            out.append(Dent(after.vertices[i] + rotation @ (dent.centre - before.vertices[i]), dent.radius,
                            rotation @ dent.direction, after.vertices[i], dent.depth))
        return out

    def burst(self, balloon: Balloon) -> Burst | None:
        """The balloon's burst (explicit track or stretch limit), found once and cached."""
        return self.burst_by(balloon, self.storyboard.output.frames)

    def burst_by(self, balloon: Balloon, frame: int) -> Burst | None:
        """The balloon's burst if it comes at or before ``frame``, else None.

        The scan of the frames (in order, each once: ``deform.scan``) goes only as far as
        asked, and goes on from there when asked further, so the answer is :meth:`burst`'s,
        and a frame, a check or an editor preview of an early frame does not solve a
        membrane's every frame."""
        if balloon.id not in self._burst:
            explicit = self.state(balloon, 1).burst_at
            last = min(frame, self.storyboard.output.frames)
            clear = self._clear.get(balloon.id, 0)             # frames 1..clear do not burst it
            if explicit is None and balloon.burst_stretch is None:
                self._burst[balloon.id] = None                 # nothing can burst it: no sweep needed
            elif last > clear:
                found = find_burst(explicit, balloon.burst_stretch, last,
                                   lambda f: self.intact_skin(balloon, f), self.rest_surface(balloon), clear + 1,
                                   self._membrane_peak(balloon))
                if found is not None or last == self.storyboard.output.frames:
                    self._burst[balloon.id] = found
                else:
                    self._clear[balloon.id] = last
        burst = self._burst.get(balloon.id)
        return burst if burst is not None and burst.frame <= frame else None

    def _membrane_peak(self, balloon: Balloon):
        """A membrane balloon's stretch for its burst: the largest principal stretch of any of
        its elements (the material's own stretch, the report's max_stretch), torn at that
        element's first corner; None (the grid-line vertex stretch) for the atan law."""
        if balloon.physics is None:
            return None
        membrane = self.physics(balloon).membrane

        def peak(skin: Surface) -> tuple[float, int]:
            stretch = membrane.principal_stretches(skin.vertices)[:, 0]
            k = int(np.argmax(stretch))
            return float(stretch[k]), int(membrane.faces[k, 0])
        return peak

    def is_burst(self, balloon: Balloon, frame: int) -> bool:
        """True from the burst frame on: no intact balloon is drawn."""
        return self.burst_by(balloon, frame) is not None

    def skin(self, balloon: Balloon, frame: int) -> Surface:
        """The deformed skin at ``frame``; a :class:`BurstError` once the balloon has burst."""
        if self.is_burst(balloon, frame):
            burst = self.burst(balloon)
            raise BurstError(
                f"balloon '{balloon.id}' {burst.describe(balloon.burst_stretch)}: at frame {frame} "
                f"it is shreds, there is no skin to take (choose a frame before {burst.frame})")
        return self.intact_skin(balloon, frame)

    def shreds(self, balloon: Balloon, frame: int) -> Shreds | None:
        """The burst balloon's flying shreds at ``frame``, or None (not burst yet, or all gone).

        The pieces are the skin as it stood at the burst frame; their age at
        ``frame`` is (frame - burst + 1) / fps seconds, so the burst frame
        itself already shows the pop.
        """
        burst = self.burst_by(balloon, frame)
        if burst is None:
            return None
        if balloon.id not in self._pieces:
            at_burst = self.intact_skin(balloon, burst.frame)
            rupture = at_burst.vertices[burst.vertex]
            self._pieces[balloon.id] = (at_burst, cut_pieces(at_burst, seed_for(balloon.id), rupture))
        at_burst, pieces = self._pieces[balloon.id]
        age = (frame - burst.frame + 1) / self.storyboard.output.fps
        return shreds_at(at_burst, pieces, age)

    def shreds_views(self, frame: int) -> list:
        """The emitter's views of every burst balloon's shreds still flying at ``frame``."""
        from .shreds import shreds_view

        views = []
        for b in self.storyboard.balloons:
            shreds = self.shreds(b, frame)
            if shreds is not None:
                views.append(shreds_view(b.id, shreds, b.material))
        return views

    def mesh(self, balloon: Balloon, frame: int) -> TriMesh:
        return triangulate(self.skin(balloon, frame))

    def scene_include(self) -> str:
        return scene_include(self.storyboard)

    # --- appearance and emission (owned by the appearance stage) -------------

    def appearance(self, balloon: Balloon, skin: Surface, mesh: TriMesh) -> SkinAppearance:
        """Palette and per-corner textures of ``skin`` (thinning against the rest skin)."""
        params = thinning_of(balloon)
        rest = self.rest_surface(balloon)
        if balloon.id not in self._rest_areas:
            self._rest_areas[balloon.id] = skin_areas(rest)
        thickness = skin_thickness(rest, skin, params.strength, self._rest_areas[balloon.id],
                                   self.rest_thickness(balloon))
        where = self.placement(balloon)
        return skin_appearance(balloon.material, balloon.regions, mesh, thickness, params,
                               decal=balloon.decal, inked=None if where is None else where.faces)

    def placement(self, balloon: Balloon) -> PrintPlacement | None:
        """Where a ``facing`` decal lies on the rest skin (cached); None for a u x v box or no decal."""
        decal = balloon.decal
        if decal is None or decal.facing is None:
            return None
        if balloon.id not in self._placements:
            from ..look.textures import print_aspect

            camera = camera_at(self.storyboard, 1)
            self._placements[balloon.id] = place_print(self.rest_surface(balloon), decal.facing, decal.size,
                                                       decal.rotate, print_aspect(decal), camera.location,
                                                       camera.look_at)
        return self._placements[balloon.id]

    def rest_thickness(self, balloon: Balloon) -> np.ndarray | None:
        """A membrane's rest thickness over its ``physics.thickness`` per vertex, where a keyframe
        makes it thicker or thinner (the look follows it, ``look.appearance``); else None (cached)."""
        if balloon.physics is None or all(kf.thickness is None for kf in balloon.keyframes):
            return None
        if balloon.id not in self._rest_thickness:
            self._rest_thickness[balloon.id] = rest_thickness(balloon) / balloon.physics.thickness
        return self._rest_thickness[balloon.id]

    def balloon_view(self, balloon: Balloon, frame: int) -> BalloonView:
        skin = self.skin(balloon, frame)
        mesh = triangulate(skin)
        where = self.placement(balloon)
        return balloon_view(balloon.id, mesh, balloon.material,
                            appearance=self.appearance(balloon, skin, mesh), decal=balloon.decal,
                            print_coords=None if where is None else where.coords)

    def frame_pov(self, frame: int) -> str:
        views = [self.balloon_view(b, frame) for b in self.storyboard.balloons
                 if not self.is_burst(b, frame)]
        fingers = [finger_view(balloon_id, dent.centre, dent.radius) for balloon_id, dent in self.fingers(frame)]
        return frame_text(self.storyboard, frame, views, shreds=self.shreds_views(frame), fingers=fingers)

    def assets(self) -> dict[str, bytes]:
        """Images the frames refer to (decals, background): {safe file name: PNG bytes}.

        The same for every frame of the storyboard; deterministic; computed once.
        """
        if self._assets is None:
            from ..look.textures import storyboard_assets
            self._assets = storyboard_assets(self.storyboard, self.rest_surface, self.placement)
        return self._assets


def _rotation_between(before: Surface, after: Surface, vertex: int, neighbours: int = 16) -> np.ndarray:
    """The rotation (3, 3) that best takes the skin near ``vertex`` from ``before`` to
    ``after`` (Kabsch, on its nearest vertices): how a twist turns the skin there."""
    x, y = before.vertices, after.vertices
    near = np.argsort(np.linalg.norm(x - x[vertex], axis=1))[:neighbours]
    p, q = x[near] - x[near].mean(axis=0), y[near] - y[near].mean(axis=0)
    u, _, vt = np.linalg.svd(p.T @ q)
    flip = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, flip]) @ u.T
