"""Emission stage: scene data in, POV-Ray text out.

One Jinja environment (StrictUndefined, filters registered once) renders the
templates in ``templates/``.  Values reach the templates only as numbers
(through the ``scalar``/``vector`` filters), validated identifiers, file names
this program made itself (the ``asset`` filter), or blocks of numbers
preformatted by :mod:`povballoon.scene.povtext`; no storyboard string ever becomes
POV-Ray syntax.  Output is byte-for-byte deterministic.

Structure of the text (see the templates):

* ``scene.inc`` — global settings, camera, lights, the background (a colour,
  or an image on a plane behind the scene that exactly fills the view), the
  floor and props; shared by all frames of a storyboard.
* ``frame_NNNN.pov`` — per balloon: a finish, a palette of textures (skin at
  each thickness level, each an ``aoi`` pigment_map for the view-dependent
  transparency, with the decal layered on top by uv mapping), and a ``mesh2``
  whose ``face_indices`` carry a texture index per face (three, blended, with
  ``thinning.blend``).
"""

from __future__ import annotations

import functools
import math
import re
import weakref
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from . import povtext
from .templates import template_sources
from ..look.appearance import SkinAppearance
from ..look.color import scene_color
from ..geometry.surface import TriMesh, unit
from ..storyboard.model import Material, Storyboard, SurfaceMaterial
from ..look.textures import ASSET_NAME, BACKGROUND_ASSET, decal_asset

if TYPE_CHECKING:                     # imported when first needed: a command that writes no scene
    import jinja2                     # text (report, export-mesh) does not pay for Jinja

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

#: diffuse of every finish (the thesis' k_d)
DIFFUSE = 0.7
#: a balloon skin's diffuse for light arriving from behind it (POV-Ray 3.7's
#: backside diffuse): rubber is translucent, so a light behind the balloon
#: makes the near wall glow
DIFFUSE_BACK = 0.3
#: how far behind the camera the background plane stands, in camera distances
#: (camera to look_at) — behind anything the scene is likely to hold
BACKGROUND_DEPTH = 3.0


def _identifier(value: str) -> str:
    if not _IDENTIFIER.match(value):
        raise ValueError(f"not an identifier: {value!r}")
    return value


def _asset(value: str) -> str:
    """A generated file name, quoted for POV-Ray."""
    if not ASSET_NAME.match(value):
        raise ValueError(f"not a generated texture name: {value!r}")
    return f'"{value}"'


@functools.lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The one Jinja environment of povballoon."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.DictLoader(template_sources()),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["scalar"] = povtext.scalar
    env.filters["vector"] = povtext.vector
    env.filters["identifier"] = _identifier
    env.filters["asset"] = _asset
    return env


def render(context) -> str:
    """The text of ``context``'s template (its class's ``TEMPLATE``), from exactly its fields.

    Each top-level template has one frozen dataclass, its context
    (:class:`FrameContext`, :class:`SceneContext`, :class:`ShredsContext`); the
    templates it includes read the typed views among its fields.  A missing or
    misspelt field is a TypeError when the context is made, and a template
    reading a name the context lacks an UndefinedError (``StrictUndefined``);
    ``tests/test_emit.py`` checks every name and attribute the templates read
    against these dataclasses.
    """
    values = {f.name: getattr(context, f.name) for f in fields(context)}
    return environment().get_template(type(context).TEMPLATE).render(values)


# --- materials ----------------------------------------------------------------


@dataclass(frozen=True)
class MaterialView:
    """A material's finish and base pigment, as numbers for the template."""

    pigment: tuple[float, ...]        # linear r, g, b, filter, transmit
    ambient: float
    diffuse: float
    diffuse_back: float               # 0 = none (props); see DIFFUSE_BACK
    phong: float
    phong_size: float
    specular: float
    roughness: float
    reflection: float
    ior: float


def material_view(material: Material | SurfaceMaterial, skin: bool = True) -> MaterialView:
    """The finish numbers of ``material``; ``skin``: a balloon's (translucent rubber)."""
    return MaterialView(
        pigment=scene_color(material.color) + (float(material.filter), float(material.transmit)),
        ambient=1.0,                  # times the scene's ambient_light
        diffuse=DIFFUSE,
        diffuse_back=DIFFUSE_BACK if skin else 0.0,
        phong=material.phong,
        phong_size=material.phong_size,
        specular=material.specular,
        roughness=material.roughness,
        reflection=material.reflection,
        ior=material.ior,
    )


# --- balloons -----------------------------------------------------------------


@dataclass(frozen=True)
class DecalView:
    """A decal image layered over the skin in uv space."""

    file: str                          # a generated name (tex_<id>_decal.png)
    scale: tuple[float, float, float]  # image unit square -> the u x v rectangle,
    translate: tuple[float, float, float]  # mirrored in u (see decal_view)
    clear: tuple[float, float, float, float]  # rgbt of the fully transmitting pigment the ink
                                              # fades into: the ink's colour for text, white for images


def print_view(balloon_id: str, decal) -> DecalView:
    """A ``facing`` print: the image's unit square is the print's own coordinates, which
    the mesh carries as its uv (``look.decal``: read from outside, s right, t up)."""
    clear = (scene_color(decal.color) if decal.text is not None else (1.0, 1.0, 1.0)) + (1.0,)
    return DecalView(decal_asset(balloon_id), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), clear)


def decal_view(balloon_id: str, decal) -> DecalView:
    """Place the image's unit square on the decal's rectangle u x v.

    Seen from outside, u increases to the *left* when v points up (the
    surface's faces are numerically (b-a)x(c-a) outward in POV-Ray's
    left-handed space), so the image is mirrored in u to read the right way.
    A u range with u0 > u1 crosses the seam (it is u0 .. 1 + u1).
    """
    u, v = decal.u, decal.v
    u0, u1 = float(u[0]), float(u[1])
    if u1 <= u0:
        u1 += 1.0
    clear = (scene_color(decal.color) if decal.text is not None else (1.0, 1.0, 1.0)) + (1.0,)
    return DecalView(decal_asset(balloon_id), (-(u1 - u0), float(v[1] - v[0]), 1.0),
                     (u1, float(v[0]), 0.0), clear)


@dataclass(frozen=True)
class TextureView:
    """One palette entry: a declared (possibly layered) texture."""

    name: str                                     # identifier, pb_<id>_t<k>
    entries: tuple[tuple[float, tuple[float, ...]], ...]   # aoi map; one entry = plain colour
    decal: bool                                   # the decal layer goes on top
    ink_opacity: float                            # the decal's weight in the average ...
    ink_clear: float                              # ... against DecalView.clear (1 - ink_opacity)


@dataclass(frozen=True)
class BalloonView:
    """One balloon's mesh2 as preformatted number blocks, and its textures."""

    id: str
    n_vertices: int
    n_faces: int
    n_uv: int
    vertices: str
    normals: str
    uv: str
    faces: str                        # with ", ta,tb,tc" per face when texture_list
    uv_faces: str
    inside_vector: tuple[float, float, float]
    material: MaterialView
    ink: MaterialView                 # the decal's finish: the skin's, mirroring nothing
    textures: tuple[TextureView, ...]
    texture_list: bool                # per-vertex textures (else one texture)
    decal: DecalView | None


#: formatted blocks of read-only arrays, by the array (see _block)
_BLOCKS: dict[int, tuple[weakref.ref, int | None, str]] = {}


def _block(array: np.ndarray, digits: int | None = None) -> str:
    """``povtext.vector_list(array, digits)``, made once for a read-only array.

    The grid's faces, uv table and uv indices are the same (cached, read-only)
    arrays in every frame of a balloon, so their text is too; a writable array
    is formatted every time.
    """
    if array.flags.writeable:
        return povtext.vector_list(array, digits)
    hit = _BLOCKS.get(id(array))
    if hit is not None and hit[0]() is array and hit[1] == digits:
        return hit[2]
    text = povtext.vector_list(array, digits)
    if len(_BLOCKS) >= 16:
        _BLOCKS.clear()
    key = id(array)
    _BLOCKS[key] = (weakref.ref(array, lambda _ref: _BLOCKS.pop(key, None)), digits, text)
    return text


def faces_with_textures(faces: np.ndarray, corner_textures: np.ndarray) -> str:
    """Face lines of a mesh2 with a texture_list, built from fixed-width rows.

    ``<a,b,c>, t`` for a face whose three corners wear the same texture (POV-Ray
    then shades it with that one texture), ``<a,b,c>, ta,tb,tc`` where they
    differ (POV-Ray blends the three across the face, at three times the
    secondary rays, so only where needed).

    faces, corner_textures: (m, 3) int.  povtext gives fixed-width rows, so the
    blocks are spliced and trimmed as byte arrays, not per face in Python.
    """
    m = len(faces)
    if m == 0:
        return ""
    f_rows = np.frombuffer((_block(faces) + ",\n").encode("ascii"), np.uint8).reshape(m, -1)
    same = (corner_textures[:, 0] == corner_textures[:, 1]) & (corner_textures[:, 0] == corner_textures[:, 2])
    if same.all():                  # one texture per face (thinning.blend false): no trimming
        t_rows = np.frombuffer((povtext.vector_list(corner_textures[:, :1]) + ",\n").encode("ascii"),
                               np.uint8).reshape(m, -1)
        sep = np.broadcast_to(np.frombuffer(b", ", np.uint8), (m, 2))
        rows = np.concatenate([f_rows[:, :-2], sep, t_rows[:, 1:-3], f_rows[:, -2:]], axis=1)
        return rows.tobytes()[:-2].decode("ascii")
    t_rows = np.frombuffer((povtext.vector_list(corner_textures) + ",\n").encode("ascii"), np.uint8).reshape(m, -1)
    t_cells = t_rows[:, 1:-3]                        # "ta,tb,tc", each index W wide
    width = (t_cells.shape[1] - 2) // 3
    sep = np.broadcast_to(np.frombuffer(b", ", np.uint8), (m, 2))
    rows = np.concatenate([f_rows[:, :-2], sep, t_cells, f_rows[:, -2:]], axis=1)
    keep = np.ones(rows.shape, dtype=bool)
    start = f_rows.shape[1] - 2 + 2 + width          # just after ta
    keep[np.ix_(same, np.arange(start, start + 2 * width + 2))] = False
    return rows[keep].tobytes()[:-2].decode("ascii")


def _uniform_appearance(material: Material, n_faces: int) -> SkinAppearance:
    from ..look.appearance import SkinTexture, ThinningParams, ink_opacity, skin_pigment

    pigment = skin_pigment(scene_color(material.color), material.filter, material.transmit,
                           1.0, ThinningParams().silhouette)
    return SkinAppearance((SkinTexture(0, 0, 1.0, pigment, False, ink_opacity(1.0)),),
                          np.zeros((n_faces, 3), dtype=np.int64))


def balloon_view(balloon_id: str, mesh: TriMesh, material: Material, *,
                 appearance: SkinAppearance | None = None, decal=None,
                 print_coords: np.ndarray | None = None) -> BalloonView:
    """The emitter's view of one balloon.

    appearance: the skin's palette and per-corner textures (appearance stage);
    None = the material's own look everywhere (still view-dependent).
    decal: the balloon's storyboard ``decal`` (its image is ``decal_asset(id)``).
    print_coords: (n, 2) float, a ``facing`` decal's print coordinates per vertex
    (``look.decal.PrintPlacement.coords``): the mesh's uv is then these, one per
    vertex (only the decal reads a balloon's uv in POV-Ray), else the skin's u, v.
    """
    balloon_id = _identifier(balloon_id)
    if appearance is None:
        appearance = _uniform_appearance(material, len(mesh.faces))
    textures = tuple(
        TextureView(f"pb_{balloon_id}_t{k}", t.pigment, t.decal and decal is not None, t.ink_opacity,
                    round(1.0 - t.ink_opacity, 6))
        for k, t in enumerate(appearance.textures)
    )
    texture_list = len(textures) > 1
    faces = (faces_with_textures(mesh.faces, appearance.corner_textures) if texture_list
             else _block(mesh.faces))
    return BalloonView(
        id=balloon_id,
        n_vertices=len(mesh.vertices),
        n_faces=len(mesh.faces),
        n_uv=len(mesh.uv if print_coords is None else print_coords),
        vertices=povtext.vector_list(mesh.vertices, 6),
        normals=povtext.vector_list(mesh.normals, 5),
        uv=_block(mesh.uv if print_coords is None else print_coords, 6),
        faces=faces,
        uv_faces=_block(mesh.uv_faces if print_coords is None else mesh.faces),
        # any direction works for a closed mesh; one unlikely to graze a face
        inside_vector=(0.0, 0.0, 1.0),
        material=material_view(material),
        ink=replace(material_view(material), reflection=0.0),
        textures=textures,
        texture_list=texture_list,
        decal=(None if decal is None else decal_view(balloon_id, decal) if print_coords is None
               else print_view(balloon_id, decal)),
    )


# --- the scene ------------------------------------------------------------------


@dataclass(frozen=True)
class BackdropView:
    """An image on a rectangle facing the camera that exactly fills the view.

    matrix: POV-Ray ``matrix`` (12 numbers, rows x, y, z, translation) taking
    the unit square in the xy plane onto the rectangle.
    """

    file: str
    matrix: tuple[float, ...]


def backdrop_view(camera, aspect: float, file: str = BACKGROUND_ASSET) -> BackdropView:
    """The rectangle at BACKGROUND_DEPTH camera distances, sized to the view (+1%).

    POV-Ray's camera: ``right`` = sky x direction (numerically, y x z = x),
    ``up`` = direction x right; ``angle`` is the horizontal field of view.
    """
    location = np.asarray(camera.location, dtype=np.float64)
    forward = unit(np.asarray(camera.look_at, dtype=np.float64) - location)
    sky = np.array([0.0, 1.0, 0.0])
    if abs(forward @ sky) > 0.999999:          # looking straight up or down
        sky = np.array([0.0, 0.0, 1.0])
    right = unit(np.cross(sky, forward))
    up = np.cross(forward, right)
    distance = BACKGROUND_DEPTH * float(np.linalg.norm(np.asarray(camera.look_at) - location))
    half_w = distance * math.tan(math.radians(camera.angle) / 2.0) * 1.01
    half_h = half_w / aspect
    corner = location + distance * forward - half_w * right - half_h * up
    rows = np.concatenate([2 * half_w * right, 2 * half_h * up, forward, corner])
    return BackdropView(file, tuple(float(x) for x in np.round(rows, 6)))


@dataclass(frozen=True)
class CameraView:
    """The camera as POV-Ray's ``camera`` block reads it (templates/camera.pov.j2)."""

    location: tuple[float, float, float]
    look_at: tuple[float, float, float]
    angle: float
    aspect: float                      # width / height: POV-Ray's ``right``


def camera_view(camera, aspect: float) -> CameraView:
    """The still camera or a moving camera's state at one frame, with the image's aspect."""
    return CameraView(camera.location, camera.look_at, camera.angle, aspect)


@dataclass(frozen=True)
class LightView:
    location: tuple[float, float, float]
    color: tuple[float, ...]           # linear rgb times the intensity
    fade_distance: float | None
    fade_power: float


@dataclass(frozen=True)
class BackgroundView:
    color: tuple[float, ...] | None    # POV-Ray's background colour (also what reflections see)
    backdrop: BackdropView | None      # the image rectangle, when still and not a plain colour


@dataclass(frozen=True)
class FloorView:
    height: float
    material: MaterialView


@dataclass(frozen=True)
class PropView:
    """A prop as numbers for scene.inc.j2: the fields of its ``kind``, the others None."""

    kind: str                          # sphere | box | cylinder | plane
    material: MaterialView
    center: tuple[float, float, float] | None = None
    radius: float | None = None
    corner1: tuple[float, float, float] | None = None
    corner2: tuple[float, float, float] | None = None
    base: tuple[float, float, float] | None = None
    cap: tuple[float, float, float] | None = None
    normal: tuple[float, float, float] | None = None
    distance: float | None = None


#: the shape fields of each kind of prop
PROP_FIELDS = {"sphere": ("center", "radius"), "box": ("corner1", "corner2"),
               "cylinder": ("base", "cap", "radius"), "plane": ("normal", "distance")}


def _prop_view(prop) -> PropView:
    """A prop (sphere, box, cylinder, plane) as numbers for scene.inc.j2."""
    return PropView(prop.kind, material_view(prop.material, skin=False),
                    **{name: getattr(prop.shape, name) for name in PROP_FIELDS[prop.kind]})


@dataclass(frozen=True)
class SceneContext:
    """What templates/scene.inc.j2 reads: everything the frames of one storyboard share."""

    TEMPLATE: ClassVar[str] = "scene.inc.j2"
    ambient: tuple[float, float, float]
    max_trace_level: int
    adc_bailout: float
    camera: CameraView | None          # None: the camera moves, each frame has its own
    lights: tuple[LightView, ...]
    background: BackgroundView
    floor: FloorView | None
    props: tuple[PropView, ...]


#: POV-Ray's own adc_bailout (a ray that would add less than one 8-bit level is not traced)
POVRAY_ADC_BAILOUT = 1.0 / 255.0
#: the largest automatic adc_bailout (a ray that would add under 2% is not traced)
ADC_BAILOUT_MAX = 0.02


def adc_bailout(storyboard: Storyboard) -> float:
    """The scene's ``adc_bailout``: ``output.adc_bailout``, or automatic.

    POV-Ray traces a secondary ray only while its weight in the pixel (the
    product of the reflection and filter/transmit amounts along its path) is
    at least ``adc_bailout``.  A balloon's skin seen face-on sends a reflected
    ray of weight r (its ``reflection``) and a transmitted one; inside, every
    further reflection is r times the transmitted weight (r * 0.25 for the
    default skin), and those rays -- the inner walls mirrored in each other --
    are most of the render time and none of the picture.  Automatic:

        adc_bailout = clip(r_min / 2, 1/255, ADC_BAILOUT_MAX)

    with r_min the smallest non-zero reflection of the scene's materials, so
    every reflection seen directly is still traced.  Measured on the default
    storyboard (docs/rendering.md): 0.02 takes 54% of the CPU of 1/255 at
    PSNR 55.7 dB.
    """
    if storyboard.output.adc_bailout is not None:
        return float(storyboard.output.adc_bailout)
    scene = storyboard.scene
    materials = [b.material for b in storyboard.balloons] + [p.material for p in scene.props]
    if scene.floor is not None:
        materials.append(scene.floor.material)
    reflections = [float(m.reflection) for m in materials if m.reflection > 0]
    if not reflections:
        return ADC_BAILOUT_MAX
    return round(min(ADC_BAILOUT_MAX, max(POVRAY_ADC_BAILOUT, 0.5 * min(reflections))), 6)


def scene_include(storyboard: Storyboard) -> str:
    """Text of ``scene.inc``: global settings, camera, lights, background, floor, props."""
    out = storyboard.output
    aspect = out.width / out.height
    lights = tuple(
        LightView(
            location=light.location,
            color=tuple(c * light.intensity for c in scene_color(light.color)),
            fade_distance=light.fade_distance,
            fade_power=2.0 if light.fade_power is None else light.fade_power,
        )
        for light in storyboard.lights
    )
    background = storyboard.background
    still = storyboard.camera.keys is None     # a moving camera is in each frame, with the backdrop
    if background.color is not None:
        backdrop, color = None, scene_color(background.color)
    elif background.text is not None:
        backdrop = backdrop_view(storyboard.camera, aspect) if still else None
        color = scene_color(background.text.paper)
    else:   # an image: beyond the rectangle (in reflections) the image's mean colour
        from ..look.textures import mean_color, open_image
        image = open_image(background.image, background.loc_of("image"),
                           f"{background.path}.image" if background.path else "image")
        backdrop = backdrop_view(storyboard.camera, aspect) if still else None
        color = scene_color(mean_color(image))
    scene = storyboard.scene
    floor = None if scene.floor is None else FloorView(
        scene.floor.height, material_view(scene.floor.material, skin=False))
    return render(SceneContext(
        ambient=(scene.ambient,) * 3,
        max_trace_level=16,
        adc_bailout=adc_bailout(storyboard),
        camera=camera_view(storyboard.camera, aspect) if still else None,
        lights=lights,
        background=BackgroundView(color, backdrop),
        floor=floor,
        props=tuple(_prop_view(p) for p in scene.props),
    ))


#: the finger of a squash, as it looks: matte skin (sRGB)
FINGER_COLOR = (0.87, 0.69, 0.58)


@dataclass(frozen=True)
class FingerView:
    """A squash's finger: a sphere in the world."""

    balloon: str
    centre: tuple[float, float, float]
    radius: float
    color: tuple[float, ...]


def finger_view(balloon_id: str, centre, radius: float) -> FingerView:
    return FingerView(_identifier(balloon_id), tuple(float(c) for c in centre), float(radius),
                      scene_color(FINGER_COLOR))


#: a tether's string: its colour (a white ribbon) and radius (metres; storyboard units are
#: ``scene.dynamics.unit`` metres)
STRING_COLOR = (0.93, 0.92, 0.88)
STRING_RADIUS = 0.0015


@dataclass(frozen=True)
class StringView:
    """A tether's string: a sphere sweep through ``points`` from its anchor to the neck."""

    balloon: str
    points: tuple[tuple[float, float, float], ...]
    radius: float
    color: tuple[float, ...]


def string_view(balloon_id: str, points, unit: float) -> StringView:
    return StringView(_identifier(balloon_id), tuple(tuple(float(c) for c in p) for p in points),
                      STRING_RADIUS / unit, scene_color(STRING_COLOR))


@dataclass(frozen=True)
class FrameContext:
    """What templates/frame.pov.j2 reads: one frame's scene below the shared scene.inc."""

    TEMPLATE: ClassVar[str] = "frame.pov.j2"
    frame: int
    frames: int
    balloons: tuple[BalloonView, ...]
    camera: CameraView | None          # the frame's own camera when it moves (else in scene.inc)
    backdrop: BackdropView | None      # and the background image facing it
    shreds: tuple                      # ShredsView of the balloons burst by this frame
    fingers: tuple[FingerView, ...]
    strings: tuple[StringView, ...] = ()


def frame_text(storyboard: Storyboard, frame: int, balloons, *, shreds=(), fingers=(), strings=()) -> str:
    """Text of ``frame_NNNN.pov``: the balloons' views, the burst balloons' shreds
    (:class:`~povballoon.scene.shreds.ShredsView`), the fingers and strings shown."""
    camera = backdrop = None
    if storyboard.camera.keys is not None:       # the camera moves: this frame's camera (and backdrop)
        from ..storyboard.timeline import camera_at
        out = storyboard.output
        state = camera_at(storyboard, frame)
        camera = camera_view(state, out.width / out.height)
        if storyboard.background.color is None:
            backdrop = backdrop_view(state, out.width / out.height)
    return render(FrameContext(frame=frame, frames=storyboard.output.frames, balloons=tuple(balloons),
                               camera=camera, backdrop=backdrop, shreds=tuple(shreds),
                               fingers=tuple(fingers), strings=tuple(strings)))
