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


def still_row(spec: str, frames, work: str, picture: str, cell=CELL) -> int:
    """Render ``frames`` of ``spec`` (a path under the repository) into out/``work``/ and put
    them in a row, each labelled with its frame, as docs/``picture``; the render's exit code."""
    out = ROOT / "out" / work
    code = povballoon(["render", str(ROOT / spec), "-o", str(out),
                       "--frames", ",".join(map(str, frames)), "--quiet"])
    if code:
        return code
    sheet = Image.new("RGB", (cell[0] * len(frames), cell[1]))
    for i, frame in enumerate(frames):
        image = Image.open(out / f"frame_{frame:04d}.png").convert("RGB").resize(cell, Image.LANCZOS)
        ImageDraw.Draw(image).text((6, 4), f"frame {frame}", fill=(60, 60, 60))
        sheet.paste(image, (i * cell[0], 0))
    sheet.save(ROOT / "docs" / picture, optimize=True)
    return 0


def main() -> int:
    return still_row("specs/membrane_squash.yaml", FRAMES, "membrane_squash_still", "membrane_squash.png")


if __name__ == "__main__":
    sys.exit(main())
