"""The README's export still: the same frame by POV-Ray and, exported as GLB, by three.js.

    .venv/bin/python docs/make_export_still.py

Each row is one storyboard frame: left POV-Ray's render of the storyboard, right
the balloon exported with ``export-mesh -o FILE.glb`` and shown by three.js'
GLTFLoader in headless Chromium through the file's own camera (the storyboard's,
mirrored to right-handed coordinates), lit by the storyboard's lights as
directional lights.  Only the balloon is in the GLB (no finger, floor or
backdrop).  Work files go to out/export_still/; the picture to docs/export_still.png.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "web"))

from povballoon.cli import main as povballoon  # noqa: E402
from povballoon.output.interchange import gltf_from_pov  # noqa: E402
from povballoon.storyboard import load  # noqa: E402
from povballoon.storyboard.fonts import default_font, load_font  # noqa: E402
from three_view import view_glb  # noqa: E402

#: (storyboard, balloon, frame, cell size)
ROWS = (
    ("tests/fixtures/good/mission_example.yaml", "red", 16, (256, 192)),
    ("tests/fixtures/good/press_front.yaml", "ball", 4, (192, 192)),
)
MAX_BYTES = 150_000


def pair(spec: str, balloon: str, frame: int, size: tuple[int, int], out: Path) -> list[Image.Image]:
    sb = load(ROOT / spec)
    name = Path(spec).stem
    small = ROOT / spec
    frames = out / name
    assert povballoon(["render", str(small), "-o", str(frames), "--frames", str(frame), "--quiet"]) == 0
    pov = Image.open(frames / f"frame_{frame:04d}.png").convert("RGB").resize(size, Image.LANCZOS)
    glb = out / f"{name}.glb"
    assert povballoon(["export-mesh", str(small), "--frame", str(frame), "--balloon", balloon, "-o", str(glb)]) == 0
    lights = [list(gltf_from_pov(np.array([light.location]))[0]) + list(light.color) + [3.0 * light.intensity]
              for light in sb.lights]
    bg = "".join(f"{round(c * 255):02x}" for c in sb.background.color)
    w, h = sb.output.width, sb.output.height
    png, info = view_glb(glb, w, h, background=bg, lights=lights)
    if not info.get("ok"):
        raise SystemExit(f"three.js could not show {glb}: {info}")
    three = Image.open(io.BytesIO(png)).convert("RGB").resize(size, Image.LANCZOS)
    return [pov, three]


def main() -> int:
    out = ROOT / "out" / "export_still"
    out.mkdir(parents=True, exist_ok=True)
    gap = 4
    rows = [(pair(spec, b, f, size, out), f, Path(spec).stem) for spec, b, f, size in ROWS]
    width = max(sum(im.width for im in cells) + gap for cells, _, _ in rows)
    height = sum(cells[0].height for cells, _, _ in rows) + gap * (len(rows) - 1)
    sheet = Image.new("RGB", (width, height), (40, 40, 40))
    draw = ImageDraw.Draw(sheet)
    font = load_font(default_font(), 12)
    y = 0
    for cells, frame, name in rows:
        x = (width - sum(im.width for im in cells) - gap) // 2
        for im, label in zip(cells, (f"POV-Ray, {name} frame {frame}", "GLB in three.js (Chromium)")):
            sheet.paste(im, (x, y))
            draw.rectangle((x + 3, y + im.height - 18, x + 9 + draw.textlength(label, font=font), y + im.height - 3),
                           fill=(0, 0, 0))
            draw.text((x + 6, y + im.height - 17), label, font=font, fill=(255, 255, 255))
            x += im.width + gap
        y += cells[0].height + gap
    path = ROOT / "docs" / "export_still.png"
    sheet.save(path, optimize=True)
    if path.stat().st_size > MAX_BYTES:
        sheet.quantize(colors=256, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.FLOYDSTEINBERG) \
            .save(path, optimize=True)
    print(f"{path.relative_to(ROOT)}: {path.stat().st_size // 1024} KB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
