"""export-mesh: one balloon at one frame as a Wavefront OBJ (v, vn, vt, f).

Coordinates are the storyboard's own (POV-Ray's: left-handed, y up); normals
point outward; faces are written with the winding of
:mod:`povballoon.geometry.surface` (numerically (b-a)x(c-a) outward).

A balloon has no skin to export at or after its burst frame (explicit or by
``burst_stretch``): that is a user error (:class:`~povballoon.errors.BurstError`,
exit status 2) saying when it burst and which frames can be exported.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..scene import povtext
from ..errors import BurstError
from ..scene.build import FrameBuilder
from ..atomic import write_atomic
from ..storyboard.model import Storyboard


def _lines(prefix: str, block: str) -> str:
    # povtext gives "<a,b,c>,\n<...>"; OBJ wants "prefix a b c"
    body = block.replace("<", prefix + " ").replace(">,", "").replace(">", "").replace(",", " ")
    return body + "\n"


def obj_text(storyboard: Storyboard, balloon_id: str, frame: int) -> str:
    builder = FrameBuilder(storyboard)
    balloon = storyboard.balloon(balloon_id)
    if builder.is_burst(balloon, frame):
        burst = builder.burst(balloon)
        raise BurstError(
            f"--frame {frame}: balloon '{balloon_id}' {burst.describe(balloon.burst_stretch)}, and from "
            f"then on it is flying shreds, not a skin (expected a frame before {burst.frame})")
    mesh = builder.mesh(balloon, frame)
    corners = np.stack([mesh.faces + 1, mesh.uv_faces + 1, mesh.faces + 1], axis=-1)   # (m, 3, 3)
    face_lines = "\n".join(
        "f " + " ".join(f"{v}/{t}/{n}" for v, t, n in face) for face in corners.tolist()
    )
    return (
        f"# povballoon: balloon {balloon_id}, frame {frame}\n"
        f"o {balloon_id}\n"
        + _lines("v", povtext.vector_list(mesh.vertices, 6))
        + _lines("vn", povtext.vector_list(mesh.normals, 6))
        + _lines("vt", povtext.vector_list(mesh.uv, 6))
        + face_lines + "\n"
    )


def export_obj(storyboard: Storyboard, balloon_id: str, frame: int, path: Path) -> None:
    write_atomic(path, obj_text(storyboard, balloon_id, frame))
