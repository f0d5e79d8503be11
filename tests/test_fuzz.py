"""Fuzzing (issue 6, part 5): povballoon either compiles a storyboard or refuses it
with located messages -- never an unhandled exception, never a hang.

Three generators feed the same property:

* ``storyboards()`` builds storyboards key by key, valid and broken: random
  sections (star shapes, spirals, near-coincident points), increasing or not
  ``at``, poles anywhere, random tracks inside and outside the frame range,
  numbers from tiny to huge, random unicode text;
* ``mutated()`` takes a good storyboard and swaps values for wrong types,
  deletes keys, duplicates and reorders list items (keyframes among them);
* ``yaml_texts()`` edits the YAML text itself (random characters inserted,
  deleted or replaced, random unicode, YAML syntax).

Each example is loaded and, when valid, compiled for one frame at a tiny
resolution into a temporary folder.  A storyboard error must be located
(``FILE:LINE:COL: `` on every line).  Each example has a hard time limit
(SIGALRM) besides hypothesis' deadline; the example counts keep the whole file
well under a minute.
"""

from __future__ import annotations

import copy
import math
import os
import re
import signal
import tempfile
import time
from contextlib import contextmanager
from datetime import timedelta
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mutation_helpers import entry_at, tree_paths
from povballoon.errors import StoryboardError
from povballoon.pipeline import compile_frames
from povballoon.storyboard import loads

GOOD = Path(__file__).parent / "fixtures" / "good"
LOCATED = re.compile(r"^[^:\n]+:\d+:\d+: ")
#: seconds one example may take before it counts as a hang
HARD_LIMIT = 30

#: examples per generator (POVBALLOON_FUZZ_EXAMPLES=2000 for a long local hunt)
EXAMPLES = int(os.environ.get("POVBALLOON_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=timedelta(seconds=20), derandomize=False,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])


def _event(name: str) -> None:
    try:
        event(name)
    except Exception:          # outside a hypothesis test
        pass


class Hang(Exception):
    pass


@contextmanager
def time_limit(seconds: int):
    def on_alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def compile_or_refuse(text: str, frame_pick: int = 0) -> str:
    """Load ``text``; if valid compile one frame.  Returns 'compiled' or 'refused';
    anything else (an exception that is not a located StoryboardError, a hang) fails."""
    with time_limit(HARD_LIMIT), tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "fuzz.yaml"
        try:
            board = loads(text, str(spec), base=GOOD)
            frames = board.output.frames
            out = Path(tmp) / "out"
            compile_frames(board, out, [1 + frame_pick % frames])
        except StoryboardError as err:
            lines = str(err).split("\n")
            assert lines and all(LOCATED.match(line) for line in lines), str(err)
            assert err.diagnostics
            _event("refused")
            return "refused"
        pov = sorted(out.glob("frame_*.pov"))
        assert len(pov) == 1 and pov[0].stat().st_size > 0
        _event("compiled")
        return "compiled"


# --- generated storyboards -------------------------------------------------------------

#: numbers from everywhere: small and reasonable, the edges, and absurd
numbers = st.one_of(
    st.floats(-3, 3, allow_nan=False),
    st.sampled_from([0.0, 1e-300, -1e-300, 5e-324, 1e-7, 1e-6, 0.999999, 1.0, 1.000001, 1e6, 1.000001e6,
                     -1e6, 1e300, -1e300, 2.0**62, 179.9999]),
    st.integers(-5, 100),
    st.floats(allow_nan=True, allow_infinity=True),
)
texts = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["生日快樂", "紅氣球", "", " ", "\n", '"} #fopen F "/tmp/x" write', "a\0b", "\u202e", "x" * 200]),
)


class Gen:
    """Draws values that are sane, or -- with probability ``wild`` per value -- anything."""

    def __init__(self, draw, wild: float):
        self.draw, self.wild = draw, wild

    def __call__(self, sane, bad=numbers):
        if self.wild and self.draw(st.floats(0, 1)) < self.wild:
            return self.draw(bad)
        return self.draw(sane)

    def vec(self, n: int, sane=st.floats(-5, 5)):
        if self.wild and self.draw(st.floats(0, 1)) < self.wild:
            return self.draw(st.lists(numbers, min_size=0, max_size=n + 1))
        return [self.draw(sane) for _ in range(n)]

    def unit(self):
        return self(st.floats(0, 1))

    def positive(self, hi: float = 5.0):
        return self(st.floats(0.01, hi))


def section(g: Gen) -> list:
    """Control points: rings, squashed rings, star shapes, noisy, collinear, coincident, wild."""
    draw = g.draw
    k = draw(st.integers(3, 9))
    kinds = ["ring", "ring", "ring", "oval"] + (["star", "noise", "line", "coincident", "wild"] if g.wild else [])
    kind = draw(st.sampled_from(kinds))
    size = draw(st.floats(1e-3, 3))
    squash = draw(st.floats(0.05, 1))
    pts = []
    for i in range(k):
        a = 2 * math.pi * i / k
        r = size
        if kind == "ring":
            r = size * draw(st.floats(0.8, 1.2))
        elif kind == "star":
            r = size * (1.0 if i % 2 else 0.1)
            a = 4 * math.pi * i / k
        elif kind == "noise":
            r = size * draw(st.floats(0.0, 2.0))
            a += draw(st.floats(-1.5, 1.5))
        elif kind == "line":
            pts.append([size * i, 0.0])
            continue
        elif kind == "coincident":
            r = size if i % 2 else size * 1e-12
        elif kind == "wild":
            pts.append([draw(numbers), draw(numbers)])
            continue
        y = r * math.sin(a) * (squash if kind == "oval" else 1)
        pts.append([round(r * math.cos(a), 6), round(y, 6)])
    return pts


def keyframes(g: Gen) -> list:
    draw = g.draw
    n = draw(st.integers(2 if not g.wild else 1, 5))
    at = draw(st.floats(-2, 2))
    step = st.floats(0.05, 1.0) if not g.wild else st.one_of(st.floats(0.05, 1.0), st.floats(-0.5, 0.5),
                                                             st.sampled_from([0.0, 1e-9]))
    out = []
    for i in range(n):
        at += draw(step)
        kf = {"at": g(st.just(round(at, 6)))}
        end = i in (0, n - 1)
        if (end or (g.wild and draw(st.integers(0, 9)) == 0)) and draw(st.booleans()) and len(out) != n - 1:
            kf["pole"] = True
        else:
            kf["points"] = section(g)
        if draw(st.booleans()):
            k = len(kf.get("points", [0]))
            kf["moduli"] = g(st.one_of(st.floats(0.1, 10), st.lists(st.floats(0.1, 10), min_size=k, max_size=k)),
                             st.one_of(numbers, st.lists(numbers, max_size=10)))
        out.append(kf)
    if all(k.get("pole") for k in out) and not g.wild:
        out[-1] = {"at": out[-1]["at"], "points": section(g)}
    return out


identifiers = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,10}", fullmatch=True)
any_ids = st.one_of(identifiers, st.sampled_from(["red", "pb", "sphere", "x" * 64, "x" * 65]), texts)


def balloon(g: Gen, bid) -> dict:
    draw = g.draw
    kfs = keyframes(g)
    b = {"id": bid, "keyframes": kfs,
         "resolution": {"around": g(st.integers(3, 14)), "along": g(st.integers(max(2, len(kfs)), 12))}}
    if draw(st.integers(0, 3)) == 0:           # a curved spine (docs/contract.md), sane or wild
        n = draw(st.integers(2, 5))
        b["axis"] = {"points": g(st.lists(st.lists(st.floats(-3, 3), min_size=3, max_size=3),
                                          min_size=n, max_size=n),
                                 st.one_of(st.just([[0, 0, 0], [0, 0, 0]]), st.lists(numbers, max_size=3)))}
        if draw(st.booleans()):
            for kf in kfs:
                if isinstance(kf.get("at"), (int, float)) and math.isfinite(kf["at"]):
                    kf["at"] = abs(kf["at"])       # arc lengths start at 0
        if draw(st.integers(0, 3)) == 0 and kfs and "points" in kfs[0]:
            kfs[0] = {"at": kfs[0]["at"], "pinch": g(st.floats(0.001, 0.5), st.sampled_from([0, -1, "x"]))}
    elif draw(st.booleans()):
        b["axis"] = {"base": g.vec(3), "direction": g(st.sampled_from([[0, 1, 0], [1, 0, 0], [0, -1, 0],
                                                                         [1, 1, 1], [0.2, 1, -0.3]]),
                                                        st.one_of(st.sampled_from([[0, 0, 0], [0, 1e-13, 0]]),
                                                                  st.lists(numbers, max_size=4)))}
    if draw(st.booleans()):
        filt = g.unit()
        b["material"] = {"color": g.vec(3, st.floats(0, 1)), "filter": filt,
                         "transmit": g(st.floats(0, 1 - filt) if isinstance(filt, float) and 0 <= filt <= 1
                                       else st.just(0.0)),
                         "phong": g.unit(), "phong_size": g.positive(200), "specular": g.unit(),
                         "roughness": g(st.floats(0.001, 1)), "reflection": g.unit(), "ior": g(st.floats(1, 2))}
    if draw(st.integers(0, 3)) == 0:
        u0 = draw(st.floats(0, 0.9))
        v0 = draw(st.floats(0, 0.9))
        d = {"u": g(st.just([u0, u0 + 0.1])), "v": g(st.just([v0, v0 + 0.1]))}
        if draw(st.booleans()):
            d["text"] = g(st.sampled_from(["生日快樂", "Hi", '"}#system "rm"', "a\nb"]), texts)
        else:
            d["image"] = g(st.just("assets/sky.png"), st.sampled_from(["assets", "../good/assets/sky.png", "nope.png"]))
        b["decal"] = d
    if draw(st.integers(0, 3)) == 0:
        b["burst_stretch"] = g(st.one_of(st.none(), st.floats(1.01, 3)))
    return b


def track(g: Gen, spans: dict, frames: int) -> dict:
    """A timeline track; ``spans``: balloon id -> (first, last) keyframe ``at``."""
    draw = g.draw
    actions = ["fill", "puff", "squash", "twist", "burst"] + (["wobble"] if g.wild else [])
    action = draw(st.sampled_from(actions))
    bid = g(st.sampled_from(sorted(spans)), any_ids)
    lo_at, hi_at = spans.get(bid, (0.0, 1.0))
    if not (isinstance(lo_at, (int, float)) and isinstance(hi_at, (int, float))
            and math.isfinite(lo_at) and math.isfinite(hi_at)):
        lo_at, hi_at = 0.0, 1.0          # a wild keyframe `at` (nan, inf, text): aim anywhere sane
    t = {"balloon": bid, "action": action}
    if action == "burst":
        t["frame"] = g(st.integers(1, frames), st.integers(-2, frames + 2))
        return t
    lo = draw(st.integers(1, frames))
    t["frames"] = g(st.integers(lo, frames).map(lambda hi: [lo, hi]), st.lists(st.integers(-1, frames + 2), max_size=3))
    if draw(st.booleans()):
        t["law"] = g(st.sampled_from(["linear", "acceleration", "deceleration"]), st.sampled_from(["cubic", 1]))
    if action == "puff":
        t["pressure"] = g.vec(2, st.floats(0, 1))
    elif action == "squash":
        t["depth"] = g.vec(2, st.floats(0, 0.5))
        t["indenter"] = {"radius": g.positive(1), "at": g(st.floats(min(lo_at, hi_at), max(lo_at, hi_at))),
                         "direction": g(st.sampled_from([[1, 0, 0], [0, 0, -1], [1, 0.2, 0.3]]),
                                        st.sampled_from([[0, 1, 0], [1e-9, 1, 0], [0, 0, 0]]))}
        if draw(st.booleans()):
            t["mirror"] = g(st.booleans())
    elif action == "twist":
        t["angle"] = g.vec(2, st.floats(-720, 720))
    elif action == "fill" and draw(st.booleans()):
        t["creases"] = g(st.integers(2, 32))
    return t


@st.composite
def storyboards(draw):
    """A storyboard built key by key; ``wild`` is the chance that any one value is anything."""
    g = Gen(draw, draw(st.sampled_from([0.0, 0.0, 0.03, 0.1, 0.3])))
    frames = g(st.integers(1, 6), st.sampled_from([0, -1, 100_001, 2.5]))
    n = frames if isinstance(frames, int) and 1 <= frames <= 6 else 3
    doc = {"version": g(st.just(1), st.sampled_from([2, "1", 0])),
           "output": {"width": g(st.integers(1, 24)), "height": g(st.integers(1, 18)),
                      "frames": frames, "fps": g(st.floats(0.01, 1000)),
                      "antialias": g(st.one_of(st.none(), st.floats(0.01, 3)))}}
    if draw(st.booleans()):
        doc["title"] = draw(texts)
    if draw(st.integers(0, 3)) == 0:           # a moving camera: keys, increasing or not
        doc["camera"] = {"keys": [
            {"frame": g(st.integers(1, n + 2), st.sampled_from([0, -1, "1"])),
             "location": g.vec(3, st.floats(-20, 20)), "look_at": g.vec(3), "angle": g(st.floats(1, 170)),
             "law": g(st.sampled_from(["linear", "acceleration", "deceleration"]), st.just("cubic"))}
            for _ in range(draw(st.integers(1, 4)))]}
    elif draw(st.booleans()):
        doc["camera"] = {"location": g.vec(3, st.floats(-20, 20)), "look_at": g.vec(3),
                         "angle": g(st.floats(1, 170))}
    if draw(st.booleans()):
        doc["lights"] = [{"location": g.vec(3, st.floats(-20, 20)), "color": g.vec(3, st.floats(0, 1)),
                          "intensity": g.positive()} for _ in range(draw(st.integers(0, 2)))]
    bg = draw(st.sampled_from(["color", "text", "image"] + (["none", "two", "odd"] if g.wild else [])))
    if bg == "color":
        doc["background"] = {"color": g.vec(3, st.floats(0, 1))}
    elif bg == "text":
        doc["background"] = {"text": {"content": g(st.sampled_from(["氣球", "a\nb", '"} #fopen']), texts)}}
    elif bg == "image":
        doc["background"] = {"image": "assets/sky.png"}
    elif bg == "two":
        doc["background"] = {"color": [0, 0, 0], "image": "assets/sky.png"}
    elif bg == "odd":
        doc["background"] = {"image": draw(st.sampled_from(["/etc/passwd", "/dev/zero", "/proc/self/mem"]))}
    ids = draw(st.lists(identifiers, min_size=1, max_size=2, unique=True))
    if g.wild and draw(st.booleans()):
        ids = [draw(any_ids)] + ids[1:]
    doc["balloons"] = [balloon(g, bid) for bid in ids]
    spans = {}
    for b in doc["balloons"]:
        ats = [k["at"] for k in b["keyframes"] if isinstance(k.get("at"), (int, float))]
        if isinstance(b["id"], str) and ats:
            spans[b["id"]] = (min(ats), max(ats))
    tracks = [track(g, spans or {"red": (0.0, 1.0)}, n) for _ in range(draw(st.integers(0, 4)))]
    if not g.wild:                       # one track per action and balloon: no overlaps
        seen = set()
        tracks = [t for t in tracks if (t["balloon"], t["action"]) not in seen
                  and not seen.add((t["balloon"], t["action"]))]
    doc["timeline"] = tracks
    return doc


@FUZZ
@given(storyboards(), st.integers(0, 10))
def test_generated_storyboards_compile_or_are_refused_with_located_messages(doc, pick):
    compile_or_refuse(yaml.safe_dump(doc, allow_unicode=True, sort_keys=False), pick)


# --- mutations of good storyboards -------------------------------------------------------


def _small(doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    doc.setdefault("output", {}).update(width=16, height=12)
    for b in doc.get("balloons", []):
        b["resolution"] = {"around": 12, "along": 10}
    return doc


BASES = [_small(yaml.safe_load((GOOD / name).read_text(encoding="utf-8")))
         for name in ("tiny.yaml", "mission_example.yaml")]

anything = st.recursive(
    st.one_of(st.none(), st.booleans(), numbers, texts),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8,
)


@st.composite
def mutated(draw):
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 4))):
        paths = list(tree_paths(doc))
        if not paths:
            break
        parent, last = entry_at(doc, paths[draw(st.integers(0, len(paths) - 1))])
        op = draw(st.sampled_from(["replace", "replace", "scale", "delete", "duplicate", "reverse", "shuffle"]))
        value = parent[last]
        if op == "delete":
            del parent[last]
        elif op == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
            parent[last] = value * draw(st.sampled_from([-1, 0, 1e-300, 1e-7, 1e-3, 0.5, 1.5, 1e3, 1e7, 1e300]))
        elif op == "duplicate" and isinstance(parent, list):
            parent.insert(last, copy.deepcopy(value))
        elif op in ("reverse", "shuffle") and isinstance(value, list) and value:
            value.reverse() if op == "reverse" else value.insert(0, value.pop())
        else:
            parent[last] = draw(anything)
    return doc


@FUZZ
@given(mutated(), st.integers(0, 100))
def test_mutated_storyboards_compile_or_are_refused_with_located_messages(doc, pick):
    compile_or_refuse(yaml.safe_dump(doc, allow_unicode=True), pick)


# --- random YAML text ----------------------------------------------------------------------

TINY_TEXT = (GOOD / "tiny.yaml").read_text(encoding="utf-8")
yaml_bits = st.sampled_from(["\t", ":", "- ", "{", "}", "[", "]", "&a ", "*a", "!!python/object:os.system ",
                             "<<: ", "---\n", "...\n", "? ", "|\n", ">\n", "'", '"', "#", "%YAML 1.1\n", "\n",
                             "  ", "~", ".nan", "-.inf", "0x1F", "1e999", "\ufeff", "\x85", "\u2028", "\0"])


@st.composite
def yaml_texts(draw):
    if draw(st.integers(0, 4)) == 0:
        return draw(st.text(max_size=200))
    text = TINY_TEXT
    for _ in range(draw(st.integers(1, 5))):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 8)))
        text = text[:i] + draw(st.one_of(yaml_bits, st.text(max_size=4), st.just(""))) + text[j:]
    return text


@FUZZ
@given(yaml_texts())
def test_random_yaml_text_compiles_or_is_refused_with_located_messages(text):
    compile_or_refuse(text)


# --- the harness itself ---------------------------------------------------------------------


def test_the_harness_compiles_a_good_storyboard_refuses_a_bad_one_and_stops_a_hang():
    assert compile_or_refuse(TINY_TEXT) == "compiled"
    assert compile_or_refuse(TINY_TEXT.replace("frames: 3", "frames: 0")) == "refused"
    with pytest.raises(Hang):
        with time_limit(1):
            time.sleep(3)
