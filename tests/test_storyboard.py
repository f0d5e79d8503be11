"""Storyboard loading and validation: good files load to the expected objects,
every bad file gives its exact messages (``tests/fixtures/bad/<case>.yaml`` with
``<case>.expected``: adding a case is adding those two files), and the JSON
Schema and the reference come from the same declarations as the validator.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mutation_helpers import mutate
from povballoon.errors import StoryboardError
from povballoon.storyboard import (BurstTrack, FillTrack, Output, PuffTrack, SquashTrack, Storyboard,
                                   TwistTrack, load, loads, reference_markdown, schema)
from povballoon.storyboard import checks, fields, keys, model
from povballoon.storyboard.yamlloc import LocatingLoader

FIXTURES = Path(__file__).parent / "fixtures"
GOOD = FIXTURES / "good"
BAD = FIXTURES / "bad"
BAD_CASES = sorted(p.stem for p in BAD.glob("*.yaml"))

MINIMAL = """\
balloons:
  - id: b
    keyframes:
      - {at: 0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}
      - {at: 1, pole: true}
"""


def all_keys() -> list[type[fields.Keys]]:
    """Every Keys class reachable from the top level."""
    found: list[type[fields.Keys]] = []

    def walk(k: type[fields.Keys]) -> None:
        if k in found:
            return
        found.append(k)
        for opt in k.options.values():
            for _, sub, _ in opt.sections():
                walk(sub)

    walk(keys.StoryboardKeys)
    return found


# --- good storyboards ------------------------------------------------------------


def test_mission_example_loads_to_the_expected_objects():
    board = load(GOOD / "mission_example.yaml")
    assert isinstance(board, Storyboard)
    assert board.source == (GOOD / "mission_example.yaml").resolve()
    assert (board.version, board.title) == (1, "紅氣球")
    assert board.output == Output(width=640, height=480, frames=84, fps=24.0, antialias=0.3)
    assert board.camera.location == (0.0, 1.5, -9.0) and board.camera.angle == 38.0
    assert len(board.lights) == 1 and board.lights[0].location == (6.0, 9.0, -7.0)
    assert board.lights[0].fade_distance is None
    assert board.background.color == (0.95, 0.93, 0.88)
    assert board.background.image is None and board.background.text is None

    (red,) = board.balloons
    assert red.id == "red" and board.balloon("red") is red
    assert red.axis.direction == (0.0, 1.0, 0.0)
    assert (red.resolution.around, red.resolution.along) == (96, 72)
    assert [k.at for k in red.keyframes] == [0.0, 0.3, 1.1, 1.9, 2.3]
    neck, _, widest, _, top = red.keyframes
    assert neck.points.shape == (4, 2) and neck.points.dtype == np.float64
    np.testing.assert_array_equal(neck.points[1], [0, 0.06])
    np.testing.assert_array_equal(neck.moduli, [4, 4, 4, 4])            # scalar broadcast
    np.testing.assert_array_equal(widest.moduli, [1, 1.3, 1, 1.3])
    assert top.pole and top.points is None
    np.testing.assert_array_equal(top.moduli, [2.0])
    with pytest.raises(ValueError):
        neck.points[0, 0] = 9                                           # read-only
    assert red.material.color == (0.85, 0.05, 0.1) and red.material.phong_size == 80.0
    assert red.material.transmit == model.Material().transmit          # model default
    assert red.decal.text == "生日快樂" and red.decal.u == (0.05, 0.45) and red.decal.font is None
    assert red.burst_stretch == 2.2

    fill, puff, squash, twist, burst = board.timeline
    assert isinstance(fill, FillTrack) and (fill.first, fill.last, fill.law) == (1, 12, "linear")
    assert isinstance(puff, PuffTrack) and puff.pressure == (0.0, 1.0) and puff.law == "deceleration"
    assert isinstance(squash, SquashTrack) and squash.depth == (0.0, 0.4) and squash.mirror is True
    assert squash.indenter.radius == 0.35 and squash.indenter.direction == (1.0, 0.0, 0.0)
    assert squash.indenter.at == 1.1
    assert isinstance(twist, TwistTrack) and twist.angle == (0.0, 180.0)
    assert isinstance(burst, BurstTrack) and (burst.first, burst.last) == (80, 80)
    assert board.tracks_for("red") == board.timeline


def test_objects_keep_their_locations_and_key_paths():
    board = load(GOOD / "mission_example.yaml")
    kf = board.balloons[0].keyframes[2]
    assert kf.path == "balloons[0].keyframes[2]"
    assert (kf.loc.line, kf.loc.col) == (21, 9)
    assert kf.loc_of("at").line == 21 and kf.loc_of("at").file.endswith("mission_example.yaml")
    assert board.timeline[2].indenter.path == "timeline[2].indenter"
    assert board.timeline[2].indenter.loc_of("direction").line == 31


def test_anchors_merge_keys_and_relative_files():
    board = load(GOOD / "anchors.yaml")
    left, right = board.balloons
    assert board.background.image == GOOD / "assets" / "sky.png"
    assert board.background.image.is_absolute()
    assert left.decal.image == GOOD / "assets" / "sky.png" and left.decal.text is None
    assert [k.at for k in right.keyframes] == [k.at for k in left.keyframes]
    assert left.keyframes[0].pole and left.keyframes[-1].pole
    assert right.material.color == (0.9, 0.8, 0.1)                    # explicit key wins
    assert right.material.filter == 0.4 and right.material.transmit == 0.1   # merged
    assert board.output.antialias is None
    assert board.timeline[3].mirror is False and board.timeline[2].law == "acceleration"


def test_absent_keys_take_the_model_defaults():
    board = loads(MINIMAL)
    assert board.output == model.Output()
    assert board.camera == model.Camera()
    assert board.background == model.Storyboard.__dataclass_fields__["background"].default_factory()
    assert board.balloons[0].material == model.Material()
    assert board.balloons[0].resolution == model.Resolution()
    assert board.balloons[0].decal is None and board.timeline == () and board.lights == ()
    np.testing.assert_array_equal(board.balloons[0].keyframes[0].moduli, [1, 1, 1, 1])


def test_text_background_font_relative_to_the_storyboard(tmp_path):
    from povballoon.storyboard.fonts import FontNotFound, default_font
    try:
        real = default_font()
    except FontNotFound:
        pytest.skip("no CJK font installed (`make test` installs fonts-wqy-microhei)")
    (tmp_path / "fonts").mkdir()
    (tmp_path / "fonts" / "kai.ttf").symlink_to(real)    # the loader reads the font (it must be one)
    story = tmp_path / "story.yaml"
    story.write_text(MINIMAL + "background:\n  text: {content: 氣球, font: fonts/kai.ttf}\n"
                     "  # the decal's font is absent: the default\n", encoding="utf-8")
    board = load(story)
    assert board.background.text.content == "氣球"
    assert board.background.text.font == tmp_path / "fonts" / "kai.ttf"
    assert board.background.text.paper == model.TextBackground(content="x").paper
    board = loads(MINIMAL + "background: {text: {content: x, font: null}}\n")
    assert board.background.text.font is None


def test_yaml_12_scalars():
    board = loads(MINIMAL.replace("[1, 0]", "[1e0, 0x0]") + "title: no\n")
    assert board.title == "no"                                           # not False
    np.testing.assert_array_equal(board.balloons[0].keyframes[0].points[0], [1, 0])


def test_the_global_safe_loader_is_untouched():
    loads(MINIMAL)
    assert yaml.safe_load("a: yes") == {"a": True}                      # YAML 1.1 stays there
    assert issubclass(LocatingLoader, yaml.SafeLoader)
    assert "tag:yaml.org,2002:timestamp" in str(yaml.SafeLoader.yaml_implicit_resolvers)


# --- bad storyboards -----------------------------------------------------------------


def test_the_bad_corpus_is_complete():
    assert len(BAD_CASES) >= 40
    expected = sorted(p.stem for p in BAD.glob("*.expected"))
    assert expected == BAD_CASES, "every bad case needs both <case>.yaml and <case>.expected"


@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_storyboard(case, monkeypatch):
    monkeypatch.chdir(BAD)
    name = f"{case}.yaml"
    with pytest.raises(StoryboardError) as info:
        load(name)
    err = info.value
    got = str(err).splitlines()
    want = (BAD / f"{case}.expected").read_text(encoding="utf-8").splitlines()
    assert got == want
    assert err.exit_code == 2
    for line in got:
        assert re.match(rf"^{re.escape(name)}:\d+:\d+: ", line), line
    positions = [(d.loc.line, d.loc.col) for d in err.diagnostics]
    assert positions == sorted(positions)


def test_several_errors_are_all_reported():
    with pytest.raises(StoryboardError) as info:
        load(BAD / "several_errors.yaml")
    assert len(info.value.diagnostics) >= 8


def test_alias_bomb_is_refused_quickly():
    start = time.perf_counter()
    with pytest.raises(StoryboardError, match="document too large"):
        load(BAD / "yaml_alias_bomb.yaml")
    assert time.perf_counter() - start < 10


def test_missing_storyboard_file(tmp_path):
    with pytest.raises(StoryboardError, match=r"nowhere\.yaml: cannot read the storyboard"):
        load(tmp_path / "nowhere.yaml")


# --- numerics of the cross-section checks --------------------------------------------


def test_a_fine_circle_and_an_ellipse_pass():
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    circle = np.column_stack([np.cos(theta), np.sin(theta)])
    assert list(checks.section_problems(circle)) == []
    assert list(checks.section_problems(np.array([[3, 0], [0, 0.2], [-3, 0], [0, -0.2]]))) == []


def test_spline_samples_interpolate_the_control_points():
    pts = np.array([[1.0, 0], [0, 2], [-1, 0], [0, -0.5]])
    samples = checks.closed_spline_samples(pts, 8)
    np.testing.assert_allclose(samples[::8], pts, atol=1e-12)


def test_crossing_point_is_where_the_curve_crosses():
    star = np.array([[np.cos(a), np.sin(a)] for a in np.arange(5) * 4 * np.pi / 5])  # pentagram
    (problem,) = checks.section_problems(star)
    assert problem[0] is None and problem[1].startswith("cross-section crosses itself near")
    bow = np.array([[1.0, 1], [-1, -1], [1, -1], [-1, 1]])
    np.testing.assert_allclose(checks.first_crossing(bow), [0, 0], atol=1e-12)


# --- one declaration: validator, schema, reference --------------------------------------


def test_every_model_field_has_a_descriptor_and_back():
    node_fields = {f.name for f in dataclasses.fields(model.Node)}
    for k in all_keys():
        filled = {a for o in k.options.values() if o.stored for a in (o.attrs or (o.attr,))}
        init = {f.name for f in dataclasses.fields(k.model) if f.init} - node_fields
        assert filled | set(k.extra_fields) | set(k.model_only) == init, k.__name__


def test_descriptor_defaults_agree_with_the_model():
    for k in all_keys():
        model_fields = {f.name: f for f in dataclasses.fields(k.model)}
        for key, opt in k.options.items():
            f = model_fields.get((opt.attrs or (opt.attr,))[0])
            if opt.required or f is None:
                continue
            if f.default is not dataclasses.MISSING:
                assert opt.default == f.default, (k.__name__, key)


def test_schema_is_json_and_lists_every_key():
    s = schema()
    text = json.dumps(s, ensure_ascii=False, sort_keys=True)
    assert json.loads(text) == s
    assert s["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert s["additionalProperties"] is False and s["required"] == ["balloons"]
    for k in all_keys():
        obj = s if k is keys.StoryboardKeys else s["$defs"][k.name()]
        assert obj["additionalProperties"] is False
        assert set(obj["properties"]) == set(k.options), k.name()
        for key, prop in obj["properties"].items():
            assert prop.get("description"), (k.name(), key)
    track = s["$defs"]["PuffTrack"]
    assert track["properties"]["action"] == {"const": "puff", "description": track["properties"]
                                             ["action"]["description"]}
    assert track["properties"]["law"]["enum"] == ["linear", "acceleration", "deceleration"]
    assert s["$defs"]["Camera"]["properties"]["angle"]["exclusiveMaximum"] == 180
    assert s["$defs"]["Output"]["properties"]["width"]["default"] == 640


def test_schema_accepts_the_example_and_is_a_valid_2020_12_schema():
    jsonschema = pytest.importorskip("jsonschema")
    s = schema()
    jsonschema.Draft202012Validator.check_schema(s)
    example = yaml.safe_load((GOOD / "mission_example.yaml").read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator(s).validate(example)
    bad = dict(example, output={"width": 640, "colr": 1})
    assert not jsonschema.Draft202012Validator(s).is_valid(bad)


def test_reference_markdown_documents_every_key():
    ref = reference_markdown()
    for k in all_keys():
        for key, opt in k.options.items():
            assert f"- `{key}` (" in ref, (k.name(), key)
    assert "### `balloons[].keyframes[]`" in ref
    assert "### `timeline[]` with `action: squash`" in ref
    assert "default `[0.85, 0.05, 0.1]`" in ref                      # from the model


# --- robustness -------------------------------------------------------------------------

_EXAMPLE = yaml.safe_load((GOOD / "mission_example.yaml").read_text(encoding="utf-8"))
_REPLACEMENTS = [None, True, 0, -1, 2.5, 1e9, float("nan"), "x", "red", [], [1], [1, 2], [1, 2, 3],
                 [[1, 0]], {}, {"a": 1}, [0, 0, 0], "fill", 85, "DELETE"]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 10_000), st.sampled_from(_REPLACEMENTS)), min_size=1, max_size=3))
def test_any_mutation_of_the_example_gives_located_errors_or_a_storyboard(edits):
    """No input makes the loader fail other than with located StoryboardError lines."""
    doc = mutate(_EXAMPLE, edits)
    text = yaml.safe_dump(doc, allow_unicode=True)
    try:
        loads(text, "fuzz.yaml")
    except StoryboardError as err:
        assert all(re.match(r"^fuzz\.yaml:\d+:\d+: ", line) for line in str(err).splitlines()), str(err)
