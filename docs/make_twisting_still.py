"""The README's twisting pictures: specs/bubble_chain.yaml made (its last frame) and a contact
sheet of the making (every fourth frame, numbered).

    .venv/bin/python docs/make_twisting_still.py

Renders the storyboard's frames into out/twisting_still/ (its states persist there, so a
second run reuses the solves) and writes docs/twisting_made.png (the last frame) and
docs/twisting_sheet.png (frames 4, 8, ..., and the last, in rows of five, at half size).
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402
from povballoon.storyboard import load  # noqa: E402

SPEC = ROOT / "specs" / "bubble_chain.yaml"
COLUMNS = 5


def main() -> int:
    out = ROOT / "out" / "twisting_still"
    frames = load(SPEC).output.frames
    shown = sorted(set(range(4, frames + 1, 4)) | {frames})
    assert povballoon(["render", str(SPEC), "-o", str(out), "--frames", ",".join(map(str, shown)), "--quiet"]) == 0
    Image.open(out / f"frame_{frames:04d}.png").convert("RGB").quantize(128).save(ROOT / "docs" / "twisting_made.png",
                                                                                 optimize=True)
    cells = [Image.open(out / f"frame_{f:04d}.png").convert("RGB") for f in shown]
    w, h = cells[0].size[0] // 2, cells[0].size[1] // 2
    rows = (len(cells) + COLUMNS - 1) // COLUMNS
    sheet = Image.new("RGB", (COLUMNS * w, rows * h), cells[0].getpixel((0, 0)))   # the backdrop's colour
    draw = ImageDraw.Draw(sheet)
    for i, (f, cell) in enumerate(zip(shown, cells)):
        x, y = (i % COLUMNS) * w, (i // COLUMNS) * h
        sheet.paste(cell.resize((w, h), Image.LANCZOS), (x, y))
        draw.text((x + 6, y + 4), f"frame {f}", fill=(40, 40, 40))
    sheet.quantize(128).save(ROOT / "docs" / "twisting_sheet.png", optimize=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
