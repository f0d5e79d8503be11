"""The storyboard contract v1, key by key: the one declaration of the storyboard.

Each class declares one mapping of the storyboard and builds one class of
``model.py``; each attribute is one key (see ``fields.py`` for the descriptor
types and for how to add a key).  Defaults are the model's.  The validator,
:func:`schema` (``povballoon schema``) and :func:`reference_markdown` (the
README's reference) all read these declarations.

Resource limits live here, named, so messages can quote them.
"""

from __future__ import annotations

from typing import Any, get_args

import numpy as np

from . import checks
from .fields import (Boolean, Choice, Color, Discriminator, Either, Entries, Exclusive, File, Identifier,
                     ImageFile, Integer, Keys, ListOf, Nullable, Number, OneOrMany, Pair, Requires, Section,
                     String, Tagged, Text, Vector, fmt, index_path, json_schema, key_path,
                     reference_markdown as _reference)
from .actions import TRACKS
from .model import (Axis, Background, Balloon, Camera, CameraKey, Decal, Keyframe, Law, Light, Material, Modelling,
                    Output, Physics, Resolution, Storyboard, TextBackground)
from .model import (Box, Cylinder, Dynamics, Floor, Plane, Prop, Region, Scene, Sphere, SurfaceMaterial,
                    Thinning)
from .yamlloc import YSeq

#: largest image side, and largest image, in pixels
MAX_SIDE = 8192
MAX_PIXELS = 33_554_432
#: most frames in one storyboard
MAX_FRAMES = 100_000
#: mesh resolution: points per ring, rings per balloon, points per balloon
MIN_AROUND, MAX_AROUND = 3, 4096
MIN_ALONG, MAX_ALONG = 2, 4096
MAX_MESH_POINTS = 4_000_000
#: most control points in one keyframe
MAX_SECTION_POINTS = 1024
#: most points of a curved spine, and most camera keys
MAX_SPINE_POINTS = 256
MAX_CAMERA_KEYS = 1024
#: control points of a pinch's round waist
PINCH_POINTS = 8
#: longest free text (titles, decal text, background text)
MAX_TEXT = 10_000
#: largest decal or background image read, in pixels (decoded as RGBA: 128 MiB)
MAX_IMAGE_PIXELS = 33_554_432

LAWS: tuple[str, ...] = get_args(Law)


# --- scene --------------------------------------------------------------------


class OutputKeys(Keys, model=Output):
    """Size, length and speed of the animation."""

    width = Integer("Image width in pixels.", ge=1, le=MAX_SIDE)
    height = Integer("Image height in pixels.", ge=1, le=MAX_SIDE)
    frames = Integer("Number of frames; frames are numbered 1..frames.", ge=1, le=MAX_FRAMES)
    fps = Number("Frames per second of the GIF and MP4 (at least 0.01: a GIF frame lasts "
                 "at most 655 s).", ge=0.01, le=1000)
    antialias = Nullable(Number(gt=0, le=3), "POV-Ray antialiasing threshold (`+A`); smaller is "
                                             "smoother and slower; null for no antialiasing.")
    adc_bailout = Nullable(Number(gt=0, le=1), "POV-Ray `adc_bailout`: a ray whose weight in the pixel "
                           "falls below this is not traced.  null (the default): half the smallest "
                           "non-zero `reflection` in the scene, at most 0.02 and at least 1/255 — it "
                           "drops the skin's reflections seen through the skin, which nobody sees, at "
                           "about half the render time; 0.00392 (1/255) traces what POV-Ray traces "
                           "by default (see docs/rendering.md).")

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.ok("width", "height") and e["width"] * e["height"] > MAX_PIXELS:
            w, h = e["width"], e["height"]
            e.error(None, f"too large: {w} x {h} = {w * h} pixels (limit {MAX_PIXELS})")


class CameraKeyKeys(Keys, model=CameraKey):
    """The camera at one frame of a camera move."""

    frame = Integer("The frame at which the camera stands exactly so; strictly increasing from key to key.",
                    ge=1)
    location = Vector("Where the camera stands.")
    look_at = Vector("The point the camera looks at.")
    angle = Number("Horizontal field of view in degrees.", gt=0, lt=180)
    law = Choice("How the move from this key to the next runs in time, along the same smooth path: "
                 "`linear` (the C2 spline in frame time), `acceleration` (starts slowly from this key), "
                 "`deceleration` (arrives slowly at the next key); a law other than linear trades the "
                 "C2 timing at this key for the ease.", choices=LAWS)

    @classmethod
    def check(cls, e: Entries) -> None:
        _check_look_at(e)


def _check_look_at(e: Entries) -> None:
    if e.ok("location", "look_at") and np.allclose(e["location"], e["look_at"], rtol=0, atol=1e-12):
        e.error("look_at", "must differ from location (expected a point the camera looks towards)")


class CameraKeys(Keys, model=Camera):
    """The camera (POV-Ray coordinates: left-handed, y up): still, or moving through `keys`."""

    rules = (Exclusive((("keys",), ("location", "look_at", "angle")), required=False,
                       expected="a still camera, or keys"),)

    location = Vector("Where the camera stands.")
    look_at = Vector("The point the camera looks at.")
    angle = Number("Horizontal field of view in degrees.", gt=0, lt=180)
    keys = Nullable(ListOf(item=Section(CameraKeyKeys), noun="keys", min_items=1, max_items=MAX_CAMERA_KEYS),
                    "A camera move instead of `location`/`look_at`/`angle`: the camera at given frames. "
                    "Between keys location, look_at and angle follow C2 cubic splines through the keys "
                    "(not-a-knot; two keys: a straight move); at a key frame the camera is exactly the "
                    "key; before the first key and after the last it holds still.")

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.chosen("keys"):
            if e.ok("keys"):
                previous = None
                for i, k in enumerate(e["keys"]):
                    if previous is not None and not k.frame > previous:
                        e.error(None, f"must increase (previous {previous}, got {k.frame})",
                                loc=k.loc_of("frame"), path=key_path(k.path, "frame"))
                    previous = k.frame
            return
        _check_look_at(e)


class LightKeys(Keys, model=Light):
    """A point light."""

    location = Vector("Position of the light.")
    color = Color("Colour of the light.")
    intensity = Number("Brightness: multiplies the colour.", ge=0)
    fade_distance = Nullable(Number(gt=0), "Distance at which the light has its full intensity; "
                                           "null for no attenuation with distance.")
    fade_power = Nullable(Number(gt=0), "How fast the light fades past `fade_distance` "
                                        "(2 is physical); null for no attenuation.")


def _check_glyphs(e: Entries, key: str) -> None:
    """The font (the default CJK font when none is given) must be readable and draw
    every character of ``key``."""
    if e.given(key) and e.ok(key, "font"):
        from .fonts import glyph_problem, load_font
        if e["font"] is not None:
            try:
                load_font(e["font"], 32)
            except OSError as exc:
                e.error("font", f"cannot read font file {e['font'].name!r}: {exc} "
                                "(expected a TTF, OTF or TTC font)")
                return
        problem = glyph_problem(e["font"], e[key], unreadable=False)
        if problem is not None:
            e.error(key, problem)


class TextBackgroundKeys(Keys, model=TextBackground):
    """A text background: the string is drawn as an image (e.g. Chinese captions behind a balloon)."""

    content = Text("The text to draw; line breaks start new lines.", nonempty=True, max_length=MAX_TEXT)
    color = Color("Colour of the characters.")
    paper = Color("Colour of the paper behind them.")
    font = Nullable(File(), "TTF/OTF/TTC font file, relative to the storyboard; "
                            "null for the default CJK font (WenQuanYi Micro Hei).")

    @classmethod
    def check(cls, e: Entries) -> None:
        _check_glyphs(e, "content")


class BackgroundKeys(Keys, model=Background):
    """What is behind the balloons."""

    rules = (Exclusive((("color",), ("image",), ("text",))),)
    color = Color("A plain colour.")
    image = ImageFile("An image file (relative to the storyboard) filling the background.",
                      max_pixels=MAX_IMAGE_PIXELS)
    text = Section(TextBackgroundKeys, "A text drawn as the background image.")


# --- balloons -------------------------------------------------------------------


class AxisKeys(Keys, model=Axis):
    """The line the balloon is swept along: straight (`base`, `direction`) or a curved spine (`points`)."""

    rules = (Exclusive((("points",), ("base", "direction")), required=False,
                       expected="a straight axis, or points"),)

    base = Vector("Where the balloon starts (the neck end); keyframe `at` is measured from here.")
    direction = Vector("Direction from the base towards the top; any length but zero.", nonzero=True)
    points = Nullable(ListOf(item=Vector(), noun="points", min_items=2, max_items=MAX_SPINE_POINTS),
                      "A curved spine instead of `base`/`direction`: a C2 cubic spline through these "
                      "points `[x, y, z]` (not-a-knot); keyframe `at` is the arc length from the first "
                      "point. Section frames are rotation-minimising along it (no spin where the curve "
                      "twists in space); section x starts along world x made perpendicular to the first "
                      "tangent (world z where that is nearly along x), as for a straight axis. The spine "
                      "may run on past the keyframes; past its ends it continues straight.")

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.chosen("points") and e.ok("points"):
            items = e.nodes["points"].items
            for i in range(1, len(e["points"])):
                if np.allclose(e["points"][i], e["points"][i - 1], rtol=0, atol=1e-9):
                    e.error(None, f"coincides with point {i - 1} (expected distinct consecutive points)",
                            loc=items[i].loc, path=index_path(e.key_path("points"), i))


class ResolutionKeys(Keys, model=Resolution):
    """How finely the balloon's surface is divided (the mesh)."""

    around = Integer("Points on each ring around the axis.", ge=MIN_AROUND, le=MAX_AROUND)
    along = Integer("Rings from the base to the top, keyframe rings included.", ge=MIN_ALONG, le=MAX_ALONG)

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.ok("around", "along") and e["around"] * e["along"] > MAX_MESH_POINTS:
            a, b = e["around"], e["along"]
            e.error(None, f"too fine: {a} x {b} = {a * b} points (limit {MAX_MESH_POINTS})")


class KeyframeKeys(Keys, model=Keyframe):
    """A keyframe cross-section: a closed curve through control points, at a distance along the axis."""

    rules = (Exclusive((("pole",), ("points",), ("pinch",), ("svg",)),
                       expected="one of: points, pinch, svg, pole: true",
                       missing="missing required key 'points' (expected points: a list of points, "
                               "pole: true, pinch: RADIUS or svg: FILE)"),
             Requires("scale", "svg", expected="svg: FILE beside it"))

    at = Number("Distance along the axis from its base (on a curved spine: arc length from its first "
                "point); strictly increasing from keyframe to keyframe.")
    points = ListOf("Control points `[x, y]` in the section's plane (x along a fixed direction "
                    "across the axis, y = axis × x); the closed curve passes through them in order. "
                    "Not with `pole`, `pinch` or `svg`.",
                    item=Vector(names=("x", "y")), noun="points", min_items=3,
                    max_items=MAX_SECTION_POINTS, required=False,
                    requirement="required unless `pole`, `pinch` or `svg`")
    pole = Boolean("The section is a point on the axis where the surface closes smoothly; "
                   "only the first or last keyframe.")
    pinch = Nullable(Number(gt=0), "A modelling balloon's twist joint: the section is squeezed nearly "
                                   f"shut to a round waist of this radius ({PINCH_POINTS} control points "
                                   "on a circle, the first along x), so the sections either side "
                                   "become separate lobes. Instead of `points`.")
    svg = Nullable(File(), "An SVG file (relative to the storyboard) whose first closed path "
                           "(path ending in Z, circle, ellipse, rect or polygon; transforms applied) is "
                           "the section: sampled into control points (every corner, and "
                           "12 points per curved segment), centred on its centroid, y flipped "
                           "(SVG's y runs down), scaled by `scale`. Instead of `points`; "
                           "`povballoon import-svg FILE` prints the points.")
    scale = Number("Storyboard units per SVG unit, for `svg`.", gt=0)
    moduli = OneOrMany("Elastic modulus of the skin: one number for the whole section or one per "
                       "control point; lower gives more when puffed.",
                       item=Number(gt=0), noun="moduli", default=1.0)
    thickness = Nullable(OneOrMany(item=Number(gt=0), noun="thicknesses"),
                         "Rest thickness of the rubber here (membrane `physics`): one number or one "
                         "per control point, interpolated like the moduli; null: the balloon's "
                         "`physics.thickness`.  It shows: rubber twice the balloon's thickness looks "
                         "as deep in colour and as clear as two layers (a thick neck is darker), "
                         "and thins by its own stretch.")

    @classmethod
    def check(cls, e: Entries) -> None:
        # which kind of section, and that there is one, is the rules' (above)
        pole, moduli, thickness = e["pole"], e["moduli"], e["thickness"]
        kinds = [k for k in ("points", "pinch", "svg") if e.chosen(k)]
        if pole is True and isinstance(thickness, tuple) and len(thickness) != 1:
            e.error("thickness", f"wrong length: got {len(thickness)} thicknesses for a pole "
                                 "(expected one number)")
        if kinds and kinds[0] in ("pinch", "svg") and isinstance(thickness, tuple) and len(thickness) != 1:
            e.error("thickness", f"wrong length: got {len(thickness)} thicknesses for a {kinds[0]} section "
                                 "(expected one number)")
        if pole is False and e.given("points") and e.ok("points") and isinstance(thickness, tuple) \
                and len(thickness) != len(e["points"]):
            e.error("thickness", f"wrong length: got {len(thickness)} thicknesses for "
                                 f"{len(e['points'])} points (expected one per point, or a single number)")
        if pole is True:
            if isinstance(moduli, tuple) and len(moduli) != 1:
                e.error("moduli", f"wrong length: got {len(moduli)} moduli for a pole (expected one number)")
        elif pole is False and kinds:
            if kinds[0] != "points":
                if isinstance(moduli, tuple) and len(moduli) != 1:
                    e.error("moduli", f"wrong length: got {len(moduli)} moduli for a {kinds[0]} "
                                      "section (expected a single number)")
                if kinds[0] == "svg" and e.ok("svg", "scale") and len(kinds) == 1:
                    points = _svg_points(e)
                    if points is not None:
                        for _, message in checks.section_problems(points):
                            e.error("svg", f"its first closed path: {message}")
            elif e.ok("points"):
                points = e["points"]
                if isinstance(moduli, tuple) and len(moduli) != len(points):
                    e.error("moduli", f"wrong length: got {len(moduli)} moduli for {len(points)} points "
                                      "(expected one per point, or a single number)")
                items = e.nodes["points"].items
                for index, message in checks.section_problems(np.array(points, dtype=float)):
                    if index is None:
                        e.error("points", message)
                    else:
                        e.error(None, message, loc=items[index].loc,
                                path=index_path(e.key_path("points"), index))

    @classmethod
    def build(cls, e: Entries) -> dict[str, Any]:
        if e["pole"]:
            points = None
        elif e["pinch"] is not None:
            angle = 2.0 * np.pi * np.arange(PINCH_POINTS) / PINCH_POINTS
            points = _frozen(e["pinch"] * np.column_stack([np.cos(angle), np.sin(angle)]))
        elif e["svg"] is not None:
            points = _frozen(_svg_points(e))
        else:
            points = _frozen(np.array(e["points"], dtype=float).reshape(-1, 2))
        k = 1 if points is None else len(points)
        moduli = np.broadcast_to(np.asarray(e["moduli"], dtype=float), (k,))
        thickness = None if e["thickness"] is None else \
            _frozen(np.broadcast_to(np.asarray(e["thickness"], dtype=float), (k,)))
        return {"at": e["at"], "points": points, "moduli": _frozen(moduli), "pole": e["pole"],
                "pinch": e["pinch"], "svg": e["svg"], "scale": e["scale"], "thickness": thickness}


def _svg_points(e: Entries) -> np.ndarray | None:
    """The control points of a keyframe's ``svg`` (read once per keyframe); None after reporting."""
    from .svg import SvgError, svg_section

    cache = e.values.setdefault("_svg", {})
    if "points" not in cache:
        try:
            cache["points"] = svg_section(e["svg"], e["scale"], max_points=MAX_SECTION_POINTS)
        except SvgError as exc:
            e.error("svg", str(exc))
            cache["points"] = None
    return cache["points"]


def _spine_length(e: Entries) -> float | None:
    """Arc length of the balloon's curved spine, or None (straight, or not valid)."""
    if not (e.given("axis") and e.ok("axis")) or e["axis"].points is None:
        return None
    from ..geometry.sweep import spine_of
    return spine_of(e["axis"]).length


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64)                     # own, contiguous copy
    a.flags.writeable = False
    return a


class MaterialKeys(Keys, model=Material):
    """How the skin looks (POV-Ray pigment, finish and interior); puffing lightens and clears it."""

    color = Color("Colour of the skin at rest.")
    filter = Number("Transparency tinted by the colour, like coloured rubber.", ge=0, le=1)
    transmit = Number("Transparency not tinted by the colour.", ge=0, le=1)
    phong = Number("Strength of the Phong highlight.", ge=0, le=1)
    phong_size = Number("Tightness of the Phong highlight: larger is smaller and sharper.", gt=0)
    specular = Number("Strength of the specular highlight.", ge=0, le=1)
    roughness = Number("Spread of the specular highlight: smaller is sharper.", gt=0, le=1)
    reflection = Number("How much of the scene the skin mirrors.", ge=0, le=1)
    ior = Number("Index of refraction of the air inside (1 bends no light).", gt=0, le=4)

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.ok("filter", "transmit") and e["filter"] + e["transmit"] > 1:
            key = "transmit" if e.given("transmit") else "filter"
            e.error(key, f"filter + transmit must be <= 1 (got {fmt(e['filter'])} + {fmt(e['transmit'])})")


class DecalKeys(Keys, model=Decal):
    """A text or an image printed on the skin; it stretches with the skin.  Placed by
    `facing` (centred where the skin faces that way, upright, reading left to right from
    outside, whatever the order of the sections' points), or in the box `u` x `v` of the
    skin's texture coordinates."""

    rules = (Exclusive((("text",), ("image",))),
             Exclusive((("facing",), ("u", "v")), required=False,
                       expected="a print placed by facing, or a u x v box"),
             Requires("size", "facing", expected="facing: camera or facing: [x, y, z] beside it"),
             Requires("rotate", "facing", expected="facing: camera or facing: [x, y, z] beside it"))
    text = Text("Text to print, e.g. 生日快樂, drawn with `font`; line breaks start new lines "
                "(with `facing` the lines are as written; in a `u` x `v` box they are wrapped "
                "to fill it, never to one character per line).",
                nonempty=True, max_length=MAX_TEXT)
    image = ImageFile("Image file to print, relative to the storyboard.", max_pixels=MAX_IMAGE_PIXELS)
    color = Color("Colour of the text.")
    font = Nullable(File(), "TTF/OTF/TTC font file for `text`; null for the default CJK font.")
    u = Pair("Span around the balloon (instead of `facing`): 0..1 from the first control point, "
             "turning about the axis from section x toward section y (y = axis × x) whatever "
             "order the points are drawn in — seen from outside with the top up, u grows to "
             "the left; the picture is laid so that it reads left to right from outside.",
             item=Number(ge=0, le=1), names=("u0", "u1"), order="<")
    v = Pair("Span along the balloon (instead of `facing`): 0 at the base end, 1 at the top "
             "(by arc length along the skin).",
             item=Number(ge=0, le=1), names=("v0", "v1"), order="<")
    facing = Nullable(Either(Choice(choices=("camera",)), Vector(nonzero=True)),
                      "Where the print goes (instead of `u`/`v`): `camera` — centred on the point "
                      "of the rest skin that looks most squarely at the camera (its location at "
                      "frame 1) — or a direction [x, y, z] — centred where the skin's outward "
                      "normal points most nearly that way (the middle of such points where many "
                      "do, as along a straight tube).  Upright to the world's up (+y) as seen "
                      "from there, reading left to right from outside; laid onto the skin as "
                      "paper smoothed onto it from the centre, and stretching with the skin "
                      "afterwards.")
    size = Nullable(Number(gt=0), "With `facing`: the print's width on the rest skin (storyboard "
                                  "units), its height following the text's or image's aspect; null: "
                                  "half the balloon's width across the print.")
    rotate = Number("With `facing`: degrees the print is turned, counter-clockwise as seen from "
                    "outside.", ge=-360, le=360)

    @classmethod
    def check(cls, e: Entries) -> None:
        _check_glyphs(e, "text")


class ThinningKeys(Keys, model=Thinning):
    """How the skin pales and clears as it stretches, and with the view (Kay–Greenberg, t = T^d)."""

    strength = Number("How much stretching thins the skin: its thickness is (1 / (λ1 λ2))^strength "
                      "(λ1 λ2: current over rest area); thin skin is lighter and more transparent. "
                      "0 never thins, 1 is rubber.", ge=0, le=4)
    levels = Integer("Thickness levels the skin is drawn with (textures of the mesh2 texture_list).",
                     ge=1, le=256)
    silhouette = Number("View dependence: light crosses the skin along thickness / cos(θ)^silhouette, "
                        "so it is clearest face-on and opaque at the rim; 0 turns it off.", ge=0, le=4)
    blend = Boolean("Blend the textures of a face's three corners (faces across a level boundary "
                    "cost about three times as much to render); false (the default): each face "
                    "wears the texture of its corners' mean level, which looks the same at 24 "
                    "levels (PSNR 60 dB, see docs/rendering.md) for 61% of the render time.")


class RegionKeys(Keys, model=Region):
    """A part of the skin painted its own colour: a stripe or rectangle in uv, or a polygon."""

    rules = (Exclusive((("u", "v"), ("polygon",)), expected="a polygon, or a u x v rectangle",
                       missing="missing 'u', 'v' or 'polygon' (expected where the region lies)"),)

    color = Color("Colour of the region.")
    filter = Nullable(Number(ge=0, le=1), "Filter transparency of the region; null for the balloon's.")
    transmit = Nullable(Number(ge=0, le=1), "Transmit transparency of the region; null for the balloon's.")
    u = Nullable(Pair(item=Number(ge=0, le=1), names=("u0", "u1")),
                 "Span around the balloon (0..1 from the first control point); u0 > u1 wraps across "
                 "u = 0; null for all the way round.")
    v = Nullable(Pair(item=Number(ge=0, le=1), names=("v0", "v1"), order="<"),
                 "Span along the balloon (0 at the base, 1 at the top); null for base to top.")
    polygon = Nullable(ListOf(item=Vector(item=Number(ge=0, le=1), names=("u", "v")), noun="corners",
                              min_items=3, max_items=MAX_SECTION_POINTS),
                       "Corners [u, v] of a polygon in uv, instead of `u` and `v`.")



class PhysicsKeys(Keys, model=Physics):
    """Membrane physics: the skin is a thin incompressible rubber membrane around the gas, its
    rest (stress-free) shape the swept keyframes; an `inflate` track sets the gas volume and the
    pressure comes out of the equilibrium (instead of the thesis' atan puff)."""

    rules = (Requires("alpha", "model", "mooney-rivlin"), Requires("jm", "model", "gent"))

    model = Choice("The rubber law: `neo-hookean`, `mooney-rivlin` (with `alpha`) or `gent` "
                   "(with `jm`).", choices=("neo-hookean", "mooney-rivlin", "gent"))
    shear_modulus = Number("Initial shear modulus of the rubber; pressures are reported in its units.",
                           gt=0)
    thickness = Number("Rest thickness of the rubber in storyboard length units (a keyframe's "
                       "`thickness` overrides it there).", gt=0)
    alpha = Number("Mooney-Rivlin only: the ratio C2/C1 (0 is neo-Hookean; larger stiffens at "
                   "large stretch).", ge=0, le=100)
    jm = Number("Gent only: the limiting value of I1 - 3, where the chains lock (smaller locks "
                "sooner).", gt=0, le=1e6)
    density = Number("Under `scene.dynamics`: the rubber's density, kg/m^3 (the skin's mass is "
                     "density x thickness x area).", gt=0, le=1e5)
    damping = Number("Under `scene.dynamics`: the rubber's own damping, as the share of critical "
                     "damping of a skin wobble at 10 Hz (a viscous rubber: a wobble at f Hz gets "
                     "damping x f / 10, so ripples die out fast, while the swing of the whole "
                     "balloon, which does not strain the rubber, only the air damps); 0 = none.",
                     ge=0, le=10)
    drag = Number("Under `scene.dynamics`: the drag coefficient C_d; the air pulls back with "
                  "1/2 air_density C_d A |v| v, A the area the skin turns to its motion.", ge=0, le=10)
    gas = Choice("Under `scene.dynamics`: the gas inside: `air` (1.204 kg/m^3 at 101325 Pa, 20 C) "
                 "or `helium` (0.1664 kg/m^3), denser as it is compressed.", choices=("air", "helium"))
    gamma = Nullable(Number(ge=1, le=2),
                     "Under `scene.dynamics`: the exponent of the sealed gas, p V^gamma = const after "
                     "its `release`; null: 1.4 for air, 1.66 for helium; 1 = isothermal.")


class ModellingKeys(Keys, model=Modelling):
    """A modelling balloon (a "260" is 0.05 x 1.5 in metres), instead of `keyframes`: a long
    latex tube with a rolled neck at the base and a nipple at the far end, inflated from the neck
    by `inflate` tracks (the blown part grows along it, the rest stays a tail) and twisted into
    bubbles (`bubble`) that `lock` tracks twist together. Its rest tube is the nominal size
    divided by the stretches of a bulge running along a tube of the default rubber (gent, jm 50:
    4.086 around, 2.890 along): a 260 is a rest tube 12.2 mm across and 51.9 cm long, with
    rubber 3 times the wall's at the neck (docs/twisting.md). Needs `physics`."""

    length = Number("Nominal inflated length: the length of the balloon blown all the way.", gt=0)
    diameter = Number("Nominal inflated diameter.", gt=0)

    @classmethod
    def check(cls, e: Entries) -> None:
        from ..geometry.modelling import min_length
        if e.ok("length", "diameter") and e["length"] < min_length(e["diameter"]):
            e.error("length", f"too short for a modelling balloon {fmt(e['diameter'])} across: "
                              f"{fmt(e['length'])} (expected at least {min_length(e['diameter']):.4g}, room "
                              "for its neck, the first bubble and the nipple)")


def modelling_keyframes(modelling: Modelling, thickness: float, path: str) -> tuple[Keyframe, ...]:
    """The keyframes of a modelling balloon's rest tube (``geometry/modelling.py``): circles of
    PINCH_POINTS control points, the rubber's thickness the wall's ``thickness`` times the
    section's share."""
    from ..geometry.modelling import tube_sections

    angle = 2.0 * np.pi * np.arange(PINCH_POINTS) / PINCH_POINTS
    circle = np.column_stack([np.cos(angle), np.sin(angle)])
    out = []
    for i, section in enumerate(tube_sections(modelling.length, modelling.diameter)):
        pole = section.radius is None
        k = 1 if pole else PINCH_POINTS
        out.append(Keyframe(at=section.at, points=None if pole else _frozen(section.radius * circle),
                            moduli=_frozen(np.ones(k)), pole=pole,
                            thickness=_frozen(np.full(k, section.thickness * thickness)),
                            path=index_path(key_path(path, "modelling"), i), loc=modelling.loc))
    return tuple(out)


class BalloonKeys(Keys, model=Balloon):
    """A balloon: cross-sections swept along an axis (`keyframes`), or a modelling balloon
    (`modelling`), with its skin."""

    rules = (Exclusive((("modelling",), ("keyframes",)), expected="keyframes, or modelling",
                       missing="missing required key 'keyframes' (expected keyframes: a list of keyframes)"),
             Requires("modelling", "physics", expected="physics: beside it, the modelling balloon's rubber "
                                                       "(e.g. {model: gent, shear_modulus: 1.0, "
                                                       "thickness: 0.0004, jm: 50})"))

    id = Identifier("Name of the balloon, used by the timeline's tracks.", max_length=64)
    axis = Section(AxisKeys, "The sweep axis: a straight line, or a curved spine through points.")
    resolution = Section(ResolutionKeys, "Mesh resolution.")
    keyframes = ListOf("Cross-sections ordered from the base to the top (or `modelling`).",
                       item=Section(KeyframeKeys), noun="keyframes", min_items=2,
                       requirement="required unless `modelling`")
    material = Section(MaterialKeys, "The skin's appearance.")
    decal = Section(DecalKeys, "A text or image printed on the skin.")
    burst_stretch = Nullable(Number(gt=1), "Burst when the local linear stretch of the skin (current "
                                           "over rest length) exceeds this; null: only a burst track "
                                           "bursts it.  Under membrane `physics` the stretch is the "
                                           "largest principal stretch of any element (the report's "
                                           "max_stretch).")
    thinning = Section(ThinningKeys, "How the skin pales and clears as it stretches.")
    regions = ListOf("Parts of the skin with their own colour (later regions paint over earlier ones).",
                     item=Section(RegionKeys), noun="regions")
    physics = Nullable(Section(PhysicsKeys), "Membrane physics (blown by `inflate` tracks); null: the "
                                             "thesis' atan law (`puff`).")
    modelling = Nullable(Section(ModellingKeys), "A modelling balloon instead of `keyframes` (its rest "
                                                 "tube is swept from its size; `axis` places it, the neck "
                                                 "at the base). Needs `physics`; `resolution` defaults "
                                                 "to 16 points around and rings about square when blown.")

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.chosen("modelling"):
            _check_modelling(e)
            return
        # Read each keyframe's own keys, so that an error elsewhere in a keyframe
        # does not hide a misplaced one.
        node = e.nodes.get("keyframes")
        if not isinstance(node, YSeq):
            return
        n = len(node.items)
        path = e.key_path("keyframes")
        previous = None
        length = _spine_length(e)
        for i in range(n):
            kf = index_path(path, i)
            at, pole = e.ctx.value(kf, "at"), e.ctx.value(kf, "pole")
            if at is not None:
                if previous is not None and not at > previous:
                    e.error(None, f"must increase (previous {fmt(previous)}, got {fmt(at)})",
                            loc=e.ctx.entries[kf].loc("at"), path=key_path(kf, "at"))
                elif length is not None and not -1e-9 <= at <= length * (1 + 1e-9):
                    e.error(None, f"off the spine: {fmt(at)} (expected an arc length within "
                                  f"[0, {length:.6g}], the length of axis.points)",
                            loc=e.ctx.entries[kf].loc("at"), path=key_path(kf, "at"))
                previous = at
            if pole and 0 < i < n - 1:
                e.error(None, "only the first or last keyframe can be a pole",
                        loc=e.ctx.entries[kf].loc("pole"), path=key_path(kf, "pole"))
        poles = [e.ctx.value(index_path(path, i), "pole") for i in range(n)]
        if n >= 2 and all(p is True for p in poles):
            e.error("keyframes", "only poles (expected at least one keyframe with points)")
        along = e.ctx.value(e.key_path("resolution"), "along")
        if along is not None and along < n:
            e.error(None, f"must be >= {n}, the number of keyframes (got {along})",
                    loc=e.ctx.entries[e.key_path("resolution")].loc("along")
                    if e.given("resolution") else e.node.loc,
                    path=key_path(e.key_path("resolution"), "along"))

    @classmethod
    def build(cls, e: Entries) -> dict[str, Any]:
        kwargs = super().build(e)
        if e["modelling"] is not None and e["physics"] is not None:
            kwargs["keyframes"] = modelling_keyframes(e["modelling"], e["physics"].thickness, e.path)
            kwargs["resolution"] = _modelling_resolution(e)
        return kwargs


def _check_modelling(e: Entries) -> None:
    """A modelling balloon: a straight axis, a resolution its sections fit in."""
    if e.given("axis") and e.ok("axis") and e["axis"].points is not None:
        e.error("axis", "a modelling balloon lies along a straight axis (expected base and direction: "
                        "the twists and locks bend it)")
    if e.ok("modelling", "resolution") and e.given("resolution") and e["modelling"] is not None:
        from ..geometry.modelling import tube_sections
        sections = len(tube_sections(e["modelling"].length, e["modelling"].diameter))
        along = _modelling_resolution(e).along
        if along < sections:
            e.error(None, f"must be >= {sections}, the sections of the modelling balloon's tube (got {along})",
                    loc=e.ctx.entries[e.key_path("resolution")].loc("along"),
                    path=key_path(e.key_path("resolution"), "along"))


def _modelling_resolution(e: Entries) -> Resolution:
    """A modelling balloon's resolution: as written, else 16 around and rings about square blown."""
    from ..geometry.modelling import AROUND, tube_resolution
    written = e.ctx.entries.get(e.key_path("resolution"))
    res = e["resolution"]
    around = res.around if written is not None and written.given("around") else AROUND
    along = res.along if written is not None and written.given("along") else \
        tube_resolution(e["modelling"].length, e["modelling"].diameter, around)
    return Resolution(around=around, along=along, path=res.path, loc=res.loc, key_locs=res.key_locs)


# --- timeline -------------------------------------------------------------------


# Each action's keys are declared with the action (storyboard/actions/, one module each).



# --- scene: floor and props ------------------------------------------------------


class SurfaceMaterialKeys(MaterialKeys, model=SurfaceMaterial):
    """How a prop or the floor looks: the balloon's material keys, with matte defaults."""


class SphereKeys(Keys, model=Sphere):
    """A sphere."""

    center = Vector("Centre of the sphere.")
    radius = Number("Radius of the sphere.", gt=0)


class BoxKeys(Keys, model=Box):
    """A box with faces parallel to the axes."""

    corner1 = Vector("One corner of the box.")
    corner2 = Vector("The opposite corner.")


class CylinderKeys(Keys, model=Cylinder):
    """A closed cylinder."""

    base = Vector("Centre of one end.")
    cap = Vector("Centre of the other end.")
    radius = Number("Radius of the cylinder.", gt=0)

    @classmethod
    def check(cls, e: Entries) -> None:
        if e.ok("base", "cap") and np.allclose(e["base"], e["cap"], rtol=0, atol=1e-12):
            e.error("cap", "must differ from base (expected the other end of the cylinder)")


class PlaneKeys(Keys, model=Plane):
    """An infinite plane."""

    normal = Vector("Direction the plane faces.", nonzero=True)
    distance = Number("Distance of the plane from the origin along its normal.")


class PropKeys(Keys, model=Prop):
    """A simple object in the scene."""

    rules = (Exclusive((("sphere",), ("box",), ("cylinder",), ("plane",))),)
    sphere = Section(SphereKeys, "A sphere.")
    box = Section(BoxKeys, "A box.")
    cylinder = Section(CylinderKeys, "A cylinder.")
    plane = Section(PlaneKeys, "A plane.")
    material = Section(SurfaceMaterialKeys, "How it looks.")


class FloorKeys(Keys, model=Floor):
    """A floor: a horizontal plane the balloons cast their shadows on."""

    height = Number("Height (y) of the floor.")
    material = Section(SurfaceMaterialKeys, "How the floor looks.")


class DynamicsKeys(Keys, model=Dynamics):
    """The scene moves in real time: every balloon with `physics` has mass and is moved by
    gravity, its gas, the air and its contacts; the floor, plane props and every other
    balloon are obstacles, and no skin ever passes through another skin or itself. Shear
    moduli and pressures are in Pa."""

    gravity = Vector("Gravity, m/s^2, in storyboard axes (y is up).")
    unit = Number("Metres per storyboard length unit.", gt=0, le=1e3)
    air_density = Number("Density of the air, kg/m^3 (0 = vacuum: no buoyancy, no drag).", ge=0, le=1e3)
    air_pressure = Number("Pressure of the air outside the balloons, Pa.", gt=0, le=1e8)


class SceneKeys(Keys, model=Scene):
    """What surrounds the balloons."""

    ambient = Number("Ambient light: the fraction of light that reaches everything (shadows are "
                     "never darker than this).", ge=0, le=1)
    floor = Nullable(Section(FloorKeys), "A floor; null for none.")
    props = ListOf("Simple objects: spheres, boxes, cylinders, planes.", item=Section(PropKeys),
                   noun="props")
    dynamics = Nullable(Section(DynamicsKeys), "Time: balloons with `physics` fall, float, bounce, "
                                               "swing on strings and collide; null: nothing moves by itself.")


# --- the storyboard ---------------------------------------------------------------


class StoryboardKeys(Keys, model=Storyboard):
    """A povballoon storyboard (contract v1): the scene, the balloons and the timeline."""

    extra_fields = ("source",)
    version = Integer("Storyboard format version.", one_of=(1,))
    title = String("Free text, e.g. 紅氣球.", max_length=MAX_TEXT)
    output = Section(OutputKeys, "Image size, length and frame rate.")
    camera = Section(CameraKeys, "The camera.")
    lights = ListOf("Point lights.", item=Section(LightKeys), noun="lights")
    background = Section(BackgroundKeys, "Exactly one of a colour, an image or a text.")
    scene = Section(SceneKeys, "Ambient light, a floor and props.")
    balloons = ListOf("The balloons of the scene.", item=Section(BalloonKeys), noun="balloons", min_items=1)
    timeline = ListOf("Tracks: what happens to which balloon over which frames. Tracks of the same "
                      "action on the same balloon must not overlap; one burst per balloon; a join "
                      "overlaps no inflate, fill, burst or other join of its balloons.",
                      item=Tagged(by="action", variants=TRACKS), noun="tracks")

    @classmethod
    def check(cls, e: Entries) -> None:
        checks.check_storyboard(e)

    @classmethod
    def build(cls, e: Entries) -> dict[str, Any]:
        return {**super().build(e), "source": e.ctx.source}


SCHEMA_ID = "https://povballoon.example/schema/storyboard-v1.json"


def schema() -> dict:
    """The JSON Schema (draft 2020-12) of a storyboard, for editors (``povballoon schema``)."""
    return json_schema(StoryboardKeys, title="povballoon storyboard v1", schema_id=SCHEMA_ID)


def reference_markdown() -> str:
    """The key-by-key storyboard reference in Markdown (included in the README)."""
    head = ("<!-- generated from povballoon/storyboard/keys.py by "
            "povballoon.storyboard.reference_markdown(); do not edit by hand -->\n\n")
    limits = (f"Limits: images up to {MAX_SIDE} x {MAX_SIDE} and {MAX_PIXELS} pixels; up to "
              f"{MAX_FRAMES} frames; `resolution.around` in [{MIN_AROUND}, {MAX_AROUND}], `along` in "
              f"[{MIN_ALONG}, {MAX_ALONG}], around x along up to {MAX_MESH_POINTS} points; up to "
              f"{MAX_SECTION_POINTS} control points per keyframe.\n\n")
    return head + limits + _reference(StoryboardKeys)
