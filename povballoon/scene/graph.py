"""The stage graph: every stage of a frame, the inputs it is keyed by, and its function.

A frame is built by asking for stage results (:mod:`povballoon.memo`); each is
kept under the digest of exactly the inputs its function is called with, so a
result made for one storyboard is reused by any other — a later draft in the
editor, the next save under ``render --watch``, the next command — that reads
the same inputs, and never by one that does not.  :class:`~.build.FrameBuilder`
walks this graph for one storyboard; it keeps no results of its own.

The stage list (:data:`STAGES`, in the order a frame needs them):

=====================  ==========================================================  ==============================
stage                  keyed by                                                    function
=====================  ==========================================================  ==============================
rest                   the balloon's shape: id, keyframes, axis, resolution        geometry.sweep.sweep
rest areas             rest                                                        look.appearance.skin_areas  
rest thickness         shape + physics                                             physics.balloon.rest_thickness
membrane               shape + physics, rest, rest thickness                       physics.balloon.BalloonPhysics
equilibria (chain)     membrane; step f: the gas volume at f (inflate tracks and   BalloonPhysics.advance
                       joins' flows), so state f is keyed by volumes 1..f
flow                   both membranes, both equilibria at the frame before the     physics.join.solve_flow
                       valve opens, the volumes then, conductance, open time
dynamics system        what dynamics reads of the scene (physics.motion.scene_of),  physics.motion.SceneMotion
                       every physics balloon's membrane
dynamics (chain)       the system; start: every balloon's frame-1 input; step k:   SceneMotion.step
                       what the storyboard says at frame k + 1 (gas volumes,
                       the hand, the strings), so state k is keyed by frames 1..k+1
pressed (chain)        membrane; start: equilibria at the run's first frame and    BalloonPhysics.press
                       the touching fingers; step f: the fingers and the volume
limp                   rest, fill amount, seed, creases, axis                      deform.fill.fill
membrane skin          membrane, a chain state                                     BalloonPhysics.skin
modelling              shape + physics, rest, the floor's height, its              physics.twisting.TwistedBalloon
                       gravity (settling.Gravity), its inflate/bubble/lock tracks
twisting (chain)       modelling, keyed by all of it but the tracks; step f: f     TwistedBalloon.step
                       and the tracks it reads (tracks_by: begun by f), so an
                       edit of a later track keeps the frames before it
twisted skin           modelling, a twisting state                                 TwistedBalloon.skin
moving skin            the dynamics system, a dynamics state, the balloon's id      SceneMotion.skin
puffed                 skin, pressure                                              deform.puff.puff
twisted                skin, twist angle, axis                                     deform.twist.twist
dents                  the skin before the squeeze, the squeeze, axis              deform.squash.dents
squashed               twisted skin, dents, conserve_volume                        deform.squash.squash
peak                   intact skin, rest (the atan law's grid-line stretch)        deform.scan.peak_stretch
membrane peak          intact skin, membrane (its elements' principal stretch)     Membrane.principal_stretches
burst scan (chain)     stretch limit, burst track's frame; step f: peak at f       deform.scan.Burst
pieces                 intact skin at the burst, seed, rupture vertex              deform.burst.cut_pieces
print placement        rest, decal, the camera at frame 1, default font            look.decal.place_print
textures               background, output, camera, inflate tracks, each balloon's  look.textures
                       decal and physics, rests, placements, default font
=====================  ==========================================================  ==============================

(chains: sequential stages, state f from state f-1; see :class:`povballoon.memo.Chain`.)
Results of the two membrane chains, the flows, the rest skins and the rest thickness are also
stored on disk by a workspace (povballoon/workspace.py); the rest are kept in
memory.

Adding a stage (e.g. a dynamics chain): write its function of data (in the
stage folder it belongs to), declare it here with a :class:`~povballoon.memo.Stage`
or :class:`~povballoon.memo.Chain` (and a :class:`~povballoon.memo.Codec` if its
results should persist), add it to :data:`STAGES` and the table, and ask for it
in ``build.py`` through ``self.cache.ref(STAGE, *inputs)`` / ``self.cache.chain(...)``
with exactly the inputs its function takes (docs/stages.md).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ..deform import cut_pieces, dents, fill, puff, squash, twist
from ..deform.scan import Burst, peak_stretch
from ..deform.squash import press_line
from ..geometry.surface import Surface
from ..geometry.sweep import spine_of, sweep
from ..look.appearance import skin_areas
from ..memo import Chain, Codec, Stage
from ..physics.balloon import BalloonPhysics, MembraneState, PressState, rest_thickness
from ..physics.join import Flow, solve_flow
from ..errors import SolveError
from ..physics.solver import Equilibrium, Finger, Refresh, Warm
from ..storyboard.model import Balloon, Storyboard

if TYPE_CHECKING:     # imported by the stages that use them (see scene/build.py)
    from ..physics import motion
    from ..physics.twisting import TwistedBalloon


# --- what a stage reads of a balloon ------------------------------------------------------


def shape_of(balloon: Balloon) -> Balloon:
    """The balloon with only what its sweep reads (its id names it in errors): every
    other key at its default, so a stage given it cannot read anything its key leaves out."""
    return Balloon(balloon.id, balloon.keyframes, axis=balloon.axis, resolution=balloon.resolution,
                   path=balloon.path, loc=balloon.loc, key_locs=balloon.key_locs)


def membrane_of(balloon: Balloon) -> Balloon:
    """The balloon with what its membrane reads: the shape and ``physics``."""
    return replace(shape_of(balloon), physics=balloon.physics)


# --- codecs: stage results on disk, exact to the bit -----------------------------------------


def _eq_encode(eq: Equilibrium, prefix: str = "") -> dict:
    out = {prefix + "x": eq.x, prefix + "pressure": np.float64(eq.pressure), prefix + "volume": np.float64(eq.volume),
           prefix + "iterations": np.int64(eq.iterations)}
    if eq.tangent is not None:
        out[prefix + "tangent"] = eq.tangent
    if eq.past:
        out[prefix + "past_volume"] = np.array([v for v, _, _ in eq.past], dtype=np.float64)
        out[prefix + "past_x"] = np.stack([x for _, x, _ in eq.past])
        out[prefix + "past_pressure"] = np.array([p for _, _, p in eq.past], dtype=np.float64)
    if eq.held is not None:
        out[prefix + "held"] = eq.held
    if eq.refresh is not None:
        out[prefix + "refresh_eps"] = np.float64(eq.refresh.eps)
        out[prefix + "refresh_target"] = np.float64(eq.refresh.target)
        out[prefix + "refresh_indefinite"] = np.bool_(eq.refresh.indefinite)
        if eq.refresh.held is not None:
            out[prefix + "refresh_held"] = eq.refresh.held
    return out


def _eq_decode(data: dict, prefix: str = "") -> Equilibrium:
    past = ()
    if prefix + "past_x" in data:
        past = tuple((float(v), x, float(p)) for v, x, p in
                     zip(data[prefix + "past_volume"], data[prefix + "past_x"], data[prefix + "past_pressure"]))
    refresh = None
    if prefix + "refresh_eps" in data:
        refresh = Refresh(float(data[prefix + "refresh_eps"]), float(data[prefix + "refresh_target"]),
                          data.get(prefix + "refresh_held"), bool(data[prefix + "refresh_indefinite"]))
    return Equilibrium(data[prefix + "x"], float(data[prefix + "pressure"]), float(data[prefix + "volume"]),
                       int(data[prefix + "iterations"]), data.get(prefix + "tangent"), past, data.get(prefix + "held"),
                       refresh)


def _warm_encode(w: Warm | None) -> dict:
    if w is None:
        return {}
    out = dict(warm_x=w.x, warm_pressure=np.float64(w.pressure), warm_eps=np.float64(w.eps),
               warm_target=np.float64(w.target))
    if w.free is not None:
        out["warm_free"] = w.free
    if w.held is not None:
        out["warm_held"] = w.held
    return out


def _warm_decode(data: dict) -> Warm | None:
    if "warm_x" not in data:
        return None
    return Warm(data["warm_x"], float(data["warm_pressure"]), float(data["warm_eps"]), float(data["warm_target"]),
                data.get("warm_free"), data.get("warm_held"))


def _stretch_encode(stretch: float | None) -> dict:
    return {} if stretch is None else {"stretch": np.float64(stretch)}


def _stretch_decode(data: dict) -> float | None:
    return float(data["stretch"]) if "stretch" in data else None


def _membrane_encode(state: MembraneState) -> dict:
    return {**_eq_encode(state.eq), **_warm_encode(state.warm), **_stretch_encode(state.stretch)}


def _membrane_decode(data: dict) -> MembraneState:
    return MembraneState(_eq_decode(data), _warm_decode(data), _stretch_decode(data))


def _press_encode(state: PressState) -> dict:
    out = {**_eq_encode(state.eq), **_warm_encode(state.warm), **_stretch_encode(state.stretch)}
    out["finger_centres"] = np.array([f.centre for f in state.fingers], dtype=np.float64).reshape(-1, 3)
    out["finger_radii"] = np.array([f.radius for f in state.fingers], dtype=np.float64)
    return out


def _press_decode(data: dict) -> PressState:
    fingers = tuple(Finger(c, float(r)) for c, r in zip(data["finger_centres"], data["finger_radii"]))
    return PressState(_eq_decode(data), fingers, _warm_decode(data), _stretch_decode(data))


def _flow_encode(flow: Flow) -> dict:
    return {"volumes": np.array(flow.volumes, dtype=np.float64), "sign": np.float64(flow.sign), "q": flow.q,
            "g": flow.g, "t": flow.t, "conductance": np.float64(flow.conductance),
            "duration": np.float64(flow.duration)}


def _flow_decode(data: dict) -> Flow:
    return Flow(tuple(float(v) for v in data["volumes"]), float(data["sign"]), data["q"], data["g"], data["t"],
                float(data["conductance"]), float(data["duration"]))


def _surface_encode(skin: Surface) -> dict:
    out = {"rings": skin.rings, "poles": skin.poles, "u": skin.u, "v": skin.v, "moduli": skin.moduli,
           "pole_moduli": skin.pole_moduli}
    if skin.body is not None:
        out["body"] = np.array(skin.body, dtype=np.int64)
    if skin.spine_s is not None:
        out["spine_s"] = skin.spine_s
    return out


def _surface_decode(data: dict) -> Surface:
    body = data.get("body")
    return Surface(data["rings"], data["poles"], data["u"], data["v"], data["moduli"], data["pole_moduli"],
                   None if body is None else (int(body[0]), int(body[1])), data.get("spine_s"))


SURFACE_CODEC = Codec(_surface_encode, _surface_decode)
MEMBRANE_CODEC = Codec(_membrane_encode, _membrane_decode)
PRESS_CODEC = Codec(_press_encode, _press_decode)
FLOW_CODEC = Codec(_flow_encode, _flow_decode)
ARRAY_CODEC = Codec(lambda array: {"array": array}, lambda data: data["array"])


# --- the stage functions (data in, data out) ------------------------------------------------


def _membrane(balloon: Balloon, rest: Surface, thickness: np.ndarray) -> BalloonPhysics:
    return BalloonPhysics(balloon, rest, thickness)


def _equilibria_step(physics: BalloonPhysics, state: MembraneState, ratio: float, frame: int, live):
    return physics.advance(state, ratio, frame, live)


def _pressed_step(physics: BalloonPhysics, state: PressState, step: tuple, index: int, live):
    fingers, volume, frame = step
    return physics.press(state, fingers, volume, frame), None


def _flow(a: BalloonPhysics, b: BalloonPhysics, start_a: MembraneState, start_b: MembraneState,
          volumes: tuple[float, float], conductance: float, duration: float) -> Flow:
    try:
        return solve_flow(a, b, start_a.eq, start_b.eq, volumes, conductance, duration)
    except SolveError as err:
        raise SolveError(f"a membrane solve of the flow failed ({err})") from None


def _modelling(balloon: Balloon, rest: Surface, floor: float | None, gravity, tracks: tuple) -> TwistedBalloon:
    from ..physics.twisting import TwistedBalloon

    return TwistedBalloon(balloon, tracks, rest, floor, gravity)


def _twisting_step(balloon: TwistedBalloon, state, step_input: tuple, index: int, live):
    frame, _ = step_input            # (the tracks it reads are in the key; the balloon holds them all)
    return balloon.step(state, frame), None


def _twisting_encode(frame) -> dict:
    from ..physics.twisting import encode
    return encode(frame)


def _twisting_decode(data: dict):
    from ..physics.twisting import decode
    return decode(data)


def _twisted_skin(balloon: TwistedBalloon, state):
    return balloon.skin(state)


def _scene_motion(scene, membranes: tuple) -> motion.SceneMotion:
    from ..physics import motion

    return motion.SceneMotion(scene, membranes)


def _motion_encode(state: motion.MotionState) -> dict:
    from ..physics import motion

    return motion.encode(state)


def _motion_decode(arrays: dict) -> motion.MotionState:
    from ..physics import motion

    return motion.decode(arrays)


def _dynamics_step(system: motion.SceneMotion, state: motion.MotionState, frame_input: motion.FrameInput,
                   index: int, live):
    """State ``index`` of the scene's dynamics chain is frame index + 1 (state 0 is frame 1)."""
    return system.step(state, frame_input, index + 1), None


def _moving_skin(system: motion.SceneMotion, state: motion.MotionState, balloon_id: str):
    return system.skin(state, balloon_id)


def _limp(rest, amount: float, axis, seed: int, creases: int):
    return fill(rest, amount, axis.base, axis.direction, seed=seed, creases=creases, spine=spine_of(axis))


def _membrane_skin(physics: BalloonPhysics, state):
    return physics.skin(state.eq)


def _twisted(skin, angle: float, axis):
    return twist(skin, angle, axis.base, axis.direction, spine=spine_of(axis))


def _dents(skin, indenter, depth: float, mirror: bool, axis):
    base, direction = press_line(indenter.at, axis.base, axis.direction, spine_of(axis))
    return dents(skin, indenter.radius, indenter.direction, indenter.at, depth, mirror, base, direction)


def _squashed(skin, dent_list, conserve_volume: bool):
    return squash(skin, dent_list, conserve_volume=conserve_volume)


def _vertex_peak(rest, skin) -> tuple[float, int]:
    return peak_stretch(rest, skin)


def _membrane_peak(physics: BalloonPhysics, skin) -> tuple[float, int]:
    """The largest principal stretch of any element (the material's own stretch, the report's
    max_stretch), torn at that element's first corner."""
    return physics.peak(skin.vertices)


def _burst_step(context: tuple, state: Burst | None, peak, frame: int, live):
    """Burst scan: the first frame whose peak stretch is over the limit, or the burst
    track's frame (deform/scan.py); ``peak`` (a ref to the frame's peak stretch) is None on
    frames the scan need not measure, and read only where it must be."""
    limit, explicit = context
    if state is not None:
        return state, None
    if frame == explicit:
        return Burst(frame, "track", *peak.value), None
    if limit is not None and peak is not None:
        value, vertex = peak.value
        if value > limit:
            return Burst(frame, "stretch", value, vertex), None
    return None, None


def _pieces(at_burst, seed: int, vertex: int):
    return at_burst, cut_pieces(at_burst, seed, at_burst.vertices[vertex])


def textures_of(storyboard: Storyboard) -> Storyboard:
    """The storyboard with what its textures read (``look.textures.storyboard_assets``): the
    background, the output size, the camera (a print's size on screen), the inflate tracks
    (how far a membrane stretches its print) and each balloon's id, decal and physics."""
    balloons = tuple(Balloon(b.id, (), decal=b.decal, physics=b.physics) for b in storyboard.balloons)
    inflates = tuple(t for t in storyboard.timeline if t.action == "inflate")
    return Storyboard(storyboard.source, balloons, output=storyboard.output, camera=storyboard.camera,
                      background=storyboard.background, timeline=inflates)


def _textures(board: Storyboard, rests: tuple, placements: tuple, default_font) -> dict[str, bytes]:
    """look.textures.storyboard_assets of :func:`textures_of`'s storyboard; rests and placements:
    each balloon's rest skin and print placement (None: no facing decal); ``default_font``
    (which font a text without ``font`` is drawn in) is read there, so it is an input here."""
    from ..look.textures import storyboard_assets

    rest_of = {b.id: rest for b, rest in zip(board.balloons, rests)}
    placement_of = {b.id: where for b, where in zip(board.balloons, placements)}
    return storyboard_assets(board, lambda b: rest_of[b.id], lambda b: placement_of[b.id])


def _placement(rest, decal, camera_location, camera_look_at, default_font):
    """look.decal.place_print; the print's aspect is its text's in its font (the default font
    where it names none: an input)."""
    from ..look.decal import place_print
    from ..look.textures import print_aspect

    return place_print(rest, decal.facing, decal.size, decal.rotate, print_aspect(decal), camera_location,
                       camera_look_at)


# --- the declarations ------------------------------------------------------------------------

REST = Stage("rest", sweep, codec=SURFACE_CODEC, doc="the smooth, unpressurised skin swept from the keyframes")
REST_AREAS = Stage("rest areas", skin_areas, doc="area of every vertex's fan of faces on the rest skin")
REST_THICKNESS = Stage("rest thickness", rest_thickness, codec=ARRAY_CODEC,
                       doc="a membrane's rest thickness per vertex (m), swept as the moduli are")
MEMBRANE = Stage("membrane", _membrane, doc="the membrane of a physics balloon, its held vertices")
EQUILIBRIA = Chain("equilibria", _equilibria_step, MEMBRANE_CODEC,
                   doc="the unpressed membrane at each frame, by volume continuation")
FLOW = Stage("flow", _flow, codec=FLOW_CODEC, doc="the gas flow of a join")
DYNAMICS_SYSTEM = Stage("dynamics system", _scene_motion,
                        doc="every physics balloon of a scene under dynamics, as one moving system")
DYNAMICS = Chain("dynamics", _dynamics_step, Codec(_motion_encode, _motion_decode),
                 doc="the scene's moving balloons, frame after frame (state k: frame k + 1)")
MOVING_SKIN = Stage("moving skin", _moving_skin, per_frame=True, doc="a balloon's skin in a dynamics state")
PRESSED = Chain("pressed", _pressed_step, PRESS_CODEC, doc="the membrane pressed by fingers, over one run of frames")
MODELLING = Stage("modelling", _modelling, doc="a modelling balloon's tube, rubber and twisting tracks")
TWISTING = Chain("twisting", _twisting_step, Codec(_twisting_encode, _twisting_decode),
                 doc="a modelling balloon at each frame: blown, twisted, locked")
TWISTED_SKIN = Stage("twisted skin", _twisted_skin, per_frame=True, doc="a twisting state as a skin")
LIMP = Stage("limp", _limp, per_frame=True, doc="the fill's limp skin")
MEMBRANE_SKIN = Stage("membrane skin", _membrane_skin, per_frame=True, doc="a membrane state as a skin")
PUFFED = Stage("puffed", puff, per_frame=True, doc="the thesis' atan puff")
TWISTED = Stage("twisted", _twisted, per_frame=True, doc="the twist about the axis")
DENTS = Stage("dents", _dents, per_frame=True, doc="where a squash's fingers press")
SQUASHED = Stage("squashed", _squashed, per_frame=True, doc="the kinematic dent")
VERTEX_PEAK = Stage("peak", _vertex_peak, doc="largest vertex stretch over the rest skin")
MEMBRANE_PEAK = Stage("membrane peak", _membrane_peak, doc="largest principal stretch of any membrane element")
BURST_SCAN = Chain("burst scan", _burst_step, doc="the balloon's burst, if it has come by frame f")
PIECES = Stage("pieces", _pieces, doc="the pieces a burst skin tears into")
PLACEMENT = Stage("print placement", _placement, doc="where a facing decal lies on the rest skin")
TEXTURES = Stage("textures", _textures, doc="decal and background images")

#: the deformers of a balloon's skin, in the order they compose
#: (docs/contract.md#the-order-of-deformations); an action names its own (storyboard/actions:
#: ``Action.deformer``) and ``FrameBuilder`` applies each (its method of the same name):
#: fill — the limp skin (limp); blow — the atan puff (puffed) or, under membrane physics, the
#: membrane's equilibrium (membrane skin: equilibria, pressed by the fingers while they
#: press); twist (twisted); squash — the kinematic dent (dents, squashed), a membrane's
#: being pressed in its solve; burst — the intact skin ends: shreds from the burst frame on
DEFORMERS = ("fill", "blow", "twist", "squash", "burst")

#: every stage, in the order a frame needs them
STAGES = (REST, REST_AREAS, REST_THICKNESS, MEMBRANE, EQUILIBRIA, FLOW, DYNAMICS_SYSTEM, DYNAMICS, PRESSED, MODELLING,
          TWISTING, TWISTED_SKIN, LIMP, MEMBRANE_SKIN, MOVING_SKIN, PUFFED, TWISTED, DENTS, SQUASHED, VERTEX_PEAK,
          MEMBRANE_PEAK, BURST_SCAN, PIECES, PLACEMENT, TEXTURES)
