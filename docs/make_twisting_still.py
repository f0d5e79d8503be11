"""The README's twisting pictures: a storyboard of twists made (its last frame) and a contact
sheet of the making (every few frames, numbered).

    .venv/bin/python docs/make_twisting_still.py [dog|chain|sword]

dog (the default): specs/balloon_dog_twisted.yaml into out/twisting_dog/, docs/twisting_dog.png
and docs/twisting_dog_sheet.png (every sixth frame); sword: specs/sword.yaml into
out/twisting_sword/, docs/twisting_sword.png and docs/twisting_sword_sheet.png (every fifth);
chain: specs/bubble_chain.yaml into out/twisting_still/, docs/twisting_made.png and docs/twisting_sheet.png (every fourth).  The
states persist in the output folder, so a second run reuses the solves.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402
from povballoon.storyboard import load  # noqa: E402

#: name: (storyboard, output folder, the still, the sheet, every how many frames the sheet shows)
PICTURES = {
    "dog": ("balloon_dog_twisted.yaml", "twisting_dog", "twisting_dog.png", "twisting_dog_sheet.png", 6),
    "chain": ("bubble_chain.yaml", "twisting_still", "twisting_made.png", "twisting_sheet.png", 4),
    "sword": ("sword.yaml", "twisting_sword", "twisting_sword.png", "twisting_sword_sheet.png", 5),
}
COLUMNS = 5


def main(argv: list[str]) -> int:
    spec_name, folder, still, sheet_name, every = PICTURES[argv[0] if argv else "dog"]
    spec = ROOT / "specs" / spec_name
    out = ROOT / "out" / folder
    frames = load(spec).output.frames
    shown = sorted(set(range(every, frames + 1, every)) | {frames})
    assert povballoon(["render", str(spec), "-o", str(out), "--frames", ",".join(map(str, shown)), "--quiet"]) == 0
    Image.open(out / f"frame_{frames:04d}.png").convert("RGB").quantize(128).save(ROOT / "docs" / still, optimize=True)
    cells = [Image.open(out / f"frame_{f:04d}.png").convert("RGB") for f in shown]
    w, h = cells[0].size[0] // 2, cells[0].size[1] // 2
    rows = (len(cells) + COLUMNS - 1) // COLUMNS
    sheet = Image.new("RGB", (COLUMNS * w, rows * h), cells[0].getpixel((0, 0)))   # the backdrop's colour
    draw = ImageDraw.Draw(sheet)
    for i, (f, cell) in enumerate(zip(shown, cells)):
        x, y = (i % COLUMNS) * w, (i // COLUMNS) * h
        sheet.paste(cell.resize((w, h), Image.LANCZOS), (x, y))
        label = f"frame {f}"                    # white on a dark box: readable on backdrop and floor
        box = draw.textbbox((x + 6, y + 4), label)
        draw.rectangle((box[0] - 3, box[1] - 2, box[2] + 3, box[3] + 2), fill=(30, 30, 30))
        draw.text((x + 6, y + 4), label, fill=(255, 255, 255))
    sheet.quantize(128).save(ROOT / "docs" / sheet_name, optimize=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
