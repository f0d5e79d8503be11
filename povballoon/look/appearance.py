"""Appearance stage: how the skin looks where it is thick, thin, or seen edge-on.

A deformed skin (and its rest shape) in; a small palette of textures and, for
every face corner, which texture it wears, out.  The emitter writes these as a
``mesh2`` ``texture_list`` with texture indices per face (or, with
``thinning.blend``, per corner, which POV-Ray blends across each triangle).

The one law behind it is the thesis' Kay–Greenberg transparency (3.3.1)

    t = T^d                                   (thesis: t = T^d)

with T the transparency of unit thickness and d the thickness of rubber the
light crosses.  Two things set d:

* **Thinning.** Rubber is incompressible, so stretched by principal stretches
  λ1 and λ2, its thickness falls to h = 1 / (λ1 λ2) of the rest thickness
  (λ1 λ2 is the ratio of current to rest area, :func:`areal_stretch`).  With
  ``strength`` s the thickness used is h^s (s = 0: never thins; 1: as rubber).
* **View.** Seen at angle θ from its normal, a skin of thickness h is crossed
  along h / cos θ: clearest face-on, opaque at the silhouette (the thesis: "the
  centre we look at squarely is the most transparent; the larger the angle to
  the viewer, the more opaque").  ``silhouette`` k makes that h / cos^k θ
  (0: no view dependence).  POV-Ray's ``aoi`` pattern gives θ per ray
  (value 1 − θ/π: 1 face-on, 0.5 edge-on, below 0.5 for the inside of the far
  wall, which is mirrored), so the palette entries are aoi pigment_maps.

So per texture, with the material's colour c, filter f and transmit τ (each at
rest thickness, face-on):

    colour  = c^h                  (in linear light: thin rubber pales)
    filter  = f^(h / cos^k θ)      transmit = τ^(h / cos^k θ)

A printed decal's ink thins with the skin too: its opacity is
1 − (1 − INK_OPACITY)^h (the same law for the ink film), so the print fades
into the (paler) skin as it stretches.

Under membrane physics the rubber may be thicker in places at rest (a
keyframe's ``thickness``: a neck, a thick band): there the rest h is H0 / H,
with H the balloon's own ``physics.thickness`` (the thickness its material
describes), so a neck four times as thick starts four times as deep in colour
and filter (darker, less clear, as a real balloon's neck), and thins by its own
stretch: h = (H0 / H) / (λ1 λ2)^s.  Levels above 1 (up to H_MAX) are spaced
geometrically, by the factor 1 + step of the thin levels' spacing.

Per-vertex thickness is quantised to ``levels`` values of h, evenly spaced in
[H_MIN, 1] (and the thicker levels above), and only the levels a frame uses are emitted, so the .pov stays
small.  A face whose three corners share a texture is emitted with one index;
only faces across a level boundary get three, which POV-Ray blends across the
face -- evaluating each of the three textures, secondary rays included, so
such faces cost about three times as much.  By default (``blend: false``)
every face wears the texture of its corners' mean level instead: at 24 levels
the steps between levels stay within a grey level or two (PSNR 60 dB against
the blended picture) and the default storyboard renders in 61% of the CPU
(docs/rendering.md).  Per-region colours (stripes and polygons in uv) are per face: a
face takes the last region containing its uv centroid.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..geometry.surface import Surface, TriMesh, grid_faces, vertex_areas
from .color import scene_color

#: thinnest skin the palette represents (a tenth of the rest thickness)
H_MIN = 0.1
#: thickest skin the palette represents (rubber 8 times the balloon's own thickness at rest)
H_MAX = 8.0
#: default number of thickness levels in a balloon's palette
DEFAULT_LEVELS = 24
#: opacity of printed ink at rest thickness (at thickness h: 1 - (1 - this)^h)
INK_OPACITY = 0.97
#: viewing angles (degrees from the normal) sampled by the aoi pigment_map;
#: denser toward the silhouette, where the transparency changes fastest
VIEW_ANGLES = (0.0, 25.0, 45.0, 60.0, 70.0, 78.0, 84.0, 90.0)
#: cos θ never below this in h / cos θ (the path through a grazing skin is long, not infinite)
MIN_COS = 0.05
#: filter + transmit never above this (a skin always shows a little)
MAX_CLEAR = 0.98
#: colour channels never below this before c^h (so even black rubber pales a little)
MIN_CHANNEL = 0.002


@dataclass(frozen=True)
class ThinningParams:
    """How the skin's look follows its stretch (a balloon's storyboard ``thinning``)."""

    strength: float = 1.0       # exponent on 1/(λ1 λ2); 0 = never thins
    levels: int = DEFAULT_LEVELS
    silhouette: float = 1.0     # exponent k on 1/cos θ; 0 = no view dependence
    blend: bool = False         # True: per-vertex textures blended across faces; False: one per face


def thinning_of(balloon) -> ThinningParams:
    """A balloon's thinning parameters (its storyboard ``thinning``)."""
    t = balloon.thinning
    return ThinningParams(float(t.strength), int(t.levels), float(t.silhouette), bool(t.blend))


# --- stretch and thickness -----------------------------------------------------


def skin_areas(surface: Surface) -> np.ndarray:
    """:func:`~povballoon.geometry.surface.vertex_areas` of a skin: (R*A + 2,) float."""
    return vertex_areas(surface.vertices, grid_faces(surface.n_rings, surface.n_around))


def areal_stretch(rest: Surface, current: Surface, rest_areas: np.ndarray | None = None) -> np.ndarray:
    """λ1 λ2 at every vertex: current over rest area of its fan of faces, (R*A + 2,) float.

    The product of the two principal stretches is the determinant of the
    skin's deformation gradient, i.e. the ratio of areas; measured on the
    faces it stays right under shear (a twist turns rings rigidly and shears
    the meridians, stretching no area), where the product of the stretches
    along the grid lines (``deform.stretch.principal_stretches``, the right
    measure for bursting) would overstate the thinning.  ``rest_areas``:
    :func:`skin_areas` of ``rest``, if already known (it is the same every frame).
    """
    if rest_areas is None:
        rest_areas = skin_areas(rest)
    return skin_areas(current) / np.maximum(rest_areas, 1e-300)


def skin_thickness(rest: Surface, current: Surface, strength: float = 1.0,
                   rest_areas: np.ndarray | None = None, rest_thickness: np.ndarray | None = None) -> np.ndarray:
    """Relative thickness at every vertex, in [H_MIN, H_MAX]: (R*A + 2,) float.

    h = t0 / (λ1 λ2)^strength (incompressible rubber), t0 the rest thickness over
    the material's (``rest_thickness``, (R*A + 2,); None: 1 everywhere, and h is
    in [H_MIN, 1]).  Slack skin (λ1 λ2 < 1, as in a deflated balloon) keeps its
    rest look: h is at most t0.
    """
    t0 = 1.0 if rest_thickness is None else np.asarray(rest_thickness, dtype=np.float64)
    if strength == 0.0 or current is rest:
        return np.clip(np.broadcast_to(t0, (len(rest.vertices),)), H_MIN, H_MAX).astype(np.float64)
    h = 1.0 / np.maximum(areal_stretch(rest, current, rest_areas), 1e-12)
    return np.clip(t0 * np.minimum(h, 1.0) ** strength, H_MIN, H_MAX)


def quantise(h: np.ndarray, levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Thickness levels: (level index per value (n,) int, h of each level (levels,) float).

    Level 0 is the rest thickness h = 1, level ``levels - 1`` is H_MIN.  Skin thicker
    than 1 (a membrane's thick neck) takes levels of h = (1 + step)^j, j = 1..J, as many
    as the thickest value needs, put first (so h still falls as the level rises, and a
    face's mean level stays between its corners'): then level J is h = 1.  None are
    added when no h is above 1.
    """
    levels = max(int(levels), 1)
    if levels == 1:
        return np.zeros(len(h), dtype=np.int64), np.ones(1)
    step = (1.0 - H_MIN) / (levels - 1)
    k = np.rint((1.0 - np.clip(h, H_MIN, 1.0)) / step).astype(np.int64)
    h_of_level = 1.0 - step * np.arange(levels)
    j = np.rint(np.log(np.clip(h, 1.0, H_MAX)) / np.log1p(step)).astype(np.int64)
    thickest = int(j.max(initial=0))
    if thickest > 0:
        k = np.where(j > 0, thickest - j, thickest + k)
        h_of_level = np.concatenate([(1.0 + step) ** np.arange(thickest, 0, -1), h_of_level])
    return k, h_of_level


# --- regions -------------------------------------------------------------------


def _in_range(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """x in [lo, hi]; a range with lo > hi wraps around (for u across the seam)."""
    if lo <= hi:
        return (x >= lo) & (x <= hi)
    return (x >= lo) | (x <= hi)


def _in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule, vectorised over points: (k, 2) points, (p, 2) polygon -> (k,) bool."""
    x, y = points[:, 0][:, None], points[:, 1][:, None]
    x0, y0 = polygon[:, 0][None], polygon[:, 1][None]
    x1, y1 = np.roll(polygon[:, 0], -1)[None], np.roll(polygon[:, 1], -1)[None]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (crosses & (x < x_at)).sum(axis=1) % 2 == 1


def region_mask(region, uv: np.ndarray) -> np.ndarray:
    """Which uv points (k, 2) lie in ``region`` (a rectangle ``u`` x ``v`` or a ``polygon``)."""
    polygon = getattr(region, "polygon", None)
    if polygon is not None:
        return _in_polygon(uv, np.asarray(polygon, dtype=np.float64))
    inside = np.ones(len(uv), dtype=bool)
    if region.u is not None:
        inside &= _in_range(uv[:, 0], *region.u)
    if region.v is not None:
        inside &= _in_range(uv[:, 1], *region.v)
    return inside


def face_regions(regions, mesh: TriMesh) -> np.ndarray:
    """Region of every face: (m,) int, 0 = the balloon's own material, i = regions[i-1].

    A face takes the last region that contains its uv centroid (later regions
    paint over earlier ones).
    """
    out = np.zeros(len(mesh.faces), dtype=np.int64)
    if not regions:
        return out
    centroid = mesh.uv[mesh.uv_faces].mean(axis=1)                      # (m, 2)
    for i, region in enumerate(regions, start=1):
        out[region_mask(region, centroid)] = i
    return out


# --- pigments -------------------------------------------------------------------


def _aoi_value(theta_deg: float) -> float:
    """POV-Ray's aoi pattern value for a ray at θ from the outward normal (front side)."""
    return 1.0 - theta_deg / 180.0


def skin_rgbft(color_linear, filter_: float, transmit: float, h: float, path: float) -> tuple[float, ...]:
    """rgbft of skin of thickness h crossed along h * path (see the module docstring)."""
    c = np.maximum(np.asarray(color_linear, dtype=np.float64), MIN_CHANNEL) ** h
    d = h * path
    f = float(filter_) ** d if filter_ > 0 else 0.0
    t = float(transmit) ** d if transmit > 0 else 0.0
    clear = f + t
    if clear > MAX_CLEAR:
        f, t = f * MAX_CLEAR / clear, t * MAX_CLEAR / clear
    return tuple(float(x) for x in np.round(np.concatenate([c, [f, t]]), 6))


@functools.lru_cache(maxsize=4096)       # the same few levels every frame
def skin_pigment(color_linear, filter_: float, transmit: float, h: float,
                 silhouette: float) -> tuple[tuple[float, tuple[float, ...]], ...]:
    """The aoi pigment_map of skin of thickness h: ((aoi value, rgbft), ...) increasing.

    A single entry (value 0) when the look does not depend on the view (opaque
    skin, or ``silhouette`` 0).
    """
    face_on = skin_rgbft(color_linear, filter_, transmit, h, 1.0)
    if silhouette == 0.0 or (filter_ == 0.0 and transmit == 0.0):
        return ((0.0, face_on),)
    front = []
    for theta in VIEW_ANGLES:
        cos = max(np.cos(np.radians(theta)), MIN_COS)
        front.append((_aoi_value(theta), skin_rgbft(color_linear, filter_, transmit, h, cos ** -silhouette)))
    # the inside of the far wall (aoi below 0.5) mirrors the front about 0.5
    back = [(round(1.0 - v, 6), rgbft) for v, rgbft in front if v > 0.5]
    entries = sorted(back) + sorted(front)
    return tuple((round(v, 6), rgbft) for v, rgbft in entries)


def ink_opacity(h: float) -> float:
    """Opacity of a decal's ink on skin of thickness h: 1 - (1 - INK_OPACITY)^h."""
    return round(1.0 - float((1.0 - INK_OPACITY) ** h), 6)


# --- the palette ------------------------------------------------------------------


@dataclass(frozen=True)
class SkinTexture:
    """One palette entry: a region at a thickness level, with or without the decal."""

    region: int                                 # 0 = the balloon's material
    level: int
    h: float
    pigment: tuple[tuple[float, tuple[float, ...]], ...]    # aoi map (see skin_pigment)
    decal: bool                                 # the decal is layered on top
    ink_opacity: float                          # decal ink at this thickness


@dataclass(frozen=True, eq=False)
class SkinAppearance:
    """Palette and per-corner texture indices of one balloon in one frame.

    textures:        the palette, sorted by (region, decal, level)
    corner_textures: (m, 3) int, index into ``textures`` for every face corner;
                     a face's three corners differ only in their level
    """

    textures: tuple[SkinTexture, ...]
    corner_textures: np.ndarray

    @property
    def uniform(self) -> bool:
        return len(self.textures) == 1


def _region_look(material, region) -> tuple[tuple[float, ...], float, float]:
    if region is None:
        return scene_color(material.color), material.filter, material.transmit
    f = material.filter if region.filter is None else region.filter
    t = material.transmit if getattr(region, "transmit", None) is None else region.transmit
    return scene_color(region.color), f, t


def decal_faces(mesh: TriMesh, u: tuple[float, float], v: tuple[float, float]) -> np.ndarray:
    """Faces whose uv bounding box meets the decal's rectangle u x v: (m,) bool.

    Only these wear the decal layer (a layer costs rays wherever it is, even
    where it is transparent).
    """
    corners = mesh.uv[mesh.uv_faces]                                          # (m, 3, 2)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    return (hi[:, 0] >= u[0]) & (lo[:, 0] <= u[1]) & (hi[:, 1] >= v[0]) & (lo[:, 1] <= v[1])


def skin_appearance(material, regions, mesh: TriMesh, thickness: np.ndarray,
                    params: ThinningParams, decal=None, inked: np.ndarray | None = None) -> SkinAppearance:
    """The palette of a balloon whose vertices have relative thickness ``thickness`` (n,).

    Colours are the scene's (:func:`~povballoon.look.color.scene_color` of the
    storyboard's sRGB); ``decal`` the balloon's decal (its ``u``, ``v``) or None;
    ``inked`` (m,) bool the faces that wear it, where that is known already (a
    ``facing`` print's: ``look.decal.PrintPlacement.faces``), else those meeting u x v.
    """
    level, h_of_level = quantise(thickness, params.levels)
    n_levels = len(h_of_level)
    region = face_regions(regions, mesh)                                    # (m,)
    if decal is None:
        inked = np.zeros(len(mesh.faces), dtype=bool)
    elif inked is None:
        inked = decal_faces(mesh, decal.u, decal.v)
    with_decal = inked.astype(np.int64)
    if params.blend:
        corner_level = level[mesh.faces]                                               # (m, 3)
    else:                         # one texture per face (see the module docstring):
        # rint of the mean of three integers s / 3 (never a half) = (2 s + 3) // 6
        s = level[mesh.faces[:, 0]] + level[mesh.faces[:, 1]] + level[mesh.faces[:, 2]]
        corner_level = ((2 * s + 3) // 6)[:, None]                                     # (m, 1)
    keys = (region[:, None] * 2 + with_decal[:, None]) * n_levels + corner_level        # (m, 3) or (m, 1)
    # np.unique(keys, return_inverse=True), by counting: the keys are small integers
    present = np.bincount(keys.ravel(), minlength=1) > 0
    used = np.flatnonzero(present)
    index = np.cumsum(present) - 1
    inverse = np.broadcast_to(index[keys], (len(keys), 3))
    looks = [_region_look(material, None if r == 0 else regions[r - 1])
             for r in range(len(regions or ()) + 1)]
    textures = []
    for key in used.tolist():
        rd, k = divmod(int(key), n_levels)
        r, d = divmod(rd, 2)
        h = float(h_of_level[k])
        color, f, t = looks[r]
        textures.append(SkinTexture(r, k, h, skin_pigment(color, f, t, h, params.silhouette),
                                    bool(d), ink_opacity(h)))
    return SkinAppearance(tuple(textures), np.ascontiguousarray(inverse, dtype=np.int64))


# --- decal geometry -------------------------------------------------------------------


def decal_aspect(rest: Surface, u: tuple[float, float], v: tuple[float, float]) -> float:
    """Width over height of the uv rectangle u x v as it lies on the rest skin."""
    width, height, _ = decal_extent(rest, u, v)
    return width / height


def decal_extent(rest: Surface, u: tuple[float, float], v: tuple[float, float]) -> tuple[float, float, np.ndarray]:
    """(width, height, centre (3,)) of the uv rectangle u x v as it lies on the rest skin.

    Width: the mean perimeter of the rings within v, times the u extent;
    height (at least 1e-9): the mean meridian length from v0 to v1 over the columns
    within u; centre: the ring point nearest the rectangle's middle in uv.
    """
    rings, vs = rest.rings, rest.v
    inside = (vs >= min(v)) & (vs <= max(v))
    if not inside.any():
        inside = np.abs(vs - 0.5 * (v[0] + v[1])) == np.abs(vs - 0.5 * (v[0] + v[1])).min()
    perimeter = np.linalg.norm(np.roll(rings, -1, axis=1) - rings, axis=-1).sum(axis=1)   # (R,)
    du = (u[1] - u[0]) % 1.0 or 1.0
    width = float(perimeter[inside].mean()) * du
    # cumulative arc length up every column, base pole first
    pts = np.concatenate([np.broadcast_to(rest.poles[0], (1,) + rings.shape[1:]), rings,
                          np.broadcast_to(rest.poles[1], (1,) + rings.shape[1:])])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=-1)                                  # (R+1, A)
    arc = np.concatenate([np.zeros((1, rings.shape[1])), np.cumsum(seg, axis=0)])        # (R+2, A)
    v_all = np.concatenate([[0.0], vs, [1.0]])
    cols = _in_range(rest.u, u[0], u[1])
    if not cols.any():
        cols[:] = True
    lengths = [np.interp(v[1], v_all, arc[:, j]) - np.interp(v[0], v_all, arc[:, j]) for j in np.nonzero(cols)[0]]
    height = max(float(np.mean(lengths)), 1e-9)
    u_mid = (u[0] + 0.5 * ((u[1] - u[0]) % 1.0 or 1.0)) % 1.0
    i = int(np.argmin(np.abs(vs - 0.5 * (v[0] + v[1]))))
    j = int(np.argmin(np.abs((rest.u - u_mid + 0.5) % 1.0 - 0.5)))
    return width, height, rings[i, j].copy()
