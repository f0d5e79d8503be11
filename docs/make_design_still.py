"""The README's inverse-design still: a peanut drawn as it should look blown up, the rest
shape `povballoon design` finds for it, and that rest shape blown up.

    .venv/bin/python docs/make_design_still.py

The target is the test suite's peanut (tests/design_targets.py: two bulbs and a waist)
on a 32 x 28 mesh in a small scene; it is designed at --ratio 2 into
out/design_still/peanut_designed.yaml (a few minutes), then three frames are rendered:
the target (no tracks: its frame 1 is its swept shape), the design at frame 1 (volume 1:
the rest shape) and at its last frame (blown up).  The picture goes to
docs/design_peanut.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from design_targets import target_text  # noqa: E402

from povballoon.cli import main as povballoon  # noqa: E402

CELL = (200, 240)
SCENE = """camera: {location: [0, 1.2, -7.5], look_at: [0, 1.1, 0], angle: 30}
lights:
  - {location: [-5, 8, -8], color: [1, 1, 1], intensity: 1.1}
  - {location: [6, 2, -4], color: [0.75, 0.8, 1.0], intensity: 0.35}
background:
  color: [0.95, 0.93, 0.88]
"""
MATERIAL = "    material: {color: [0.95, 0.62, 0.1], filter: 0.15, phong: 0.9, phong_size: 80}\n"


def main() -> int:
    out = ROOT / "out" / "design_still"
    out.mkdir(parents=True, exist_ok=True)
    text = target_text("peanut", around=32, along=28, frames=12)
    text = text.replace("output: {width: 64, height: 48, frames: 12}",
                        "output: {width: 200, height: 240, frames: 12}\n" + SCENE.rstrip("\n"))
    text = text.replace("    keyframes:\n", MATERIAL + "    keyframes:\n", 1)
    target, designed = out / "peanut.yaml", out / "peanut_designed.yaml"
    target.write_text(text, encoding="utf-8")
    assert povballoon(["design", str(target), "--balloon", "peanut", "--ratio", "2", "-o", str(designed)]) == 0
    columns = ((target, 1, "target (drawn inflated)"), (designed, 1, "designed rest shape"),
               (designed, 12, "designed, frame 12 (blown up x2)"))
    sheet = Image.new("RGB", (CELL[0] * len(columns), CELL[1]), "white")
    draw = ImageDraw.Draw(sheet)
    for col, (spec, frame, label) in enumerate(columns):
        folder = out / f"{spec.stem}_{frame}"
        assert povballoon(["render", str(spec), "-o", str(folder), "--frames", str(frame), "--quiet"]) == 0
        cell = Image.open(folder / f"frame_{frame:04d}.png").convert("RGB").resize(CELL, Image.LANCZOS)
        sheet.paste(cell, (col * CELL[0], 0))
        draw.text((col * CELL[0] + 6, 4), label, fill=(40, 40, 40))
    picture = ROOT / "docs" / "design_peanut.png"
    sheet.save(picture, optimize=True)
    print(f"wrote {picture} ({picture.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
