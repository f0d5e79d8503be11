"""The README's picture of two joined balloons: four frames of specs/two_balloons.yaml and
both balloons' pressure against their volume (the report's rows) on one chart.

    .venv/bin/python docs/make_two_balloons_still.py

Work files go to out/two_balloons_still/; the picture to docs/two_balloons.png.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.cli import main as povballoon  # noqa: E402
from povballoon.output.report import report_rows, sphere_reference  # noqa: E402
from povballoon.scene.build import FrameBuilder  # noqa: E402
from povballoon.storyboard import load  # noqa: E402

SPEC = ROOT / "specs" / "two_balloons.yaml"
FRAMES = (1, 10, 30, 48)
CELL = (240, 150)


def chart(builder: FrameBuilder, width: int, height: int) -> Image.Image:
    """Both balloons' (volume ratio, pressure) per frame over the thin-sphere curve."""
    import matplotlib
    matplotlib.use("Agg")
    import numpy as np
    from matplotlib.figure import Figure

    board = builder.storyboard
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    ax = fig.add_subplot()
    top = 1.0
    join = next(t for t in board.timeline if t.action == "join")
    for balloon, colour in zip(board.balloons, ("#1f52d9", "#db1019")):
        rows = report_rows(board, balloon.id, builder)
        ratio = np.array([r.volume_ratio for r in rows])
        pressure = np.array([r.pressure for r in rows])
        ax.plot(ratio, pressure, "o", ms=2.5, color=colour, label=f"{balloon.id}, frames 1-{len(rows)}")
        for frame, marker, size in ((join.first, "s", 6), (rows[-1].frame, "*", 10)):
            ax.plot(ratio[frame - 1], pressure[frame - 1], marker, ms=size, mfc="none", mec=colour)
        top = max(top, float(ratio.max()))
    ax.plot([], [], "s", ms=6, mfc="none", mec="0.3", label=f"valve opens (frame {join.first})")
    ax.plot([], [], "*", ms=10, mfc="none", mec="0.3", label=f"frame {len(rows)}: equal pressures")
    grid = np.linspace(1.0, top * 1.02, 200)
    ax.plot(grid, sphere_reference(builder, board.balloons[0], grid), "--", color="0.5", lw=1,
            label="thin sphere, closed form")
    ax.set_xlabel("gas volume / rest volume")
    ax.set_ylabel("gauge pressure")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return Image.open(buf).convert("RGB")


def main() -> int:
    out = ROOT / "out" / "two_balloons_still"
    assert povballoon(["render", str(SPEC), "-o", str(out), "--frames", ",".join(map(str, FRAMES)),
                       "--quiet"]) == 0
    width = CELL[0] * 2
    sheet = Image.new("RGB", (width * 2, CELL[1] * 2), "white")
    draw = ImageDraw.Draw(sheet)
    for k, frame in enumerate(FRAMES):
        cell = Image.open(out / f"frame_{frame:04d}.png").convert("RGB").resize(CELL, Image.LANCZOS)
        x, y = (k % 2) * CELL[0], (k // 2) * CELL[1]
        sheet.paste(cell, (x, y))
        draw.text((x + 6, y + 4), f"frame {frame}", fill=(40, 40, 40))
    sheet.paste(chart(FrameBuilder(load(SPEC)), width, CELL[1] * 2), (width, 0))
    target = ROOT / "docs" / "two_balloons.png"
    sheet.save(target, optimize=True)
    print(f"wrote {target} ({target.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
