"""The README's inverse-design still: a heart drawn as it should look blown up
(specs/heart_target.yaml), the rest shape `povballoon design` found for it
(specs/heart_designed.yaml), and that rest shape blown up.

    .venv/bin/python docs/make_design_still.py [--design]

Three frames are rendered: the target (no tracks: its frame 1 is its swept shape), the
design at frame 1 (volume 1: the rest shape) and at its last frame (blown up to twice its
volume).  With --design the design is made again first (`povballoon design
specs/heart_target.yaml --balloon heart --ratio 2 -o specs/heart_designed.yaml`, about
15 minutes on a busy 2-core machine).  The picture goes to docs/design_heart.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402
from povballoon.storyboard import load  # noqa: E402

CELL = (320, 240)


def main(argv: list[str]) -> int:
    out = ROOT / "out" / "design_still"
    out.mkdir(parents=True, exist_ok=True)
    target, designed = ROOT / "specs" / "heart_target.yaml", ROOT / "specs" / "heart_designed.yaml"
    if "--design" in argv:
        assert povballoon(["design", str(target.relative_to(ROOT)), "--balloon", "heart", "--ratio", "2",
                           "-o", str(designed.relative_to(ROOT))]) == 0
    last = load(designed).output.frames
    columns = ((target, 1, "target (drawn inflated)"), (designed, 1, "designed rest shape"),
               (designed, last, f"designed, frame {last} (blown up x2)"))
    sheet = Image.new("RGB", (CELL[0] * len(columns), CELL[1]), "white")
    draw = ImageDraw.Draw(sheet)
    for col, (spec, frame, label) in enumerate(columns):
        folder = out / f"{spec.stem}_{frame}"
        assert povballoon(["render", str(spec), "-o", str(folder), "--frames", str(frame), "--quiet"]) == 0
        cell = Image.open(folder / f"frame_{frame:04d}.png").convert("RGB").resize(CELL, Image.LANCZOS)
        sheet.paste(cell, (col * CELL[0], 0))
        draw.text((col * CELL[0] + 6, 4), label, fill=(40, 40, 40))
    picture = ROOT / "docs" / "design_heart.png"
    sheet.save(picture, optimize=True)
    print(f"wrote {picture} ({picture.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
