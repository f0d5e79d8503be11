"""The README's pinch still: specs/membrane_squash.yaml blown (frame 24), pinched (34, and
41 at the full 0.4) and letting go (52), in a row.

    .venv/bin/python docs/make_membrane_squash_still.py

Work files go to out/membrane_squash_still/; the picture to docs/membrane_squash.png.
(The membrane is solved for frames 1..52 first: about two minutes.)
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402

FRAMES = (24, 34, 41, 52)
CELL = (240, 180)


def main() -> int:
    out = ROOT / "out" / "membrane_squash_still"
    code = povballoon(["render", str(ROOT / "specs" / "membrane_squash.yaml"), "-o", str(out),
                       "--frames", ",".join(map(str, FRAMES)), "--quiet"])
    if code:
        return code
    sheet = Image.new("RGB", (CELL[0] * len(FRAMES), CELL[1]))
    for i, frame in enumerate(FRAMES):
        cell = Image.open(out / f"frame_{frame:04d}.png").convert("RGB").resize(CELL, Image.LANCZOS)
        ImageDraw.Draw(cell).text((6, 4), f"frame {frame}", fill=(60, 60, 60))
        sheet.paste(cell, (i * CELL[0], 0))
    sheet.save(ROOT / "docs" / "membrane_squash.png", optimize=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
