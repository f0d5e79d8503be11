"""Animation assembly: GIF, MP4, contact sheet, onion skin — on synthetic frames."""

from __future__ import annotations

import struct
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from povballoon.output import animate


def _frames(folder: Path, n: int = 7, size: tuple[int, int] = (40, 30)) -> list[Path]:
    """A disc growing over a vertical gradient: smooth shading, a moving edge."""
    w, h = size
    yy, xx = np.mgrid[0:h, 0:w]
    paths = []
    for i in range(n):
        sky = np.stack([40 + 150 * yy / h, 90 + 0 * yy, 200 - 100 * yy / h], axis=-1)
        r = 4 + 2 * i
        inside = (xx - w / 2) ** 2 + (yy - h / 2) ** 2 < r * r
        shade = 120 + 100 * (1 - (xx - w / 2 + r) / (2 * r + 1)).clip(0, 1)
        sky[inside] = np.stack([shade, 20 + 0 * shade, 30 + 0 * shade], axis=-1)[inside]
        path = folder / f"frame_{i + 1:04d}.png"
        Image.fromarray(sky.astype(np.uint8), "RGB").save(path)
        paths.append(path)
    return paths


def test_evenly_spaced_includes_both_ends():
    assert animate.evenly_spaced(48, 8) == [0, 7, 13, 20, 27, 34, 40, 47]
    assert animate.evenly_spaced(3, 8) == [0, 1, 2]
    assert animate.evenly_spaced(1, 8) == [0]


def test_gif_delays_keep_the_true_duration():
    delays = animate.gif_delays(48, 24)
    assert sum(delays) == 200 and set(delays) == {4, 5}
    assert animate.gif_delays(10, 10) == [10] * 10


def test_gif_has_every_frame_loops_and_decodes_to_the_quantised_frames(tmp_path):
    pngs = _frames(tmp_path)
    out = tmp_path / "animation.gif"
    animate.write_gif(pngs, out, fps=12)
    palette = animate.gif_palette(pngs)
    with Image.open(out) as gif:
        assert gif.n_frames == len(pngs)
        assert gif.info["loop"] == 0
        durations = []
        for i, png in enumerate(pngs):
            gif.seek(i)
            durations.append(gif.info["duration"])
            decoded = np.asarray(gif.convert("RGB"))
            expected = np.asarray(Image.open(png).convert("RGB").quantize(
                palette=palette, dither=Image.Dither.NONE).convert("RGB"))
            np.testing.assert_array_equal(decoded, expected)      # the cropped, transparent patches compose exactly
    assert sum(durations) == pytest.approx(1000 * len(pngs) / 12, abs=10)
    assert not list(tmp_path.glob(".animation.gif.*"))            # no temporary left


def test_gif_palette_error_is_small_without_dithering(tmp_path):
    pngs = _frames(tmp_path)
    palette = animate.gif_palette(pngs)
    a = np.asarray(Image.open(pngs[3]).convert("RGB")).astype(int)
    q = np.asarray(Image.open(pngs[3]).convert("RGB").quantize(
        palette=palette, dither=Image.Dither.NONE).convert("RGB")).astype(int)
    assert np.abs(a - q).max() <= 12


def _mp4_boxes(data: bytes) -> list[bytes]:
    boxes, i = [], 0
    while i + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[i:i + 8])
        boxes.append(kind)
        if size < 8:
            break
        i += size
    return boxes


def test_mp4_header_frames_and_duration(tmp_path):
    pngs = _frames(tmp_path, n=12, size=(33, 25))                  # odd: padded to even for yuv420p
    out = tmp_path / "animation.mp4"
    animate.write_mp4(pngs, out, fps=12)
    data = out.read_bytes()
    assert data[4:8] == b"ftyp"
    boxes = _mp4_boxes(data)
    assert boxes.index(b"moov") < boxes.index(b"mdat")             # faststart
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n == 12 and secs == pytest.approx(1.0, abs=0.05)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    reader.close()
    assert tuple(meta["size"]) == (34, 26) and meta["fps"] == pytest.approx(12)


def test_contact_sheet_size_and_stages(tmp_path):
    pngs = _frames(tmp_path, n=7)
    out = tmp_path / "contact_sheet.png"
    animate.write_contact_sheet(pngs, out, stages=4)
    layout = animate.contact_sheet_layout(7, (40, 30), 4)
    assert layout.picks == (0, 2, 4, 6)
    assert (layout.columns, layout.rows) == (2, 2)                # nearer 16:9 than 4 x 1
    with Image.open(out) as sheet:
        assert sheet.size == layout.size
        assert sheet.size == (8 + 2 * (40 + 8), 8 + 2 * (30 + layout.label_height + 8))
        x, y = layout.origin(3)
        np.testing.assert_array_equal(np.asarray(sheet.convert("RGB"))[y:y + 30, x:x + 40],
                                      np.asarray(Image.open(pngs[6]).convert("RGB")))


def test_contact_sheet_grid_for_default_storyboard():
    layout = animate.contact_sheet_layout(48, (480, 360))
    assert len(layout.picks) == 8 and (layout.columns, layout.rows) == (4, 2)
    assert layout.size[0] <= animate.CONTACT_MAX_WIDTH


def test_onion_skin_keeps_last_frame_and_inks_earlier_outlines(tmp_path):
    pngs = _frames(tmp_path, n=7)
    out = tmp_path / "onion_skin.png"
    animate.write_onion_skin(pngs, out, stages=4)
    onion = np.asarray(Image.open(out).convert("RGB")).astype(int)
    last = np.asarray(Image.open(pngs[-1]).convert("RGB")).astype(int)
    assert onion.shape == last.shape
    changed = np.abs(onion - last).max(axis=2) > 8
    assert changed.any()                                          # ghosts drawn
    assert changed[0, :].sum() == 0 and changed[:, 0].sum() == 0  # far from every disc: untouched
    # the first stage's disc (radius 4) leaves a ring inside the last one (radius 16)
    h, w = last.shape[:2]
    ring = changed[h // 2 - 6:h // 2 + 6, w // 2 - 6:w // 2 + 6]
    assert ring.any()


def test_outputs_keys_change_with_frames_and_options():
    gif, mp4, sheet = animate.outputs(24)
    assert [o.name for o in (gif, mp4, sheet)] == ["animation.gif", "animation.mp4", "contact_sheet.png"]
    assert gif.key(["a", "b"]) == gif.key(["a", "b"])
    assert gif.key(["a", "b"]) != gif.key(["a", "c"])
    assert gif.key(["a"]) != animate.outputs(12)[0].key(["a"])
    assert [o.name for o in animate.outputs(24, onion=5)][-1] == "onion_skin.png"
