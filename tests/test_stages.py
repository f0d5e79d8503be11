"""The stage graph (scene/graph.py, memo.py) and the workspace: results keyed by what they
read, so a frame built through a workspace that has seen any edits is the frame built afresh.

- issue 18's stale solve: editing only a join's conductance (4000 -> 40) through a
  workspace gives a fresh build's volumes (before, the editor kept 6.48 / 43.75 at frame
  12 where a fresh build gave 15.38 / 34.84);
- a fuzz of edit sequences: after every edit, a frame through the workspace (memory, and
  a second workspace reading the first one's stored states) is byte-identical to a
  fresh build;
- the chain of membrane solves resumes from a stored state with the same bits as one
  that never stopped (the solver's warm data travels with the state), from a frame that
  still owes the next its factorisation too;
- a second command reuses the first one's solves, and a changed input never picks up
  an old one.
"""

from __future__ import annotations

import random
import re
from pathlib import Path

import numpy as np
import pytest

from povballoon.cli import main
from povballoon.memo import STATE_SUFFIX, Stage, StageCache, Store, key_of
from povballoon.scene import graph
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads
from povballoon.workspace import STATES_DIR, Workspace

from test_physics_join import two

ROOT = Path(__file__).resolve().parent.parent

# --- keys ------------------------------------------------------------------------------------


def test_a_key_covers_every_value_and_no_location():
    board = loads(two())
    moved = loads("\n\n" + two())                           # every location moves two lines down
    assert key_of(board.balloons[0]) == key_of(moved.balloons[0])
    assert board.balloons[0].loc != moved.balloons[0].loc
    assert key_of(1.0) != key_of(1.0 + 1e-16 * 2) and key_of(1.0) != key_of(1)
    assert key_of(np.zeros(3)) != key_of(np.zeros(3, dtype=np.float32))
    with pytest.raises(TypeError):
        key_of(object())                                    # a stage input must be data


def test_every_stage_of_the_graph_is_listed_once_and_documented():
    names = [s.name for s in graph.STAGES]
    assert len(names) == len(set(names))
    table = graph.__doc__
    for stage in graph.STAGES:
        assert stage.doc, stage.name
        assert re.search(rf"^{re.escape(stage.name)}( \(chain\))?\s{{2,}}", table, re.M), stage.name


def test_a_stage_is_made_once_per_inputs_and_never_served_for_others():
    cache = StageCache()
    calls = []
    double = Stage("double", lambda x: calls.append(x) or 2 * x)
    assert cache.ref(double, 3).value == 6 and cache.ref(double, 3).value == 6
    assert cache.ref(double, 4).value == 8
    assert calls == [3, 4]
    outer = Stage("plus one", lambda y: y + 1)
    assert cache.ref(outer, cache.ref(double, 4)).value == 9      # keyed by the ref's key


def test_per_frame_results_stay_within_the_memory_budget():
    cache = StageCache(budget=10 * 8000)
    frame = Stage("frame", lambda f: np.full(1000, float(f)), per_frame=True)
    for f in range(1000):
        cache.ref(frame, f).value
    assert cache.memory <= 10 * 8000 + 1000
    assert np.array_equal(cache.ref(frame, 3).value, np.full(1000, 3.0))     # made again when asked


# --- the chain of solves ------------------------------------------------------------------------


def test_the_membrane_chain_resumes_from_a_stored_state_with_the_same_bits(tmp_path):
    """Frames 1..3 solved, state 3 stored and read back, frames 4..5 solved by a fresh
    solver of a fresh membrane: the same bits as frames 1..5 solved in one go."""
    board = loads(two(frames=8))
    straight = FrameBuilder(board)
    small = board.balloons[0]
    expected = [straight.equilibrium(small, f).x for f in range(1, 6)]

    store = Store(tmp_path / "states", salt="test")
    first = FrameBuilder(board, StageCache((store,)))
    for f in range(1, 4):
        first.equilibrium(small, f)
    second = FrameBuilder(board, StageCache((store,)))       # another process: only the disk
    got = [second.equilibrium(small, f).x for f in range(1, 6)]
    assert second.cache.made["equilibria"] == 2              # 1..3 read back, 4..5 solved
    for f, (a, b) in enumerate(zip(expected, got), start=1):
        assert np.array_equal(a, b), f"frame {f}"


@pytest.mark.parametrize("stored", [2, 3])
def test_the_chain_resumes_with_the_same_bits_from_a_state_that_owes_its_refresh(tmp_path, stored):
    """The first frame from rest starts from the coarse twin (48 x 36 has one) and owes the
    factorisation at its equilibrium to the next frame (``Equilibrium.refresh``): stored then,
    or one frame on, and read back by a fresh builder, frames 3..4 come out with the bits of
    frames 1..4 solved in one go."""
    text = (ROOT / "specs" / "membrane.yaml").read_text(encoding="utf-8")
    board = loads(text.replace("resolution: {around: 96, along: 72}", "resolution: {around: 48, along: 36}"))
    balloon = board.balloons[0]
    straight = FrameBuilder(board)
    expected = [straight.equilibrium(balloon, f) for f in range(1, 5)]
    assert expected[1].refresh is not None and expected[2].refresh is None
    store = Store(tmp_path / "states", salt="test")
    first = FrameBuilder(board, StageCache((store,)))
    for f in range(1, stored + 1):
        first.equilibrium(balloon, f)
    second = FrameBuilder(board, StageCache((store,)))
    got = [second.equilibrium(balloon, f) for f in range(1, 5)]
    assert second.cache.made["equilibria"] == 4 - stored
    for f, (a, b) in enumerate(zip(expected, got), start=1):
        assert np.array_equal(a.x, b.x) and a.pressure == b.pressure, f"frame {f}"


def test_a_stored_result_comes_back_to_the_bit_and_a_damaged_file_is_a_miss(tmp_path):
    """The store's own format: every dtype a codec writes, 0-d and empty arrays, NaN and -0.0
    bit patterns; arrays come back writable; a file cut short, another key's file or a file
    that is not a state reads as a miss (the stage is made again), never as a wrong value."""
    store = Store(tmp_path / "states", salt="test")
    weird = np.array([np.nan, -0.0, np.inf, 1e-308, 5e-324])
    data = {"x": np.random.default_rng(3).normal(size=(7, 3)), "weird": weird, "n": np.array(5, dtype=np.int64),
            "held": np.array([True, False, True]), "empty": np.zeros((0, 3)), "name": np.array("neck"),
            "ints": np.arange(10, dtype=np.int32)}
    store.write("some key", data)
    back = store.read("some key")
    assert sorted(back) == sorted(data)
    for name, array in data.items():
        assert back[name].dtype == array.dtype and back[name].shape == array.shape, name
        assert back[name].tobytes() == array.tobytes(), name
    back["x"][0, 0] = 1.0                                     # writable, as np.load's were
    path = store.path("some key")
    assert store.read("another key") is None
    blob = path.read_bytes()
    path.write_bytes(blob[:-40])
    assert store.read("some key") is None
    path.write_bytes(b"PK\x03\x04" + blob[4:])
    assert store.read("some key") is None


# --- issue 18: the join edit ----------------------------------------------------------------------


def test_gh18_editing_a_joins_conductance_gives_a_fresh_builds_volumes():
    workspace = Workspace(persist=False)
    before = loads(two(c=4000, frames=14))
    workspace.use(before)
    small, big = before.balloons
    stale = [workspace.builder.equilibrium(b, 12).volume for b in before.balloons]
    edited = loads(two(c=40, frames=14))
    workspace.use(edited)
    through = [workspace.builder.equilibrium(b, 12).volume for b in edited.balloons]
    fresh = FrameBuilder(edited)
    assert through == [fresh.equilibrium(b, 12).volume for b in edited.balloons]
    # the slower flow leaves far more gas in the small balloon at frame 12 (when the issue was
    # filed: 15.38 / 34.84 against the kept 6.48 / 43.75)
    assert through[0] > stale[0] + 5 and through[1] < stale[1] - 5
    # frames 7..12 of both solved again (at frame 6, the valve opening, no gas has moved yet)
    assert workspace.cache.made["equilibria"] == 24 + 2 * 6


# --- the fuzz: any sequence of edits against fresh builds ------------------------------------------

FUZZ_BOARD = """\
output: {{width: 48, height: 36, frames: 8, fps: 8}}
camera: {{location: [0, 0, -9], look_at: [0, 0, 0], angle: {angle}}}
balloons:
  - id: small
    axis: {{base: [-2, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 12, along: 8}}
    physics: {{model: neo-hookean, shear_modulus: {mu}, thickness: 0.01}}
    material: {{color: {color}}}
    keyframes:
      - {{at: 0.0, pole: true}}
      - {{at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}}
      - {{at: 2.0, pole: true}}
  - id: big
    axis: {{base: [2, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 12, along: 8}}
    physics: {{model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}}
    keyframes:
      - {{at: 0.0, pole: true}}
      - {{at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}}
      - {{at: 2.0, pole: true}}
  - id: red
    axis: {{base: [0, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 12, along: 8}}
    burst_stretch: {burst}
    keyframes:
      - {{at: 0.0, points: [[0.1, 0], [0, 0.1], [-0.1, 0], [0, -0.1]], moduli: 4}}
      - {{at: 1.0, points: [[0.8, 0], [0, 0.8], [-0.8, 0], [0, -0.8]], moduli: 2}}
      - {{at: 2.0, pole: true, moduli: 2}}
timeline:
  - {{balloon: small, action: inflate, frames: [1, 3], volume: [1, {small}]}}
  - {{balloon: big, action: inflate, frames: [1, 3], volume: [1, 9]}}
  - {{action: join, balloons: [small, big], frames: [4, 8], conductance: {c}}}
  - {{balloon: red, action: puff, frames: [1, 8], pressure: [0, {pressure}]}}
  - {{balloon: red, action: twist, frames: [2, 6], angle: [0, {angle}]}}
  - {{balloon: red, action: squash, frames: [3, 7], depth: [0, {depth}],
     indenter: {{radius: 0.3, direction: [1, 0, 0], at: 1.0}}}}
"""
#: each key's values: every draft of the fuzz is one choice per key
FUZZ_VALUES = {"angle": (40, 50), "mu": (1.0, 1.5), "color": ("[0.8, 0.1, 0.1]", "[0.1, 0.2, 0.9]"),
               "burst": ("null", "1.3"), "small": (4, 5), "c": (4000, 40), "pressure": (0.6, 1), "depth": (0.1, 0.2)}


@pytest.mark.parametrize("seed", [1, 2])
def test_a_frame_through_a_workspace_that_has_seen_any_edits_is_the_fresh_frame(seed, tmp_path, monkeypatch):
    rng = random.Random(seed)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    workspace = Workspace(out_dir=tmp_path / "out")
    values = {k: v[0] for k, v in FUZZ_VALUES.items()}
    for _ in range(6):
        for key in rng.sample(sorted(FUZZ_VALUES), rng.randint(1, 2)):        # one or two keys change
            values[key] = rng.choice(FUZZ_VALUES[key])
        board = loads(FUZZ_BOARD.format(**values))
        frame = rng.randint(1, 8)
        workspace.use(board)
        through = workspace.builder.frame_pov(frame)
        assert through == FrameBuilder(board).frame_pov(frame), (values, frame)
        # a second command: a workspace of its own, the first one's stored states only
        again = Workspace(out_dir=tmp_path / "out")
        again.use(board)
        assert again.builder.frame_pov(frame) == through, (values, frame)


# --- a second command ------------------------------------------------------------------------------


def _report(tmp_path, text: str, capsys) -> str:
    spec = tmp_path / "two.yaml"
    spec.write_text(text)
    assert main(["report", str(spec), "--balloon", "small"]) == 0
    return capsys.readouterr().out


def test_a_second_command_reuses_the_first_ones_solves_and_never_a_stale_one(tmp_path, monkeypatch, capsys,
                                                                             solves):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    solved = solves

    spec = tmp_path / "two.yaml"
    spec.write_text(two(frames=10))
    assert main(["compile", str(spec), "-o", str(tmp_path / "out")]) == 0
    assert len(solved) == 20                                 # two balloons, 10 frames
    assert sorted((tmp_path / "out" / STATES_DIR).glob(f"*/*{STATE_SUFFIX}"))         # beside the output too
    first = _report(tmp_path, two(frames=10), capsys)
    assert len(solved) == 20                                 # report solved nothing again
    edited = _report(tmp_path, two(frames=10, c=40), capsys)
    assert solved[20:] == [7, 8, 9, 10]                      # small's frames after gas moves (a new flow)
    assert edited != first
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "empty"))
    fresh = _report(tmp_path, two(frames=10, c=40), capsys)
    assert fresh == edited                                   # what a fresh solve says
