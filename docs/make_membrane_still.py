"""The README's physics still: the default balloon blown by the thesis' atan law and by
membrane physics, side by side at the same frames.

    .venv/bin/python docs/make_membrane_still.py

Top row specs/puff.yaml (atan puff, P from 0 to 1), bottom row specs/membrane.yaml (the
same keyframes as a neo-Hookean membrane, gas volume 1 to 3 times the rest shape's),
frames 1, 16, 32 and 48.  Work files go to out/membrane_still/; the picture to
docs/membrane_vs_atan.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402

FRAMES = (1, 16, 32, 48)
ROWS = (("specs/puff.yaml", "atan law (thesis)"), ("specs/membrane.yaml", "membrane (neo-Hookean)"))
CELL = (200, 150)


def main() -> int:
    out = ROOT / "out" / "membrane_still"
    frames = ",".join(str(f) for f in FRAMES)
    sheet = Image.new("RGB", (CELL[0] * len(FRAMES), CELL[1] * len(ROWS)), "white")
    draw = ImageDraw.Draw(sheet)
    for row, (spec, label) in enumerate(ROWS):
        folder = out / Path(spec).stem
        assert povballoon(["render", str(ROOT / spec), "-o", str(folder), "--frames", frames,
                           "--quality", "preview", "--quiet"]) == 0
        for col, frame in enumerate(FRAMES):
            cell = Image.open(folder / f"frame_{frame:04d}.png").convert("RGB").resize(CELL, Image.LANCZOS)
            sheet.paste(cell, (col * CELL[0], row * CELL[1]))
        draw.text((6, row * CELL[1] + 4), label, fill=(40, 40, 40))
    for col, frame in enumerate(FRAMES):
        draw.text((col * CELL[0] + CELL[0] - 60, 4), f"frame {frame}", fill=(40, 40, 40))
    target = ROOT / "docs" / "membrane_vs_atan.png"
    sheet.save(target, optimize=True)
    print(f"wrote {target} ({target.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
