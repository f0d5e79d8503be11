"""Incremental rendering: unchanged frames are not rendered twice
(docs/contract.md#output-and-determinism)."""

from __future__ import annotations

import json

import pytest

from povballoon.render.cache import (CACHE_FORMAT, MANIFEST_NAME, Manifest, SceneInputs, digest, frame_key,
                                     storyboard_digest)
from povballoon.pipeline import render_frames
from povballoon.storyboard import load, loads

from render_helpers import STRIP, FakeBackend


def _edited(old: str, new: str):
    text = STRIP.read_text()
    assert old in text
    return loads(text.replace(old, new), str(STRIP), base=STRIP.parent)


def test_unchanged_storyboard_renders_nothing(tmp_path):
    first = FakeBackend()
    report = render_frames(load(STRIP), tmp_path, backend=first)
    assert first.rendered == [1, 2, 3, 4, 5, 6] and report.cached == []
    again = FakeBackend()
    report = render_frames(load(STRIP), tmp_path, backend=again)
    assert again.rendered == [] and report.cached == [1, 2, 3, 4, 5, 6]
    assert report.outputs == [] and len(report.outputs_cached) == 3       # GIF, MP4, sheet not remade


def test_one_track_changed_renders_exactly_its_frames(tmp_path):
    render_frames(load(STRIP), tmp_path, backend=FakeBackend())
    before = {f: (tmp_path / f"frame_{f:04d}.pov").read_bytes() for f in range(1, 7)}
    # the twist runs over frames 3-6: another law changes the frames strictly inside it
    board = _edited("angle: [0, 90], law: linear", "angle: [0, 90], law: acceleration")
    backend = FakeBackend()
    report = render_frames(board, tmp_path, backend=backend)
    changed = [f for f in range(1, 7) if (tmp_path / f"frame_{f:04d}.pov").read_bytes() != before[f]]
    assert changed == [4, 5]
    assert backend.rendered == [4, 5] and report.cached == [1, 2, 3, 6]
    assert {p.name for p in report.outputs} == {"animation.gif", "animation.mp4", "contact_sheet.png"}


def test_force_renders_everything(tmp_path):
    render_frames(load(STRIP), tmp_path, backend=FakeBackend())
    backend = FakeBackend()
    render_frames(load(STRIP), tmp_path, backend=backend, force=True)
    assert backend.rendered == [1, 2, 3, 4, 5, 6]


def test_scene_include_options_and_povray_version_are_in_the_key(tmp_path):
    render_frames(load(STRIP), tmp_path, backend=FakeBackend())
    backend = FakeBackend(version="POV-Ray fake 2.0")
    render_frames(load(STRIP), tmp_path, backend=backend)
    assert backend.rendered == [1, 2, 3, 4, 5, 6]                          # another POV-Ray
    backend = FakeBackend(version="POV-Ray fake 2.0")
    render_frames(load(STRIP), tmp_path, backend=backend, quality="preview")
    assert backend.rendered == [1, 2, 3, 4, 5, 6]                          # other options
    backend = FakeBackend(version="POV-Ray fake 2.0")
    render_frames(_edited("angle: 40}", "angle: 41}"), tmp_path, backend=backend, quality="preview")
    assert backend.rendered == [1, 2, 3, 4, 5, 6]                          # the camera is in scene.inc


def test_png_edited_or_deleted_by_hand_is_rendered_again(tmp_path):
    render_frames(load(STRIP), tmp_path, backend=FakeBackend())
    (tmp_path / "frame_0002.png").write_bytes(b"not a png")
    (tmp_path / "frame_0005.png").unlink()
    backend = FakeBackend()
    render_frames(load(STRIP), tmp_path, backend=backend)
    assert backend.rendered == [2, 5]


def test_pov_edited_by_hand_is_regenerated_and_rendered(tmp_path):
    render_frames(load(STRIP), tmp_path, backend=FakeBackend())
    pov = tmp_path / "frame_0003.pov"
    original = pov.read_bytes()
    pov.write_bytes(original + b"// edited\n")
    backend = FakeBackend()
    render_frames(load(STRIP), tmp_path, backend=backend)
    assert pov.read_bytes() == original                 # made again, not trusted
    assert backend.rendered == []                       # same text as the PNG was rendered from


def test_corrupt_or_foreign_manifest_means_render_everything(tmp_path):
    render_frames(load(STRIP), tmp_path, backend=FakeBackend())
    (tmp_path / MANIFEST_NAME).write_text("{ not json")
    backend = FakeBackend()
    render_frames(load(STRIP), tmp_path, backend=backend)
    assert backend.rendered == [1, 2, 3, 4, 5, 6]
    data = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert data["format"] == CACHE_FORMAT and sorted(data["frames"]) == [f"{f:04d}" for f in range(1, 7)]
    assert not list(tmp_path.glob(f".{MANIFEST_NAME}.*"))                  # written atomically


def test_interrupted_render_keeps_what_finished(tmp_path):
    class Interrupted(FakeBackend):
        def _render(self, job, on_done):
            if job.frame == 4:
                raise KeyboardInterrupt
            super()._render(job, on_done)

    with pytest.raises(KeyboardInterrupt):
        render_frames(load(STRIP), tmp_path, backend=Interrupted(ahead=1))
    manifest = Manifest.load(tmp_path)
    assert sorted(manifest.frames) == [1, 2, 3]
    backend = FakeBackend()
    render_frames(load(STRIP), tmp_path, backend=backend)
    assert backend.rendered == [4, 5, 6]


def test_scene_inputs_follow_includes_and_textures(tmp_path):
    (tmp_path / "scene.inc").write_text('#include "colors_x.inc"\n')
    (tmp_path / "colors_x.inc").write_text('#declare T = pigment { image_map { png "tex_a.png" } };\n')
    (tmp_path / "tex_a.png").write_bytes(b"png")
    (tmp_path / "unused.png").write_bytes(b"png")
    text = b'#include "scene.inc"\ntext { ttf "nonexistent.ttf" "Hi" 1, 0 }\n#include "../escape.inc"\n'
    inputs = SceneInputs(tmp_path)
    assert inputs.of(text) == ["colors_x.inc", "scene.inc", "tex_a.png"]
    key = frame_key(digest(text), inputs.digests(inputs.of(text)), ["+W32"], "v")
    (tmp_path / "tex_a.png").write_bytes(b"png2")
    fresh = SceneInputs(tmp_path)
    assert frame_key(digest(text), fresh.digests(fresh.of(text)), ["+W32"], "v") != key
    assert frame_key(digest(text + b" "), inputs.digests(inputs.of(text)), ["+W32"], "v") != key


def test_storyboard_digest_sees_values_not_locations():
    a = load(STRIP)
    b = loads("# a comment moves every line down\n" + STRIP.read_text(), str(STRIP), base=STRIP.parent)
    assert storyboard_digest(a) == storyboard_digest(b)
    c = _edited("pressure: [0, 0.6]", "pressure: [0, 0.61]")
    assert storyboard_digest(c) != storyboard_digest(a)


@pytest.mark.parametrize("mode", ["gzip", "drop"])
def test_pov_files_gzipped_or_dropped_keep_the_cache_gh14(tmp_path, mode):
    import gzip

    from povballoon.pipeline import compile_frames

    board = load(STRIP)
    compile_frames(board, tmp_path / "compiled", range(1, 7))
    render_frames(board, tmp_path / "out", backend=FakeBackend(), pov_files=mode)
    out = tmp_path / "out"
    assert not list(out.glob("frame_*.pov"))                              # nothing left as .pov
    gz = sorted(out.glob("frame_*.pov.gz"))
    if mode == "gzip":
        assert [p.name for p in gz] == [f"frame_{f:04d}.pov.gz" for f in range(1, 7)]
        for p in gz:                                                       # compile's text, exactly
            assert gzip.decompress(p.read_bytes()) == (tmp_path / "compiled" / p.name[:-3]).read_bytes()
        first = [p.read_bytes() for p in gz]
    else:
        assert gz == []
    again = FakeBackend()
    report = render_frames(board, out, backend=again, pov_files=mode)
    assert again.rendered == [] and report.cached == [1, 2, 3, 4, 5, 6]   # still cached
    if mode == "gzip":
        assert [p.read_bytes() for p in sorted(out.glob("frame_*.pov.gz"))] == first   # deterministic
    (out / "frame_0004.png").unlink()                                      # one frame to render again
    again = FakeBackend()
    render_frames(board, out, backend=again, pov_files=mode)
    assert again.rendered == [4]
    # back to keeping them: the .pov files are compile's again, nothing re-rendered
    again = FakeBackend()
    render_frames(board, out, backend=again)
    assert again.rendered == [] and not list(out.glob("*.gz"))
    for f in range(1, 7):
        name = f"frame_{f:04d}.pov"
        assert (out / name).read_bytes() == (tmp_path / "compiled" / name).read_bytes()
