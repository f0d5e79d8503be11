"""Render the gallery (thesis figures 6.1-6.5) into small PNGs under docs/.

    .venv/bin/python docs/make_gallery.py            # all figures
    .venv/bin/python docs/make_gallery.py 6_2 6_4    # some of them
    .venv/bin/python docs/make_gallery.py spines     # curved spines, the dog, the orbit

Each figure is a row of stages of its storyboard (specs/gallery_*.yaml), like
the thesis' photographs "several successive still images in one picture",
rendered at STAGE_SIZE with the storyboard's own scene, labelled with the frame
number, saved as an adaptive-palette PNG to stay small.  The frames are
compiled into out/gallery/<name>/ (with their textures) and kept there.
"""

from __future__ import annotations

import sys
from pathlib import Path

from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.scene.build import FrameBuilder  # noqa: E402
from povballoon.render.povray import RenderSettings, render_frame  # noqa: E402
from povballoon.storyboard import load  # noqa: E402
from povballoon.storyboard.fonts import default_font, load_font  # noqa: E402

#: largest PNG kept in true colour
MAX_BYTES = 150_000
#: figure -> (storyboard, frames shown, stage size)
FIGURES = {
    "6_1": ("gallery_6_1_blowing.yaml", (1, 10, 20, 32, 48, 72), (200, 200)),
    "6_2": ("gallery_6_2_captions.yaml", (1, 24, 48), (320, 240)),
    "6_3": ("gallery_6_3_textured.yaml", (1, 30, 60), (320, 240)),
    "6_4": ("gallery_6_4_twisted.yaml", (1, 20, 36, 60), (220, 260)),
    "6_5": ("gallery_6_5_squeezed.yaml", (1, 22, 30, 44), (280, 280)),
}
#: figures whose stages come from several storyboards: figure -> ((storyboard, frame), ...), stage size
MIXED = {
    "spines": ((("curved.yaml", 1), ("curved.yaml", 24), ("balloon_dog.yaml", 24),
                ("orbit.yaml", 13), ("orbit.yaml", 37)), (240, 180)),
}


def render_stage(builder: FrameBuilder, out: Path, frame: int, size: tuple[int, int]) -> Image.Image:
    pov = out / f"frame_{frame:04d}.pov"
    pov.write_text(builder.frame_pov(frame), encoding="utf-8")
    png = pov.with_suffix(".png")
    render_frame(pov, png, RenderSettings(size[0], size[1], 0.3, threads=2))
    return Image.open(png).convert("RGB")


def _builder(spec: str, cache: dict) -> tuple[FrameBuilder, Path]:
    """The frame builder of ``spec`` and its folder under out/gallery/ (scene and assets written)."""
    if spec not in cache:
        builder = FrameBuilder(load(ROOT / "specs" / spec))
        out = ROOT / "out" / "gallery" / Path(spec).stem
        out.mkdir(parents=True, exist_ok=True)
        (out / "scene.inc").write_text(builder.scene_include(), encoding="utf-8")
        for name, data in builder.assets().items():
            (out / name).write_bytes(data)
        cache[spec] = (builder, out)
    return cache[spec]


def figure(key: str) -> Path:
    if key in MIXED:
        shown, size = MIXED[key]
    else:
        spec, frames, size = FIGURES[key]
        shown = tuple((spec, f) for f in frames)
    cache: dict = {}
    stages = [render_stage(*_builder(spec, cache), f, size) for spec, f in shown]
    frames = [f for _, f in shown]
    gap = 4
    sheet = Image.new("RGB", (len(stages) * size[0] + (len(stages) - 1) * gap, size[1]), (40, 40, 40))
    font = load_font(default_font(), 13)
    draw = ImageDraw.Draw(sheet)
    for i, (stage, f) in enumerate(zip(stages, frames)):
        x = i * (size[0] + gap)
        sheet.paste(stage, (x, 0))
        label = f"frame {f}"
        draw.rectangle((x + 3, size[1] - 19, x + 9 + draw.textlength(label, font=font), size[1] - 3),
                       fill=(0, 0, 0))
        draw.text((x + 6, size[1] - 18), label, font=font, fill=(255, 255, 255))
    path = ROOT / "docs" / f"gallery_{key}.png"
    sheet.save(path, optimize=True)                  # true colour when it is small enough,
    if path.stat().st_size > MAX_BYTES:              # else an adaptive palette
        sheet.quantize(colors=256, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.FLOYDSTEINBERG) \
            .save(path, optimize=True)
    return path


def main(argv: list[str]) -> int:
    for key in argv or [*FIGURES, *MIXED]:
        path = figure(key)
        print(f"{path.relative_to(ROOT)}: {path.stat().st_size // 1024} KB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
