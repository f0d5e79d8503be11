"""Print that reads (issue 22): a decal's ``facing``, ``size`` and ``rotate``.

Placement on analytic skins (a sphere: the exponential map is the azimuthal
equidistant projection), the order of a section's points changing nothing, the
keys' errors, the texture's size from the screen, and tiny real POV-Ray renders
read back: an asymmetric glyph (F) is upright and unmirrored for clockwise and
counter-clockwise sections, straight and curved spines, and a pole facing the camera.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from appearance_scenes import balloon, luminance, render_pixels, storyboard, storyboard_dict
from povballoon.errors import StoryboardError
from povballoon.geometry.surface import triangulate
from povballoon.look.decal import MAX_TEXTURE, MIN_TEXTURE, place_print, screen_pixels, texture_side
from povballoon.look.textures import text_decal_image, text_print_image
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard.fonts import resolve_font
from povballoon.errors import Loc

CAMERA = {"location": [0, 1, -6], "look_at": [0, 1, 0], "angle": 40}


def ring(r: float, n: int = 8, clockwise: bool = False) -> list[list[float]]:
    a = 2 * np.pi * np.arange(n) / n * (-1 if clockwise else 1)
    return [[round(float(r * np.cos(t)), 6), round(float(r * np.sin(t)), 6)] for t in a]


def ball_keyframes(clockwise: bool = False, radius: float = 0.8) -> list[dict]:
    """A round balloon: circles at five latitudes between two poles, at 0 .. 2 r."""
    theta = np.pi * np.arange(1, 6) / 6
    return ([{"at": 0.0, "pole": True, "moduli": 2.0}]
            + [{"at": round(float(radius * (1 - np.cos(t))), 6), "points": ring(radius * np.sin(t), 8, clockwise),
                "moduli": 1.0} for t in theta]
            + [{"at": 2 * radius, "pole": True, "moduli": 2.0}])


def print_balloon(decal: dict, clockwise: bool = False, **changes) -> dict:
    return balloon(keyframes=ball_keyframes(clockwise), resolution={"around": 48, "along": 36},
                   decal=decal, **changes)


def board(tmp_path, decal: dict, name: str = "scene.yaml", clockwise: bool = False, camera=CAMERA,
          output=None, **changes):
    return storyboard(tmp_path, name=name, camera={**camera, "_replace": True}, output=output or {},
                      balloons=[print_balloon(decal, clockwise, **changes)], timeline=[])


# --- placement --------------------------------------------------------------------------------


def test_facing_a_direction_centres_the_print_where_the_normal_points_that_way(tmp_path):
    sb = board(tmp_path, {"text": "F", "facing": [0, 0, -1], "size": 0.6})
    where = FrameBuilder(sb).placement(sb.balloons[0])
    # the ball's centre is (0, 1.0, 0), radius 0.8: the point facing -z is (0, 1.0, -0.8)
    np.testing.assert_allclose(where.centre, [0, 1.0, -0.8], atol=0.03)
    np.testing.assert_allclose(where.normal, [0, 0, -1], atol=0.03)
    np.testing.assert_allclose(where.up, [0, 1, 0], atol=0.03)        # upright to the world's up
    np.testing.assert_allclose(where.right, [1, 0, 0], atol=0.03)     # read from -z: x is right
    assert where.width == 0.6 and where.folded == 0


def test_the_print_is_laid_by_distances_along_the_skin():
    """On a sphere the map is the azimuthal equidistant projection: a point at arc length d
    from the centre, in direction θ, has print coordinates 0.5 + d (cos θ, sin θ) / size."""
    import sys
    sys.path.insert(0, "tests")
    from test_geometry import sphere
    from povballoon.geometry.sweep import sweep

    rest = sweep(sphere(96, 72))                                       # radius 1 about (0, 1, 0)
    where = place_print(rest, (0.0, 0.0, -1.0), 1.0, 0.0, 2.0, (0, 1, -6), (0, 1, 0))
    p = rest.vertices
    centre = where.centre - [0, 1, 0]
    q = p - [0, 1, 0]
    arc = np.arccos(np.clip(q @ centre, -1, 1))
    near = (arc > 0.05) & (arc < 0.45)
    tangent = q[near] - (q[near] @ centre)[:, None] * centre
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    exact = 0.5 + arc[near, None] * np.stack([tangent @ where.right, 2.0 * (tangent @ where.up)], axis=1)
    assert np.abs(where.coords[near] - exact).max() < 0.01


def test_facing_the_camera_follows_the_camera(tmp_path):
    left = board(tmp_path, {"text": "F", "facing": "camera"}, name="left.yaml",
                 camera={"location": [-4, 1, -4], "look_at": [0, 1, 0], "angle": 40})
    where = FrameBuilder(left).placement(left.balloons[0])
    towards = np.array([-4, 1, -4]) - where.centre
    assert where.normal @ towards / np.linalg.norm(towards) > 0.99        # it looks at the camera
    assert where.centre[0] < -0.5 and where.centre[2] < -0.5


def test_rotate_turns_the_print_counter_clockwise_seen_from_outside(tmp_path):
    sb = board(tmp_path, {"text": "F", "facing": [0, 0, -1], "size": 0.6, "rotate": 90})
    where = FrameBuilder(sb).placement(sb.balloons[0])
    np.testing.assert_allclose(where.up, [-1, 0, 0], atol=0.03)        # its top to the left
    np.testing.assert_allclose(where.right, [0, 1, 0], atol=0.03)


def test_a_clockwise_section_prints_the_same_scene(tmp_path):
    """The placement reads the skin alone, never u: points drawn either way round give
    the same .pov, byte for byte."""
    decal = {"text": "F", "facing": "camera", "size": 0.6}
    ccw = FrameBuilder(board(tmp_path, decal, name="ccw.yaml")).frame_pov(1)
    cw = FrameBuilder(board(tmp_path, decal, name="cw.yaml", clockwise=True)).frame_pov(1)
    assert "tex_red_decal.png" in ccw and ccw == cw


def test_a_print_too_big_for_the_balloon_is_cut_where_it_would_fold_never_mirrored(tmp_path):
    sb = board(tmp_path, {"text": "FFFFFFFFFFFF", "facing": "camera", "size": 6.0})
    where = FrameBuilder(sb).placement(sb.balloons[0])
    mesh = triangulate(FrameBuilder(sb).rest_surface(sb.balloons[0]))
    corners = where.coords[mesh.faces][where.faces]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0)        # every inked face reads
    assert where.faces.sum() > 0.3 * len(mesh.faces)


def test_the_print_rides_with_the_skin(tmp_path):
    """The print's coordinates are the rest skin's; a puffed frame carries the same uv."""
    sb = storyboard(tmp_path, camera={**CAMERA, "_replace": True},
                    balloons=[print_balloon({"text": "F", "facing": "camera", "size": 0.6})])
    builder = FrameBuilder(sb)
    first, last = builder.balloon_view(sb.balloons[0], 1), builder.balloon_view(sb.balloons[0], 4)
    assert first.uv == last.uv and first.vertices != last.vertices
    assert first.n_uv == first.n_vertices


# --- keys -------------------------------------------------------------------------------------


@pytest.mark.parametrize("decal, path, words", [
    ({"text": "F", "facing": "camera", "u": [0.1, 0.3]}, "decal.u", "cannot be combined with 'facing'"),
    ({"text": "F", "size": 0.5}, "decal.size", "only goes with 'facing'"),
    ({"text": "F", "rotate": 10, "u": [0.1, 0.3]}, "decal.rotate", "only goes with 'facing'"),
    ({"text": "F", "facing": [0, 0, 0]}, "decal.facing", "must not be zero"),
    ({"text": "F", "facing": "camra"}, "decal.facing", "did you mean 'camera'"),
    ({"text": "F", "facing": 3}, "decal.facing", "expected `camera` or a list of 3 numbers"),
    ({"text": "F", "facing": "camera", "size": -1}, "decal.size", "> 0"),
])
def test_decal_key_errors_are_located(tmp_path, decal, path, words):
    with pytest.raises(StoryboardError) as err:
        board(tmp_path, decal)
    messages = [d.path + ": " + d.message for d in err.value.diagnostics]
    assert any(m.startswith("balloons[0]." + path) and words in m for m in messages), messages


# --- the texture ----------------------------------------------------------------------------


def test_texture_resolution_follows_the_print_on_screen():
    cameras = [((0.0, 0.0, -5.0), 40.0)]
    near = screen_pixels(0.6, (0, 0, 0), [((0.0, 0.0, -2.5), 40.0)], 480)
    far = screen_pixels(0.6, (0, 0, 0), cameras, 480)
    # 0.6 units at 5 units with a 40 degree view 480 pixels wide: 0.6 * 480 / (2 * 5 * tan 20)
    assert far == pytest.approx(0.6 * 480 / (10 * np.tan(np.radians(20))))
    assert near == pytest.approx(2 * far)
    assert texture_side(far) == int(np.ceil(2 * far)) and texture_side(near) == int(np.ceil(4 * far))
    assert texture_side(1e6) == MAX_TEXTURE and texture_side(1.0) == MIN_TEXTURE


def test_a_print_close_to_the_camera_gets_more_pixels(tmp_path):
    def width(location):
        sb = board(tmp_path, {"text": "F", "facing": "camera", "size": 0.6}, name=f"c{location[2]}.yaml",
                   camera={"location": location, "look_at": [0, 1, 0], "angle": 40},
                   output={"width": 640, "height": 480})
        png = FrameBuilder(sb).assets()["tex_red_decal.png"]
        import io
        return Image.open(io.BytesIO(png)).size[0]
    assert width([0, 1, -3]) > 1.8 * width([0, 1, -6])


def test_a_print_keeps_its_lines_and_a_thin_box_does_not_stack_characters():
    font = resolve_font(None, Loc("s.yaml", 1, 1), "decal.font")
    line = np.asarray(text_print_image("我愛你", (1, 1, 1), font, 300))[..., 3]
    assert line.shape[1] > 2.0 * line.shape[0]                  # one line, three characters wide
    thin = np.asarray(text_decal_image("我愛你", (1, 1, 1), font, 40 / 256))[..., 3]   # 40 x 256
    rows = np.flatnonzero((thin > 128).any(axis=1))
    assert rows.max() - rows.min() < 0.3 * thin.shape[0]        # not one character per line


# --- read back from real renders ------------------------------------------------------------------

GLYPH_GRID = (20, 16)                    # (rows, columns) the ink is compared on


def _grid(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    crop = mask[ys.min():ys.max() + 1, xs.min():xs.max() + 1].astype(np.uint8) * 255
    return np.asarray(Image.fromarray(crop).resize(GLYPH_GRID[::-1], Image.BILINEAR)) / 255.0


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


def read_glyph(sb, out) -> dict[str, float]:
    """Render frame 1 at 128 x 96 and compare its dark ink (near-black on a white, lit
    balloon: darker than any shading) with the glyph as drawn: correlation as it is,
    mirrored, upside down, and turned a quarter either way."""
    px = render_pixels(sb, out, 1, 128, 96)
    ink = luminance(px) < 80
    assert ink.sum() > 40, "no print to be seen"
    seen = _grid(ink)
    font = resolve_font(None, Loc("s.yaml", 1, 1), "decal.font")
    truth_mask = np.asarray(text_print_image("F", (0, 0, 0), font, 200))[..., 3] > 128
    truth = _grid(truth_mask)
    turned = _grid(np.rot90(truth_mask))
    return {"upright": _corr(seen, truth), "mirrored": _corr(seen, truth[:, ::-1]),
            "upside down": _corr(seen, truth[::-1]),
            "turned": max(_corr(seen, turned), _corr(seen, turned[::-1, ::-1]))}


INK = {"text": "F", "color": [0.02, 0.02, 0.02], "facing": "camera", "size": 0.7}
WHITE = {"color": [0.95, 0.95, 0.95], "filter": 0.0, "phong": 0.0}
LIGHT = [{"location": [0, 3, -8], "color": [1, 1, 1], "intensity": 1.2}]


def _assert_reads(scores: dict[str, float]) -> None:
    up = scores["upright"]
    assert up > 0.5 and all(up > s + 0.2 for k, s in scores.items() if k != "upright"), scores


@pytest.mark.povray
@pytest.mark.parametrize("clockwise", [False, True], ids=["counter-clockwise", "clockwise"])
def test_print_reads_upright_and_unmirrored_in_a_render_gh22(tmp_path, clockwise):
    sb = storyboard(tmp_path, camera={**CAMERA, "_replace": True}, lights=LIGHT, timeline=[],
                    balloons=[print_balloon(INK, clockwise, material=WHITE)])
    _assert_reads(read_glyph(sb, tmp_path / "out"))


@pytest.mark.povray
@pytest.mark.parametrize("clockwise", [False, True], ids=["counter-clockwise", "clockwise"])
def test_print_on_a_pole_facing_the_camera_reads_gh22(tmp_path, clockwise):
    """Lying on its side, its top pole toward the camera (the horizontal heart's case: a u x v
    box could only wind around the pole)."""
    sb = storyboard(tmp_path, camera={**CAMERA, "_replace": True}, lights=LIGHT, timeline=[],
                    balloons=[print_balloon(INK, clockwise, material=WHITE,
                                            axis={"base": [0, 1, 0.8], "direction": [0, 0, -1]})])
    where = FrameBuilder(sb).placement(sb.balloons[0])
    assert where.centre[2] < -0.75                                 # on the pole
    _assert_reads(read_glyph(sb, tmp_path / "out"))


@pytest.mark.povray
@pytest.mark.parametrize("clockwise", [False, True], ids=["counter-clockwise", "clockwise"])
def test_print_on_a_curved_spine_reads_gh22(tmp_path, clockwise):
    """A long balloon bent through space; the camera sees its side."""
    keyframes = ([{"at": 0.0, "pole": True, "moduli": 2.0}]
                 + [{"at": a, "points": ring(0.35, 8, clockwise), "moduli": 1.0} for a in (0.25, 0.9, 1.6, 2.25)]
                 + [{"at": 2.5, "pole": True, "moduli": 2.0}])
    spine = {"points": [[-1.2, 0.2, 0.3], [-0.3, 1.1, -0.1], [0.6, 1.3, 0.1], [1.3, 0.5, 0.4]]}
    sb = storyboard(tmp_path, camera={**CAMERA, "_replace": True}, lights=LIGHT, timeline=[],
                    balloons=[balloon(keyframes=keyframes, axis={**spine, "_replace": True}, material=WHITE,
                                      resolution={"around": 40, "along": 60},
                                      decal={**INK, "size": 0.45})])
    _assert_reads(read_glyph(sb, tmp_path / "out"))


# --- warnings -----------------------------------------------------------------------------------


def test_a_box_on_the_far_side_and_a_print_too_big_are_warned_about(tmp_path):
    from povballoon.scene.lint import storyboard_warnings

    # camera at -z; section x = world x, y = -z: u = 0.25 faces the camera, u = 0.75 the far side
    near = storyboard_warnings(board(tmp_path, {"text": "F", "u": [0.15, 0.35], "v": [0.4, 0.6]}, name="n.yaml"))
    far = storyboard_warnings(board(tmp_path, {"text": "F", "u": [0.65, 0.85], "v": [0.4, 0.6]}, name="f.yaml"))
    assert near == [] and [d.path for d in far] == ["balloons[0].decal.u"]
    assert "away from the camera" in far[0].message and "facing: camera" in far[0].message
    big = storyboard_warnings(board(tmp_path, {"text": "FFFFFFFFFFFF", "facing": "camera", "size": 6.0},
                                    name="b.yaml"))
    assert [d.path for d in big] == ["balloons[0].decal.size"] and "fold back" in big[0].message
    fits = storyboard_warnings(board(tmp_path, {"text": "F", "facing": "camera", "size": 0.6}, name="s.yaml"))
    assert fits == []


# --- exported: the print baked into the skin picture reads from the mirrored camera ----------------


@pytest.mark.parametrize("suffix", [".obj", ".glb"])
def test_an_exported_print_reads_left_to_right_from_the_mirrored_camera(tmp_path, suffix):
    import trimesh

    from conftest import FIXTURES
    from povballoon.output.interchange import gltf_from_pov
    from povballoon.look.textures import print_image
    from povballoon.storyboard import load
    from test_export import _ink_grid, _project, export, only_geometry

    text = (FIXTURES / "good" / "press_front.yaml").read_text(encoding="utf-8")
    text = text.replace("u: [0.15, 0.35], v: [0.55, 0.75]", "facing: camera, size: 0.9")
    spec = tmp_path / "press_print.yaml"
    spec.write_text(text, encoding="utf-8")
    out = export(tmp_path, spec, "ball" + suffix, "--frame", "1", "--balloon", "ball")
    mesh = only_geometry(trimesh.load(out, process=False))
    material = mesh.visual.material
    image = getattr(material, "image", None) or material.baseColorTexture
    sb = load(spec)
    camera = gltf_from_pov(np.array([sb.camera.location]))[0]
    look_at = gltf_from_pov(np.array([sb.camera.look_at]))[0]
    screen, colour = _project(mesh, np.asarray(image.convert("RGB")), np.asarray(mesh.visual.uv), camera, look_at)
    ink = (colour[:, 0] > 0.6) & (colour[:, 1] > 0.6) & (colour[:, 2] < 0.5)
    assert ink.sum() > 200, "the print is not on the side facing the mirrored camera"
    lo, hi = screen[ink].min(axis=0), screen[ink].max(axis=0)
    shape = (16, 48)
    seen = _ink_grid(screen, colour, ((lo[0], hi[0]), (lo[1], hi[1])), shape)
    letters = np.asarray(print_image(sb.balloon("ball").decal, 600))[..., 3]
    ys, xs = np.nonzero(letters > 128)
    crop = letters[ys.min():ys.max() + 1, xs.min():xs.max() + 1]
    truth = np.asarray(Image.fromarray(crop).resize(shape[::-1], Image.BILINEAR)) / 255.0
    straight, mirrored = _corr(seen, truth), _corr(seen, truth[:, ::-1])
    assert straight > 0.6 and straight > mirrored + 0.2, (straight, mirrored)
