"""The fonts a storyboard names: the default CJK font, reading a font, glyph coverage.

``font: null`` means the default CJK font of the system: Debian's
``fonts-wqy-microhei`` first, then Noto CJK (known paths, then ``fc-match``).
Any TTF/OTF/TTC path may be given.  A character the font has no glyph for is a
located error (:func:`check_glyphs`), never a tofu box in the picture.

The loader checks fonts here at the boundary; the appearance stage
(:mod:`povballoon.look.textures`) draws with them.
"""

from __future__ import annotations

import functools
import shutil
import subprocess
import unicodedata
from pathlib import Path

from PIL import ImageFont

from ..errors import FontNotFound, Loc, StoryboardError

#: Debian/Ubuntu paths of CJK fonts, in order of preference.
KNOWN_CJK_FONTS = (
    "/usr/share/fonts/truetype/wqy/wqy-microhei.ttc",
    "/usr/share/fonts/truetype/wqy/wqy-zenhei.ttc",
    "/usr/share/fonts/opentype/noto/NotoSansCJK-Regular.ttc",
    "/usr/share/fonts/opentype/noto/NotoSerifCJK-Regular.ttc",
    "/usr/share/fonts/noto-cjk/NotoSansCJK-Regular.ttc",
    "/usr/share/fonts/google-noto-cjk/NotoSansCJK-Regular.ttc",
)
#: fontconfig patterns tried when none of the known paths exists.
FC_PATTERNS = ("WenQuanYi Micro Hei", "Noto Sans CJK TC", "Noto Sans CJK SC", ":lang=zh-tw", ":lang=zh-cn")
#: A character every CJK font has; used to tell a CJK font from fontconfig's fallback.
_CJK_PROBE = "中"
#: A code point no font maps (plane 16 private use): it renders as .notdef.
_NOTDEF_PROBE = "\U0010FFFD"

def _has_cjk(path: str) -> bool:
    try:
        font = ImageFont.truetype(path, 32)
    except OSError:
        return False
    return not _missing_by_rendering(font, _CJK_PROBE)


def _fc_match(pattern: str) -> str | None:
    exe = shutil.which("fc-match")
    if exe is None:
        return None
    try:
        proc = subprocess.run([exe, "-f", "%{file}", pattern], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    path = proc.stdout.strip()
    return path if proc.returncode == 0 and path and Path(path).is_file() else None


@functools.lru_cache(maxsize=1)
def default_font() -> Path:
    """The system's default CJK font (see the module docstring); raises FontNotFound."""
    for path in KNOWN_CJK_FONTS:
        if Path(path).is_file() and _has_cjk(path):
            return Path(path)
    for pattern in FC_PATTERNS:
        path = _fc_match(pattern)
        if path and _has_cjk(path):
            return Path(path)
    raise FontNotFound(
        "no CJK font found on this system (looked for fonts-wqy-microhei and Noto CJK); "
        "install one with: sudo apt-get install fonts-wqy-microhei — or give font: PATH"
    )


@functools.lru_cache(maxsize=64)
def load_font(path: Path, size: int) -> ImageFont.FreeTypeFont:
    """A font file (TTF, OTF, or the first face of a TTC) at ``size`` pixels."""
    return ImageFont.truetype(str(path), int(size), index=0)


def _skip_check(ch: str) -> bool:
    """Characters that need no glyph: spaces, controls, format and combining marks."""
    return ch.isspace() or unicodedata.category(ch) in ("Cc", "Cf", "Mn", "Me", "Zs", "Zl", "Zp")


@functools.lru_cache(maxsize=8)
def _notdef(font: ImageFont.FreeTypeFont) -> tuple:
    mask = font.getmask(_NOTDEF_PROBE)
    return mask.size, bytes(mask)


def _missing_by_rendering(font: ImageFont.FreeTypeFont, ch: str) -> bool:
    mask = font.getmask(ch)
    return (mask.size, bytes(mask)) == _notdef(font)


@functools.lru_cache(maxsize=8)
def _cmap(path: str) -> frozenset[int] | None:
    """The font's character map by fontTools, or None when fontTools is absent."""
    try:
        from fontTools.ttLib import TTFont
    except ImportError:
        return None
    try:
        font = TTFont(path, fontNumber=0, lazy=True)
        return frozenset(font.getBestCmap() or {})
    except Exception:  # noqa: BLE001 - any parse failure: fall back to rendering
        return None


def missing_glyphs(font_path: Path, text: str) -> list[tuple[int, str]]:
    """(index in ``text``, character) of every character the font cannot draw.

    By the font's cmap when fontTools is installed, else by comparing Pillow's
    rendering of the character with that of the font's .notdef glyph.
    """
    cmap = _cmap(str(font_path))
    font = None if cmap is not None else load_font(Path(font_path), 48)
    missing = []
    for i, ch in enumerate(text):
        if _skip_check(ch):
            continue
        absent = (ord(ch) not in cmap) if cmap is not None else _missing_by_rendering(font, ch)
        if absent:
            missing.append((i, ch))
    return missing


def _describe(ch: str) -> str:
    name = unicodedata.name(ch, "")
    return f"{ch!r} (U+{ord(ch):04X}{' ' + name if name else ''})"


def resolve_font(font: Path | None, loc: Loc, path: str) -> Path:
    """The font file to use: ``font`` if readable, else the default CJK font.

    Raises StoryboardError located at ``loc`` / ``path`` (the ``font`` key).
    """
    if font is None:
        try:
            return default_font()
        except FontNotFound as exc:
            raise StoryboardError.at(loc, path, str(exc)) from None
    try:
        load_font(Path(font), 32)
    except OSError as exc:
        raise StoryboardError.at(loc, path, f"cannot read font file {font}: {exc}") from None
    return Path(font)


def glyph_problem(font: Path | None, text: str, *, unreadable: bool = True) -> str | None:
    """What is wrong with drawing ``text`` in ``font`` (None: the default CJK font), or None.

    No font found, an unreadable font file (unless ``unreadable`` is False:
    then it is left for the texture stage to report), or the characters the
    font has no glyph for.
    """
    try:
        font_path = default_font() if font is None else Path(font)
        load_font(font_path, 32)
    except FontNotFound as exc:
        return str(exc)
    except OSError as exc:
        return f"cannot read font file {font}: {exc}" if unreadable else None
    missing = missing_glyphs(font_path, text)
    if not missing:
        return None
    shown = ", ".join(f"{_describe(ch)} at character {i + 1}" for i, ch in missing[:5])
    more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
    return (f"the font {font_path.name} has no glyph for {shown}{more} "
            f"(choose a font that has them with `font: PATH`)")


def check_glyphs(font_path: Path, text: str, loc: Loc, path: str) -> None:
    """Raise a located StoryboardError naming every character the font lacks."""
    problem = glyph_problem(font_path, text)
    if problem is not None:
        raise StoryboardError.at(loc, path, problem)
