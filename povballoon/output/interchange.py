"""The skin as other tools read it: their coordinates, and its look baked into a picture.

OBJ and glTF are right-handed and y-up (Blender, three.js, trimesh read them
so); POV-Ray, and the storyboard with it, is left-handed and y-up.  The one
change of handedness is :func:`gltf_from_pov`,

    (x, y, z)_gltf = (x, y, -z)_pov          (GLTF_FROM_POV = diag(1, 1, -1))

so what stood in front of the POV-Ray camera (at -z) stands at +z, in front
of the mirrored camera, and a right-handed renderer looking from there draws
the same picture as POV-Ray.  A reflection turns every triangle's numeric
normal (b - a) x (c - a) inward, so faces are re-wound (a, c, b) to point out
again (:func:`outward_in_gltf`); vertex normals are reflected like positions
(an outward normal stays outward).

Texture coordinates are left as POV-Ray uses them (u around from the first
control point, v from the base to the top), and the baked picture
(:func:`skin_look`) gives every (u, v) the colour POV-Ray gives it: so the
decal is laid into it mirrored in u, as ``emit.decal_view`` lays it (seen
from outside, u grows to the left), and the print reads the right way from
the mirrored camera.  Picture rows run from v = 1 (row 0) down to v = 0: the
OBJ convention (vt v up, image bottom at v = 0); glTF's texture coordinates
are (u, 1 - v).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageOps

from ..look.appearance import INK_OPACITY, MAX_CLEAR, decal_aspect, region_mask
from ..look.color import linear_from_srgb, scene_color, srgb_from_linear
from ..geometry.surface import Surface, TriMesh

#: right-handed y-up (OBJ, glTF) from POV-Ray's left-handed y-up: mirror z
GLTF_FROM_POV = np.diag([1.0, 1.0, -1.0])
#: the baked skin picture: (width along u, height along v) in pixels
SKIN_PICTURE = (2048, 1024)


def gltf_from_pov(vectors: np.ndarray) -> np.ndarray:
    """Points or directions (n, 3) in POV-Ray's frame -> the right-handed frame (n, 3)."""
    return np.asarray(vectors, dtype=np.float64) @ GLTF_FROM_POV.T


def outward_in_gltf(faces: np.ndarray) -> np.ndarray:
    """Faces (m, 3) wound outward in POV-Ray's frame -> outward after :func:`gltf_from_pov`."""
    return np.asarray(faces)[:, [0, 2, 1]]


@dataclass(frozen=True, eq=False)
class Corners:
    """One vertex per distinct (position, uv) pair, as glTF (one index per corner) needs.

    source:   (k,) int   index of each exchange vertex in the TriMesh's vertices
    uv:       (k, 2) float its (u, v)
    faces:    (m, 3) int  faces into the k vertices, wound outward in the right-handed frame
    """

    source: np.ndarray
    uv: np.ndarray
    faces: np.ndarray


def corners(mesh: TriMesh) -> Corners:
    """Split ``mesh``'s vertices where their uv differs (the u seam, the pole fans).

    The split depends on the topology only, so one split serves every frame of
    a balloon.  Order: by source vertex, then uv index (deterministic).
    """
    pairs = np.stack([mesh.faces.ravel(), mesh.uv_faces.ravel()], axis=1)          # (3m, 2)
    unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
    faces = inverse.reshape(mesh.faces.shape)
    return Corners(unique[:, 0].copy(), mesh.uv[unique[:, 1]], outward_in_gltf(faces))


# --- the baked look ---------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SkinLook:
    """A balloon's look at rest thickness, for tools that do not know POV-Ray's textures.

    picture:  RGB image (sRGB) over the uv square, or None when the skin is one colour
    color:    the material's colour (sRGB, 0..1)
    clear:    filter + transmit of the material (0 = opaque), at most MAX_CLEAR
    clear_map: (H, W) float clearness per pixel of ``picture``, or None when uniform
    """

    picture: Image.Image | None
    color: tuple[float, float, float]
    clear: float
    clear_map: np.ndarray | None


def _clear(filter_: float, transmit: float) -> float:
    return float(min(filter_ + transmit, MAX_CLEAR))


def _decal_layer(decal, rest: Surface, size: tuple[int, int]) -> np.ndarray:
    """The decal's RGBA (H, W, 4) float over the whole uv square, laid as POV-Ray lays it:
    image left edge at u1, right edge at u0 (mirrored in u), top at v1; across the seam
    when u0 > u1."""
    from ..look.textures import decal_image

    W, H = size
    u0, u1 = float(decal.u[0]), float(decal.u[1])
    if u1 <= u0:
        u1 += 1.0
    v0, v1 = float(decal.v[0]), float(decal.v[1])
    image = decal_image(decal, decal_aspect(rest, decal.u, decal.v))
    x0, x1 = int(round(u0 * W)), int(round(u1 * W))
    y0, y1 = int(round((1.0 - v1) * H)), int(round((1.0 - v0) * H))
    placed = ImageOps.mirror(image.resize((max(x1 - x0, 1), max(y1 - y0, 1)), Image.LANCZOS))
    layer = Image.new("RGBA", (W, H), (0, 0, 0, 0))
    for shift in (0, -W):                       # the part past u = 1 wraps to u = 0
        layer.paste(placed, (x0 + shift, y0))
    return np.asarray(layer, dtype=np.float64) / 255.0


def uv_lookup(surface: Surface, values: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex ``values`` (n, k) read at texture coordinates ``uv`` (p, 2) as the mesh's
    triangles interpolate them (``geometry.surface.grid_faces`` / ``grid_uv``): (values (p, k),
    the face each point lies in (p,)).  Points in a pole fan's uv strip outside its
    triangle take its nearest edge's values."""
    R, A = surface.n_rings, surface.n_around
    v_rings = np.asarray(surface.v)
    u, v = uv[:, 0], uv[:, 1]
    j = np.clip(np.floor(u * A).astype(np.int64), 0, A - 1)
    fu = np.clip(u * A - j, 0.0, 1.0)
    vertex = lambda i, jj: 1 + i * A + jj % A  # noqa: E731
    out = np.empty((len(uv), values.shape[1]))
    face = np.empty(len(uv), dtype=np.int64)

    body = (v >= v_rings[0]) & (v <= v_rings[-1])
    i = np.clip(np.searchsorted(v_rings, v[body], side="right") - 1, 0, R - 2)
    jb, a_u = j[body], fu[body]
    a_v = np.clip((v[body] - v_rings[i]) / (v_rings[i + 1] - v_rings[i]), 0.0, 1.0)
    a, b = values[vertex(i, jb)], values[vertex(i, jb + 1)]
    c, d = values[vertex(i + 1, jb)], values[vertex(i + 1, jb + 1)]
    lower = (a_u >= a_v)[:, None]                   # triangle (a, b, d), else (a, d, c)
    out[body] = np.where(lower, a + a_u[:, None] * (b - a) + a_v[:, None] * (d - b),
                         a + a_v[:, None] * (c - a) + a_u[:, None] * (d - c))
    face[body] = A + 2 * (i * A + jb) + (~lower[:, 0])

    for fan, pole, ring, v_edge in ((v < v_rings[0], 0, 0, v_rings[0]), (v > v_rings[-1], -1, R - 1, v_rings[-1])):
        if not fan.any():
            continue
        jf = j[fan]
        near = (v[fan] / v_edge) if pole == 0 else ((1.0 - v[fan]) / (1.0 - v_edge))   # 1 at the ring
        u_mid = (jf + 0.5) / A
        w = np.clip(((u[fan] - (1.0 - near) * u_mid) / np.maximum(near, 1e-12) - jf / A) * A, 0.0, 1.0)
        edge = (1.0 - w)[:, None] * values[vertex(ring, jf)] + w[:, None] * values[vertex(ring, jf + 1)]
        out[fan] = (1.0 - near)[:, None] * values[pole] + near[:, None] * edge
        face[fan] = jf if pole == 0 else A + 2 * (R - 1) * A + jf
    return out, face


def _print_layer(decal, placement, rest: Surface, size: tuple[int, int]) -> np.ndarray:
    """A ``facing`` print's RGBA (H, W, 4) float over the whole uv square: every pixel (u, v)
    reads the print at the print coordinates the mesh interpolates there, on the faces that
    wear it (``look.decal.PrintPlacement``)."""
    from ..look.textures import print_image

    W, H = size
    picture = np.asarray(print_image(decal, 1024), dtype=np.float64) / 255.0     # (h, w, 4)
    ph, pw = picture.shape[:2]
    layer = np.zeros((H, W, 4))
    u = (np.arange(W) + 0.5) / W
    v = 1.0 - (np.arange(H) + 0.5) / H
    uu, vv = np.meshgrid(u, v)
    st, face = uv_lookup(rest, placement.coords, np.stack([uu.ravel(), vv.ravel()], axis=1))
    inside = placement.faces[face] & (st >= 0).all(axis=1) & (st <= 1).all(axis=1)
    x = np.clip((st[inside, 0] * pw).astype(np.int64), 0, pw - 1)
    y = np.clip(((1.0 - st[inside, 1]) * ph).astype(np.int64), 0, ph - 1)
    layer.reshape(-1, 4)[inside] = picture[y, x]
    return layer


def skin_look(balloon, rest: Surface, size: tuple[int, int] = SKIN_PICTURE, placement=None) -> SkinLook:
    """The balloon's colour, regions and decal baked into one picture over uv.

    Per pixel (u, v) at its centre: the material's colour, painted over by the
    last region containing (u, v) (as POV-Ray paints a face by its uv centroid),
    then the decal's ink over that with opacity alpha * INK_OPACITY (the ink at
    rest thickness, appearance.ink_opacity(1)), mixed in linear light.
    Thinning (paler, clearer skin where it stretches) is not baked: the picture
    is the rest look, the same for every frame.  placement: a ``facing`` decal's place on
    the rest skin (``FrameBuilder.placement``), read back through the mesh's uv.
    """
    material = balloon.material
    clear = _clear(material.filter, material.transmit)
    color = tuple(float(c) for c in material.color)
    regions = balloon.regions or ()
    if balloon.decal is None and not regions:
        return SkinLook(None, color, clear, None)
    W, H = size
    u = (np.arange(W) + 0.5) / W
    v = 1.0 - (np.arange(H) + 0.5) / H                      # row 0 is the top (v = 1)
    uu, vv = np.meshgrid(u, v)
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    rgb = np.empty((H * W, 3))
    rgb[:] = scene_color(material.color)
    clear_map = np.full(H * W, clear)
    for region in regions:
        inside = region_mask(region, uv)
        rgb[inside] = scene_color(region.color)
        f = material.filter if region.filter is None else region.filter
        t = material.transmit if region.transmit is None else region.transmit
        clear_map[inside] = _clear(f, t)
    rgb = rgb.reshape(H, W, 3)
    clear_map = clear_map.reshape(H, W)
    if balloon.decal is not None:
        layer = (_decal_layer(balloon.decal, rest, size) if placement is None
                 else _print_layer(balloon.decal, placement, rest, size))
        ink = linear_from_srgb(layer[..., :3])
        a = layer[..., 3:] * INK_OPACITY
        rgb = rgb * (1.0 - a) + ink * a
        clear_map = clear_map * (1.0 - a[..., 0])
    picture = Image.fromarray(np.rint(srgb_from_linear(rgb) * 255.0).astype(np.uint8), "RGB")
    uniform = bool(np.all(clear_map == clear))
    return SkinLook(picture, color, clear, None if uniform else clear_map)
