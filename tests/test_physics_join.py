"""Two physics balloons joined by a tube (issue 12's classic demonstration, physics/join.py).

Two thin neo-Hookean spheres of the same rest shape, blown to 4 and 9 times their
rest volume (both past the pressure peak at 7^(1/2) ~ 2.65), then joined: the small
one empties into the big one down past its peak, until the pressures are equal.
"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from povballoon.cli import main
from povballoon.errors import StoryboardError
from povballoon.physics import Law, VolumeSolver
from povballoon.scene.build import FrameBuilder
from povballoon.scene.lint import storyboard_warnings
from povballoon.storyboard import loads

BALLOON = """\
  - id: {id}
    axis: {{base: [{x}, -1, 0], direction: [0, 1, 0]}}
    resolution: {{around: 16, along: 10}}
{physics}    keyframes:
      - {{at: 0.0, pole: true}}
      - {{at: 0.293, points: [[0.707, 0], [0, 0.707], [-0.707, 0], [0, -0.707]]}}
      - {{at: 1.0, points: [[1, 0], [0, 1], [-1, 0], [0, -1]]}}
      - {{at: 1.707, points: [[0.707, 0], [0, 0.707], [-0.707, 0], [0, -0.707]]}}
      - {{at: 2.0, pole: true}}
"""
TWO = """\
output: {{width: 64, height: 48, frames: {frames}, fps: 8}}
camera: {{location: [0, 0, -9], look_at: [0, 0, 0], angle: 50}}
balloons:
{balloons}timeline:
  - {{balloon: small, action: inflate, frames: [1, 4], volume: [1, {small}]}}
  - {{balloon: big, action: inflate, frames: [1, 4], volume: [1, {big}]}}
  - {{action: join, balloons: [small, big], frames: [6, {last}], conductance: {c}}}
{more}"""
JOIN = 6


PHYSICS = "    physics: {model: neo-hookean, shear_modulus: 1.0, thickness: 0.01}\n"


def two(small=4.0, big=9.0, c=4000, frames=24, second_physics=True, last=None, more=""):
    balloons = (BALLOON.format(id="small", x=-2, physics=PHYSICS)
                + BALLOON.format(id="big", x=2, physics=PHYSICS if second_physics else ""))
    return TWO.format(balloons=balloons, small=small, big=big, c=c, frames=frames,
                      last=frames if last is None else last, more=more)


@pytest.fixture(scope="module")
def joined():
    """(builder, small, big, [(V_small, p_small, V_big, p_big) per frame 1..24])."""
    board = loads(two())
    builder = FrameBuilder(board)
    small, big = board.balloons
    states = []
    for f in range(1, board.output.frames + 1):
        es, eb = builder.equilibrium(small, f), builder.equilibrium(big, f)
        states.append((es.volume, es.pressure, eb.volume, eb.pressure))
    return builder, small, big, np.array(states)


def test_the_total_volume_is_kept_while_joined(joined):
    builder, small, big, s = joined
    total = s[:, 0] + s[:, 2]
    opened = total[JOIN - 1]
    np.testing.assert_allclose(total[JOIN - 1:], opened, rtol=1e-8)
    # before the valve opens each follows its own inflate track
    rest = builder.physics(small).rest_volume
    assert s[3, 0] == pytest.approx(4 * rest, rel=1e-9) and s[3, 2] == pytest.approx(9 * rest, rel=1e-9)
    assert s[JOIN - 1, 0] == pytest.approx(4 * rest, rel=1e-9)


def test_gas_flows_from_the_higher_pressure_to_the_lower(joined):
    _, _, _, s = joined
    moved = -np.diff(s[JOIN - 1:, 0])                  # gas out of the small one per frame
    gain = np.diff(s[JOIN - 1:, 2])
    np.testing.assert_allclose(gain, moved, atol=1e-8 * s[0, 2])
    difference = s[JOIN - 1:-1, 1] - s[JOIN - 1:-1, 3]  # p_small - p_big at the frame before
    assert difference[0] > 0                          # past the peak: the smaller is the harder
    assert np.all(moved * difference >= -1e-12)
    assert np.all(moved[:10] > 0)


def test_the_small_one_empties_into_the_big_one_to_the_stable_shared_state(joined):
    builder, small, big, s = joined
    rest = builder.physics(small).rest_volume
    end = s[-1]
    assert end[1] == pytest.approx(end[3], rel=1e-3)  # equal pressures
    # the end state of two thin spheres, closed form: P(l_s) = P(l_b), l_s^3 + l_b^3 = 13,
    # the small one on the rising branch below the peak 7^(1/6)
    law = Law("neo-hookean", 1.0)
    p = lambda l: law.sphere_pressure(l, 1.0)
    l_small = brentq(lambda l: p(l) - p(np.cbrt(13 - l ** 3)), 1.0001, 7 ** (1 / 6))
    assert end[0] / rest == pytest.approx(l_small ** 3, rel=0.03)
    assert end[0] / rest < 7 ** 0.5 < end[2] / rest   # the small one is back below its peak ...
    assert end[2] / rest > 9                          # ... and the big one took the gas
    # stable: a little more gas moved into the big one makes the small one's pressure the
    # lower, so the gas flows back (solved afresh, nudged either way from the end state)
    eq = {b.id: builder.equilibrium(b, 24) for b in (small, big)}
    for dq, sign in ((0.01 * rest, -1), (-0.01 * rest, 1)):
        ps = VolumeSolver(builder.physics(small).membrane, builder.physics(small).fixed).advance(
            eq["small"], eq["small"].volume - dq).pressure
        pb = VolumeSolver(builder.physics(big).membrane, builder.physics(big).fixed).advance(
            eq["big"], eq["big"].volume + dq).pressure
        assert np.sign(ps - pb) == sign


def test_the_flow_integrates_the_tube_law():
    """q(t) of the closed form matches scipy's ODE solver on the same tabulated G, and the
    frames' pressures lie on the membrane's own pressure curve."""
    board = loads(two())
    builder = FrameBuilder(board)
    flow = builder.flow(board.timeline[2])
    G = lambda q: np.interp(q, flow.q, flow.g)
    times = np.linspace(0, flow.duration, 9)
    ode = solve_ivp(lambda t, q: flow.conductance * G(q), (0, flow.duration), [0.0], t_eval=times,
                    rtol=1e-10, atol=1e-12 * flow.q[-1], max_step=flow.duration / 200)
    np.testing.assert_allclose([flow.moved(t) for t in times], ode.y[0], rtol=1e-5, atol=1e-9)
    assert flow.sign == 1 and np.all(np.diff(flow.q) > 0) and flow.g[-1] == 0.0


def test_below_the_peak_the_gas_flows_from_the_big_one_into_the_small_one():
    """On the rising branch the bigger balloon has the higher pressure: the flow evens them out."""
    board = loads(two(small=1.3, big=2.0, c=4000, frames=14))
    builder = FrameBuilder(board)
    small, big = board.balloons
    rest = builder.physics(small).rest_volume
    first = [builder.equilibrium(b, JOIN) for b in (small, big)]
    last = [builder.equilibrium(b, 14) for b in (small, big)]
    assert first[1].pressure > first[0].pressure
    assert last[0].volume > first[0].volume and last[1].volume < first[1].volume
    assert last[0].volume / rest == pytest.approx(1.65, rel=2e-3)
    assert last[1].volume / rest == pytest.approx(1.65, rel=2e-3)


def test_frames_of_joined_balloons_are_a_pure_function_of_the_frame():
    board = loads(two(frames=12))
    in_order = FrameBuilder(board)
    texts = [in_order.frame_pov(f) for f in range(1, 13)]
    jumped = FrameBuilder(board)
    big = board.balloons[1]
    jumped.equilibrium(big, 9)                        # the big one asks for the flow first
    assert jumped.frame_pov(11) == texts[10]
    assert jumped.frame_pov(3) == texts[2]
    assert jumped.frame_pov(8) == texts[7]
    assert texts[5] != texts[11]


def test_report_of_each_joined_balloon(tmp_path, capsys):
    spec = tmp_path / "two.yaml"
    spec.write_text(two(frames=12, c=12000), encoding="utf-8")
    columns = {}
    for balloon in ("small", "big"):
        plot = tmp_path / f"{balloon}.png"
        assert main(["report", str(spec), "--balloon", balloon, "--plot", str(plot)]) == 0
        rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
        assert list(rows[0]) == ["frame", "volume_ratio", "pressure", "max_stretch"] and len(rows) == 12
        columns[balloon] = np.array([[float(r["volume_ratio"]), float(r["pressure"])] for r in rows])
        assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    total = columns["small"][:, 0] + columns["big"][:, 0]      # same rest volume: ratios add up
    np.testing.assert_allclose(total[JOIN - 1:], 13.0, atol=2e-6)
    assert columns["small"][-1, 0] < 4.0 < 9.0 < columns["big"][-1, 0]
    assert columns["small"][-1, 1] == pytest.approx(columns["big"][-1, 1], rel=0.02)


def test_a_join_of_a_balloon_without_physics_is_refused_where_it_is_named():
    text = "\n".join(row for row in two(second_physics=False).splitlines() if "balloon: big" not in row)
    with pytest.raises(StoryboardError) as info:
        loads(text, "two.yaml")
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "action: join" in row)
    col = text.splitlines()[line - 1].index("big]") + 1
    assert str(info.value).splitlines() == [
        f"two.yaml:{line}:{col}: timeline[1].balloons[1]: balloon 'big' has no physics (expected "
        "`physics:` on both balloons of a join: the gas flows between their membranes' pressures)"]
    assert info.value.exit_code == 2


def test_a_conductance_that_cannot_settle_the_flow_is_a_warning():
    slow = storyboard_warnings(FrameBuilder(loads(two(c=300, frames=12), "slow.yaml")))
    assert len(slow) == 1 and slow[0].path == "timeline[2].conductance"
    assert "the valve closes at frame 12 when the flow has moved" in slow[0].message
    assert storyboard_warnings(FrameBuilder(loads(two(frames=24)))) == []


def test_after_the_valve_closes_each_keeps_its_gas_until_its_own_inflate_track():
    board = loads(two(c=12000, frames=16, last=10, more="  - {balloon: big, action: inflate, frames: [14, 16], "
                                              "volume: [10, 12]}\n"), "after.yaml")
    builder = FrameBuilder(board)
    small, big = board.balloons
    rest = builder.physics(big).rest_volume
    closed = [builder.equilibrium(b, 10).volume for b in (small, big)]
    for frame in (11, 13):
        assert [builder.equilibrium(b, frame).volume for b in (small, big)] == pytest.approx(closed, rel=1e-9)
    assert builder.equilibrium(small, 16).volume == pytest.approx(closed[0], rel=1e-9)
    assert builder.equilibrium(big, 14).volume == pytest.approx(10 * rest, rel=1e-9)
    # the inflate track starts from another volume than the join left: a located warning
    warnings = storyboard_warnings(builder)
    assert [w.path for w in warnings] == ["timeline[3].volume"]
    assert f"leaves balloon 'big' at {closed[1] / rest:.4g} times its rest volume" in warnings[0].message
    assert str(warnings[0]).startswith("after.yaml:")


@pytest.mark.povray
def test_rendered_the_small_one_shrinks_and_the_big_one_grows(tmp_path):
    """A tiny real render of the valve's first and last frames: each balloon's width on the
    picture changes by the cube root of its gas (the small one's 4 -> 1.41, the big one's
    9 -> 11.59 rest volumes)."""
    from appearance_scenes import render_pixels

    text = two().replace("angle: 50", "angle: 62").replace("width: 64, height: 48", "width: 240, height: 180")
    board = loads(text, str(tmp_path / "two.yaml"))
    builder = FrameBuilder(board)
    ratios = [[builder.equilibrium(b, f).volume / builder.physics(b).rest_volume for b in board.balloons]
              for f in (JOIN, 24)]
    widths = []
    for frame in (JOIN, 24):
        px = render_pixels(board, tmp_path / f"f{frame}", frame)
        balloon = ~np.all(np.abs(px - [242, 237, 224]) <= 6, axis=-1)
        # split where the two are farthest apart (the grown big one reaches past the middle)
        third = balloon.shape[1] // 3
        split = third + int(np.argmin(balloon[:, third:2 * third].sum(axis=0)))
        widths.append([balloon[:, :split].sum(axis=1).max(), balloon[:, split:].sum(axis=1).max()])
    widths, ratios = np.array(widths, dtype=float), np.array(ratios)
    np.testing.assert_allclose(widths[1] / widths[0], np.cbrt(ratios[1] / ratios[0]), rtol=0.06)
    assert widths[1, 0] < 0.75 * widths[0, 0] and widths[1, 1] > 1.05 * widths[0, 1]


def test_a_join_of_balloons_at_the_same_pressure_is_a_warning():
    """Two equal balloons blown alike (past their peak: an unstable balance) exchange nothing."""
    warnings = storyboard_warnings(FrameBuilder(loads(two(small=4.0, big=4.0, frames=8), "same.yaml")))
    assert [w.path for w in warnings] == ["timeline[2].frames"]
    assert "have the same pressure when the valve opens at frame 6: no gas flows" in warnings[0].message


def test_the_flow_runs_in_seconds_not_frames():
    """Twice the frame rate over twice the frames: at the same instants, the same volumes."""
    slow = loads(two(frames=14))
    fast = loads(two(frames=27).replace("fps: 8", "fps: 16").replace("frames: [1, 4]", "frames: [1, 7]")
                 .replace("frames: [6, 27]", "frames: [11, 27]"))
    a, b = FrameBuilder(slow), FrameBuilder(fast)
    small_a, small_b = slow.balloons[0], fast.balloons[0]
    for frame in (JOIN, 9, 14):                  # frame f at 8 fps is frame 2 f - 1 at 16
        assert b.equilibrium(small_b, 2 * frame - 1).volume == pytest.approx(
            a.equilibrium(small_a, frame).volume, rel=1e-6)


def test_joins_one_after_the_other_hand_the_gas_on():
    """a joined to b, then b to c: the second flow starts from what the first left in b."""
    balloons = "".join(BALLOON.format(id=name, x=x, physics=PHYSICS) for name, x in (("a", -3), ("b", 0), ("c", 3)))
    text = f"""\
output: {{width: 64, height: 48, frames: 16, fps: 8}}
balloons:
{balloons}timeline:
  - {{balloon: a, action: inflate, frames: [1, 3], volume: [1, 4]}}
  - {{balloon: b, action: inflate, frames: [1, 3], volume: [1, 9]}}
  - {{balloon: c, action: inflate, frames: [1, 3], volume: [1, 1.2]}}
  - {{action: join, balloons: [a, b], frames: [4, 10], conductance: 12000}}
  - {{action: join, balloons: [c, b], frames: [11, 16], conductance: 12000}}
"""
    board = loads(text)
    builder = FrameBuilder(board)
    a, b, c = board.balloons
    volume = {(x.id, f): builder.equilibrium(x, f).volume for x in (a, b, c) for f in (3, 10, 11, 16)}
    assert volume["a", 10] + volume["b", 10] == pytest.approx(volume["a", 3] + volume["b", 3], rel=1e-8)
    assert volume["c", 10] == pytest.approx(volume["c", 3], rel=1e-9)      # not joined yet
    assert volume["b", 11] == pytest.approx(volume["b", 10], rel=1e-9)     # the valve opens on it
    assert volume["a", 16] == pytest.approx(volume["a", 10], rel=1e-9)     # closed: a keeps its gas
    assert volume["b", 16] + volume["c", 16] == pytest.approx(volume["b", 11] + volume["c", 11], rel=1e-8)
    # c (1.2, below the peak) has less pressure than the big b: b gives, c takes
    assert volume["c", 16] > volume["c", 11] and volume["b", 16] < volume["b", 11]


@pytest.mark.parametrize("stored", [2, 3])
def test_a_join_from_states_that_owe_their_refresh_has_the_same_bits_resumed_from_the_store(tmp_path, stored):
    """Both balloons at 40 x 24 (a coarse twin each) blown from rest in one frame (frame 2,
    the coarse twin's start: both states owe the factorisation at them, ``Equilibrium.refresh``),
    the valve open from frame 3 (the flow starts from frame 2's states; frame 3's are those,
    owing still).  Stored at frame 2 (the flow not made) or 3 (made) and read back by a fresh
    builder, frames 1-8 of both come out with the bits of a run that never stopped.  Against
    main before the owed refresh (b54209e, checked by hand on 2026-12-18): frames 1-8's x and
    pressure of both bit-identical."""
    from povballoon.memo import StageCache, Store

    text = (two(frames=8).replace("around: 16, along: 10", "around: 40, along: 24")
            .replace("frames: [1, 4]", "frames: [1, 2]").replace("frames: [6, 8]", "frames: [3, 8]"))
    board = loads(text)
    balloons = board.balloons
    straight = FrameBuilder(board)
    expected = [[straight.equilibrium(b, f) for b in balloons] for f in range(1, 9)]
    assert all(e.refresh is not None for e in expected[1] + expected[2])
    assert expected[7][0].volume < 0.6 * expected[2][0].volume          # the gas has flowed
    store = Store(tmp_path / "states", salt="test")
    first = FrameBuilder(board, StageCache((store,)))
    for b in balloons:
        first.equilibrium(b, stored)
    second = FrameBuilder(board, StageCache((store,)))             # another process: only the disk
    got = [[second.equilibrium(b, f) for b in balloons] for f in range(1, 9)]
    assert second.cache.made["flow"] == (stored == 2)
    for f, (row_a, row_b) in enumerate(zip(expected, got), start=1):
        for a, c in zip(row_a, row_b):
            assert np.array_equal(a.x, c.x) and a.pressure == c.pressure, f"frame {f}"
