"""Small storyboards for the appearance tests, built as dicts and loaded through the loader.

``storyboard(tmp_path, **changes)`` writes a YAML storyboard (a round balloon
closed by poles at both ends, in front of a camera at -z) and loads it, so the
tests exercise exactly what a user's file does.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import yaml
from PIL import Image

from povballoon.scene.build import FrameBuilder
from povballoon.render.povray import RenderSettings, render_frame
from povballoon.storyboard import load


def round_keyframes(radius: float = 0.8, moduli=1.0) -> list[dict]:
    """A sphere-like balloon of ``radius`` from at 0 to at 2 r, poles at both ends."""
    r = radius
    ring = lambda k: [[k, 0], [0, k], [-k, 0], [0, -k]]  # noqa: E731
    return [
        {"at": 0.0, "pole": True, "moduli": 2.0},
        {"at": 0.3 * r, "points": ring(0.71 * r), "moduli": moduli},
        {"at": 1.0 * r, "points": ring(r), "moduli": moduli},
        {"at": 1.7 * r, "points": ring(0.71 * r), "moduli": moduli},
        {"at": 2.0 * r, "pole": True, "moduli": 2.0},
    ]


BASE = {
    "version": 1,
    "title": "測試 \"quotes\" } #declare",
    "output": {"width": 64, "height": 48, "frames": 4, "fps": 24, "antialias": None},
    "camera": {"location": [0, 1, -6], "look_at": [0, 1, 0], "angle": 40},
    "lights": [{"location": [-5, 8, -8], "color": [1, 1, 1], "intensity": 1.0}],
    "background": {"color": [0.95, 0.93, 0.88]},
    "balloons": [{
        "id": "red",
        "axis": {"base": [0, 0.2, 0], "direction": [0, 1, 0]},
        "resolution": {"around": 8, "along": 6},
        "keyframes": round_keyframes(),
        "material": {"color": [0.85, 0.05, 0.1], "filter": 0.3, "phong": 0.9, "phong_size": 80},
    }],
    "timeline": [{"balloon": "red", "action": "puff", "frames": [1, 4], "pressure": [0, 1],
                  "law": "linear"}],
}


def merge(base: dict, changes: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and not value.get("_replace"):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
            if isinstance(out[key], dict):
                out[key].pop("_replace", None)
    return out


def balloon(**changes) -> dict:
    return merge(BASE["balloons"][0], changes)


def storyboard_dict(**changes) -> dict:
    return merge(BASE, changes)


def storyboard(tmp_path: Path, name: str = "scene.yaml", **changes):
    """Write ``BASE`` with ``changes`` (nested dicts merge; lists replace) and load it."""
    path = Path(tmp_path) / name
    path.write_text(yaml.safe_dump(storyboard_dict(**changes), allow_unicode=True, sort_keys=True),
                    encoding="utf-8")
    return load(path)


def compile_into(sb, out_dir: Path, frame: int) -> Path:
    """scene.inc, the frame's .pov and its images into ``out_dir``; the .pov path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    builder = FrameBuilder(sb)
    (out_dir / "scene.inc").write_text(builder.scene_include(), encoding="utf-8")
    for name, data in builder.assets().items():
        (out_dir / name).write_bytes(data)
    pov = out_dir / f"frame_{frame:04d}.pov"
    pov.write_text(builder.frame_pov(frame), encoding="utf-8")
    return pov


def render_pixels(sb, out_dir: Path, frame: int = 1, width: int | None = None,
                  height: int | None = None, antialias: float | None = None) -> np.ndarray:
    """Render one frame (one thread) and return its pixels: (H, W, 3) int, sRGB bytes."""
    pov = compile_into(sb, out_dir, frame)
    png = pov.with_suffix(".png")
    w = width or sb.output.width
    h = height or sb.output.height
    render_frame(pov, png, RenderSettings(w, h, antialias, threads=1))
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def luminance(pixels: np.ndarray) -> np.ndarray:
    """Rec. 709 luma of sRGB bytes (close enough to tell light from dark)."""
    p = np.asarray(pixels, dtype=float)
    return 0.2126 * p[..., 0] + 0.7152 * p[..., 1] + 0.0722 * p[..., 2]
