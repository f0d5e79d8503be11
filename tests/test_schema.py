"""The published JSON Schema is exact: it refuses what the loader refuses for a structural
reason, and only that (docs/contract.md#command-line, ``povballoon schema``).

Structural: unknown and missing keys, wrong types, words outside their choices, numbers
and lengths outside their bounds, text patterns, keys that exclude or require each other.
Not structural (the loader alone can tell): files that exist, positions that increase, a
section that crosses itself, a track naming a balloon, values compared with each other.
Every bad storyboard of ``tests/fixtures/bad`` is read as JSON data (those that are not
JSON — bad YAML, NaN — are the YAML layer's) and each structural diagnostic of the
loader must have a schema error at the same key path (or its mapping) of the same kind.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from mutation_helpers import DELETE, mutate
from povballoon.errors import StoryboardError
from povballoon.storyboard import schema
from povballoon.storyboard.load import check_text
from povballoon.storyboard.yamlloc import YMap, YScalar, YSeq, parse

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests" / "fixtures"
BAD = FIXTURES / "bad"
VALIDATOR = jsonschema.Draft202012Validator(schema())

#: structural messages of the loader -> the JSON Schema keywords that say the same
STRUCTURAL: list[tuple[str, set[str]]] = [
    (r"unknown key '", {"additionalProperties"}),
    (r"missing required key '", {"required", "oneOf"}),
    (r"missing one of: |missing '", {"oneOf"}),
    (r"wrong type: ", {"type", "anyOf", "oneOf"}),
    (r"wrong length: got \d+ items? \(expected \d+: \[", {"minItems", "maxItems"}),
    (r".*cannot be combined with '", {"oneOf"}),
    (r"'\w+' only goes with '|only for \w+: ", {"required", "const", "not"}),
    (r"unknown value '", {"enum", "const"}),
    (r"must be (in [\[(]|[<>]=? )[-+\d.e]+(, [-+\d.e]+[\])])? \(got ", {"minimum", "maximum",
                                                                    "exclusiveMinimum", "exclusiveMaximum"}),
    (r"must be [-+\d.e]+( or [-+\d.e]+)* \(got ", {"enum"}),
    (r"too small: got .* \(expected a number >= ", {"minimum"}),
    (r"out of range: got .* the limit for storyboard numbers", {"minimum", "maximum"}),
    (r"must have at least \d+ ", {"minItems"}),
    (r"too many \w+: \d+ \(limit \d+\)", {"maxItems"}),
    (r"must not be empty", {"minLength", "pattern", "minItems"}),
    (r"too long: \d+ characters", {"maxLength"}),
    (r"invalid id ", {"pattern"}),
    (r"invalid file name ", {"pattern"}),
    (r"must not be zero ", {"not"}),
    (r"control character U\+[0-9A-F]+ at character", {"pattern"}),
]


def structural(message: str) -> set[str] | None:
    """The schema keywords for a structural loader message, or None (not structural)."""
    return next((kw for pattern, kw in STRUCTURAL if re.match(pattern, message)), None)


class NotJson(Exception):
    """A storyboard no JSON document can be (NaN, a YAML-level problem)."""


def _plain(node):
    if isinstance(node, YMap):
        return {k.text: _plain(v) for k, v in node.entries}
    if isinstance(node, YSeq):
        return [_plain(v) for v in node.items]
    if isinstance(node, YScalar):
        if isinstance(node.value, float) and not math.isfinite(node.value):
            raise NotJson
        return node.value
    raise NotJson                                   # a node the YAML layer refused


def as_json(text: str, file: str):
    """The storyboard as the JSON data an editor would check (YAML 1.2 as the loader reads it)."""
    try:
        root, diagnostics = parse(text, file)
    except (StoryboardError, yaml.YAMLError):
        raise NotJson from None
    if diagnostics:
        raise NotJson
    return _plain(root)


def key_path(parts) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def schema_errors(data) -> set[tuple[str, str]]:
    """(key path, keyword) of every schema error, the branches of oneOf/anyOf included."""
    out: set[tuple[str, str]] = set()
    stack = list(VALIDATOR.iter_errors(data))
    while stack:
        err = stack.pop()
        out.add((key_path(err.absolute_path), err.validator))
        stack.extend(err.context)
    return out


def _parent(path: str) -> str:
    return re.sub(r"(\.\w+|\[\d+\])$", "", path)


def unmatched(data, diagnostics) -> list[str]:
    """The structural diagnostics with no schema error of their kind at their path, their
    mapping's or a sibling key's (``alpha`` needs ``model: mooney-rivlin``: the schema
    faults the model)."""
    found = schema_errors(data)
    missed = []
    for d in diagnostics:
        keywords = structural(d.message)
        if keywords and not any(kw in keywords and (p in (d.path, _parent(d.path)) or _parent(p) == _parent(d.path))
                                for p, kw in found):
            missed.append(f"{d.path}: {d.message}")
    return missed


def _corpus():
    cases = {}
    for path in sorted(BAD.glob("*.yaml")):
        try:
            text = path.read_bytes().decode("utf-8-sig")
            data = as_json(text, path.name)
        except (UnicodeDecodeError, NotJson):
            continue
        _root, _board, diagnostics = check_text(text, str(path), path.parent)
        assert diagnostics, f"{path.name} is in the bad corpus but loads"
        cases[path.stem] = (data, diagnostics)
    return cases


CORPUS = _corpus()
STRUCTURAL_CASES = sorted(c for c, (_, ds) in CORPUS.items() if any(structural(d.message) for d in ds))
OTHER_CASES = sorted(set(CORPUS) - set(STRUCTURAL_CASES))


def test_the_corpus_is_mostly_json_and_mostly_structural():
    """The classification above cannot quietly drop the corpus: 127 of its 150 files are JSON
    data, and 83 of those are refused for their structure."""
    assert len(CORPUS) >= 120 and len(STRUCTURAL_CASES) >= 80 and len(OTHER_CASES) >= 40


@pytest.mark.parametrize("case", STRUCTURAL_CASES)
def test_the_schema_refuses_each_structural_error_as_the_loader_does(case):
    data, diagnostics = CORPUS[case]
    assert not VALIDATOR.is_valid(data)
    assert not unmatched(data, diagnostics)


@pytest.mark.parametrize("case", OTHER_CASES)
def test_the_schema_accepts_what_only_the_loader_can_refuse(case):
    """The schema is no stricter than the loader: a file refused only for what a schema
    cannot see (a missing image, non-increasing positions) passes it."""
    data, diagnostics = CORPUS[case]
    errors = sorted(VALIDATOR.iter_errors(data), key=str)
    assert not errors, (case, errors[0].message, [d.message for d in diagnostics])


VALID = sorted((ROOT / "specs").glob("*.yaml")) + sorted(FIXTURES.glob("good/*.yaml")) \
    + sorted(FIXTURES.glob("render/*.yaml"))


@pytest.mark.parametrize("path", VALID, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_valid_storyboard_passes_the_schema(path):
    text = path.read_text(encoding="utf-8")
    errors = list(VALIDATOR.iter_errors(as_json(text, path.name)))
    assert not errors, errors[0].message


def test_exclusive_keys_are_one_of_in_the_schema():
    """One declaration (fields.Exclusive) gives both the validator's messages and these oneOfs."""
    defs = schema()["$defs"]
    for name in ("Camera", "Axis", "Region", "Background", "Keyframe", "Decal", "Prop"):
        s = defs[name]
        rules = s.get("allOf", [s])
        assert any("oneOf" in r for r in rules), name
    camera = {"location": [0, 1, -9], "keys": [{"frame": 1, "location": [0, 1, -9], "look_at": [0, 0, 0]}]}
    assert not jsonschema.Draft202012Validator(defs["Camera"] | {"$defs": defs}).is_valid(camera)
    assert jsonschema.Draft202012Validator(defs["Camera"] | {"$defs": defs}).is_valid({"keys": None, "angle": 30})


# --- both ways, on any mutation of the contract's example --------------------------------

_EXAMPLE = yaml.safe_load((FIXTURES / "good" / "mission_example.yaml").read_text(encoding="utf-8"))
_REPLACEMENTS = [None, True, False, 0, -1, 2.5, 1e9, 1e-9, "x", "  ", "red", "linear", [], [1], [1, 2],
                 [0, 0, 0], [[1, 0]], {}, {"a": 1}, {"color": [1, 0, 0]}, {"image": "x.png"},
                 {"keys": [{"frame": 1, "location": [0, 1, -9], "look_at": [0, 1, 0]}]},
                 {"points": [[0, 0, 0], [0, 1, 0]]}, {"pole": True}, {"pinch": 0.1},
                 DELETE]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, 10_000), st.sampled_from(_REPLACEMENTS),
                          st.booleans()), min_size=1, max_size=3))
def test_on_any_mutation_the_schema_and_the_loader_agree_on_structure(edits):
    """The loader finds a structural error exactly when the schema refuses the data,
    and each such error has its schema error (a merge adds keys: a second kind of background)."""
    doc = mutate(_EXAMPLE, edits)
    text = yaml.safe_dump(doc, allow_unicode=True)
    _root, _board, diagnostics = check_text(text, "fuzz.yaml", FIXTURES / "good")
    data = as_json(text, "fuzz.yaml")
    structural_errors = [d for d in diagnostics if structural(d.message)]
    refused = not VALIDATOR.is_valid(data)
    assert refused == bool(structural_errors), (
        [d.message for d in diagnostics], [e.message for e in VALIDATOR.iter_errors(data)][:3])
    assert not unmatched(data, diagnostics)
