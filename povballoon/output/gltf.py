"""export-mesh -o FILE.glb: one balloon as glTF 2.0 binary, one frame or the whole animation.

glTF is right-handed and y-up like OBJ: positions and normals go through
:func:`~povballoon.output.interchange.gltf_from_pov`, faces are re-wound outward
(:func:`~povballoon.output.interchange.corners`).  The GLB container (header, JSON
and BIN chunks, their padding) is pygltflib's; this module lays out the
buffer views and accessors, each view 4-byte aligned, every accessor with its
min/max (the validator's rule for POSITION and animation input; we give them
all).

The file holds one scene: the balloon's node, and the storyboard's camera
mirrored like the balloon (so a right-handed renderer looking through it sees
POV-Ray's picture).

Material (PBR metallic-roughness).  baseColor: the material's colour, or the
baked picture of its colour, regions and decal (``interchange.skin_look``,
sRGB as glTF wants); metallic 0; roughness from phong_size n by the usual
Blinn-Phong to GGX match, alpha = sqrt(2 / (n + 2)) and roughness = sqrt(alpha);
a clear skin (filter + transmit > 0) gets ``KHR_materials_transmission``
(transmissionFactor = filter + transmit; regions of another clearness add a
transmissionTexture, red channel) and is double-sided, so the far wall shows
through the near one as in POV-Ray.  Thinning (paler, clearer where the skin
stretches) is not carried over: the look is the rest look.

Animation (``--all-frames``).  Every frame of a balloon has the same topology,
so the animation is one mesh with morph targets: the base is the first frame,
target k holds frame k+1's POSITION and NORMAL as displacements from it, and
one animation drives the mesh's weights with STEP interpolation, one key per
frame at (frame - first) / fps, all weights 0 at the first frame and only
frame f's weight 1 at frame f, plus a last key one frame later, so the
animation lasts frames / fps seconds and every frame shows for 1 / fps.
Both importers play this back as is: three.js' GLTFLoader turns it into
morphTargetInfluences with a discrete (step) track; Blender's importer into
shape keys with constant keyframes.  (Per-frame meshes toggled by scale would
repeat the uv and the indices in every frame, and show a scale-0 frame as a
point that still costs a draw call.)  A balloon that bursts ends its
animation at the frame before the burst; its shreds are not exported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pygltflib as g

from ..scene.build import FrameBuilder
from .interchange import Corners, corners, gltf_from_pov, skin_look
from ..storyboard.model import Storyboard
from ..storyboard.timeline import camera_at
from ..look.color import scene_color
from ..look.textures import png_bytes

KHR_TRANSMIT = "KHR_materials_transmission"
GENERATOR = "povballoon"


def roughness_from_phong_size(phong_size: float) -> float:
    """glTF roughness for a Phong exponent n: alpha = sqrt(2 / (n + 2)), roughness = sqrt(alpha)."""
    alpha = np.sqrt(2.0 / (max(float(phong_size), 0.0) + 2.0))
    return float(np.round(np.sqrt(alpha), 6))


def yfov_from_angle(angle_deg: float, aspect: float) -> float:
    """glTF's vertical field of view (radians) for POV-Ray's horizontal ``angle`` (degrees)
    and ``right x*aspect``: tan(yfov / 2) = tan(angle / 2) / aspect."""
    return float(2.0 * np.arctan(np.tan(np.radians(angle_deg) / 2.0) / aspect))


def camera_rotation(location: np.ndarray, look_at: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) turning a glTF camera (looking down -z, y up) to look from
    ``location`` at ``look_at`` (right-handed, y up), as POV-Ray's look_at with sky y."""
    from scipy.spatial.transform import Rotation

    forward = look_at - location
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right = right / np.linalg.norm(right)
    up = np.cross(right, forward)
    world_from_camera = np.stack([right, up, -forward], axis=1)        # columns: local x, y, z
    return [float(x) for x in np.round(Rotation.from_matrix(world_from_camera).as_quat(), 9)]


class _Blob:
    """The BIN chunk: buffer views appended 4-byte aligned, accessors over them."""

    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[g.BufferView] = []
        self.accessors: list[g.Accessor] = []

    def view(self, raw: bytes, target: int | None = None) -> int:
        self.data.extend(b"\0" * (-len(self.data) % 4))
        self.views.append(g.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw), target=target))
        self.data.extend(raw)
        return len(self.views) - 1

    def accessor(self, array: np.ndarray, target: int | None = None) -> int:
        """An accessor over ``array`` (n,) or (n, k): float32, or uint16/uint32 indices."""
        array = np.ascontiguousarray(array)
        if array.dtype.kind == "f":
            array = array.astype("<f4")
            component = g.FLOAT
        else:
            array = array.astype("<u2" if array.max() < 65535 else "<u4")
            component = g.UNSIGNED_SHORT if array.dtype.itemsize == 2 else g.UNSIGNED_INT
        k = 1 if array.ndim == 1 else array.shape[1]
        kind = {1: g.SCALAR, 2: g.VEC2, 3: g.VEC3, 4: g.VEC4}[k]
        rows = array.reshape(len(array), k)
        lo, hi = rows.min(axis=0), rows.max(axis=0)
        as_list = (lambda a: [float(x) for x in a]) if component == g.FLOAT else (lambda a: [int(x) for x in a])
        self.accessors.append(g.Accessor(
            bufferView=self.view(array.tobytes(), target), componentType=component,
            count=len(array), type=kind, min=as_list(lo), max=as_list(hi)))
        return len(self.accessors) - 1


@dataclass(frozen=True)
class Animation:
    """What ``--all-frames`` exports: frames ``first..last`` of one balloon."""

    frames: list[int]
    burst: object | None          # the balloon's Burst when it ends the animation, else None


def animation_frames(builder: FrameBuilder, balloon_id: str) -> Animation:
    """The frames with an intact skin: 1 up to the one before the burst (if it bursts)."""
    balloon = builder.storyboard.balloon(balloon_id)
    total = builder.storyboard.output.frames
    burst = builder.burst(balloon)
    last = total if burst is None else min(total, burst.frame - 1)
    return Animation(list(range(1, last + 1)), burst if burst is not None and burst.frame <= total else None)


def _frame_arrays(builder: FrameBuilder, balloon, frame: int, split: Corners | None):
    mesh = builder.mesh(balloon, frame)
    split = split or corners(mesh)
    return split, gltf_from_pov(mesh.vertices[split.source]), gltf_from_pov(mesh.normals[split.source])


def _material(blob: _Blob, balloon, look, images: list, textures: list) -> g.Material:
    m = balloon.material
    pbr = g.PbrMetallicRoughness(baseColorFactor=[1.0, 1.0, 1.0, 1.0], metallicFactor=0.0,
                                 roughnessFactor=roughness_from_phong_size(m.phong_size))

    def texture(picture) -> g.TextureInfo:
        images.append(g.Image(bufferView=blob.view(png_bytes(picture)), mimeType="image/png"))
        textures.append(g.Texture(sampler=0, source=len(images) - 1))
        return g.TextureInfo(index=len(textures) - 1)

    if look.picture is not None:
        pbr.baseColorTexture = texture(look.picture)
    else:
        pbr.baseColorFactor = list(scene_color(look.color)) + [1.0]
    material = g.Material(name=balloon.id, pbrMetallicRoughness=pbr, emissiveFactor=None)
    clear = look.clear if look.clear_map is None else float(look.clear_map.max())
    if clear > 0.0:
        transmission: dict = {"transmissionFactor": float(np.round(clear, 6))}
        if look.clear_map is not None:
            from PIL import Image

            red = np.rint(look.clear_map / clear * 255.0).astype(np.uint8)
            info = texture(Image.fromarray(red, "L").convert("RGB"))
            transmission["transmissionTexture"] = {"index": info.index}
        material.extensions = {KHR_TRANSMIT: transmission}
        material.doubleSided = True
    return material


def glb_bytes(storyboard: Storyboard, balloon_id: str, frames: list[int],
              builder: FrameBuilder | None = None) -> bytes:
    """The GLB of ``balloon_id``: ``frames[0]`` as the mesh, later frames as morph targets
    animated at the storyboard's fps (see the module docstring); every frame intact."""
    builder = builder or FrameBuilder(storyboard)
    balloon = storyboard.balloon(balloon_id)
    blob = _Blob()
    split, base_pos, base_nrm = _frame_arrays(builder, balloon, frames[0], None)
    attributes = g.Attributes(
        POSITION=blob.accessor(base_pos, g.ARRAY_BUFFER),
        NORMAL=blob.accessor(base_nrm, g.ARRAY_BUFFER),
        TEXCOORD_0=blob.accessor(np.stack([split.uv[:, 0], 1.0 - split.uv[:, 1]], axis=1), g.ARRAY_BUFFER))
    targets = []
    for frame in frames[1:]:
        _, pos, nrm = _frame_arrays(builder, balloon, frame, split)
        targets.append(g.Attributes(POSITION=blob.accessor(pos - base_pos, g.ARRAY_BUFFER),
                                    NORMAL=blob.accessor(nrm - base_nrm, g.ARRAY_BUFFER)))
    indices = blob.accessor(split.faces.ravel(), g.ELEMENT_ARRAY_BUFFER)

    images: list = []
    textures: list = []
    look = skin_look(balloon, builder.rest_surface(balloon), placement=builder.placement(balloon))
    material = _material(blob, balloon, look, images, textures)
    primitive = g.Primitive(attributes=attributes, indices=indices, material=0, mode=g.TRIANGLES,
                            targets=targets or None)
    mesh = g.Mesh(name=balloon.id, primitives=[primitive], weights=[0.0] * len(targets) or None)
    if targets:
        mesh.extras = {"targetNames": [f"frame_{f:04d}" for f in frames[1:]]}

    out = storyboard.output
    cam = camera_at(storyboard, frames[0])      # a moving camera (camera.keys): where it is at the first frame
    location, look_at = (gltf_from_pov(np.asarray([p], dtype=np.float64))[0] for p in (cam.location, cam.look_at))
    aspect = out.width / out.height
    camera = g.Camera(type=g.PERSPECTIVE, name="storyboard camera", perspective=g.Perspective(
        aspectRatio=float(np.round(aspect, 6)), yfov=float(np.round(yfov_from_angle(cam.angle, aspect), 9)),
        znear=0.01, zfar=1000.0))
    nodes = [g.Node(name=balloon.id, mesh=0),
             g.Node(name="camera", camera=0, translation=[float(x) for x in location],
                    rotation=camera_rotation(location, look_at))]

    animations = []
    if targets:
        n = len(targets)
        times = np.arange(len(frames) + 1, dtype=np.float64) / out.fps
        weights = np.zeros((len(frames) + 1, n))
        weights[np.arange(1, len(frames)), np.arange(n)] = 1.0      # key k shows frame k
        weights[-1] = weights[-2]                                     # the last frame lasts 1 / fps
        sampler = g.AnimationSampler(input=blob.accessor(times), output=blob.accessor(weights.ravel()),
                                     interpolation=g.ANIM_STEP)
        animations.append(g.Animation(name=f"{balloon.id} frames {frames[0]}-{frames[-1]} at {out.fps:g} fps",
                                      samplers=[sampler], channels=[g.AnimationChannel(
                                          sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))]))

    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator=GENERATOR),
        scene=0, scenes=[g.Scene(name=storyboard.title or balloon.id, nodes=[0, 1])],
        nodes=nodes, meshes=[mesh], materials=[material], cameras=[camera],
        accessors=blob.accessors, bufferViews=blob.views, buffers=[g.Buffer(byteLength=len(blob.data))],
        animations=animations, images=images, textures=textures,
        samplers=[g.Sampler(magFilter=g.LINEAR, minFilter=g.LINEAR_MIPMAP_LINEAR,
                            wrapS=g.REPEAT, wrapT=g.CLAMP_TO_EDGE)] if textures else [],
    )
    if material.extensions:
        gltf.extensionsUsed = [KHR_TRANSMIT]
    gltf.set_binary_blob(bytes(blob.data))
    return b"".join(gltf.save_to_bytes())


def export_glb(storyboard: Storyboard, balloon_id: str, frame: int | None, path,
               builder: FrameBuilder | None = None) -> str:
    """Write the GLB of one frame, or (``frame`` None) of the animation; returns a note for
    the user: how many frames, and where a burst ended the animation ("" for one frame).

    One frame at or after the burst is a BurstError (exit 2), as for OBJ; an animation of a
    balloon that bursts ends at the frame before it (a burst at frame 1 leaves no frame to
    export: a BurstError too).
    """
    from ..atomic import write_atomic
    from ..errors import BurstError
    from .export import intact_mesh

    builder = builder or FrameBuilder(storyboard)
    balloon = storyboard.balloon(balloon_id)
    if frame is not None:
        intact_mesh(builder, balloon_id, frame)          # the BurstError of a burst frame
        write_atomic(path, glb_bytes(storyboard, balloon_id, [frame], builder))
        return ""
    animation = animation_frames(builder, balloon_id)
    burst = animation.burst
    if not animation.frames:
        raise BurstError(f"--all-frames: balloon '{balloon_id}' {burst.describe(balloon.burst_stretch)}: "
                         "it has no intact frame to export (expected a balloon that lives one frame at least)")
    write_atomic(path, glb_bytes(storyboard, balloon_id, animation.frames, builder))
    n = len(animation.frames)
    note = f"{n} frame{'s' if n != 1 else ''}, {n / storyboard.output.fps:g} s at {storyboard.output.fps:g} fps"
    if burst is not None:
        note += (f"; balloon '{balloon_id}' {burst.describe(balloon.burst_stretch)}, so the animation ends "
                 f"at frame {animation.frames[-1]} (its shreds are not exported)")
    return note
