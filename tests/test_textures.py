"""Text and image textures: fonts, missing glyphs, CJK line breaking, captions, decals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from appearance_scenes import balloon, storyboard
from povballoon.look import textures as T
from povballoon.storyboard import fonts as F
from povballoon.errors import Loc, StoryboardError

PAPER = (0.95, 0.93, 0.88)
INK = (0.1, 0.1, 0.1)


@pytest.fixture(scope="module")
def font() -> Path:
    try:
        return F.default_font()
    except F.FontNotFound as exc:  # pragma: no cover - `make test` installs fonts-wqy-microhei
        pytest.skip(str(exc))


# --- fonts and glyphs -----------------------------------------------------------


def test_default_font_is_a_cjk_font(font):
    assert font.is_file()
    assert F.missing_glyphs(font, "模擬氣球吹氣變形之動畫研究生日快樂") == []


def test_missing_glyphs_finds_what_the_font_cannot_draw(font):
    # WenQuanYi Micro Hei has no Thai and no emoji; spaces need no glyph
    text = "生日 快樂ก😀"
    missing = F.missing_glyphs(font, text)
    assert [ch for _, ch in missing] == ["ก", "😀"]
    assert [text[i] for i, _ in missing] == ["ก", "😀"]


def test_missing_glyph_is_a_located_error_naming_the_character(font):
    with pytest.raises(StoryboardError) as info:
        F.check_glyphs(font, "生日ก", Loc("s.yaml", 7, 13), "balloons[0].decal.text")
    message = str(info.value)
    assert message.startswith("s.yaml:7:13: balloons[0].decal.text: the font ")
    assert "'ก' (U+0E01 THAI CHARACTER KO KAI) at character 3" in message
    assert "font: PATH" in message


def test_unreadable_font_file_is_a_located_error(tmp_path):
    bad = tmp_path / "not_a_font.ttf"
    bad.write_bytes(b"hello")
    with pytest.raises(StoryboardError, match=r"^s.yaml:2:3: decal.font: cannot read font file .*not_a_font.ttf"):
        F.resolve_font(bad, Loc("s.yaml", 2, 3), "decal.font")


def test_decal_text_missing_glyph_is_reported_at_the_decal_text_key(tmp_path, font):
    with pytest.raises(StoryboardError) as info:
        storyboard(tmp_path, balloons=[balloon(decal={"text": "ok ก", "u": [0.1, 0.4], "v": [0.4, 0.6]})])
    (diag,) = info.value.diagnostics
    assert diag.path == "balloons[0].decal.text"
    assert diag.loc.file.endswith("scene.yaml") and diag.loc.line > 1
    assert "U+0E01" in diag.message


def test_unreadable_decal_font_is_a_located_error(tmp_path, font):
    (tmp_path / "broken.ttf").write_bytes(b"not a font")
    with pytest.raises(StoryboardError) as info:
        storyboard(tmp_path, balloons=[balloon(decal={"text": "氣球", "font": "broken.ttf",
                                                      "u": [0.1, 0.4], "v": [0.4, 0.6]})])
    (diag,) = info.value.diagnostics
    assert diag.path == "balloons[0].decal.font" and "cannot read font file" in diag.message


# --- line breaking ----------------------------------------------------------------


def _measure(s: str) -> float:
    """Wide characters 2 units, narrow 1 (like a monospace CJK font)."""
    return float(sum(2 if T._is_wide(c) else 1 for c in s))


def test_cjk_lines_break_between_characters_but_never_before_closing_punctuation():
    text = "氣球吹氣變形的動畫過程，加上中文字幕為背景。「模擬」氣球"
    for width in range(6, 40, 2):
        lines = T.wrap_lines(text, width, _measure)
        assert "".join(lines) == text
        for line in lines[1:]:
            assert line[0] not in T.NO_LINE_START, (width, lines)
        for line in lines[:-1]:
            assert line[-1] not in T.NO_LINE_END, (width, lines)
        assert all(_measure(line) <= width + 2 for line in lines)   # a glued mark may overhang


def test_latin_words_stay_whole_and_spaces_at_breaks_are_dropped():
    text = "a balloon in front of Chinese captions"
    lines = T.wrap_lines(text, 12, _measure)
    assert lines == ["a balloon in", "front of", "Chinese", "captions"]
    assert " ".join(lines) == text


def test_a_word_longer_than_the_line_is_cut_between_characters():
    assert T.wrap_lines("abcdefghij xy", 4, _measure) == ["abcd", "efgh", "ij", "xy"]


def test_explicit_newlines_start_new_lines_and_mixed_text_wraps():
    assert T.wrap_lines("中文\nEnglish", 100, _measure) == ["中文", "English"]
    lines = T.wrap_lines("中文 and English mixed 句子，好。", 16, _measure)
    assert "".join(lines).replace(" ", "") == "中文andEnglishmixed句子，好。"
    assert all(not line.startswith(("，", "。")) for line in lines)


def test_balanced_lines_leave_no_lone_character():
    text = "模擬氣球吹氣變形之動畫研究"           # 13 characters
    greedy = T.wrap_lines(text, 12, _measure)   # 6 + 6 + 1
    assert [len(x) for x in greedy] == [6, 6, 1]
    balanced = T.balanced_lines(text, 12, _measure)
    assert len(balanced) == 3 and min(len(x) for x in balanced) >= 3
    assert "".join(balanced) == text


# --- images -------------------------------------------------------------------------


def _dark(image: Image.Image) -> np.ndarray:
    a = np.asarray(image.convert("L"), dtype=float)
    return a < 100


def test_caption_is_dark_strokes_centred_on_paper(font):
    image = T.caption_image("模擬氣球吹氣變形之動畫研究\n淡江大學 1990", INK, PAPER, font, (640, 480))
    assert image.size == (640, 480) and image.mode == "RGB"
    a = np.asarray(image).astype(int)
    np.testing.assert_array_equal(a[0, 0], [242, 237, 224])           # paper, sRGB bytes
    dark = _dark(image)
    assert 0.05 < dark.mean() < 0.5                                    # legible strokes, mostly paper
    rows, cols = np.nonzero(dark)
    assert abs(cols.mean() - 320) < 40 and abs(rows.mean() - 240) < 40  # centred
    assert cols.min() > 0.05 * 640 and cols.max() < 0.95 * 640          # inside the margins
    assert rows.max() - rows.min() > 0.5 * 480                          # large: fills the page


def test_long_caption_still_fits_and_short_one_is_big(font):
    long = T.caption_image("氣球" * 200, INK, PAPER, font, (320, 240))
    rows, cols = np.nonzero(_dark(long))
    assert cols.min() >= 0.05 * 320 and cols.max() <= 0.95 * 320
    assert rows.min() >= 0.05 * 240 and rows.max() <= 0.95 * 240
    short = T.caption_image("氣", INK, PAPER, font, (320, 240))
    rows, _ = np.nonzero(_dark(short))
    assert rows.max() - rows.min() > 0.2 * 240


def test_text_decal_is_ink_on_transparency_with_the_rectangle_aspect(font):
    image = T.text_decal_image("生日快樂", (1.0, 0.85, 0.2), font, aspect=2.5)
    assert image.mode == "RGBA"
    w, h = image.size
    assert abs(w / h - 2.5) < 0.02
    a = np.asarray(image).astype(int)
    assert a[0, 0, 3] == 0 and a[-1, -1, 3] == 0                      # transparent margins
    solid = a[..., 3] == 255
    assert solid.mean() > 0.05
    np.testing.assert_array_equal(np.unique(a[solid][:, :3], axis=0), [[255, 217, 51]])


def test_user_image_decal_keeps_its_aspect_inside_the_rectangle():
    src = Image.new("RGB", (100, 100), (0, 0, 255))
    image = T.image_decal(src, aspect=2.0)
    assert image.size == (200, 100)
    a = np.asarray(image)
    assert a[50, 100, 3] == 255 and tuple(a[50, 100, :3]) == (0, 0, 255)
    assert a[50, 10, 3] == 0                                           # padded, not stretched


def test_user_image_background_covers_the_frame_cropping_centrally():
    src = Image.new("RGB", (400, 100), (255, 0, 0))
    src.paste((0, 255, 0), (150, 0, 250, 100))                        # a green middle
    image = T.image_background(src, (300, 300))
    assert image.size == (300, 300) and image.mode == "RGB"
    assert tuple(image.getpixel((150, 150))) == (0, 255, 0)


def test_png_bytes_are_deterministic(font):
    a = T.png_bytes(T.caption_image("氣球", INK, PAPER, font, (200, 100)))
    b = T.png_bytes(T.caption_image("氣球", INK, PAPER, font, (200, 100)))
    assert a == b and a.startswith(b"\x89PNG")


def test_asset_names_are_safe():
    assert T.asset_name("red", "decal") == "tex_red_decal.png"
    for bad in ("a b", 'x"', "../x", "x.png"):
        with pytest.raises(ValueError):
            T.asset_name(bad)


def test_backdrop_size_keeps_the_frame_aspect_and_is_legible():
    assert T.backdrop_size(64, 48) == (1024, 768)
    assert T.backdrop_size(1920, 1080) == (1920, 1080)
    w, h = T.backdrop_size(8000, 100)
    assert w <= T.MAX_SIDE and h >= 1


def test_default_font_falls_back_to_fontconfig_then_says_how_to_get_one(monkeypatch, font):
    monkeypatch.setattr(F, "KNOWN_CJK_FONTS", ("/nonexistent/wqy-microhei.ttc",))
    asked = []
    monkeypatch.setattr(F, "_fc_match", lambda pattern: asked.append(pattern) or str(font))
    F.default_font.cache_clear()
    try:
        assert F.default_font() == font                     # found through fc-match
        assert asked[0] == F.FC_PATTERNS[0]
        F.default_font.cache_clear()
        latin = Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf")
        monkeypatch.setattr(F, "_fc_match", lambda pattern: str(latin) if latin.is_file() else None)
        with pytest.raises(F.FontNotFound, match="apt-get install fonts-wqy-microhei"):
            F.default_font()                                 # a Latin-only fallback is not taken
    finally:
        F.default_font.cache_clear()
