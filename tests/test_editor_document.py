"""The editor's document: edits spliced into the user's text, nothing else touched."""

from __future__ import annotations

import difflib
import re
import shutil
from pathlib import Path

import pytest

from povballoon.editor.document import (Document, EditError, History, InvalidStoryboard, SaveConflict,
                                        format_number)
from povballoon.storyboard import load

SPECS = Path(__file__).resolve().parent.parent / "specs"
KF = ["balloons", 0, "keyframes"]
#: a number as a storyboard writes one (split keeps it as its own token)
NUMBER = re.compile(r"(-?[0-9]+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?)")


def changed_lines(before: str, after: str) -> list[tuple[str, str]]:
    """(old line, new line) pairs of a diff that only replaces lines one for one."""
    a, b = before.splitlines(keepends=True), after.splitlines(keepends=True)
    assert len(a) == len(b), "lines were added or removed"
    return [(x, y) for x, y in zip(a, b) if x != y]


def test_set_one_coordinate_changes_only_that_number():
    doc = Document.read(SPECS / "puff.yaml")
    new = doc.apply([{"op": "set", "path": KF + [4, "points", 1, 1], "value": 0.7345}])
    (old_line, new_line), = changed_lines(doc.text, new.text)
    assert old_line == "      - {at: 0.95, points: [[0.70, 0], [0, 0.70], [-0.70, 0], [0, -0.70]], moduli: 3.2}\n"
    assert new_line == "      - {at: 0.95, points: [[0.70, 0], [0, 0.7345], [-0.70, 0], [0, -0.70]], moduli: 3.2}\n"
    assert new.values["balloons"][0]["keyframes"][4]["points"][1] == [0, 0.7345]
    assert new.problems() == []
    pts = new.storyboard.balloons[0].keyframes[4].points
    assert pts[1].tolist() == [0.0, 0.7345]


def test_setting_a_point_to_what_it_says_changes_nothing():
    """A point sent back unchanged keeps its spelling (0.70 stays 0.70, not 0.7)."""
    doc = Document.read(SPECS / "puff.yaml")
    same = doc.apply([{"op": "set", "path": KF + [4, "points", 0], "value": [0.7, 0]},
                      {"op": "set", "path": KF + [4], "value": doc.values["balloons"][0]["keyframes"][4]}])
    assert same.text == doc.text


@pytest.mark.parametrize("spec", sorted(p.name for p in SPECS.glob("*.yaml")))
def test_an_edit_in_every_spec_keeps_every_other_byte(spec):
    """Multi-line flow mappings (squash.yaml), aligned flow mappings (life.yaml) and
    anchors (gallery 6.3) are where a re-serialising round trip changes text."""
    doc = Document.read(SPECS / spec)
    balloon = doc.values["balloons"][0]
    if "keyframes" in balloon:
        k = next(i for i, kf in enumerate(balloon["keyframes"]) if isinstance(kf.get("points"), list))
        path = KF + [k, "points", 0, 0]
        x = balloon["keyframes"][k]["points"][0][0]
    else:                                                   # a modelling balloon: its tube's length
        path = ["balloons", 0, "modelling", "length"]
        x = balloon["modelling"]["length"]
    new = doc.apply([{"op": "set", "path": path, "value": x * 1.01 + 0.001}])
    diff = [line for line in difflib.ndiff(doc.text.splitlines(), new.text.splitlines())
            if line[:1] in "+-"]
    assert len(diff) == 2, diff
    old_tokens = NUMBER.split(diff[0][2:])
    new_tokens = NUMBER.split(diff[1][2:])
    assert len(old_tokens) == len(new_tokens)
    differ = [(a, b) for a, b in zip(old_tokens, new_tokens) if a != b]
    assert len(differ) == 1 and differ[0][1] == format_number(x * 1.01 + 0.001), differ
    assert float(differ[0][0]) == x
    assert new.problems() == []


def test_insert_and_delete_points_and_moduli():
    doc = Document.read(SPECS / "puff.yaml")
    new = doc.apply([
        {"op": "insert", "path": KF + [5, "points", 1], "value": [0.6, 0.6]},
        {"op": "insert", "path": KF + [5, "moduli", 1], "value": 2.1},
        {"op": "delete", "path": KF + [3, "points", 3]},
    ])
    pairs = changed_lines(doc.text, new.text)
    assert [p[1] for p in pairs] == [
        "      - {at: 0.45, points: [[0.33, 0], [0, 0.33], [-0.33, 0]], moduli: 5.0}\n",
        "      - {at: 1.50, points: [[0.80, 0], [0.6, 0.6], [0, 0.80], [-0.80, 0], [0, -0.80]], "
        "moduli: [2.0, 2.1, 2.2, 2.0, 2.2]}\n",
    ]
    assert new.problems() == []
    assert len(new.storyboard.balloons[0].keyframes[5].moduli) == 5


def test_a_per_point_modulus_turns_a_scalar_into_a_list():
    doc = Document.read(SPECS / "puff.yaml")
    new = doc.apply([{"op": "set", "path": KF + [4, "moduli"], "value": [3.2, 3.2, 1.5, 3.2]}])
    (_, line), = changed_lines(doc.text, new.text)
    assert line.endswith("moduli: [3.2, 3.2, 1.5, 3.2]}\n")
    assert new.storyboard.balloons[0].keyframes[4].moduli.tolist() == [3.2, 3.2, 1.5, 3.2]


def test_keyframes_added_and_removed_as_lines():
    doc = Document.read(SPECS / "puff.yaml")
    value = {"at": 1.2, "points": [[0.8, 0], [0, 0.8], [-0.8, 0], [0, -0.8]], "moduli": 2.5}
    new = doc.apply([{"op": "insert", "path": KF + [5], "value": value}])
    added = [line for line in difflib.ndiff(doc.text.splitlines(), new.text.splitlines()) if line[:1] in "+-"]
    assert added == ["+       - {at: 1.2, points: [[0.8, 0], [0, 0.8], [-0.8, 0], [0, -0.8]], moduli: 2.5}"]
    assert [k.at for k in new.storyboard.balloons[0].keyframes][4:7] == [0.95, 1.2, 1.5]
    back = new.apply([{"op": "delete", "path": KF + [5]}])
    assert back.text == doc.text


def test_pole_toggle_rewrites_only_that_keyframe():
    doc = Document.read(SPECS / "puff.yaml")
    new = doc.apply([{"op": "set", "path": KF + [7],
                      "value": {"at": 2.4, "points": [[0.2, 0], [0, 0.2], [-0.2, 0], [0, -0.2]], "moduli": 2}}])
    (old, line), = changed_lines(doc.text, new.text)
    assert old == "      - {at: 2.40, pole: true, moduli: 2.0}\n"
    assert line == "      - {at: 2.40, points: [[0.2, 0], [0, 0.2], [-0.2, 0], [0, -0.2]], moduli: 2.0}\n"
    assert new.problems() == []


def test_an_invalid_draft_has_the_loaders_located_messages():
    doc = Document.read(SPECS / "puff.yaml", file="puff.yaml")
    # point 1 dragged across the section: the curve crosses itself
    bad = doc.apply([{"op": "set", "path": KF + [4, "points", 1], "value": [-0.3, -1.0]}])
    texts = [str(d) for d in bad.problems()]
    assert texts and all(t.startswith("puff.yaml:") for t in texts)
    assert any("balloons[0].keyframes[4].points: cross-section crosses itself" in t for t in texts), texts
    with pytest.raises(Exception) as loader:
        load_text(bad.text)
    assert str(loader.value).replace("<string>", "puff.yaml") == "\n".join(texts)
    assert bad.storyboard is None


def load_text(text):
    from povballoon.storyboard import loads
    return loads(text, "<string>", base=SPECS)


def test_save_is_atomic_and_refuses_invalid_or_outside_edits(tmp_path):
    spec = tmp_path / "puff.yaml"
    shutil.copy(SPECS / "puff.yaml", spec)
    doc = Document.read(spec)
    loaded = doc.digest

    bad = doc.apply([{"op": "set", "path": KF + [4, "at"], "value": 0.1}])   # not increasing
    with pytest.raises(InvalidStoryboard) as err:
        bad.save(spec, loaded)
    assert "keyframes[4].at" in str(err.value)
    assert spec.read_bytes() == (SPECS / "puff.yaml").read_bytes()

    good = doc.apply([{"op": "set", "path": KF + [4, "at"], "value": 0.96}])
    spec.write_text(spec.read_text() + "# an outside edit\n")
    with pytest.raises(SaveConflict):
        good.save(spec, loaded)
    assert spec.read_text().endswith("# an outside edit\n")

    fresh = Document.read(spec)
    fresh.apply([{"op": "set", "path": KF + [4, "at"], "value": 0.96}]).save(spec, fresh.digest)
    assert load(spec).balloons[0].keyframes[4].at == 0.96
    assert spec.read_text().endswith("# an outside edit\n")
    assert [p.name for p in tmp_path.iterdir()] == ["puff.yaml"]       # no temporary left


def test_an_edit_through_a_merge_key_is_refused(tmp_path):
    doc = Document(
        "version: 1\nbase: &b {width: 64, height: 48}\noutput:\n  <<: *b\n  frames: 4\n", "m.yaml")
    with pytest.raises(EditError, match="merge key"):
        doc.apply([{"op": "set", "path": ["output", "width"], "value": 32}])
    assert doc.apply([{"op": "set", "path": ["output", "frames"], "value": 5}]).text.endswith("frames: 5\n")


@pytest.mark.parametrize("value,text", [(0.07500001, "0.075"), (2.0, "2"), (-0.0, "0"), (1e-5, "0"),
                                        (-1.23456, "-1.2346"), (3, "3"), (True, "true")])
def test_format_number(value, text):
    assert format_number(value) == text


def test_bad_edits_are_errors():
    doc = Document.read(SPECS / "puff.yaml")
    for op in ({"op": "set", "path": KF + [99, "at"], "value": 1},
               {"op": "frobnicate", "path": KF},
               {"op": "delete", "path": KF + ["x"]},
               {"op": "set", "path": "balloons", "value": 1},
               {"op": "set", "path": KF + [0, "at"], "value": float("nan")}):
        with pytest.raises(EditError):
            doc.apply([op])


def test_history_gives_back_every_text_exactly_and_a_drag_is_one_step():
    doc = Document.read(SPECS / "puff.yaml")
    history = History()
    texts = [doc.text]
    edits = [
        ([{"op": "set", "path": KF + [4, "points", 0], "value": [0.75, 0.01]}], "drag", "g1"),
        ([{"op": "set", "path": KF + [4, "points", 0], "value": [0.8, 0.02]}], "drag", "g1"),
        ([{"op": "set", "path": KF + [5, "moduli", 1], "value": 2.5}], "modulus", None),
        ([{"op": "insert", "path": KF + [5, "points", 1], "value": [0.6, 0.6]},
          {"op": "insert", "path": KF + [5, "moduli", 1], "value": 2.1}], "add point", None),
        ([{"op": "delete", "path": KF + [2]}], "delete keyframe", None),
        ([{"op": "set", "path": KF + [3, "thickness"], "value": [0.02, 0.03, 0.02, 0.03]}], "thickness", None),
        ([{"op": "set", "path": ["balloons", 0, "material", "color"], "value": [0.2, 0.4, 0.8]}], "colour", None),
        ([{"op": "set", "path": ["scene", "floor", "height"], "value": 0}], "floor", None),
        ([{"op": "set", "path": ["timeline", 0, "frames", 1], "value": 40}], "track end", None),
    ]
    for ops, label, group in edits:
        new = doc.apply(ops)
        history.record(doc, new, label, group)
        doc = new
        if group is None or texts[-1] == texts[0]:
            texts.append(doc.text)
        else:
            texts[-1] = doc.text                  # the second move of the drag: the same step
    assert "0.80, 0.02" not in texts[0] and len(history) == len(texts) - 1 == 8
    assert history.undo_label == "track end" and history.redo_label is None
    for expected in reversed(texts[:-1]):
        doc = history.undo(doc)
        assert doc.text == expected
    assert history.undo(doc) is None and doc.text == Document.read(SPECS / "puff.yaml").text
    for expected in texts[1:]:
        doc = history.redo(doc)
        assert doc.text == expected
    assert history.redo(doc) is None
    assert doc.problems() == []


def test_history_a_gesture_back_where_it_began_leaves_no_step_and_a_new_edit_drops_redo():
    doc = Document.read(SPECS / "puff.yaml")
    history = History()
    moved = doc.apply([{"op": "set", "path": KF + [4, "at"], "value": 0.9}])
    history.record(doc, moved, "at", "g1")
    back = moved.apply([{"op": "set", "path": KF + [4, "at"], "value": 0.95}])
    history.record(moved, back, "at", "g1")
    assert len(history) == 0 and back.text == doc.text      # 0.95 is spelled as it was: no step
    history.record(doc, moved, "at", None)
    assert history.undo(moved).text == doc.text and history.redo_label == "at"
    other = doc.apply([{"op": "set", "path": KF + [3, "at"], "value": 0.4}])
    history.record(doc, other, "at 3", "g1")                 # an old group after an undo: a new step
    assert history.redo_label is None and len(history) == 1
    history.record(other, other, "nothing", None)
    assert len(history) == 1
