"""Sections from SVG files (docs/contract.md#svg-sections) and the pinch keyframe."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from povballoon import cli
from povballoon.errors import StoryboardError
from povballoon.geometry.splines import closed_section, chord_parameters
from povballoon.geometry.sweep import sweep
from povballoon.storyboard import load, loads
from povballoon.storyboard.svg import svg_section

SPECS = Path(__file__).resolve().parent.parent / "specs"
SVG = '<svg xmlns="http://www.w3.org/2000/svg" width="200" height="200">{}</svg>'


def write(tmp_path, body: str, name="s.svg") -> Path:
    p = tmp_path / name
    p.write_text(SVG.format(body))
    return p


def spline_samples(points: np.ndarray, n: int = 2000) -> np.ndarray:
    t = chord_parameters(points)
    return closed_section(points)(np.linspace(0, t[-1], n, endpoint=False))


@pytest.mark.parametrize("body", [
    '<ellipse cx="100" cy="80" rx="80" ry="30"/>',
    '<g transform="translate(50, 20)"><g transform="scale(2)"><ellipse cx="0" cy="0" rx="40" ry="15"/></g></g>',
    '<path d="M 180,80 A 80 30 0 0 1 20,80 A 80 30 0 0 1 180,80 Z"/>',
])
def test_an_svg_ellipse_becomes_a_section_within_half_a_percent(tmp_path, body):
    points = svg_section(write(tmp_path, body), scale=0.01)
    curve = spline_samples(points)
    a, b = 0.8, 0.3                                    # 80 x 30 SVG units, times 0.01
    # the distance from the centre against the ellipse's own along the same ray
    angle = np.arctan2(curve[:, 1], curve[:, 0])
    ellipse = a * b / np.hypot(b * np.cos(angle), a * np.sin(angle))
    np.testing.assert_allclose(np.hypot(curve[:, 0], curve[:, 1]), ellipse, rtol=5e-3)
    np.testing.assert_allclose(points.mean(axis=0), 0.0, atol=1e-3)       # centred


def test_a_star_keeps_its_points():
    import xml.etree.ElementTree as ET

    file = SPECS / "sections" / "star.svg"
    d = next(e for e in ET.parse(file).getroot() if e.tag.endswith("path")).get("d")
    corners = np.array([[float(v) for v in pair.split(",")] for pair in d.replace("M", "").replace("Z", "")
                        .split("L")])
    points = svg_section(file, scale=0.01)
    assert len(points) == len(corners) == 10
    # the same corners, centred and y flipped (SVG y runs down the page)
    shift = points[0] - 0.01 * np.array([corners[0, 0], -corners[0, 1]])
    np.testing.assert_allclose(points, 0.01 * corners * [1, -1] + shift, atol=1e-12)
    # and the section through them keeps its five tips: the resampled ring passes them
    board = loads(f"""
balloons:
  - id: b
    keyframes:
      - {{at: 0, svg: {file}, scale: 0.01}}
      - {{at: 1, pole: true}}
""")
    ring = sweep(board.balloons[0]).rings[8]             # the keyframe ring, after the neck lip
    radius = np.hypot(*(ring[:, [0, 2]] - ring[:, [0, 2]].mean(axis=0)).T)
    tips = np.hypot(*points[::2].T)
    assert radius.max() == pytest.approx(tips.max(), rel=2e-3)
    # five maxima of the radius around the ring
    peaks = (radius > np.roll(radius, 1)) & (radius > np.roll(radius, -1))
    assert peaks.sum() == 5


def test_the_first_closed_path_is_taken_and_open_ones_are_skipped(tmp_path):
    body = ('<polyline points="0,0 10,0 10,10"/><path d="M 0,0 L 50,0 L 50,5"/>'
            '<rect x="10" y="10" width="40" height="20"/><circle cx="0" cy="0" r="5"/>')
    points = svg_section(write(tmp_path, body), scale=1.0)
    np.testing.assert_allclose(np.sort(np.abs(points[:, 0])), [20, 20, 20, 20])
    np.testing.assert_allclose(np.abs(points[:, 1]), 10)


def _load_error(tmp_path, svg_name: str) -> str:
    spec = tmp_path / "k.yaml"
    spec.write_text(f"""balloons:
  - id: b
    keyframes:
      - {{at: 0, svg: {svg_name}, scale: 0.01}}
      - {{at: 1, pole: true}}
""")
    with pytest.raises(StoryboardError) as err:
        load(spec)
    return str(err.value)


def test_bad_svg_files_are_located_errors(tmp_path):
    (tmp_path / "bad.svg").write_text("<svg><path d='M 0 0'")
    write(tmp_path, '<path d="M 0,0 L 10,0 L 10,10"/><line x1="0" y1="0" x2="5" y2="5"/>', "open.svg")
    spec = str(tmp_path / "k.yaml")
    assert _load_error(tmp_path, "missing.svg") == (
        f"{spec}:4:22: balloons[0].keyframes[0].svg: file not found: 'missing.svg' (expected an existing "
        "file; relative paths are relative to the storyboard's folder)")
    assert _load_error(tmp_path, "bad.svg").startswith(
        f"{spec}:4:22: balloons[0].keyframes[0].svg: cannot read SVG 'bad.svg': bad XML:")
    assert _load_error(tmp_path, "open.svg") == (
        f"{spec}:4:22: balloons[0].keyframes[0].svg: no closed path in 'open.svg' (expected a closed "
        "<path> ending in Z, a <circle>, <ellipse>, <rect> or <polygon>)")


def test_svg_and_points_together_and_a_stray_scale_are_errors(tmp_path):
    write(tmp_path, '<circle cx="0" cy="0" r="5"/>', "c.svg")
    with pytest.raises(StoryboardError) as err:
        loads("""balloons:
  - id: b
    keyframes:
      - {at: 0, svg: c.svg, points: [[1, 0], [0, 1], [-1, 0]]}
      - {at: 0.5, points: [[1, 0], [0, 1], [-1, 0]], scale: 2}
      - {at: 1, pole: true, pinch: 0.1}
""", "k.yaml", base=tmp_path)
    msg = str(err.value).splitlines()
    assert "k.yaml:4:22: balloons[0].keyframes[0].svg: 'svg' cannot be combined with 'points' " \
           "(expected one of: points, pinch, svg, pole: true)" in msg
    assert "k.yaml:5:61: balloons[0].keyframes[1].scale: 'scale' only goes with 'svg' " \
           "(expected svg: FILE beside it)" in msg
    assert "k.yaml:6:36: balloons[0].keyframes[2].pinch: 'pinch' cannot be combined with 'pole' " \
           "(expected one of: points, pinch, svg, pole: true)" in msg


def test_import_svg_prints_a_keyframe_that_loads(tmp_path, capsys):
    svg = write(tmp_path, '<ellipse cx="100" cy="80" rx="80" ry="30"/>')
    assert cli.main(["import-svg", str(svg), "--scale", "0.01", "--at", "0.5", "--moduli", "2"]) == 0
    text = capsys.readouterr().out
    spec = tmp_path / "k.yaml"
    spec.write_text("balloons:\n  - id: b\n    keyframes:\n" + "".join(
        "    " + line + "\n" for line in text.splitlines()) + "    - {at: 1.5, pole: true}\n")
    kf = load(spec).balloons[0].keyframes[0]
    assert kf.at == 0.5 and kf.moduli[0] == 2
    np.testing.assert_allclose(kf.points, svg_section(svg, 0.01), atol=1e-6)


@pytest.mark.parametrize("content, message", [
    (None, "{f}: file not found: '{f}' (expected an SVG file)"),
    ("<svg><g>", "{f}:1:9: cannot read SVG 's.svg': bad XML: no element found: line 1, column 8 "
                 "(expected an SVG file)"),
    (SVG.format('<path d="M 0,0 L 1,1"/>'), "{f}:1:1: no closed path in 's.svg' (expected a closed "
                                              "<path> ending in Z, a <circle>, <ellipse>, <rect> or <polygon>)"),
])
def test_import_svg_errors_are_located_and_exit_2(tmp_path, content, message):
    f = tmp_path / "s.svg"
    if content is not None:
        f.write_text(content)
    run = subprocess.run([sys.executable, "-m", "povballoon", "import-svg", str(f)],
                         capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stdout == ""
    assert run.stderr.strip() == message.format(f=f)


# --- pinch ---------------------------------------------------------------------------


def test_a_pinch_squeezes_the_section_to_a_round_waist():
    board = loads("""balloons:
  - id: b
    resolution: {around: 32, along: 40}
    keyframes:
      - {at: 0.0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 0.3, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 0.4, pinch: 0.01}
      - {at: 0.5, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]]}
      - {at: 0.8, pole: true}
""")
    kf = board.balloons[0].keyframes[2]
    assert kf.points.shape == (8, 2)
    np.testing.assert_allclose(np.hypot(*kf.points.T), 0.01)
    np.testing.assert_allclose(kf.points[0], [0.01, 0])
    skin = sweep(board.balloons[0])
    ring_y = skin.rings[:, :, 1].mean(axis=1)
    waist = int(np.argmin(np.abs(ring_y - 0.4)))
    np.testing.assert_allclose(np.hypot(skin.rings[waist, :, 0], skin.rings[waist, :, 2]), 0.01, rtol=2e-3)
    radius = np.hypot(skin.rings[..., 0], skin.rings[..., 2]).max(axis=1)
    assert radius[waist] < 0.15 * radius.max()            # two lobes either side of a near-shut waist


def test_a_polyline_back_at_its_start_is_closed(tmp_path):
    points = svg_section(write(tmp_path, '<polyline points="0,0 40,0 40,20 0,20 0,0"/>'), scale=1.0)
    np.testing.assert_allclose(np.abs(points), [[20, 10]] * 4)
