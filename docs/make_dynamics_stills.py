"""The README's dynamics stills: a strip of frames of each dynamics spec.

    .venv/bin/python docs/make_dynamics_stills.py [drop|helium|crowd ...] [--from DIR]

specs/drop.yaml (let go at frame 16, on the floor from about frame 26, bouncing),
specs/helium.yaml (let go at frame 24, caught by its string, swaying) and specs/crowd.yaml
(let go at frame 8, falling into the box), each at the frames below.  Frames are rendered
into out/dynamics_still/NAME/ (or read from DIR/NAME/, a render of them at hand); the
strips go to docs/dynamics_NAME.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402

FRAMES = {"drop": (1, 20, 28, 34, 40, 48), "helium": (1, 24, 28, 32, 40, 48), "crowd": (1, 12, 18, 24, 30, 36)}
HEIGHT = 160


def strip(name: str, folder: Path) -> Path:
    frames = FRAMES[name]
    if not all((folder / f"frame_{f:04d}.png").exists() for f in frames):
        assert povballoon(["render", str(ROOT / "specs" / f"{name}.yaml"), "-o", str(folder), "--frames",
                           ",".join(map(str, frames)), "--quiet"]) == 0
    cells = [Image.open(folder / f"frame_{f:04d}.png").convert("RGB") for f in frames]
    width = round(cells[0].width * HEIGHT / cells[0].height)
    sheet = Image.new("RGB", (width * len(cells), HEIGHT), "white")
    draw = ImageDraw.Draw(sheet)
    for k, (frame, cell) in enumerate(zip(frames, cells)):
        sheet.paste(cell.resize((width, HEIGHT), Image.LANCZOS), (k * width, 0))
        draw.text((k * width + 4, 4), f"frame {frame}", fill=(40, 40, 40))
    target = ROOT / "docs" / f"dynamics_{name}.png"
    sheet.save(target, optimize=True)
    print(f"wrote {target} ({target.stat().st_size} bytes)")
    return target


def main(argv: list[str]) -> int:
    source = None
    if "--from" in argv:
        i = argv.index("--from")
        source, argv = Path(argv[i + 1]), argv[:i] + argv[i + 2:]
    for name in argv or list(FRAMES):
        strip(name, (source or ROOT / "out" / "dynamics_still") / name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
