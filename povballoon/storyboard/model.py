"""Typed, immutable storyboard objects (contract v1).

The loader (``povballoon.storyboard.load``) validates a YAML file and builds
these; everything downstream reads only these.  Values are already normalised:
vectors are tuples of floats, control points are read-only float64 arrays,
paths are absolute, optional keys carry their defaults.  Every object keeps
``path`` (its key path, e.g. ``balloons[0].keyframes[2]``) and ``loc`` (where it
was written) so later stages can report located errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import Loc

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Law = Literal["linear", "acceleration", "deceleration"]

_NOWHERE = Loc("<builtin>", 1, 1)


@dataclass(frozen=True)
class Node:
    """Base of every storyboard object: where it was written."""

    path: str = field(default="", kw_only=True, compare=False, repr=False)
    loc: Loc = field(default=_NOWHERE, kw_only=True, compare=False, repr=False)
    #: locations of this object's own keys, by key name (for later located errors)
    key_locs: dict[str, Loc] = field(default_factory=dict, kw_only=True, compare=False, repr=False)

    def loc_of(self, key: str) -> Loc:
        return self.key_locs.get(key, self.loc)


@dataclass(frozen=True)
class Output(Node):
    width: int = 640
    height: int = 480
    frames: int = 48
    fps: float = 24.0
    antialias: float | None = 0.3
    adc_bailout: float | None = None     # POV-Ray adc_bailout; None = automatic (scene.emit.adc_bailout)


@dataclass(frozen=True)
class CameraKey(Node):
    """The camera exactly as it stands at ``frame`` (docs/contract.md#camera-keys)."""

    frame: int
    location: Vec3
    look_at: Vec3
    angle: float = 38.0
    law: Law = "linear"                  # how the move from this key to the next runs in time


@dataclass(frozen=True)
class Camera(Node):
    """A still camera, or (``keys`` not None) one moving smoothly through its keys."""

    location: Vec3 = (0.0, 1.5, -9.0)
    look_at: Vec3 = (0.0, 1.3, 0.0)
    angle: float = 38.0
    keys: tuple[CameraKey, ...] | None = None


@dataclass(frozen=True)
class Light(Node):
    location: Vec3
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    fade_distance: float | None = None   # POV-Ray fade_distance; None = no attenuation
    fade_power: float | None = None      # POV-Ray fade_power (2 = physical)


@dataclass(frozen=True)
class TextBackground(Node):
    content: str
    color: Vec3 = (0.1, 0.1, 0.1)
    paper: Vec3 = (0.95, 0.93, 0.88)
    font: Path | None = None             # None = default CJK font


@dataclass(frozen=True)
class Background(Node):
    """Exactly one of ``color``, ``image``, ``text`` is set."""

    color: Vec3 | None = None
    image: Path | None = None
    text: TextBackground | None = None


@dataclass(frozen=True)
class Axis(Node):
    """A straight axis (base, direction), or a curved spine through ``points``."""

    base: Vec3 = (0.0, 0.0, 0.0)
    direction: Vec3 = (0.0, 1.0, 0.0)    # not normalised by the loader; non-zero
    points: tuple[Vec3, ...] | None = None   # a curved spine; then base/direction unused


@dataclass(frozen=True)
class Resolution(Node):
    around: int = 96                     # points per ring
    along: int = 72                      # rings from base to top (keyframe rings included)


@dataclass(frozen=True, eq=False)
class Keyframe(Node):
    """A cross-section at distance ``at`` along the axis.

    points: (k, 2) float64, read-only, k >= 3 — or None when ``pole``.
    moduli: (k,) float64, read-only, > 0 (a scalar is broadcast by the loader;
            a pole has k = 1).
    thickness: (k,) float64, read-only, > 0, rest thickness of the rubber (membrane
            physics), or None: the balloon's ``physics.thickness``.
    """

    at: float
    points: np.ndarray | None
    moduli: np.ndarray
    pole: bool = False
    pinch: float | None = None           # a waist this round: ``points`` is its circle
    svg: Path | None = None              # the section was read from this SVG file into ``points``
    scale: float = 1.0                   # storyboard units per SVG unit
    thickness: np.ndarray | None = None


@dataclass(frozen=True)
class Material(Node):
    color: Vec3 = (0.85, 0.05, 0.1)
    filter: float = 0.3
    transmit: float = 0.0
    phong: float = 0.9
    phong_size: float = 80.0
    specular: float = 0.0
    roughness: float = 0.05
    reflection: float = 0.05
    ior: float = 1.0


@dataclass(frozen=True)
class SurfaceMaterial(Node):
    """The material of a prop or the floor: the keys of :class:`Material`, matte defaults."""

    color: Vec3 = (0.8, 0.8, 0.8)
    filter: float = 0.0
    transmit: float = 0.0
    phong: float = 0.0
    phong_size: float = 40.0
    specular: float = 0.0
    roughness: float = 0.05
    reflection: float = 0.0
    ior: float = 1.0


@dataclass(frozen=True)
class Thinning(Node):
    """How a balloon's look follows the stretch of its skin (the appearance stage)."""

    strength: float = 1.0                # thickness (1/(λ1 λ2))**strength; 0 = never thins
    levels: int = 24                     # thickness levels in the mesh2 texture_list
    silhouette: float = 1.0              # path through the skin h / cos(θ)**silhouette
    blend: bool = False                  # True: per-vertex textures blended across faces


@dataclass(frozen=True)
class Region(Node):
    """A part of the skin with its own colour: a uv rectangle ``u`` x ``v`` or a ``polygon``."""

    color: Vec3
    filter: float | None = None          # None = the balloon's
    transmit: float | None = None        # None = the balloon's
    u: Vec2 | None = None                # None = all the way round (with v) ...
    v: Vec2 | None = None                # ... or base to top (with u)
    polygon: tuple[Vec2, ...] | None = None   # (u, v) corners, instead of u / v


@dataclass(frozen=True)
class Decal(Node):
    """Exactly one of ``text`` / ``image``; placed in the uv rectangle u x v, or (``facing``
    given) centred where the rest skin faces that way (``look.decal``)."""

    text: str | None = None
    image: Path | None = None
    color: Vec3 = (1.0, 1.0, 1.0)
    font: Path | None = None
    u: Vec2 = (0.0, 1.0)
    v: Vec2 = (0.4, 0.7)
    facing: str | Vec3 | None = None     # "camera" or a direction; None: the u x v box
    size: float | None = None            # the print's width on the rest skin; None: see look.decal
    rotate: float = 0.0                  # degrees, counter-clockwise seen from outside


@dataclass(frozen=True)
class Physics(Node):
    """Membrane physics of a balloon: a thin incompressible rubber skin
    (docs/contract.md#membrane-physics)."""

    model: str = "neo-hookean"           # neo-hookean | mooney-rivlin | gent
    shear_modulus: float = 1.0           # initial shear modulus mu; pressures come out in its units
    thickness: float = 0.01              # rest thickness (storyboard length units)
    alpha: float = 0.1                   # Mooney-Rivlin C2/C1
    jm: float = 50.0                     # Gent's limiting I1 - 3
    # under scene.dynamics (docs/dynamics.md): the rubber's mass, damping and drag, the gas
    density: float = 950.0               # kg/m^3 of rubber
    damping: float = 0.02                # the share of critical damping of a 10 Hz skin wobble
    drag: float = 0.47                   # drag coefficient C_d
    gas: str = "air"                     # air | helium
    gamma: float | None = None           # the sealed gas's exponent; None: 1.4 air, 1.66 helium


@dataclass(frozen=True)
class Modelling(Node):
    """A modelling balloon (docs/contract.md#modelling-balloons): a long tube sold by its inflated size; the loader
    sweeps its rest tube (``geometry/modelling.py``) into the balloon's keyframes."""

    length: float                        # nominal inflated length (storyboard units)
    diameter: float                      # nominal inflated diameter


@dataclass(frozen=True)
class Balloon(Node):
    id: str
    keyframes: tuple[Keyframe, ...] = ()
    axis: Axis = field(default_factory=Axis)
    resolution: Resolution = field(default_factory=Resolution)
    material: Material = field(default_factory=Material)
    decal: Decal | None = None
    burst_stretch: float | None = None
    thinning: Thinning = field(default_factory=Thinning)
    regions: tuple[Region, ...] = ()
    physics: Physics | None = None       # None: the thesis' atan puff
    modelling: Modelling | None = None   # a modelling balloon: its keyframes are its rest tube


# --- scene -----------------------------------------------------------------


@dataclass(frozen=True)
class Sphere(Node):
    center: Vec3
    radius: float


@dataclass(frozen=True)
class Box(Node):
    corner1: Vec3
    corner2: Vec3


@dataclass(frozen=True)
class Cylinder(Node):
    base: Vec3
    cap: Vec3
    radius: float


@dataclass(frozen=True)
class Plane(Node):
    normal: Vec3
    distance: float = 0.0


@dataclass(frozen=True)
class Prop(Node):
    """A simple object of the scene: exactly one of ``sphere``, ``box``, ``cylinder``, ``plane``."""

    sphere: Sphere | None = None
    box: Box | None = None
    cylinder: Cylinder | None = None
    plane: Plane | None = None
    material: SurfaceMaterial = field(default_factory=SurfaceMaterial)

    @property
    def kind(self) -> str:
        for kind in ("sphere", "box", "cylinder", "plane"):
            if getattr(self, kind) is not None:
                return kind
        raise ValueError("a prop without a shape")

    @property
    def shape(self) -> Node:
        return getattr(self, self.kind)


@dataclass(frozen=True)
class Floor(Node):
    height: float = 0.0
    material: SurfaceMaterial = field(default_factory=SurfaceMaterial)


@dataclass(frozen=True)
class Dynamics(Node):
    """The scene moves in real time (docs/dynamics.md): gravity (m/s^2), metres per
    storyboard length unit, the air's density (kg/m^3) and pressure (Pa)."""

    gravity: Vec3 = (0.0, -9.81, 0.0)
    unit: float = 1.0
    air_density: float = 1.2
    air_pressure: float = 101325.0


@dataclass(frozen=True)
class Scene(Node):
    """What surrounds the balloons: ambient light, a floor, props, and time (``dynamics``)."""

    ambient: float = 0.1
    floor: Floor | None = None
    props: tuple[Prop, ...] = ()
    dynamics: Dynamics | None = None     # None: nothing moves by itself


# --- timeline -------------------------------------------------------------


@dataclass(frozen=True)
class Track(Node):
    """A timeline track over frames [first, last] inclusive."""

    balloon: str
    first: int
    last: int
    law: Law = "linear"

    action = "track"

    def acts_on(self, balloon_id: str) -> bool:
        return self.balloon == balloon_id


@dataclass(frozen=True)
class Storyboard(Node):
    source: Path                          # the storyboard file (absolute)
    balloons: tuple[Balloon, ...]
    version: int = 1
    title: str = ""
    output: Output = field(default_factory=Output)
    camera: Camera = field(default_factory=Camera)
    lights: tuple[Light, ...] = ()
    background: Background = field(default_factory=lambda: Background(color=(0.95, 0.93, 0.88)))
    timeline: tuple[Track | JoinTrack, ...] = ()             # every action's track: storyboard/actions/
    scene: Scene = field(default_factory=Scene)

    def balloon(self, balloon_id: str) -> Balloon:
        for b in self.balloons:
            if b.id == balloon_id:
                return b
        raise KeyError(balloon_id)

    def tracks_for(self, balloon_id: str) -> tuple[Track | JoinTrack, ...]:
        """The tracks acting on the balloon (a join acts on both its balloons)."""
        return tuple(t for t in self.timeline if t.acts_on(balloon_id))


#: the tracks of the timeline, declared with their actions (storyboard/actions/, one module
#: each) and read from here by every stage that reads a storyboard (``from .model import
#: JoinTrack``): looked up when first asked (the actions' modules build on ``Track`` above)
TRACK_NAMES = ("BurstTrack", "FillTrack", "Indenter", "InflateTrack", "JoinTrack", "PuffTrack", "SquashTrack",
               "TwistTrack")


def __getattr__(name: str):
    if name in TRACK_NAMES:
        from . import actions
        return getattr(actions, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
