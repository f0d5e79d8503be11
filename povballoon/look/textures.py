"""Images the scene needs, made with Pillow: text and image decals, backgrounds.

The thesis had "a Chinese-character texture system" (中文字的紋理製作系統) that
turned a string into a texture for the balloon's skin or the backdrop; this is
it.  Everything here takes values and returns images (or PNG bytes); it writes
no files and reads only fonts and the user's own images.  The emitter refers to
the results only by file names it makes itself (:func:`asset_name`), never by
a storyboard string.

Fonts are found and checked by :mod:`povballoon.storyboard.fonts` (the loader
checks them at the boundary; a missing glyph is a located error, never a tofu
box in the picture).

Line breaking (:func:`wrap_lines`) is CJK-aware: a line may break between any
two wide (CJK) characters and at spaces, never inside a Latin word (unless the
word alone is wider than the line), never before closing punctuation such as
``，。」`` nor after opening punctuation such as ``「（`` (kinsoku).
"""

from __future__ import annotations

import io
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from ..errors import Loc, StoryboardError
from ..storyboard.fonts import check_glyphs, load_font, resolve_font

#: Safe names of generated images: the only file names that reach POV-Ray text.
ASSET_NAME = re.compile(r"tex_[A-Za-z0-9_]+\.png\Z")
#: Largest side of a generated or converted image, in pixels.
MAX_SIDE = 2048

# Kinsoku: characters a line may not start with (closing punctuation, small
# kana, prolonged sound mark) and may not end with (opening punctuation).
NO_LINE_START = set("、。，．,.!?！？:;：；）)]】〕〉》」』〗〙〛｝}’”»›ー々〻ゝゞヽヾぁぃぅぇぉっゃゅょゎァィゥェォッャュョヮヵヶ…‥・·%％")
NO_LINE_END = set("（([【〔〈《「『〖〘〚｛{‘“«‹")


#: file name of a storyboard's generated or converted background image
BACKGROUND_ASSET = "tex_background.png"


def decal_asset(balloon_id: str) -> str:
    """File name of a balloon's decal image (the id is a checked identifier)."""
    return asset_name(balloon_id, "decal")


def asset_name(*parts: str) -> str:
    """``tex_<part>_<part>.png``, checked against :data:`ASSET_NAME`."""
    name = "tex_" + "_".join(parts) + ".png"
    if not ASSET_NAME.match(name):
        raise ValueError(f"not a safe texture name: {name!r}")
    return name


def png_bytes(image: Image.Image) -> bytes:
    """The image as PNG bytes: no metadata, so the same pixels give the same bytes."""
    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=False, compress_level=9)
    return buf.getvalue()


# --- line breaking ------------------------------------------------------------


def _is_wide(ch: str) -> bool:
    return unicodedata.east_asian_width(ch) in ("W", "F")


def _units(paragraph: str) -> list[str]:
    """Unbreakable units of a paragraph; a run of spaces is the unit ``" "``.

    A wide (CJK) character is a unit and a run of narrow non-space characters
    (a Latin word with its punctuation) is a unit; then kinsoku glues a unit
    that starts with closing punctuation to the unit before it, and the unit
    after opening punctuation to it.
    """
    tokens: list[str] = []
    for ch in paragraph:
        if ch.isspace():
            if not tokens or tokens[-1] != " ":
                tokens.append(" ")
        elif _is_wide(ch) or not tokens or tokens[-1] == " " or _is_wide(tokens[-1][-1]):
            tokens.append(ch)
        else:
            tokens[-1] += ch
    units: list[str] = []
    for tok in tokens:
        if tok != " " and units and units[-1] != " " and (
                tok[0] in NO_LINE_START or units[-1][-1] in NO_LINE_END):
            units[-1] += tok
        else:
            units.append(tok)
    return units


def _split_long(unit: str, width: float, measure) -> list[str]:
    """A unit wider than the line, cut between characters (the last resort)."""
    pieces, current = [], ""
    for ch in unit:
        if current and measure(current + ch) > width:
            pieces.append(current)
            current = ch
        else:
            current += ch
    return pieces + [current]


def wrap_lines(text: str, width: float, measure) -> list[str]:
    """Greedy CJK-aware wrapping of ``text`` into lines no wider than ``width``.

    ``measure(s) -> float`` gives a string's width; a line's width is taken as
    the sum of its units' widths (each measured once), so wrapping is linear in
    the length of the text.  Explicit newlines are kept; spaces at a line break
    are dropped.
    """
    widths: dict[str, float] = {}

    def w(unit: str) -> float:
        if unit not in widths:
            widths[unit] = measure(unit)
        return widths[unit]

    lines: list[str] = []
    for paragraph in text.split("\n"):
        line, line_w, space = "", 0.0, False
        for unit in _units(paragraph):
            if unit == " ":
                space = bool(line)
                continue
            gap = w(" ") if space else 0.0
            if line and line_w + gap + w(unit) <= width:
                line, line_w = line + (" " if space else "") + unit, line_w + gap + w(unit)
            else:
                if line:
                    lines.append(line)
                if w(unit) <= width:
                    line, line_w = unit, w(unit)
                else:
                    pieces = _split_long(unit, width, measure)
                    lines.extend(pieces[:-1])
                    line, line_w = pieces[-1], measure(pieces[-1])
            space = False
        lines.append(line)
    return lines


def balanced_lines(text: str, width: float, measure) -> list[str]:
    """:func:`wrap_lines`, then each paragraph re-wrapped at the narrowest width
    that keeps its number of lines, so the last line is not a lone character."""
    lines: list[str] = []
    for paragraph in text.split("\n"):
        n = len(wrap_lines(paragraph, width, measure))
        lo, hi = width / max(n, 1) * 0.5, width
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            if len(wrap_lines(paragraph, mid, measure)) <= n:
                hi = mid
            else:
                lo = mid
        lines.extend(wrap_lines(paragraph, hi, measure))
    return lines


# --- drawing ------------------------------------------------------------------


def _srgb8(color) -> tuple[int, int, int]:
    c = np.clip(np.asarray(color, dtype=np.float64), 0.0, 1.0)
    return tuple(int(x) for x in np.rint(c * 255.0))


@dataclass(frozen=True)
class TextBlock:
    lines: tuple[str, ...]
    font_size: int
    line_height: float
    width: float
    height: float


def _block(text: str, font_path: Path, size: int, max_width: float | None) -> TextBlock:
    font = load_font(font_path, size)
    measure = font.getlength
    lines = balanced_lines(text, max_width, measure) if max_width else text.split("\n")
    line_height = 1.3 * size
    width = max((measure(line) for line in lines), default=0.0)
    return TextBlock(tuple(lines), size, line_height, width, line_height * len(lines))


def _draw_block(image: Image.Image, block: TextBlock, font_path: Path, fill) -> None:
    """Draw the lines centred in the image, each centred horizontally."""
    font = load_font(font_path, block.font_size)
    draw = ImageDraw.Draw(image)
    W, H = image.size
    top = (H - block.height) / 2.0
    for k, line in enumerate(block.lines):
        cy = top + (k + 0.5) * block.line_height
        draw.text((W / 2.0, cy), line, font=font, fill=fill, anchor="mm")


def caption_image(text: str, color, paper, font_path: Path, size: tuple[int, int]) -> Image.Image:
    """A caption: ``text`` in ``color`` on ``paper``, wrapped, centred, as large as fits.

    size: (width, height) in pixels.  Margins are 8% of the width and height;
    the font size is the largest (up to a third of the height) whose wrapped
    block fits, so a short caption is big and a long one still fits.
    """
    W, H = size
    image = Image.new("RGB", (W, H), _srgb8(paper))
    if not text.strip():
        return image
    max_w, max_h = 0.84 * W, 0.84 * H
    lo, hi = 6, max(7, int(H / 3))
    best = _block(text, font_path, lo, max_w)
    while lo <= hi:                          # largest size whose block fits
        mid = (lo + hi) // 2
        block = _block(text, font_path, mid, max_w)
        if block.height <= max_h and block.width <= max_w:
            best, lo = block, mid + 1
        else:
            hi = mid - 1
    _draw_block(image, best, font_path, _srgb8(color))
    return image


def _best_lines(text: str, font_path: Path, aspect: float, size: int) -> TextBlock:
    """The wrapping of ``text`` whose block aspect is nearest ``aspect`` (w / h).

    1 to 6 lines per paragraph, and never more than half as many lines as the
    longest paragraph has units (a CJK character, a word): a tall thin box does
    not re-lay 我愛你 one character per line (it keeps the line, smaller).
    """
    font = load_font(font_path, size)
    paragraphs = text.split("\n")
    natural = max(font.getlength(p) for p in paragraphs) or 1.0
    units = max(sum(1 for u in _units(p) if u != " ") for p in paragraphs)
    best, best_err = None, None
    for n in range(1, min(6, max(1, units // 2)) + 1):
        block = _block(text, font_path, size, natural / n * 1.02 if n > 1 else None)
        if block.height <= 0 or block.width <= 0:
            continue
        err = abs(np.log((block.width / block.height) / aspect))
        if best is None or err < best_err - 1e-9:
            best, best_err = block, err
    return best


def text_decal_image(text: str, color, font_path: Path, aspect: float, height: int = 256) -> Image.Image:
    """Text for the skin: RGBA, ``color`` ink on full transparency.

    The image has the aspect (width / height) of the decal's rectangle as it
    lies on the balloon, so the letters are not distorted; the text is wrapped
    to the number of lines that best fills it, centred, with a 6% margin.
    """
    aspect = float(np.clip(aspect, 1.0 / 16.0, 16.0))
    H = int(height)
    W = int(round(H * aspect))
    if W > MAX_SIDE:
        W, H = MAX_SIDE, max(8, int(round(MAX_SIDE / aspect)))
    ink = _srgb8(color)
    image = Image.new("RGBA", (max(W, 8), max(H, 8)), ink + (0,))
    if not text.strip():
        return image
    probe = 100
    block = _best_lines(text, font_path, W / H, probe)
    scale = min(0.88 * W / max(block.width, 1e-9), 0.88 * H / max(block.height, 1e-9))
    size = max(4, int(probe * scale))
    block = _block("\n".join(block.lines), font_path, size, None)
    _draw_block(image, block, font_path, ink + (255,))
    return image


#: the text of a print fills this fraction of its picture's width and height
PRINT_FILL = 0.92


def _print_block(text: str, font_path: Path, size: int) -> TextBlock:
    """The text of a print at font ``size``: its lines as written (no wrapping)."""
    return _block(text, font_path, size, None)


def text_print_aspect(text: str, font_path: Path) -> float:
    """Width over height of a print of ``text`` (lines as written, PRINT_FILL margins)."""
    block = _print_block(text, font_path, 100)
    return max(block.width, 1e-9) / max(block.height, 1e-9)


def text_print_image(text: str, color, font_path: Path, width: int) -> Image.Image:
    """A print of ``text``: RGBA, ``color`` ink on full transparency, ``width`` pixels wide
    (at most MAX_SIDE each way), its lines as written, centred, filling PRINT_FILL of it."""
    aspect = float(np.clip(text_print_aspect(text, font_path), 1.0 / 64.0, 64.0))
    W = int(np.clip(width, 8, MAX_SIDE))
    H = int(round(W / aspect))
    if H > MAX_SIDE:
        W, H = max(8, int(round(MAX_SIDE * aspect))), MAX_SIDE
    ink = _srgb8(color)
    image = Image.new("RGBA", (W, max(H, 8)), ink + (0,))
    probe = _print_block(text, font_path, 100)
    scale = min(PRINT_FILL * W / max(probe.width, 1e-9), PRINT_FILL * max(H, 8) / max(probe.height, 1e-9))
    _draw_block(image, _print_block(text, font_path, max(4, int(100 * scale))), font_path, ink + (255,))
    return image


def image_print(image: Image.Image, width: int) -> Image.Image:
    """A user image as a print: RGBA, ``width`` pixels wide (its own aspect; at most MAX_SIDE each way)."""
    image = image.convert("RGBA")
    w, h = image.size
    W = int(np.clip(width, 8, MAX_SIDE))
    H = max(1, int(round(W * h / w)))
    if H > MAX_SIDE:
        W, H = max(1, int(round(MAX_SIDE * w / h))), MAX_SIDE
    return image.resize((W, H), Image.LANCZOS)


def _limit(image: Image.Image, max_side: int = MAX_SIDE) -> Image.Image:
    w, h = image.size
    k = max(w, h) / max_side
    if k > 1:
        image = image.resize((max(1, round(w / k)), max(1, round(h / k))), Image.LANCZOS)
    return image


def open_image(path: Path, loc: Loc, key_path: str) -> Image.Image:
    """A user's image, loaded fully; a located StoryboardError if it can't be read."""
    try:
        with Image.open(path) as im:
            im.load()
            return im.copy()
    except (OSError, ValueError, Image.DecompressionBombError) as exc:
        raise StoryboardError.at(loc, key_path, f"cannot read image {path}: {exc}") from None


def image_decal(image: Image.Image, aspect: float) -> Image.Image:
    """A user image for the skin: RGBA, fitted (whole, centred) into the decal's aspect."""
    image = _limit(image.convert("RGBA"))
    w, h = image.size
    aspect = float(np.clip(aspect, 1.0 / 16.0, 16.0))
    if w / h > aspect:
        W, H = w, max(1, round(w / aspect))
    else:
        W, H = max(1, round(h * aspect)), h
    canvas = Image.new("RGBA", (W, H), (0, 0, 0, 0))
    canvas.paste(image, ((W - w) // 2, (H - h) // 2))
    return _limit(canvas)


def image_background(image: Image.Image, size: tuple[int, int]) -> Image.Image:
    """A user image as a backdrop: RGB, scaled to cover ``size`` and cropped centrally."""
    image = image.convert("RGBA")
    flat = Image.new("RGBA", image.size, (255, 255, 255, 255))
    flat.alpha_composite(image)
    image = flat.convert("RGB")
    W, H = size
    w, h = image.size
    k = max(W / w, H / h)
    sw, sh = max(W, round(w * k)), max(H, round(h * k))
    image = image.resize((sw, sh), Image.LANCZOS)
    left, top = (sw - W) // 2, (sh - H) // 2
    return image.crop((left, top, left + W, top + H))


def mean_color(image: Image.Image) -> tuple[float, float, float]:
    """Mean sRGB colour of an image, 0..1 (for POV-Ray's background beyond the plane)."""
    a = np.asarray(image.convert("RGB"), dtype=np.float64) / 255.0
    return tuple(float(x) for x in np.round(a.reshape(-1, 3).mean(axis=0), 4))


# --- the images of a storyboard -----------------------------------------------------


def backdrop_size(width: int, height: int) -> tuple[int, int]:
    """Pixel size of a generated or converted background: the frame's aspect,
    at least 1024 wide (legible text even for small frames), at most MAX_SIDE."""
    aspect = width / height
    W = int(min(max(width, 1024), MAX_SIDE))
    H = int(round(W / aspect))
    if H > MAX_SIDE:
        H, W = MAX_SIDE, int(round(MAX_SIDE * aspect))
    return W, H


def _key(node, key: str) -> tuple[Loc, str]:
    path = f"{node.path}.{key}" if node.path else key
    return node.loc_of(key), path


def _decal_font(decal) -> Path:
    font = resolve_font(decal.font, *_key(decal, "font"))
    check_glyphs(font, decal.text, *_key(decal, "text"))
    return font


def decal_image(decal, aspect: float, height: int = 256) -> Image.Image:
    """The RGBA image of a balloon's ``decal`` (text or image) in a u x v box, for its
    aspect on the skin; a text's is ``height`` pixels high (a user image keeps its pixels)."""
    if decal.text is not None:
        return text_decal_image(decal.text, decal.color, _decal_font(decal), aspect, height)
    return image_decal(open_image(decal.image, *_key(decal, "image")), aspect)


def print_aspect(decal) -> float:
    """Width over height of a ``facing`` decal's picture (its text as written, or its image)."""
    if decal.text is not None:
        return text_print_aspect(decal.text, _decal_font(decal))
    w, h = open_image(decal.image, *_key(decal, "image")).size
    return w / h


def print_image(decal, width: int) -> Image.Image:
    """The RGBA picture of a ``facing`` decal, ``width`` pixels wide."""
    if decal.text is not None:
        return text_print_image(decal.text, decal.color, _decal_font(decal), width)
    return image_print(open_image(decal.image, *_key(decal, "image")), width)


def background_image(background, width: int, height: int) -> Image.Image | None:
    """The RGB image of an image or text background (None for a colour)."""
    size = backdrop_size(width, height)
    if background.text is not None:
        text = background.text
        font = resolve_font(text.font, *_key(text, "font"))
        check_glyphs(font, text.content, *_key(text, "content"))
        return caption_image(text.content, text.color, text.paper, font, size)
    if background.image is not None:
        return image_background(open_image(background.image, *_key(background, "image")), size)
    return None


def cameras(storyboard) -> list[tuple[tuple[float, float, float], float]]:
    """(location, angle) of every place the camera stands still or passes a key."""
    cam = storyboard.camera
    if cam.keys is None:
        return [(tuple(cam.location), float(cam.angle))]
    return [(tuple(k.location), float(k.angle)) for k in cam.keys]


def skin_stretch(storyboard, balloon) -> float:
    """How much a membrane's inflate tracks stretch its rest skin at most, linearly: the
    cube root of their largest volume ratio (1 for the atan puff, which barely stretches)."""
    volumes = [max(t.volume) for t in storyboard.timeline
               if getattr(t, "action", None) == "inflate" and t.balloon == balloon.id]
    return float(max(volumes, default=1.0)) ** (1.0 / 3.0) if balloon.physics is not None else 1.0


def decal_pixels(storyboard, balloon, length: float, point) -> int:
    """Texture pixels for ``length`` of a decal at ``point`` of the rest skin: from its size on
    screen as the nearest camera sees it, its skin's stretch, within the texture limits."""
    from .decal import screen_pixels, texture_side

    on_screen = screen_pixels(length, point, cameras(storyboard), storyboard.output.width)
    return texture_side(on_screen, skin_stretch(storyboard, balloon))


def storyboard_assets(storyboard, rest_surface, placement=None) -> dict[str, bytes]:
    """Every image a storyboard's frames refer to: {generated file name: PNG bytes}.

    rest_surface(balloon) -> Surface gives the rest skin (a box decal's aspect and
    size); placement(balloon) -> PrintPlacement a ``facing`` decal's place on it
    (its size).  A decal's picture has as many pixels as its size on screen needs
    (:func:`decal_pixels`).  Names: ``tex_background.png``, ``tex_<balloon id>_decal.png``.
    """
    from .appearance import decal_extent

    assets: dict[str, bytes] = {}
    out = storyboard.output
    image = background_image(storyboard.background, out.width, out.height)
    if image is not None:
        assets[BACKGROUND_ASSET] = png_bytes(image)
    for balloon in storyboard.balloons:
        decal = balloon.decal
        if decal is None:
            continue
        if decal.facing is not None:
            where = placement(balloon)
            picture = print_image(decal, decal_pixels(storyboard, balloon, where.width, where.centre))
        else:
            width, height, centre = decal_extent(rest_surface(balloon), decal.u, decal.v)
            picture = decal_image(decal, width / height, decal_pixels(storyboard, balloon, height, centre))
        assets[decal_asset(balloon.id)] = png_bytes(picture)
    return assets
