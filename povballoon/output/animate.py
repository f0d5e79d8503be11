"""Animation assembly: rendered frames in, the files people share out.

    animation.gif        every frame, looping, one global palette, no dithering
    animation.mp4        H.264, yuv420p, at the storyboard's fps (imageio-ffmpeg's ffmpeg)
    contact_sheet.png    evenly spaced stages in a grid, each with its frame number
                         (the thesis' figures 6.1-6.5)
    onion_skin.png       optional: earlier stages as fading ghosts over the last one

Everything streams: GIF and MP4 read, convert and write one frame at a time
(the GIF palette comes from a sample of at most :data:`PALETTE_SAMPLES`
frames), so memory does not grow with the number of frames.  Every file is
written under a temporary name and renamed when complete.

The writers are pure functions of the frame PNGs and their options, so
:func:`outputs` gives each a cache key (the pipeline skips an output whose
key is unchanged).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from PIL import GifImagePlugin, Image, ImageDraw, ImageFilter, ImageFont

from ..atomic import replace_durably, temp_path
from ..render.cache import outputs_key

#: bump when an output's bytes change for the same frames and options
ANIMATE_VERSION = 1
#: frames sampled (evenly) to build the GIF's global palette
PALETTE_SAMPLES = 16
#: GIF palette: 255 colours from the frames; index 255 marks "unchanged"
GIF_COLORS = 255
_TRANSPARENT = 255
#: a contact sheet shows this many stages by default (6-12 read well)
CONTACT_STAGES = 8
#: contact sheets are at most this wide (tiles shrink to fit)
CONTACT_MAX_WIDTH = 1600
CONTACT_GAP = 8
CONTACT_PAPER = (250, 250, 247)
CONTACT_INK = (40, 40, 40)
#: onion skin: outline colour; edge strengths (0-255) below the first are not
#: inked (shading steps, noise), above the second fully (silhouettes)
ONION_INK = (30, 40, 70)
ONION_EDGE = (6.0, 24.0)


def _rgb(path: Path) -> Image.Image:
    with Image.open(path) as im:
        return im.convert("RGB")


def evenly_spaced(n: int, k: int) -> list[int]:
    """k (or fewer, if n < k) indices 0..n-1, evenly spaced, first and last included."""
    if n <= 0:
        return []
    k = max(1, min(k, n))
    if k == 1:
        return [n - 1]
    return sorted({round(i * (n - 1) / (k - 1)) for i in range(k)})


def gif_delays(n: int, fps: float) -> list[int]:
    """Per-frame GIF delays in centiseconds whose running sum tracks i / fps exactly
    (24 fps → 4, 4, 5, 4, 4, 4, ... so 24 frames last 1.00 s, not 0.96 s)."""
    return [round(100 * (i + 1) / fps) - round(100 * i / fps) for i in range(n)]


# --- GIF ----------------------------------------------------------------------------


def gif_palette(pngs: Sequence[Path], colors: int = GIF_COLORS, samples: int = PALETTE_SAMPLES) -> Image.Image:
    """A 'P' image carrying the global palette, adapted to sampled frames.

    The sampled frames are halved and stacked into one picture, quantised to
    ``colors`` colours by maximum coverage refined by one k-means pass
    (measured on the default storyboard: worst channel error 10/255, against
    28 for median cut, which starves small highlights); the palette is padded
    to 256 entries with copies of its last colour (so a pixel never needs the
    reserved index 255).
    """
    picks = [pngs[i] for i in evenly_spaced(len(pngs), samples)]
    tiles = [t.reduce(2) if min(t.size) >= 64 else t for t in map(_rgb, picks)]
    width = max(t.width for t in tiles)
    stack = Image.new("RGB", (width, sum(t.height for t in tiles)))
    y = 0
    for t in tiles:
        stack.paste(t, (0, y))
        y += t.height
    quantised = stack.quantize(colors=colors, method=Image.Quantize.MAXCOVERAGE, kmeans=1,
                               dither=Image.Dither.NONE)
    pal = quantised.getpalette()[: 3 * colors]
    used = len(pal) // 3
    pal = pal + pal[-3:] * (256 - used)
    palette = Image.new("P", (1, 1))
    palette.putpalette(pal)
    return palette


def _gif_header(size: tuple[int, int], palette: bytes) -> bytes:
    width, height = size
    screen = b"GIF89a" + struct.pack("<HHBBB", width, height, 0xF7, 0, 0)   # global table, 256 colours
    loop = b"!\xff\x0bNETSCAPE2.0\x03\x01" + struct.pack("<H", 0) + b"\x00"  # loop forever
    return screen + palette + loop


def write_gif(pngs: Sequence[Path], path: Path, fps: float) -> None:
    """``path``: an animated GIF of ``pngs`` at ``fps``, looping forever.

    One global adaptive palette, no dithering (smooth shading stays smooth,
    without speckle).  After the first frame only the rectangle that changed
    is stored, its unchanged pixels transparent, frames left in place
    (disposal 1) — as gifsicle would optimise it.
    """
    if not pngs:
        raise ValueError("no frames to assemble")
    palette_image = gif_palette(pngs)
    palette_bytes = bytes(palette_image.getpalette()[:768])
    delays = gif_delays(len(pngs), fps)
    tmp = temp_path(Path(path), ".gif")
    try:
        with open(tmp, "wb") as f:
            previous: np.ndarray | None = None
            for i, png in enumerate(pngs):
                frame = _rgb(png)
                if i == 0:
                    f.write(_gif_header(frame.size, palette_bytes))
                    size = frame.size
                elif frame.size != size:
                    raise ValueError(f"{png}: size {frame.size} differs from the first frame's {size}")
                indices = np.asarray(frame.quantize(palette=palette_image, dither=Image.Dither.NONE))
                indices = np.minimum(indices, _TRANSPARENT - 1)      # 255 duplicates 254
                params = {"duration": 10 * delays[i], "disposal": 1}
                if previous is None:
                    patch, offset = indices, (0, 0)
                else:
                    changed = indices != previous
                    rows = np.flatnonzero(changed.any(axis=1))
                    cols = np.flatnonzero(changed.any(axis=0))
                    if len(rows) == 0:                               # identical frame: keep the time
                        patch, offset = np.full((1, 1), _TRANSPARENT, np.uint8), (0, 0)
                    else:
                        y0, y1, x0, x1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
                        patch = np.where(changed[y0:y1, x0:x1], indices[y0:y1, x0:x1], _TRANSPARENT)
                        offset = (int(x0), int(y0))
                    params["transparency"] = _TRANSPARENT
                image = Image.fromarray(np.ascontiguousarray(patch, dtype=np.uint8), "P")
                image.putpalette(palette_bytes)
                for chunk in GifImagePlugin.getdata(image, offset, **params):
                    f.write(chunk)
                previous = indices
            f.write(b";")
        replace_durably(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


# --- MP4 ----------------------------------------------------------------------------


def write_mp4(pngs: Sequence[Path], path: Path, fps: float, crf: int = 18) -> None:
    """``path``: H.264 (yuv420p) video of ``pngs`` at ``fps`` through imageio-ffmpeg.

    yuv420p needs even dimensions: an odd last column or row is repeated.
    ``-movflags +faststart`` puts the index first, so it plays while loading.
    """
    import imageio_ffmpeg

    if not pngs:
        raise ValueError("no frames to assemble")
    with Image.open(pngs[0]) as first:
        width, height = first.size
    even_w, even_h = width + width % 2, height + height % 2
    tmp = temp_path(Path(path), ".mp4")
    writer = imageio_ffmpeg.write_frames(
        str(tmp), (even_w, even_h), fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
        quality=None, macro_block_size=1, ffmpeg_log_level="error",
        output_params=["-crf", str(crf), "-preset", "medium", "-movflags", "+faststart"])
    try:
        writer.send(None)
        for png in pngs:
            pixels = np.asarray(_rgb(png))
            if pixels.shape[:2] != (height, width):
                raise ValueError(f"{png}: size differs from the first frame's {width}x{height}")
            if (even_w, even_h) != (width, height):
                pixels = np.pad(pixels, ((0, even_h - height), (0, even_w - width), (0, 0)), mode="edge")
            writer.send(np.ascontiguousarray(pixels))
        writer.close()
        replace_durably(tmp, path)
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise


# --- stills ---------------------------------------------------------------------------


def _font(size: int):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:                                    # Pillow without FreeType
        return ImageFont.load_default()


@dataclass(frozen=True)
class SheetLayout:
    """Where a contact sheet's tiles go."""

    picks: tuple[int, ...]          # 0-based frame indices shown, in order
    columns: int
    rows: int
    tile: tuple[int, int]           # tile width, height (the scaled frame)
    label_height: int
    size: tuple[int, int]           # the sheet's width, height

    def origin(self, i: int) -> tuple[int, int]:
        r, c = divmod(i, self.columns)
        return (CONTACT_GAP + c * (self.tile[0] + CONTACT_GAP),
                CONTACT_GAP + r * (self.tile[1] + self.label_height + CONTACT_GAP))


def contact_sheet_layout(n_frames: int, frame_size: tuple[int, int], stages: int = CONTACT_STAGES,
                         max_width: int = CONTACT_MAX_WIDTH) -> SheetLayout:
    """Layout for ``stages`` evenly spaced frames of ``n_frames``: the grid with
    few empty cells closest to 16:9 (8 stages of a 4:3 frame: 4 x 2; 12: 4 x 3)."""
    picks = tuple(evenly_spaced(n_frames, stages))
    k = len(picks)
    w, h = frame_size

    def badness(columns: int) -> float:
        # few empty cells, and a sheet near 16:9
        rows = math.ceil(k / columns)
        return 0.5 * (columns * rows - k) + abs(math.log(columns * w / (rows * h * 1.15) / (16 / 9)))

    columns = min(range(1, k + 1), key=badness)
    rows = math.ceil(k / columns)
    scale = min(1.0, (max_width - CONTACT_GAP * (columns + 1)) / (columns * w))
    tile = (max(1, int(w * scale)), max(1, int(h * scale)))
    label_height = max(12, min(28, tile[1] // 6))
    size = (CONTACT_GAP + columns * (tile[0] + CONTACT_GAP),
            CONTACT_GAP + rows * (tile[1] + label_height + CONTACT_GAP))
    return SheetLayout(picks, columns, rows, tile, label_height, size)


def write_contact_sheet(pngs: Sequence[Path], path: Path, stages: int = CONTACT_STAGES,
                        frame_numbers: Sequence[int] | None = None) -> None:
    """``path``: a grid of evenly spaced stages, each labelled "frame N"."""
    if not pngs:
        raise ValueError("no frames to assemble")
    numbers = list(frame_numbers) if frame_numbers is not None else list(range(1, len(pngs) + 1))
    with Image.open(pngs[0]) as first:
        layout = contact_sheet_layout(len(pngs), first.size, stages)
    sheet = Image.new("RGB", layout.size, CONTACT_PAPER)
    draw = ImageDraw.Draw(sheet)
    font = _font(max(9, layout.label_height - 4))
    for i, pick in enumerate(layout.picks):
        x, y = layout.origin(i)
        tile = _rgb(pngs[pick])
        if tile.size != layout.tile:
            tile = tile.resize(layout.tile, Image.Resampling.LANCZOS)
        sheet.paste(tile, (x, y))
        draw.text((x + layout.tile[0] / 2, y + layout.tile[1] + layout.label_height / 2),
                  f"frame {numbers[pick]}", fill=CONTACT_INK, font=font, anchor="mm")
    _save_png(sheet, path)


def _edges(image: Image.Image) -> np.ndarray:
    """Edge strength in [0, 1] of an RGB image: (h, w, 1) float32 (Laplacian of the
    slightly blurred grey, so render noise does not read as an edge)."""
    grey = image.convert("L").filter(ImageFilter.GaussianBlur(1.0)).filter(ImageFilter.FIND_EDGES)
    lo, hi = ONION_EDGE
    return np.clip((np.asarray(grey, dtype=np.float32) - lo) / (hi - lo), 0.0, 1.0)[..., None]


def write_onion_skin(pngs: Sequence[Path], path: Path, stages: int = 5, fade: float = 0.6) -> None:
    """``path``: the last of ``stages`` evenly spaced frames, with the outlines of
    the earlier ones drawn over it, fainter the older they are.

    Outlines (silhouettes, folds, highlights) are the edges of each earlier
    stage where the last frame has none; stage i of k is inked with opacity
    ``fade ** (k - 1 - i)`` (the one before the last: 0.6, then 0.36, ...),
    oldest first.  Edges need no idea of what is balloon and what is
    background, so a growing, squeezed or twisted balloon all read right.
    """
    if not pngs:
        raise ValueError("no frames to assemble")
    picks = evenly_spaced(len(pngs), stages)
    last_image = _rgb(pngs[picks[-1]])
    out = np.asarray(last_image, dtype=np.float32).copy()
    free = 1.0 - _edges(last_image)                  # no ink over the last frame's own edges
    ink = np.array(ONION_INK, dtype=np.float32)
    k = len(picks)
    for i, pick in enumerate(picks[:-1]):
        alpha = fade ** (k - 1 - i) * _edges(_rgb(pngs[pick])) * free
        out += alpha * (ink - out)
    _save_png(Image.fromarray(np.clip(np.rint(out), 0, 255).astype(np.uint8), "RGB"), path)


def _save_png(image: Image.Image, path: Path) -> None:
    tmp = temp_path(Path(path), ".png")
    try:
        image.save(tmp, format="PNG", optimize=False)
        replace_durably(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


# --- what the pipeline writes -----------------------------------------------------------


@dataclass(frozen=True)
class Output:
    """One animation file: its name, writer and options (its cache key)."""

    name: str
    writer: Callable[..., None]
    options: dict = field(default_factory=dict)

    def key(self, frame_digests: Sequence[str]) -> str:
        return outputs_key(frame_digests, {"name": self.name, "version": ANIMATE_VERSION, **self.options})

    def write(self, pngs: Sequence[Path], path: Path) -> None:
        self.writer(pngs, path, **self.options)


GIF_NAME = "animation.gif"
MP4_NAME = "animation.mp4"
CONTACT_NAME = "contact_sheet.png"
ONION_NAME = "onion_skin.png"


def outputs(fps: float, *, onion: int | None = None, stages: int = CONTACT_STAGES) -> list[Output]:
    """The animation files of a fully rendered storyboard (onion skin on request)."""
    result = [
        Output(GIF_NAME, write_gif, {"fps": float(fps)}),
        Output(MP4_NAME, write_mp4, {"fps": float(fps)}),
        Output(CONTACT_NAME, write_contact_sheet, {"stages": stages}),
    ]
    if onion:
        result.append(Output(ONION_NAME, write_onion_skin, {"stages": int(onion)}))
    return result
