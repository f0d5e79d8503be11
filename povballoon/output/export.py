"""export-mesh: one balloon at one frame as a Wavefront OBJ (v, vn, vt, f) with its MTL.

OBJ is right-handed and y-up, so positions and normals go through the one
change of handedness, :func:`~povballoon.output.interchange.gltf_from_pov` (x, y, -z),
and faces are re-wound to point outward in that frame.  ``FILE.obj`` names
``FILE.mtl`` (``mtllib``) beside it: the material's colour (Kd), clearness
(``d`` = 1 - (filter + transmit), ``Tr`` = filter + transmit), highlight (Ks from
phong, Ns from phong_size), ior (Ni); a balloon with a decal or regions gets
them baked into ``FILE_skin.png`` (``map_Kd``, a relative name).  The MTL
format multiplies map_Kd by Kd, so with a picture Kd is white and the colour
is in the picture.  Texture coordinates are POV-Ray's uv (see
:mod:`povballoon.output.interchange` for why the picture is laid as it is).

A balloon has no skin to export at or after its burst frame (explicit or by
``burst_stretch``): that is a user error (:class:`~povballoon.errors.BurstError`,
exit status 2) saying when it burst and which frames can be exported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import write_atomic
from ..errors import BurstError
from ..look.textures import png_bytes
from ..scene import povtext
from ..scene.build import FrameBuilder
from ..storyboard.model import Storyboard
from .interchange import gltf_from_pov, outward_in_gltf, skin_look


def _lines(prefix: str, block: str) -> str:
    # povtext gives "<a,b,c>,\n<...>"; OBJ wants "prefix a b c"
    body = block.replace("<", prefix + " ").replace(">,", "").replace(">", "").replace(",", " ")
    return body + "\n"


def intact_mesh(builder: FrameBuilder, balloon_id: str, frame: int):
    """The balloon's TriMesh at ``frame``; a BurstError (exit 2) at or after its burst."""
    balloon = builder.storyboard.balloon(balloon_id)
    if builder.is_burst(balloon, frame):
        burst = builder.burst(balloon)
        raise BurstError(
            f"--frame {frame}: balloon '{balloon_id}' {burst.describe(balloon.burst_stretch)}, and from "
            f"then on it is flying shreds, not a skin (expected a frame before {burst.frame})")
    return builder.mesh(balloon, frame)


def obj_text(storyboard: Storyboard, balloon_id: str, frame: int, mtl_name: str | None = None,
             builder: FrameBuilder | None = None) -> str:
    """The OBJ text (right-handed, outward); ``mtl_name``: the MTL file it names, if any."""
    builder = builder or FrameBuilder(storyboard)
    mesh = intact_mesh(builder, balloon_id, frame)
    faces = outward_in_gltf(mesh.faces)
    uv_faces = outward_in_gltf(mesh.uv_faces)
    corners = np.stack([faces + 1, uv_faces + 1, faces + 1], axis=-1)   # (m, 3, 3)
    face_lines = "\n".join(
        "f " + " ".join(f"{v}/{t}/{n}" for v, t, n in face) for face in corners.tolist()
    )
    header = f"# povballoon: balloon {balloon_id}, frame {frame}; right-handed, y up (x, y, -z of POV-Ray)\n"
    if mtl_name is not None:
        header += f"mtllib {mtl_name}\n"
    return (
        header
        + f"o {balloon_id}\n"
        + _lines("v", povtext.vector_list(gltf_from_pov(mesh.vertices), 6))
        + _lines("vn", povtext.vector_list(gltf_from_pov(mesh.normals), 6))
        + _lines("vt", povtext.vector_list(mesh.uv, 6))
        + (f"usemtl {balloon_id}\n" if mtl_name is not None else "")
        + face_lines + "\n"
    )


def _numbers(values) -> str:
    return " ".join(povtext.scalar(float(x)) for x in values)


def mtl_text(balloon, look, picture_name: str | None) -> str:
    """The MTL of ``balloon`` (its id names the material); ``look``: its SkinLook."""
    m = balloon.material
    kd = (1.0, 1.0, 1.0) if picture_name is not None else look.color
    lines = [
        f"# povballoon: material of balloon {balloon.id} (colours sRGB)",
        f"newmtl {balloon.id}",
        f"Kd {_numbers(kd)}",
        "Ka 0 0 0",
        f"Ks {_numbers([m.phong] * 3)}",
        f"Ns {_numbers([m.phong_size])}",
        f"Ni {_numbers([m.ior])}",
        f"d {_numbers([1.0 - look.clear])}",
        f"Tr {_numbers([look.clear])}",
        "illum 2",
    ]
    if picture_name is not None:
        lines.append(f"map_Kd {picture_name}")
    return "\n".join(lines) + "\n"


def obj_files(storyboard: Storyboard, balloon_id: str, frame: int, path: Path,
              builder: FrameBuilder | None = None) -> dict[Path, bytes | str]:
    """Everything ``export-mesh -o PATH.obj`` writes: {path: contents}, computed before any write."""
    path = Path(path)
    builder = builder or FrameBuilder(storyboard)
    balloon = storyboard.balloon(balloon_id)
    mtl = path.with_suffix(".mtl")
    files: dict[Path, bytes | str] = {path: obj_text(storyboard, balloon_id, frame, mtl.name, builder)}
    look = skin_look(balloon, builder.rest_surface(balloon), placement=builder.placement(balloon))
    picture = None
    if look.picture is not None:
        picture = path.with_name(path.stem + "_skin.png")
        files[picture] = png_bytes(look.picture)
    files[mtl] = mtl_text(balloon, look, None if picture is None else picture.name)
    return files


def export_obj(storyboard: Storyboard, balloon_id: str, frame: int, path: Path,
               builder: FrameBuilder | None = None) -> list[Path]:
    """Write the OBJ, its MTL and (if any) its skin picture; returns the paths written."""
    files = obj_files(storyboard, balloon_id, frame, path, builder)
    for target, data in files.items():
        write_atomic(target, data)
    return list(files)
