"""Emission: golden .pov text (texture_list, decals, backgrounds), determinism, no injection.

Golden files live in tests/golden/; regenerate them only with
``pytest --update-golden`` (``make golden``) and review the diff.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from pathlib import Path

import jinja2
import jinja2.meta
import numpy as np
import pytest
from jinja2 import nodes
from PIL import Image

from appearance_scenes import balloon, compile_into, storyboard
from conftest import GOLDEN
from povballoon.scene import emit
from povballoon.scene import povtext
from povballoon.scene.build import FrameBuilder
from povballoon.look.textures import ASSET_NAME
from povballoon.look.color import scene_color
from povballoon.scene.emit import (BackdropView, BalloonView, CameraView, FingerView, FrameContext, StringView,
                                   MaterialView, SceneContext, environment, render)
from povballoon.scene.shreds import ShredsContext

DECAL = {"text": "生日快樂", "color": [1, 0.85, 0.2], "u": [0.1, 0.4], "v": [0.35, 0.65]}
CAPTION = {"text": {"content": "模擬氣球\n吹氣變形", "color": [0.1, 0.1, 0.1], "paper": [0.95, 0.93, 0.88]}}


def check_golden(name: str, text: str, update: bool) -> None:
    path = GOLDEN / name
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return
    assert path.is_file(), f"no golden file {path}; create it with: pytest --update-golden"
    expected = path.read_text(encoding="utf-8")
    assert text == expected, f"{name} differs from its golden file (if intended: pytest --update-golden)"


def picture(tmp_path: Path) -> Path:
    path = tmp_path / "backdrop photo.jpg"
    Image.new("RGB", (40, 30), (10, 120, 200)).save(path)
    return path


# --- goldens ------------------------------------------------------------------


def test_golden_thinning_texture_list(tmp_path, update_golden):
    sb = storyboard(tmp_path)
    text = FrameBuilder(sb).frame_pov(4)             # full pressure: the skin thins unevenly
    assert "texture_list" in text and "aoi" in text
    check_golden("thinning_frame_0004.pov", text, update_golden)


def test_golden_decal(tmp_path, update_golden):
    sb = storyboard(tmp_path, balloons=[balloon(decal=DECAL)])
    text = FrameBuilder(sb).frame_pov(3)
    assert 'png "tex_red_decal.png" once' in text
    check_golden("decal_frame_0003.pov", text, update_golden)


def test_golden_text_background(tmp_path, update_golden):
    sb = storyboard(tmp_path, background={**CAPTION, "_replace": True})
    text = FrameBuilder(sb).scene_include()
    assert 'png "tex_background.png"' in text
    check_golden("text_background_scene.inc", text, update_golden)


def test_golden_image_background(tmp_path, update_golden):
    picture(tmp_path)
    sb = storyboard(tmp_path, background={"image": "backdrop photo.jpg", "_replace": True})
    check_golden("image_background_scene.inc", FrameBuilder(sb).scene_include(), update_golden)


def test_golden_lights_and_colour_background(tmp_path, update_golden):
    sb = storyboard(tmp_path, lights=[
        {"location": [-5, 8, -8], "color": [1, 0.95, 0.9], "intensity": 1.2},
        {"location": [4, 2, -3], "color": [0.6, 0.7, 1.0], "intensity": 0.5,
         "fade_distance": 6, "fade_power": 2},
    ])
    check_golden("lights_scene.inc", FrameBuilder(sb).scene_include(), update_golden)


def test_golden_regions(tmp_path, update_golden):
    regions = [
        {"color": [0.1, 0.3, 0.9], "u": [0.2, 0.3]},                                  # a stripe
        {"color": [1.0, 0.9, 0.2], "filter": 0.0, "v": [0.45, 0.55]},                 # a band
        {"color": [0.2, 0.8, 0.3], "polygon": [[0.5, 0.6], [0.8, 0.6], [0.65, 0.9]]},  # a triangle
    ]
    sb = storyboard(tmp_path, balloons=[balloon(regions=regions, thinning={"levels": 6})])
    text = FrameBuilder(sb).frame_pov(4)
    check_golden("regions_frame_0004.pov", text, update_golden)


def test_golden_floor_props_and_ambient(tmp_path, update_golden):
    sb = storyboard(tmp_path, scene={
        "ambient": 0.2,
        "floor": {"height": 0, "material": {"color": [0.7, 0.68, 0.62], "reflection": 0.1}},
        "props": [
            {"sphere": {"center": [1.5, 0.3, 0.5], "radius": 0.3}, "material": {"color": [0.2, 0.5, 0.9]}},
            {"box": {"corner1": [-2, 0, 0], "corner2": [-1.5, 0.5, 0.5]}},
            {"cylinder": {"base": [1, 0, 1], "cap": [1, 1, 1], "radius": 0.1},
             "material": {"phong": 0.6, "phong_size": 30}},
            {"plane": {"normal": [0, 0, -1], "distance": -4}, "material": {"color": [0.9, 0.9, 0.95]}},
        ]})
    text = FrameBuilder(sb).scene_include()
    assert "plane {\n  y, 0" in text and text.count("// prop ") == 4
    check_golden("props_scene.inc", text, update_golden)


# --- structure ------------------------------------------------------------------


def test_faces_with_textures_matches_a_plain_loop():
    rng = np.random.default_rng(4)
    faces = rng.integers(0, 1200, size=(300, 3))
    tex = rng.integers(0, 14, size=(300, 3))
    tex[::3] = tex[::3, :1]                                          # some faces with one texture
    text = emit.faces_with_textures(faces, tex)
    lines = text.split(",\n")
    assert len(lines) == 300
    for line, f, t in zip(lines, faces, tex):
        numbers = [int(x) for x in re.findall(r"\d+", line)]
        if t[0] == t[1] == t[2]:
            assert numbers == list(f) + [t[0]]
        else:
            assert numbers == list(f) + list(t)
        assert re.fullmatch(r"< *\d+, *\d+, *\d+>, *\d+(, *\d+, *\d+)?", line)


def test_every_material_key_reaches_the_scene(tmp_path):
    mat = {"color": [0.2, 0.4, 0.6], "filter": 0.25, "transmit": 0.125, "phong": 0.75, "phong_size": 33,
           "specular": 0.375, "roughness": 0.0625, "reflection": 0.0875, "ior": 1.25}
    sb = storyboard(tmp_path, balloons=[balloon(material=mat)], timeline=[])
    text = FrameBuilder(sb).frame_pov(1)
    for needle in ("phong 0.75", "phong_size 33", "specular 0.375", "roughness 0.0625",
                   "reflection { 0.0875 }", "ior 1.25"):
        assert needle in text, needle
    r, g, b = scene_color(mat["color"])
    assert f"color rgbft <{povtext.scalar(r)}, {povtext.scalar(g)}, {povtext.scalar(b)}, 0.25, 0.125>" in text


def test_unpuffed_balloon_without_decal_has_one_texture(tmp_path):
    sb = storyboard(tmp_path, timeline=[])
    text = FrameBuilder(sb).frame_pov(1)
    assert "texture_list" not in text
    assert "texture { pb_red_t0 }" in text


def test_backdrop_exactly_fills_the_view(tmp_path):
    sb = storyboard(tmp_path, camera={"location": [1, 2, -7], "look_at": [0.5, 1, 0], "angle": 50})
    view = emit.backdrop_view(sb.camera, 4 / 3)
    m = np.array(view.matrix).reshape(4, 3)
    loc = np.array(sb.camera.location)
    fwd = np.array(sb.camera.look_at) - loc
    fwd /= np.linalg.norm(fwd)
    right = np.cross([0, 1, 0], fwd)
    right /= np.linalg.norm(right)
    up = np.cross(fwd, right)
    tan = np.tan(np.radians(50) / 2)
    for x, y in ((0, 0), (1, 0), (0, 1), (1, 1)):
        p = x * m[0] + y * m[1] + m[3] - loc
        depth = p @ fwd
        ndc_x = (p @ right) / depth / tan
        ndc_y = (p @ up) / depth / (tan / (4 / 3))
        assert abs(abs(ndc_x) - 1.01) < 1e-4 and abs(abs(ndc_y) - 1.01) < 1e-4
        assert (ndc_x > 0) == (x == 1) and (ndc_y > 0) == (y == 1)   # image upright, not mirrored


# --- determinism and safety ---------------------------------------------------------


def test_compiling_twice_gives_identical_bytes(tmp_path):
    sb = storyboard(tmp_path, balloons=[balloon(decal=DECAL)], background={**CAPTION, "_replace": True})
    a = compile_into(sb, tmp_path / "a", 3).parent
    b = compile_into(storyboard(tmp_path, name="again.yaml", balloons=[balloon(decal=DECAL)],
                                background={**CAPTION, "_replace": True}), tmp_path / "b", 3).parent
    names = sorted(p.name for p in a.iterdir())
    assert names == ["frame_0003.pov", "scene.inc", "tex_background.png", "tex_red_decal.png"]
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_no_storyboard_string_becomes_pov_syntax(tmp_path):
    hostile = 'x" } #system "rm -rf /" #declare A = "'
    picture(tmp_path)
    sb = storyboard(tmp_path, title=hostile,
                    balloons=[balloon(decal={"text": hostile, "u": [0.1, 0.4], "v": [0.3, 0.6]})],
                    background={"image": "backdrop photo.jpg", "_replace": True})
    out = compile_into(sb, tmp_path / "out", 2).parent
    text = (out / "frame_0002.pov").read_text() + (out / "scene.inc").read_text()
    assert "rm -rf" not in text and "#system" not in text and "backdrop photo" not in text
    names = re.findall(r'"([^"]*)"', text)
    assert names and all(ASSET_NAME.match(n) or n == "scene.inc" for n in names), names
    assert set(names) <= {p.name for p in out.iterdir()}


def test_adc_bailout_is_half_the_smallest_reflection_within_bounds_gh14():
    import dataclasses

    from povballoon.scene.emit import ADC_BAILOUT_MAX, POVRAY_ADC_BAILOUT, adc_bailout

    from povballoon.scene.emit import scene_include
    from povballoon.storyboard import load

    board = load(Path(__file__).resolve().parent.parent / "specs" / "puff.yaml")

    def with_reflection(r):
        b = board.balloons[0]
        return dataclasses.replace(board, balloons=(dataclasses.replace(
            b, material=dataclasses.replace(b.material, reflection=r)),))

    assert adc_bailout(with_reflection(0.04)) == 0.02
    assert adc_bailout(with_reflection(0.01)) == 0.005
    assert adc_bailout(with_reflection(0.5)) == ADC_BAILOUT_MAX
    assert adc_bailout(with_reflection(0.0)) == ADC_BAILOUT_MAX          # nothing reflects
    assert adc_bailout(with_reflection(0.001)) == round(POVRAY_ADC_BAILOUT, 6)
    explicit = dataclasses.replace(board, output=dataclasses.replace(board.output, adc_bailout=0.1))
    assert adc_bailout(explicit) == 0.1
    assert "adc_bailout 0.1\n" in scene_include(explicit)


# --- typed template contexts ---------------------------------------------------------------

#: the top-level templates and their contexts; the included ones and the typed names they read
CONTEXTS = {"frame.pov.j2": FrameContext, "scene.inc.j2": SceneContext, "shreds.pov.j2": ShredsContext}
INCLUDED = {"balloon.pov.j2": {"balloon": BalloonView}, "camera.pov.j2": {"camera": CameraView},
            "backdrop.pov.j2": {"backdrop": BackdropView}, "finger.pov.j2": {"finger": FingerView},
            "string.pov.j2": {"string": StringView}, "material.pov.j2": {}}
MACRO_ARGUMENTS = {"m": MaterialView}                 # material.pov.j2's finish(m)


def _strip_optional(t):
    """X for ``X | None``; the item type for ``tuple[X, ...]``; else t."""
    args = typing.get_args(t)
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        return rest[0] if len(rest) == 1 else None
    return t


def _item_type(t):
    t = _strip_optional(t)
    if typing.get_origin(t) is tuple and len(typing.get_args(t)) == 2 and typing.get_args(t)[1] is Ellipsis:
        return typing.get_args(t)[0]
    return None


def _type_of(expr, scope):
    """The dataclass type of a Jinja expression (a name, or attributes of one), or None (not typed)."""
    if isinstance(expr, nodes.Name):
        return scope.get(expr.name)
    if isinstance(expr, nodes.Getattr):
        owner = _strip_optional(_type_of(expr.node, scope))
        if owner is None or not dataclasses.is_dataclass(owner):
            return None
        hints = typing.get_type_hints(owner)
        assert expr.attr in hints, f"{owner.__name__} has no field {expr.attr!r}"
        return hints[expr.attr]
    return None


def _check_template(name: str, scope: dict) -> None:
    """Every attribute the template reads of a typed value is a field of its dataclass
    (loop variables and ``set`` names take the type of what they iterate or are set to)."""
    ast = environment().parse(environment().loader.get_source(environment(), name)[0])
    scope = dict(scope)
    for node in ast.find_all((nodes.For, nodes.Assign)):
        if isinstance(node.target, nodes.Name):
            t = _type_of(node.iter, scope) if isinstance(node, nodes.For) else _type_of(node.node, scope)
            t = _item_type(t) if isinstance(node, nodes.For) else t
            if t is not None:
                scope[node.target.name] = t
    for node in ast.find_all(nodes.Getattr):
        try:
            _type_of(node, scope)
        except AssertionError as err:
            raise AssertionError(f"{name}:{node.lineno}: {err}") from None


def _names_read(name: str) -> set[str]:
    """The names a template reads from its context (not those it sets itself)."""
    ast = environment().parse(environment().loader.get_source(environment(), name)[0])
    assigned = {n.target.name for n in ast.find_all(nodes.Assign) if isinstance(n.target, nodes.Name)}
    return jinja2.meta.find_undeclared_variables(ast) - assigned


def test_every_template_reads_exactly_its_typed_context():
    for name, context in CONTEXTS.items():
        assert _names_read(name) == {f.name for f in dataclasses.fields(context)}, name
        _check_template(name, typing.get_type_hints(context))
    for name, scope in INCLUDED.items():
        assert _names_read(name) == set(scope), name
        _check_template(name, {**scope, **MACRO_ARGUMENTS})
    assert set(CONTEXTS) | set(INCLUDED) == set(environment().list_templates())


def test_the_type_check_catches_a_misspelt_attribute(monkeypatch):
    env = jinja2.Environment(loader=jinja2.DictLoader({"x.j2": "{{ finger.centre | vector }} {{ finger.radios }}"}))
    monkeypatch.setattr("test_emit.environment", lambda: env)
    with pytest.raises(AssertionError, match="FingerView has no field 'radios'"):
        _check_template("x.j2", {"finger": FingerView})


def test_a_missing_field_is_an_error_not_a_missing_finger():
    """Before, frame.pov.j2 tested ``fingers is defined``: a misspelt keyword silently
    dropped the fingers.  Now the context refuses it, and a template that reads a field
    its context lacks fails (StrictUndefined)."""
    with pytest.raises(TypeError, match="finger"):
        FrameContext(frame=1, frames=1, balloons=(), camera=None, backdrop=None, shreds=(), finger=())

    @dataclasses.dataclass(frozen=True)
    class WithoutFingers:
        TEMPLATE: typing.ClassVar[str] = "frame.pov.j2"
        frame: int
        frames: int
        balloons: tuple
        camera: None
        backdrop: None
        shreds: tuple

    with pytest.raises(jinja2.UndefinedError, match="fingers"):
        render(WithoutFingers(1, 1, (), None, None, ()))
    text = render(FrameContext(1, 1, (), None, None, (), ()))
    assert text.startswith("// povballoon frame 1 of 1\n")
