"""Tiny real POV-Ray renders of the appearance stage, checked by their pixels.

Every test renders one small frame with one thread; POV-Ray must be installed
(the ``povray`` marker skips them, saying why, when it is not).
"""

from __future__ import annotations

import numpy as np
import pytest

from appearance_scenes import balloon, luminance, render_pixels, storyboard
from povballoon.scene.build import FrameBuilder

pytestmark = pytest.mark.povray

SMOOTH = {"around": 32, "along": 20}
PAPER = [0.95, 0.93, 0.88]
GRID_TEXT = "田田田田田田\n田田田田田田\n田田田田田田"      # strokes everywhere behind the balloon


def text_background(content: str = GRID_TEXT) -> dict:
    return {"text": {"content": content, "color": [0.05, 0.05, 0.05], "paper": PAPER}, "_replace": True}


def window(pixels: np.ndarray, cx: float, cy: float, half: int) -> np.ndarray:
    """Pixels of a square window centred at (cx, cy) given as fractions of width and height."""
    h, w = pixels.shape[:2]
    x, y = int(cx * w), int(cy * h)
    return pixels[y - half:y + half + 1, x - half:x + half + 1]


def test_balloon_colour_at_the_centre_and_background_at_a_corner(tmp_path):
    sb = storyboard(tmp_path, balloons=[balloon(resolution=SMOOTH)], timeline=[])
    px = render_pixels(sb, tmp_path / "out", 1)
    np.testing.assert_allclose(px[0, 0], [242, 237, 224], atol=2)     # sRGB (0.95, 0.93, 0.88)
    r, g, b = window(px, 0.5, 0.5, 1).reshape(-1, 3).mean(axis=0)
    assert r > 120 and r > 2 * g and r > 2 * b, (r, g, b)


def test_text_background_has_dark_strokes_on_paper(tmp_path):
    # the balloon stands aside so the left of the picture is all caption
    sb = storyboard(tmp_path, background=text_background("模擬氣球\n吹氣變形"),
                    balloons=[balloon(axis={"base": [2.6, 0.2, 0]})], timeline=[])
    px = render_pixels(sb, tmp_path / "out", 1, 96, 72)
    left = px[:, :40]
    lum = luminance(left)
    paper = np.all(np.abs(left - [242, 237, 224]) <= 6, axis=-1)
    assert (lum < 90).mean() > 0.04, "no dark strokes"
    assert paper.mean() > 0.5, "not on paper"


def test_clear_balloon_shows_the_text_behind_it_and_an_opaque_one_does_not(tmp_path):
    def dark_fraction(material: dict, name: str) -> float:
        sb = storyboard(tmp_path, name=f"{name}.yaml", background=text_background(),
                        balloons=[balloon(resolution=SMOOTH, material=material)], timeline=[])
        px = render_pixels(sb, tmp_path / name, 1, 96, 72)
        inside = window(px, 0.5, 0.5, 6)                           # well inside the balloon
        return float((luminance(inside) < 0.6 * np.median(luminance(inside))).mean())

    pale = [1.0, 0.92, 0.7]
    clear = dark_fraction({"color": pale, "filter": 0.85, "phong": 0.3}, "clear")
    opaque = dark_fraction({"color": pale, "filter": 0.0, "phong": 0.3}, "opaque")
    assert clear > 0.08, clear
    assert opaque < 0.01, opaque


def test_puffed_balloon_centre_is_lighter_than_unpressurised(tmp_path):
    sb = storyboard(tmp_path, balloons=[balloon(resolution=SMOOTH, material={"filter": 0.0})])
    flat = render_pixels(sb, tmp_path / "p0", 1)                      # pressure 0
    puffed = render_pixels(sb, tmp_path / "p1", 4)                    # pressure 1
    before = luminance(window(flat, 0.5, 0.55, 2)).mean()
    after = luminance(window(puffed, 0.5, 0.55, 2)).mean()
    assert after > before + 10, (before, after)


def test_yellow_decal_puts_yellow_pixels_on_a_red_balloon(tmp_path):
    decal = {"text": "生日快樂", "color": [1.0, 0.9, 0.1], "u": [0.08, 0.42], "v": [0.3, 0.7]}
    with_decal = storyboard(tmp_path, balloons=[balloon(resolution=SMOOTH, decal=decal)], timeline=[])
    px = render_pixels(with_decal, tmp_path / "out", 1, 96, 72).astype(float)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    yellow = (r > 150) & (g > 0.6 * r) & (b < 0.5 * g)
    assert yellow.sum() >= 15, yellow.sum()
    rows, cols = np.nonzero(yellow)
    assert abs(cols.mean() - 48) < 12 and abs(rows.mean() - 38) < 14   # on the balloon's front
    plain = storyboard(tmp_path, name="plain.yaml", balloons=[balloon(resolution=SMOOTH)], timeline=[])
    q = render_pixels(plain, tmp_path / "plain", 1, 96, 72).astype(float)
    assert ((q[..., 0] > 150) & (q[..., 1] > 0.6 * q[..., 0]) & (q[..., 2] < 0.5 * q[..., 1])).sum() == 0


def _project(points: np.ndarray, camera, width: int, height: int) -> np.ndarray:
    """Pixel (column, row) of world points for POV-Ray's perspective camera as scene.inc sets it."""
    loc = np.asarray(camera.location, float)
    fwd = np.asarray(camera.look_at, float) - loc
    fwd /= np.linalg.norm(fwd)
    right = np.cross([0.0, 1.0, 0.0], fwd)
    right /= np.linalg.norm(right)
    up = np.cross(fwd, right)
    p = points - loc
    tan = np.tan(np.radians(camera.angle) / 2)
    x = (p @ right) / (p @ fwd) / (2 * tan)
    y = (p @ up) / (p @ fwd) * (width / height) / (2 * tan)
    return np.stack([(x + 0.5) * width, (0.5 - y) * height], axis=-1)


def test_highlight_is_brightest_near_the_mirror_direction_of_the_light(tmp_path):
    light = np.array([4.0, 6.0, -7.0])
    sb = storyboard(tmp_path, background={"color": [0.05, 0.05, 0.08], "_replace": True},
                    lights=[{"location": light.tolist(), "color": [1, 1, 1], "intensity": 1.0}],
                    balloons=[balloon(resolution={"around": 48, "along": 30},
                                      material={"color": [0.1, 0.2, 0.7], "filter": 0.0, "phong": 1.0,
                                                "phong_size": 60, "reflection": 0.0})],
                    timeline=[])
    W, H = 96, 72
    px = render_pixels(sb, tmp_path / "out", 1, W, H)
    lum = luminance(px)
    row, col = np.unravel_index(np.argmax(lum), lum.shape)

    # where the light's mirror direction meets the eye: the vertex maximising R . V
    b = sb.balloons[0]
    mesh = FrameBuilder(sb).mesh(b, 1)
    to_eye = np.asarray(sb.camera.location) - mesh.vertices
    to_eye /= np.linalg.norm(to_eye, axis=1, keepdims=True)
    to_light = light - mesh.vertices
    to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
    n = mesh.normals
    mirror = 2 * np.sum(n * to_light, axis=1, keepdims=True) * n - to_light
    score = np.where(np.sum(n * to_eye, axis=1) > 0, np.sum(mirror * to_eye, axis=1), -2)
    expected = _project(mesh.vertices[np.argmax(score)][None], sb.camera, W, H)[0]
    assert np.hypot(col + 0.5 - expected[0], row + 0.5 - expected[1]) < 4, ((col, row), expected)
    # and it is a highlight: much brighter than the balloon's diffuse body
    body = luminance(window(px, 0.5, 0.6, 2)).mean()
    assert lum[row, col] > body + 80


def test_region_stripe_paints_its_colour_on_the_balloon(tmp_path):
    stripe = {"color": [0.1, 0.3, 0.95], "filter": 0.0, "u": [0.2, 0.3]}    # the front (u = 1/4 faces -z)
    sb = storyboard(tmp_path, balloons=[balloon(resolution=SMOOTH, regions=[stripe])], timeline=[])
    px = render_pixels(sb, tmp_path / "out", 1, 96, 72).astype(float)
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    blue = (b > 1.5 * r) & (b > 80)
    rows, cols = np.nonzero(blue)
    assert blue.sum() >= 30
    assert abs(cols.mean() - 48) < 5                                 # a vertical stripe down the middle
    assert rows.max() - rows.min() > 25 and cols.max() - cols.min() < 16
    red = (r > 1.5 * b) & (r > 80)
    assert red[:, :36].sum() > 50 and red[:, 60:].sum() > 50           # red on both sides of it


def test_two_balloons_and_a_floor_with_their_shadows(tmp_path):
    blue = balloon(id="blue", axis={"base": [1.1, 0.2, 0], "direction": [0, 1, 0]}, resolution=SMOOTH,
                   material={"color": [0.1, 0.25, 0.9], "filter": 0.0})
    red = balloon(axis={"base": [-1.1, 0.2, 0], "direction": [0, 1, 0]}, resolution=SMOOTH,
                  material={"filter": 0.0})
    sb = storyboard(tmp_path, balloons=[red, blue], timeline=[],
                    camera={"location": [0, 2.2, -7], "look_at": [0, 0.9, 0], "angle": 50},
                    lights=[{"location": [0, 9, -2], "color": [1, 1, 1], "intensity": 1.0}],
                    scene={"ambient": 0.15, "floor": {"height": 0, "material": {"color": [0.8, 0.8, 0.8]}}})
    px = render_pixels(sb, tmp_path / "out", 1, 96, 72).astype(float)
    left, right = px[30, 30], px[30, 66]
    assert left[0] > 2 * left[2] and right[2] > 2 * right[0], (left, right)
    # the floor under each balloon is in its shadow; between and in front of them it is lit
    lum = luminance(px)
    lit = lum[64:70, 40:56].mean()
    for cols in (slice(24, 36), slice(60, 72)):
        shadow = lum[46:50, cols].mean()
        assert shadow < 0.7 * lit, (shadow, lit)
