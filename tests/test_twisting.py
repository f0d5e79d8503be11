"""A modelling balloon (docs/twisting.md): blown from the neck, it fills as a bulge that runs
along the tube and leaves a tail, whose length the bulge-propagation volume balance sets."""

from __future__ import annotations

import numpy as np
import pytest

from povballoon.errors import StoryboardError
from povballoon.geometry.modelling import REST_AXIAL, REST_HOOP, SEED, rest_size
from povballoon.physics import Law
from povballoon.physics.skin_contact import D_HAT
from povballoon.physics.twisting import propagating_bulge
from povballoon.scene.build import FrameBuilder
from povballoon.storyboard import loads

LENGTH, DIAMETER, THICKNESS = 0.6, 0.05, 0.0002
BALLOON = f"""\
balloons:
  - id: b
    modelling: {{length: {LENGTH}, diameter: {DIAMETER}}}
    resolution: {{around: 12}}
    physics: {{model: gent, shear_modulus: 1.0, thickness: {THICKNESS}, jm: 50}}
"""


def board(timeline: str, frames: int):
    return loads(f"output: {{frames: {frames}}}\n" + BALLOON + "timeline:\n" + timeline)


def ring_radii(rings: np.ndarray) -> np.ndarray:
    """(R,) mean distance of each ring's points from its centroid."""
    return np.linalg.norm(rings - rings.mean(axis=1, keepdims=True), axis=2).mean(axis=1)


def slab_volume(rings: np.ndarray, a: int, b: int) -> float:
    """The volume of the skin between rings a < b (R, A, 3 grid), closed by a fan over each ring:
    the divergence theorem on the quads between them and the two caps."""
    def cap(ring):
        o = ring.mean(axis=0)
        return float(np.einsum("i,ji->", o, np.cross(ring, np.roll(ring, -1, axis=0)))) / 6.0
    total = 0.0
    for i in range(a, b):
        p, q = rings[i], rings[i + 1]
        pn, qn = np.roll(p, -1, axis=0), np.roll(q, -1, axis=0)
        # the grid's two triangles per quad, outward: (p_j, p_j+1, q_j+1), (p_j, q_j+1, q_j)
        total += np.einsum("ji,ji->", p, np.cross(pn, qn)) / 6.0 + np.einsum("ji,ji->", p, np.cross(qn, q)) / 6.0
    return total + cap(rings[b]) - cap(rings[a])


def test_rest_tube_is_the_default_rubbers_propagating_bulge():
    """The rest tube is the nominal size over the Gent (Jm 50) bulge's stretches, so blown it is
    the size the storyboard names."""
    bulge = propagating_bulge(Law("gent", 1.0, jm=50.0))
    assert bulge.bulge[0] == pytest.approx(REST_HOOP, rel=2e-4)
    assert bulge.bulge[1] == pytest.approx(REST_AXIAL, rel=2e-4)
    radius, length = rest_size(1.5, 0.05)                      # a 260
    assert 2 * radius == pytest.approx(0.01224, abs=1e-5) and length == pytest.approx(0.519, abs=1e-3)
    with pytest.raises(ValueError, match="never rises again"):
        propagating_bulge(Law("neo-hookean", 1.0))


def test_modelling_balloon_fills_from_the_neck_and_leaves_the_tail_the_volume_balance_gives():
    b = board("  - {balloon: b, action: inflate, frames: [1, 6], volume: [1, 20]}\n", 6)
    balloon = b.balloons[0]
    builder = FrameBuilder(b)
    rest = builder.rest_surface(balloon)
    r0, l0 = rest_size(LENGTH, DIAMETER)
    rest_s = rest.rings.mean(axis=1) @ np.array([0.0, 1.0, 0.0])        # along the axis (y)
    rest_r = ring_radii(rest.rings)
    bulge = propagating_bulge(Law("gent", 1.0, jm=50.0))
    mid = 0.5 * (bulge.tail[0] + bulge.bulge[0])
    fronts = []
    for frame in (4, 6):
        eq = builder.equilibrium(balloon, frame)
        rings = builder.skin_after(balloon, frame, "blow").rings
        hoop = ring_radii(rings) / rest_r
        # the wall: from past the seed (bulged by now) to before the rounded end
        a = int(np.searchsorted(rest_s, (SEED[1] + 3.0) * r0))
        z = int(np.searchsorted(rest_s, l0 - 3.0 * r0))
        wall = hoop[a:z + 1]
        assert wall[0] > mid > wall[-1]                                # bulged at the neck end, tail beyond
        front = a + int(np.flatnonzero(wall < mid)[0])                 # first ring of the tail
        # the front is where the hoop stretch crosses the middle, between two rings
        f = (hoop[front - 1] - mid) / (hoop[front - 1] - hoop[front])
        front_s = rest_s[front - 1] + f * (rest_s[front] - rest_s[front - 1])
        measured = rest_s[z] - front_s
        # the volume balance over the wall: its gas in bulge and tail at their Maxwell stretches
        predicted = bulge.tail_rest_length(slab_volume(rings, a, z), rest_s[z] - rest_s[a], r0)
        spacing = float(np.mean(np.diff(rest_s[a:z])))
        print(f"frame {frame}: tail {measured / r0:.2f} rest radii, volume balance {predicted / r0:.2f}; "
              f"bulge {np.max(hoop):.3f} (Maxwell {bulge.bulge[0]:.3f}), tail {np.median(hoop[front + 3:z]):.3f} "
              f"({bulge.tail[0]:.3f}), pressure {eq.pressure * r0 / THICKNESS:.4f} ({bulge.pressure:.4f})")
        # the front spreads over about three rings, where the hoop stretch ramps between the
        # phases: its gas (which goes as the stretch squared) is less than a sharp front's, so the
        # bulge runs a little further than the balance of two uniform phases (about a ring)
        assert measured == pytest.approx(predicted, abs=2.0 * spacing), frame
        # the two phases and the pressure are the Maxwell state's, to the 12-sided tube's own error
        # (a 12-gon of the circle's radius holds 4.5% less: its skin is the stiffer)
        assert np.max(hoop) == pytest.approx(bulge.bulge[0], rel=0.03)
        assert np.median(hoop[front + 3:z]) == pytest.approx(bulge.tail[0], rel=0.03)
        assert eq.pressure * r0 / THICKNESS == pytest.approx(bulge.pressure, rel=0.05)
        fronts.append((front_s, measured, predicted))
    # more gas: the bulge ran on, about as far as the balance says (within a fifth: on so short a
    # tube the bulge is still widening to its Maxwell stretch, its fronts still taking shape)
    ran = fronts[1][0] - fronts[0][0]
    assert ran > 3 * spacing
    assert ran == pytest.approx(fronts[0][2] - fronts[1][2], rel=0.2)


@pytest.mark.parametrize("balloon, message", [
    ("modelling: {length: 1.5, diameter: 0.05}",
     "balloons[0].modelling: 'modelling' only goes with 'physics' (expected physics: beside it"),
    ("modelling: {length: 1.5, diameter: 0.05}\n    physics: {}\n"
     "    keyframes: [{at: 0, pole: true}, {at: 1, points: [[1, 0], [0, 1], [-1, 0]]}]",
     "balloons[0].keyframes: 'keyframes' cannot be combined with 'modelling'"),
    ("modelling: {length: 0.2, diameter: 0.05}\n    physics: {}",
     "balloons[0].modelling.length: too short for a modelling balloon 0.05 across: 0.2"),
])
def test_modelling_balloon_errors(balloon, message):
    with pytest.raises(StoryboardError) as info:
        loads(f"balloons:\n  - id: b\n    {balloon}\n")
    assert message in str(info.value)


def test_bubbles_are_for_modelling_balloons_and_loose_twists_warn():
    with pytest.raises(StoryboardError) as info:
        loads("balloons:\n  - id: b\n    keyframes: [{at: 0, pole: true}, {at: 1, points: [[1, 0], [0, 1], [-1, 0]]}]\n"
              "timeline:\n  - {balloon: b, action: bubble, frames: [1, 4], at: 0.1}\n")
    assert "timeline[0].action: balloon 'b' is not a modelling balloon" in str(info.value)
    from povballoon.scene.lint import storyboard_warnings
    warnings = [str(w) for w in storyboard_warnings(loads(
        "balloons:\n  - id: b\n    modelling: {length: 1.5, diameter: 0.05}\n    physics: {model: neo-hookean}\n"
        "timeline:\n  - {balloon: b, action: bubble, frames: [1, 4], at: 0.1, turns: 1}\n"))]
    assert any("physics.model: warning: a modelling balloon of neo-hookean rubber" in w for w in warnings)
    assert any("timeline[0].turns: warning: a twist of 1 turns does not hold" in w for w in warnings)


# --- bubbles: a short tube blown, twisted three times and locked (a module-wide solve, ~60 CPU-s) ------

TWISTED = """\
  - {balloon: b, action: inflate, frames: [1, 6], volume: [1, 20]}
  - {balloon: b, action: bubble, frames: [8, 11], at: 0.06}
  - {balloon: b, action: bubble, frames: [12, 15], at: 0.12, turns: 3}
  - {balloon: b, action: bubble, frames: [16, 17], at: 0.18}
  - {balloon: b, action: lock, frames: [18, 21], joints: [1, 3]}
"""
LAST = 24                        # the loop locked at 21 is turned across the chain over 22..24


@pytest.fixture(scope="module")
def twisted():
    """(storyboard, builder, {frame: twisting state}) of the tube above, every frame solved."""
    b = board(TWISTED, LAST)
    builder = FrameBuilder(b)
    balloon = b.balloons[0]
    return b, builder, {f: builder.twisted_frame(balloon, f) for f in range(1, LAST + 1)}


def test_each_twist_seals_its_bubbles_gas_and_keeps_it_through_the_later_twists(twisted):
    b, builder, frames = twisted
    balloon = b.balloons[0]
    rest = builder.twisted(balloon).rest_volume
    assert [len(frames[f].gas) for f in (7, 8, 11, 12, 16, LAST)] == [1, 2, 2, 3, 4, 4]
    # at a twist's first frame the gas either side is sealed as it stands: all of it is still there
    assert sum(frames[8].gas) == pytest.approx(20.0 * rest, rel=1e-12)
    assert sum(frames[12].gas) == pytest.approx(20.0 * rest, rel=1e-12)
    sealed = {0: (8, 0), 1: (12, 1), 2: (16, 2)}   # bubble: (frame it is sealed, its chamber from the neck)
    for bubble, (first, k) in sealed.items():
        gas = frames[first].gas[k]
        for f in range(first, LAST + 1):           # through the later twists and the lock
            measured = builder.twisted(balloon).collapsed_volumes(frames[f])[k]
            # the chamber's own volume, measured on the skin (not the solver's target), within 0.1%
            assert abs(measured / gas - 1.0) <= 1e-3, (bubble, f, measured / gas)
    # the bubbles are round, with their own pressures, higher than the long tail's
    p = frames[LAST].pressures
    assert min(p[:3]) > p[3]
    print("pressures (mu H / R):", p * rest_size(LENGTH, DIAMETER)[0] / THICKNESS)


def test_a_joint_is_twisted_shut_to_within_2_percent_of_the_tubes_radius(twisted):
    b, builder, frames = twisted
    balloon = b.balloons[0]
    for f in (11, 15, 17, 21, LAST):
        rings = builder.skin_after(balloon, f, "blow").rings
        radii = ring_radii(rings)
        tube = float(np.max(radii))                                  # the blown bubbles' radius
        for j, joint in frames[f].joints.items():
            if f >= builder.twisted(balloon).bubbles[j].last:
                assert radii[joint.ring] <= 0.02 * tube, (f, joint.ring, radii[joint.ring] / tube)
    # while the fingers pinch, the ring closes in steps: half-way through the first twist it is
    # narrower than at its start and not yet shut
    joint = frames[9].joints[0]
    r9 = ring_radii(builder.skin_after(balloon, 9, "blow").rings)[joint.ring]
    assert 0.02 * joint.radius < r9 < joint.radius


def test_no_skin_passes_through_itself_in_any_frame(twisted):
    from povballoon.geometry.intersections import intersecting_pairs
    b, builder, frames = twisted
    balloon = b.balloons[0]
    twisted_balloon = builder.twisted(balloon)
    knotted = 0
    for f, frame in frames.items():
        faces = twisted_balloon.collapsed_faces(frame)
        pairs = intersecting_pairs(frame.x, faces)
        # but at a lock's knot: the rubber within a ring of its two joints is wound into one point,
        # which the skin does not resolve (docs/twisting.md#contact); everything else never meets
        full = twisted_balloon.rubber_faces(frame)
        for a, b in twisted_balloon.knots(frame):
            at_a, at_b = np.isin(full, a).any(axis=1), np.isin(full, b).any(axis=1)
            knot = [(i, j) for i, j in pairs if (at_a[i] and at_b[j]) or (at_b[i] and at_a[j])]
            knotted += len(knot)
            pairs = [p for p in pairs if p not in knot]
        assert pairs == [], (f, pairs[:3])
    print(f"face pairs crossing within a lock's knot, over all frames: {knotted}")


def test_report_gives_each_chambers_pressure_and_volume(twisted):
    from povballoon.output.report import report_csv, report_rows
    b, builder, frames = twisted
    text = report_csv(report_rows(b, "b", builder)).splitlines()
    assert text[0] == ("frame,volume_ratio,pressure,max_stretch,pressure_1,volume_1,pressure_2,volume_2,"
                       "pressure_3,volume_3,pressure_4,volume_4")
    last = text[-1].split(",")
    assert float(last[1]) == pytest.approx(20.0, rel=1e-9)
    assert [float(v) for v in last[4::2]] == pytest.approx(list(frames[LAST].pressures), rel=1e-8)
    assert text[7].split(",")[6:] == [""] * 6                        # one chamber before the first twist


def test_a_twist_off_the_balloon_is_a_located_error():
    from povballoon.errors import TwistError
    b = board("  - {balloon: b, action: inflate, frames: [1, 3], volume: [1, 20]}\n"
              "  - {balloon: b, action: bubble, frames: [4, 5], at: 5.0}\n", 5)
    with pytest.raises(TwistError) as info:
        FrameBuilder(b).twisted_frame(b.balloons[0], 4)
    message = str(info.value)
    assert "timeline[1].at: off balloon 'b': 5 (expected within [" in message, message
    assert "as the balloon stands at frame 4" in message


def test_a_lock_brings_its_joints_together_and_folds_the_bubbles_between_into_a_loop(twisted):
    b, builder, frames = twisted
    skin = builder.twisted(b.balloons[0])

    def joint(f: int, j: int) -> np.ndarray:                # the joint's point (its ring's first vertex)
        return frames[f].x[1 + frames[f].joints[j].ring * skin.A]

    def bubble_centre(f: int, a: int, b: int) -> np.ndarray:      # the centre line's mean between two joints
        centres, _ = skin.centreline(frames[f].x)
        return centres[frames[f].joints[a].ring:frames[f].joints[b].ring + 1].mean(axis=0)

    gaps = [float(np.linalg.norm(joint(f, 0) - joint(f, 2))) for f in range(17, LAST + 1)]
    print("joints 1 and 3 apart (m), frames 17..:", np.round(gaps, 4))
    # the hands bring them together frame by frame from the lock's first (18); at its last they are one
    # point, and stay so
    assert gaps[1] == gaps[0] and all(g1 < g0 for g0, g1 in zip(gaps[1:4], gaps[2:5])), gaps
    assert gaps[4] == 0.0 and gaps[5] == 0.0
    assert frames[LAST].merged == ((0, 2),)
    # the two bubbles between them fold into a loop: side by side, their centres nearer each other than
    # half their distance along the straight chain, the joint between them out at the loop's far end
    before = np.linalg.norm(bubble_centre(17, 0, 1) - bubble_centre(17, 1, 2))
    after = np.linalg.norm(bubble_centre(LAST, 0, 1) - bubble_centre(LAST, 1, 2))
    reach = np.linalg.norm(joint(LAST, 1) - joint(LAST, 0))
    print(f"bubble centres {before:.4f} -> {after:.4f} m apart, the loop's far joint {reach:.4f} m out")
    assert after < 0.5 * before
    assert reach > 0.6 * np.linalg.norm(joint(17, 1) - joint(17, 0))


def loop_across(skin, frame, first: int) -> float:
    """Degrees between the plane of the loop locked from joint ``first`` (counted from the neck
    among the shut, its tip the next) and the chain's plane there: the one through the loop's axis
    (knot to tip) and the chain's direction past it (from the bubble before the knot to the one
    after).  0: the loop lies in the chain's plane, as the lock folds it; 90: across it."""
    skin.joints = dict(frame.joints)
    a, m, b = sorted(frame.joints[j].ring for j in frame.shut)[first - 1:first + 2]
    centres, _ = skin.centreline(frame.x)
    knot, tip = frame.x[skin._ring(a)[0]], frame.x[skin._ring(m)[0]]
    loop = np.cross(tip - knot, centres[(a + m) // 2] - centres[(m + b) // 2])
    chain = np.cross(tip - knot, centres[min(b + 3, skin.R - 1)] - centres[max(a - 3, 0)])
    cosine = abs(np.dot(loop, chain)) / np.linalg.norm(loop) / np.linalg.norm(chain)
    return float(np.degrees(np.arccos(min(cosine, 1.0))))


def test_a_loop_of_two_bubbles_is_turned_across_the_chain_after_its_lock(twisted):
    """The lock folds its loop in the chain's plane; over the 3 frames after it the hands turn the
    loop a quarter turn about its axis (docs/twisting.md#turning-a-loop-across), the skin solved
    with its contact at every step (no skin passes through another in any frame, the sealed gas
    kept: the tests above run through these frames too), and let it go: it stays across."""
    from povballoon.storyboard.actions.lock import TURN_FRAMES, turned
    b, builder, frames = twisted
    skin = builder.twisted(b.balloons[0])
    angles = [loop_across(skin, frames[f], 1) for f in range(21, LAST + 1)]
    print("the loop's plane to the chain's (degrees), frames 21..:", np.round(angles, 1))
    assert LAST == 21 + TURN_FRAMES
    assert angles[0] < 25.0                                  # folded in the chain's plane by the lock
    assert all(a1 > a0 for a0, a1 in zip(angles[:-1], angles[1:])), angles
    assert angles[-1] >= 70.0                                # across the chain, let go
    # the schedule (what the editor's tube strip says) is the solve's: the turn's frames 22..24
    assert turned(skin.locks[0]) == (22, LAST) and skin.made_by(skin.locks[0]) == LAST


def test_the_schedule_says_which_twists_are_shut_and_which_joints_a_lock_means_as_the_solve_does(twisted):
    """What the editor's tube strip draws without solving (storyboard/actions: shut_frame,
    shut_before) is what the solve did: the twists shut after each frame, and a lock's two joints."""
    from povballoon.storyboard.actions import BubbleTrack, LockTrack
    from povballoon.storyboard.actions.bubble import shut_frame
    from povballoon.storyboard.actions.lock import shut_before
    b, builder, frames = twisted
    bubbles = sorted((t for t in b.timeline if isinstance(t, BubbleTrack)), key=lambda t: t.first)   # the solve's j
    for f, frame in frames.items():
        scheduled = sorted(j for j, t in enumerate(bubbles) if shut_frame(t) is not None and shut_frame(t) <= f)
        assert tuple(scheduled) == tuple(sorted(frame.shut)), f
    (lock,) = (t for t in b.timeline if isinstance(t, LockTrack))
    shut = shut_before(lock, bubbles)
    pair = tuple(shut[i - 1] for i in lock.joints)
    assert frames[LAST].merged == (pair,) == ((0, 2),)


# --- the frames persist (the stage store: memo.py) -----------------------------------------------

STORED = """\
  - {balloon: b, action: inflate, frames: [1, 3], volume: [1, 20]}
  - {balloon: b, action: bubble, frames: [4, 5], at: 0.06}
"""


def test_solved_frames_are_stored_and_a_second_build_reads_them_with_the_same_bits(tmp_path):
    """Frames 1..6 solved through a disk store; another build (only the disk) reads them and
    solves none; with frames 5 and 6 gone from the disk it reads 1..4 and solves 5..6 from the
    stored frame 4 to the same bits; a changed track reads nothing old."""
    from povballoon.memo import StageCache, Store

    b = board(STORED, 6)
    balloon = b.balloons[0]
    store = Store(tmp_path / "states", salt="test")
    first = FrameBuilder(b, StageCache((store,)))
    frames = [first.twisted_frame(balloon, f) for f in range(1, 7)]
    assert first.cache.made["twisting"] == 6 and frames[5].shut == (0,) and frames[5].wound[0] == 2.0

    again = FrameBuilder(b, StageCache((store,)))                 # another process: only the disk
    assert again.twisted_frame(balloon, 6) is not None and again.cache.made["twisting"] == 0

    run = first._twisting(balloon)
    for f in (5, 6):
        store.path(run.key_at(f)).unlink()
    resumed = FrameBuilder(b, StageCache((store,)))
    got = [resumed.twisted_frame(balloon, f) for f in range(1, 7)]
    assert resumed.cache.made["twisting"] == 2                    # 1..4 read back, 5..6 solved
    for f, (a, c) in enumerate(zip(frames, got), start=1):
        assert np.array_equal(a.x, c.x) and np.array_equal(a.pressures, c.pressures), f
        assert (a.sealed, a.shut, a.merged, a.gas, a.wound) == (c.sealed, c.shut, c.merged, c.gas, c.wound), f
        assert a.joints.keys() == c.joints.keys() and all(
            a.joints[j].ring == c.joints[j].ring and np.array_equal(a.joints[j].start, c.joints[j].start)
            for j in a.joints), f

    # an edit of the twist (frames 4-5) keeps the frames before it and solves from it on, to the bits
    # of a solve of the edited storyboard from nothing; an edit of the inflate (frames 1-3) keeps none
    twist = STORED.replace("at: 0.06}", "at: 0.06, turns: 3}")
    edited = FrameBuilder(board(twist, 6), StageCache((store,)))
    e_balloon = edited.storyboard.balloons[0]
    assert np.array_equal(edited.twisted_frame(e_balloon, 3).x, frames[2].x)
    assert edited.cache.made["twisting"] == 0                     # frames 1..3 read back
    last = edited.twisted_frame(e_balloon, 6)
    assert edited.cache.made["twisting"] == 3 and last.wound[0] == 3.0
    fresh = FrameBuilder(board(twist, 6)).twisted_frame(e_balloon, 6)
    assert np.array_equal(fresh.x, last.x) and fresh.gas == last.gas and fresh.wound == last.wound
    blown = FrameBuilder(board(STORED.replace("volume: [1, 20]", "volume: [1, 19]"), 6), StageCache((store,)))
    blown.twisted_frame(blown.storyboard.balloons[0], 1)
    assert blown.cache.made["twisting"] == 1                      # frame 1 solved again, not read


def test_every_frame_goes_to_disk_and_back_to_the_bit(twisted):
    """The codec on every frame of the twisted and locked tube (a lock under way: its nodes and the
    fold's tip; locked: merged joints), through the store's own file format."""
    from povballoon.memo import _pack, _unpack
    from povballoon.physics.twisting import decode, encode

    b, builder, frames = twisted
    for f, frame in frames.items():
        back = decode(_unpack(_pack(encode(frame))))
        assert np.array_equal(back.x, frame.x) and np.array_equal(back.state.volumes, frame.state.volumes), f
        assert (back.sealed, back.shut, back.merged, back.gas, back.wound) == \
            (frame.sealed, frame.shut, frame.merged, frame.gas, frame.wound), f
        assert (back.placed is None) == (frame.placed is None), f
        assert back.nodes.keys() == frame.nodes.keys(), f
        for i, ((va, pa), (vb, pb), side, fold) in frame.nodes.items():
            (wa, qa), (wb, qb), side_back, fold_back = back.nodes[i]
            assert (wa, wb) == (va, vb) and np.array_equal(qa, pa) and np.array_equal(qb, pb), f
            assert np.array_equal(side_back, side) and len(fold_back) == len(fold), f
            assert all(v == w and np.array_equal(s, t) and np.array_equal(e, g)
                       for (v, s, e), (w, t, g) in zip(fold, fold_back)), f
        assert {j: (k.ring, k.radius, k.holds) for j, k in back.joints.items()} == \
            {j: (k.ring, k.radius, k.holds) for j, k in frame.joints.items()}, f
    assert any(frame.nodes for frame in frames.values()) and frames[LAST].merged
    from dataclasses import replace
    placed = np.arange(12.0).reshape(3, 4) / 7.0                    # put down on a floor
    assert np.array_equal(decode(_unpack(_pack(encode(replace(frames[LAST], placed=placed))))).placed, placed)


def test_the_made_balloon_pickles_without_its_contacts_and_makes_them_again(twisted):
    """bench/settling.py --save pickles the balloon: its contacts' ipctk meshes do not pickle, so
    they are left out and made again on demand, with the same active pairs."""
    import pickle

    b, builder, frames = twisted
    balloon = builder._modelling(b.balloons[0]).value
    last = frames[LAST]
    active = balloon.active_contacts(last)
    assert active > 0 and balloon._contacts
    back = pickle.loads(pickle.dumps(balloon))
    assert back._contacts == {} and balloon._contacts                # the original keeps its cache
    assert back.active_contacts(last) == active


def test_a_solve_that_fails_is_placed_at_the_track_under_way_and_exits_2(tmp_path, capsys, monkeypatch):
    """The twisting solve's SolveError names the track asking for the frame it cannot make (a lock's
    frames, as slower tracks are the way on): FILE:LINE:COL, exit 2, no traceback, nothing written."""
    from povballoon.cli import main
    from povballoon.errors import SolveError
    from povballoon.physics.twisting import TwistedBalloon

    solve = TwistedBalloon._solve_frame

    def failing(self, f, before):
        if f < 2:
            return solve(self, f, before)
        raise SolveError("no pseudo-time step settles (stiffness 1.68e+06)")
    monkeypatch.setattr(TwistedBalloon, "_solve_frame", failing)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    text = ("output: {frames: 3}\n" + BALLOON + "timeline:\n"
            "  - {balloon: b, action: inflate, frames: [1, 2], volume: [1, 3]}\n"
            "  - {balloon: b, action: lock, frames: [2, 3], joints: [1, 3]}\n")
    spec = tmp_path / "b.yaml"
    spec.write_text(text)
    assert main(["compile", str(spec), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    line = text.splitlines().index("  - {balloon: b, action: lock, frames: [2, 3], joints: [1, 3]}") + 1
    column = text.splitlines()[line - 1].index("[2, 3]") + 1             # the value's place
    assert err == (f"{spec}:{line}:{column}: timeline[1].frames: balloon 'b', frame 2: the membrane solve failed "
                   "(no pseudo-time step settles (stiffness 1.68e+06)); try slower tracks (more frames) or a finer "
                   "resolution\n"), err
    assert not list((tmp_path / "out").glob("*.pov"))


def test_a_start_past_the_rubbers_limit_is_refused_without_evaluating_the_law():
    """A Newton start past the Gent limit (a continuation's predictor run on too far) is a SolveError
    the continuation answers with a shorter step, and the law is never evaluated there (its log
    is undefined: no RuntimeWarning reaches the user)."""
    import warnings

    from povballoon.errors import SolveError
    from povballoon.physics.chambers import ChamberSolver

    b = board("  - {balloon: b, action: inflate, frames: [1, 2], volume: [1, 2]}\n", 2)
    tube = FrameBuilder(b).twisted(b.balloons[0])
    solver = ChamberSolver(tube._body((), (), ()), tube.neck)
    x = tube.rest.vertices * np.array([12.0, 1.0, 12.0])             # hoop stretch 12: I1 - 3 > Jm = 50
    assert not solver.body.membrane.admissible(x)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SolveError, match="no pseudo-time step settles"):
            solver.settle(x, np.zeros(1), (40.0 * tube.rest_volume,), steps=1, c=0.1, move_tol=0.01, force_tol=1e-4)
        assert solver.factorisations == 0


# --- a head and a pair of legs, put down on the floor --------------------------------------------

STANDING = """\
  - {balloon: b, action: inflate, frames: [1, 5], volume: [1, 40]}
  - {balloon: b, action: bubble, frames: [6, 7], at: 0.08}
  - {balloon: b, action: bubble, frames: [8, 9], at: 0.16}
  - {balloon: b, action: bubble, frames: [10, 11], at: 0.24}
  - {balloon: b, action: lock, frames: [12, 14], joints: [1, 3]}
  - {balloon: b, action: bubble, frames: [15, 16], at: 0.4}
  - {balloon: b, action: bubble, frames: [17, 18], at: 0.48}
  - {balloon: b, action: bubble, frames: [19, 20], at: 0.56}
  - {balloon: b, action: lock, frames: [21, 23], joints: [4, 6]}
"""
FLOOR = -0.3
SETTLED = 36                     # made at 26, put down 27..30, settling under gravity from 31


@pytest.fixture(scope="module")
def standing():
    """(storyboard, builder, {frame: twisting state}) of a head and a pair of legs made from an
    8-around tube 0.9 m blown, put down on the floor and settling there under scene.dynamics
    (a rubber of 0.3 MPa: under dynamics the shear modulus is in Pa), every frame solved."""
    b = loads(f"output: {{frames: {SETTLED}}}\nscene: {{floor: {{height: {FLOOR}}}, dynamics: {{}}}}\n"
              + BALLOON.replace("around: 12", "around: 8").replace(f"length: {LENGTH}", "length: 0.9")
              .replace("shear_modulus: 1.0", "shear_modulus: 3.0e5")
              + "timeline:\n" + STANDING)
    builder = FrameBuilder(b)
    return b, builder, {f: builder.twisted_frame(b.balloons[0], f) for f in range(1, SETTLED + 1)}


def test_the_first_loop_folds_up_the_next_down_and_the_made_balloon_stands_on_its_legs(standing):
    """Two locks: the loop nearest the neck (a head's ears) folds to one side, the next (a pair of
    legs) to the other, in one plane; each lock's hands keep its bubbles their length; each loop
    is then turned across the chain; once made, the balloon is put down on the floor: its legs'
    tip on it (half the floor barrier's reach above it, to settle under gravity), the ears above
    the head, resting on a face of its hull under its centre of mass.  Every sealed bubble keeps
    its gas within 0.1%."""
    last = 30                              # the lock ends at 23, its loop turned 24..26; put down 27..30
    b, builder, frames = standing
    balloon = b.balloons[0]
    skin = builder.twisted(balloon)
    lift = 0.5 * D_HAT * skin.spacing
    for f in range(1, 27):
        assert frames[f].placed is None, f                        # in the hand while being made
    ears, legs = frames[12].nodes[0][2], frames[21].nodes[1][2]   # the fold sides
    print("fold sides: ears", np.round(ears, 3), "legs", np.round(legs, 3))
    assert np.dot(ears, legs) < -0.9
    # the hands keep a loop's bubbles their length: half-way through each lock, the solved skin's
    # joints are as far apart as when it began, but for the shortening as they come side by side
    for lock, frame in ((0, 13), (1, 22)):
        (a, pa), (bv, pb), side, ((v, pm, _),) = frames[frame].nodes[lock]
        x = frames[frame].x
        first = np.linalg.norm(x[v] - x[a]) / np.linalg.norm(pm - pa)
        second = np.linalg.norm(x[bv] - x[v]) / np.linalg.norm(pb - pm)
        print(f"lock {lock}, half-way: its bubbles' joints {first:.3f} and {second:.3f} times as far apart")
        assert first == pytest.approx(0.9, rel=1e-9) and 0.85 < second <= 1.0

    made = frames[last]
    shown = made.shown
    assert float(np.min(shown[:, 1])) == pytest.approx(FLOOR + lift, abs=1e-12)  # on the floor, not in it
    (ear_point, ear_tip), (leg_point, leg_tip) = skin._loops(made.shut, made.merged)
    radius = 0.5 * DIAMETER
    near_tip = np.linalg.norm(shown - shown[leg_tip], axis=1) < 2.0 * radius
    assert float(np.min(shown[near_tip, 1])) - FLOOR < 0.25 * radius              # the legs' tip touches it
    assert shown[ear_tip, 1] > shown[ear_point, 1] > shown[leg_tip, 1]             # ears up over the head
    assert shown[leg_point, 1] > shown[leg_tip, 1] + radius                        # legs down
    # at rest: the centre of mass over the support (the skin's points within reach of the floor)
    rotation, centre = skin.resting(made.x, made.sealed, made.shut, made.merged)
    seen_centre = made.placed[:, :3] @ centre + made.placed[:, 3]
    support = shown[shown[:, 1] < FLOOR + lift + 1e-9][:, [0, 2]]
    from scipy.spatial import Delaunay
    assert len(support) >= 3 and Delaunay(support).find_simplex(seen_centre[[0, 2]]) >= 0, support
    # put down smoothly: the frames between are between
    assert frames[27].placed is not None and not np.allclose(frames[27].placed, made.placed)
    # both loops turned across the chain after their locks (the ears while the neck is twisted)
    # and so they stay: the legs stand left and right of the body
    across = {name: loop_across(skin, made, first) for name, first in (("ears", 1), ("legs", 4))}
    print("loops to the chain's plane (degrees):", {k: round(v, 1) for k, v in across.items()})
    assert min(across.values()) >= 70.0, across
    # every sealed bubble's gas through the later twists, the second lock and the putting down
    for k, first in enumerate((6, 8, 10)):
        gas = frames[first].gas[k]
        for f in range(first, last + 1):
            measured = skin.collapsed_volumes(frames[f])[k]
            assert abs(measured / gas - 1.0) <= 1e-3, (k, f, measured / gas)


def test_under_dynamics_the_made_balloon_settles_on_the_floor_under_gravity(standing):
    """Under scene.dynamics the balloon put down settles under its weight (physics/settling.py):
    the hand lets go, the joints' springs hold each bubble to its neighbours, the skin stands on
    the floor's barrier.  Stood on the one pair of legs' tip (its centre of mass just over it), this
    one falls over onto its side and comes to rest there: its steps stop by the settled rule
    (a step moving no vertex SETTLED_MOVE spacings), every frame's chambers keep their gas within
    0.1%, no skin crosses another (the exact triangle test), none goes below the floor, and no
    joint turns 10 degrees (without the springs the head and the body's end swung down about the
    legs: docs/twisting.md#settling-under-gravity)."""
    from povballoon.geometry.intersections import intersecting_pairs
    from povballoon.physics.settling import FRAME_STEPS, SETTLED_MOVE, JointSprings, Spring

    b, builder, frames = standing
    skin = builder.twisted(b.balloons[0])
    settling = [f for f in frames if frames[f].settling]
    assert settling[0] == 31 and settling == list(range(31, SETTLED + 1))
    assert all(not frames[f].settling for f in range(1, 31))           # made in the hand, without gravity
    steps = {f: frames[f].settling for f in settling}
    print("settling steps and last move (spacings):", {f: (n, f"{m:.1e}") for f, (n, m) in steps.items()})
    settled = next(f for f in settling if steps[f][0] < FRAME_STEPS)
    assert steps[settled][1] <= SETTLED_MOVE and settled < SETTLED
    # at rest: it stays, but for a creep dying away (each frame starts the steps from rest)
    moves = [float(np.max(np.linalg.norm(frames[f].x - frames[f - 1].x, axis=1))) / skin.spacing
             for f in range(settled + 1, SETTLED + 1)]
    print("moves after (spacings):", [f"{m:.1e}" for m in moves])
    assert max(moves) < 0.05 and moves == sorted(moves, reverse=True)
    # the weight moved it: it fell over, its centroid lower by more than a bubble's radius
    drop = float(np.mean(frames[30].shown[:, 1]) - np.mean(frames[SETTLED].shown[:, 1]))
    print(f"settled at frame {settled}, its centroid {1000 * drop:.1f} mm lower")
    assert drop > 0.5 * DIAMETER
    springs = frames[SETTLED].springs
    # each joint's stiffness: at least what holds the nose's and the body's end's weight within 10
    # degrees (2.4e-3 and 6.9e-3 N m/rad, docs/twisting.md#settling-under-gravity)
    print("joint stiffnesses (N m/rad):", {j: round(k, 4) for j, (k, _) in springs.items()})
    assert min(k for k, _ in springs.values()) > 6.9e-3
    joints = JointSprings([Spring(k, int(skin._ring(frames[SETTLED].joints[j].ring)[0]),
                                  skin._ring(frames[SETTLED].joints[j].ring - 2),
                                  skin._ring(frames[SETTLED].joints[j].ring + 2), rest)
                           for j, (k, rest) in sorted(springs.items())], skin.n)
    for f in settling:
        frame = frames[f]
        turned = np.degrees(joints.angles(frame.x))
        assert np.max(turned) < 10.0, (f, turned)
        assert float(np.min(frame.shown[:, 1])) > FLOOR, f
        for k, gas in enumerate(frame.gas):
            assert abs(skin.collapsed_volumes(frame)[k] / gas - 1.0) <= 1e-3, (f, k)
        pairs = intersecting_pairs(frame.x, skin.collapsed_faces(frame))
        full = skin.rubber_faces(frame)
        for ka, kb in skin.knots(frame):
            at_a, at_b = np.isin(full, ka).any(axis=1), np.isin(full, kb).any(axis=1)
            pairs = [(i, j) for i, j in pairs if not ((at_a[i] and at_b[j]) or (at_b[i] and at_a[j]))]
        assert pairs == [], (f, pairs[:3])
    print("largest joint turn (degrees):", round(float(np.max(turned)), 2))
    # the springs and the settling go to the stage store and back to the bit
    from povballoon.physics.twisting import decode, encode
    back = decode(encode(frames[settled]))
    assert back.settling == frames[settled].settling and sorted(back.springs) == sorted(springs)
    assert all(back.springs[j][0] == k and np.array_equal(back.springs[j][1], rest) for j, (k, rest) in springs.items())


def test_the_joint_springs_jacobian_is_the_frames_derivative():
    """The joints' springs (physics/settling.py) differentiate the far bubble's frame in the near
    one's analytically: within 1e-8 of central differences (a step of 1e-6 of each arm) on random
    coordinates and on a joint near straight."""
    from povballoon.physics.settling import relative_frame, relative_frame_jacobian

    rng = np.random.default_rng(23)
    q = rng.normal(size=(6, 15))
    q[0] = [0, 0, 0, -1, 0, 0, -1, 0.3, 0, 1, 1e-3, 0, 1, 0.3, 0.1]      # straight but for 1e-3
    h = 1e-6 * np.linalg.norm(q[:, 3:6] - q[:, 0:3], axis=1)
    step = h[:, None, None] * np.eye(15)
    v = relative_frame(np.concatenate([q[:, None] + step, q[:, None] - step], axis=1))
    central = np.swapaxes((v[:, :15] - v[:, 15:]) / (2.0 * h[:, None, None]), 1, 2)
    analytic = relative_frame_jacobian(q)
    assert analytic.shape == (6, 9, 15)
    assert np.max(np.abs(analytic - central)) < 1e-8 * np.max(np.abs(analytic))

def test_a_bubble_dropped_as_a_rigid_body_falls_freely_then_comes_to_rest_on_the_floor():
    """The settle's rigid bodies (physics/settling.py): one bubble (an ellipsoid of 0.1 x 0.04 x
    0.03 m, 120 points) dropped from 1.5 m, tilted 30 degrees, under its weight, on the floor's
    barrier and friction.  Before it reaches the barrier its centre falls as a free body does,
    g t^2 / 2 within 1% (backward Euler's own k (k + 1) / 2 steps, exact here, against k^2 / 2);
    it lands on its end, tips over and comes to rest by the settled rule lying on its flattest
    side, its lowest point within the barrier's reach of the floor and never below it.  A step of
    h / 10: the fall's 129 steps keep the integrator's 1 / k within 1%."""
    from scipy.spatial import ConvexHull
    from povballoon.physics.energies.gravity import Gravity
    from povballoon.physics.settling import (FLOOR_KAPPA, SETTLED_MOVE, SLIP, Floor, FloorFriction, JointSprings,
                                             RigidBubbles, settle_rigid)

    k = np.arange(120) + 0.5                                  # a Fibonacci sphere
    phi, theta = np.arccos(1.0 - 2.0 * k / 120), np.pi * (1.0 + 5.0 ** 0.5) * k
    unit = np.stack([np.cos(theta) * np.sin(phi), np.cos(phi), np.sin(theta) * np.sin(phi)], axis=1)
    faces = ConvexHull(unit).simplices
    tilt = np.radians(30.0)
    turn = np.array([[np.cos(tilt), -np.sin(tilt), 0.0], [np.sin(tilt), np.cos(tilt), 0.0], [0.0, 0.0, 1.0]])
    x = (unit * [0.1, 0.04, 0.03]) @ turn.T + [0.0, 1.5, 0.0]
    n, g, h = len(x), 9.81, 1.0 / 240.0
    mass = np.full(n, 1e-3 / n)
    length = float(np.mean(np.linalg.norm(x[faces[:, 1]] - x[faces[:, 0]], axis=1)))
    d_hat = D_HAT * length
    floor = Floor(np.array([0.0, 1.0, 0.0]), 0.0, np.arange(n), d_hat, FLOOR_KAPPA * g * mass.sum())
    terms = (Gravity(mass, [0.0, -g, 0.0]), floor, FloorFriction(floor, SLIP * length), JointSprings([], n))
    bubble = RigidBubbles(x, np.arange(n), faces, np.zeros(len(faces), dtype=np.int64), mass, 1.0, terms,
                          mass / h ** 2, length)
    centres, lowest = [], []

    def watch(bodies, before, after, dt, iterations):
        assert dt == 1.0                                      # every step at the full step
        centres.append(float(mass @ after[:, 1]) / mass.sum())
        lowest.append(float(np.min(after[:, 1])))
    y, taken, move = settle_rigid(bubble, d_hat, steps=3000, watch=watch)
    fall = float(mass @ x[:, 1]) / mass.sum() - np.array(centres)
    free = next(i for i, low in enumerate(lowest) if low <= d_hat)          # steps before the barrier
    t = free * h
    print(f"free fall: {free} steps, {fall[free - 1]:.4f} m against g t^2 / 2 = {0.5 * g * t * t:.4f} m; "
          f"at rest after {taken} steps, its lowest point {1000 * np.min(y[:, 1]):.2f} mm up (d_hat "
          f"{1000 * d_hat:.2f}), {1000 * min(lowest):.3f} mm at the least")
    assert free > 100 and abs(fall[free - 1] / (0.5 * g * t * t) - 1.0) < 0.01
    assert np.allclose(fall[:free] / (g * h * h), [(i + 1) * (i + 2) / 2 for i in range(free)], rtol=1e-6)
    assert taken < 3000 and move <= SETTLED_MOVE
    assert 0.0 < np.min(y[:, 1]) < d_hat and min(lowest) > 0.0
    # lying on its flattest side: its long axis level, its shortest (0.03) upright
    centre = mass @ y / mass.sum()
    assert centres[-1] == pytest.approx(0.03, abs=d_hat)
    long_axis = y[np.argmax(np.linalg.norm(x - x.mean(axis=0), axis=1))] - centre
    assert abs(long_axis[1]) < 0.05 * np.linalg.norm(long_axis)


def test_the_floor_is_in_the_twisting_chains_key():
    """A floor added or moved makes the frames anew (the put-down frames rest on it): it is in the
    chain's root key, as the shape and the rubber are."""
    def key(text: str) -> str:
        b = loads(text)
        return FrameBuilder(b)._twisting(b.balloons[0]).key_at(3)
    base = "output: {frames: 6}\n" + BALLOON + "timeline:\n" + STORED
    assert key(base) != key("scene: {floor: {height: -0.3}}\n" + base) != key("scene: {floor: {height: -0.2}}\n" + base)
    assert key(base) == key(base)
