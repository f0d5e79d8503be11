"""Dynamics (physics/step.py) on small meshes, against the laws it must obey: free fall,
a helium balloon's terminal speed, a drop on the floor, a string, a crowd that never
intersects (an exact test), and the energy of a swinging, wobbling balloon."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from povballoon.geometry.sweep import sweep
from povballoon.physics.balloon import BalloonPhysics
from povballoon.physics.energies import Contact
from povballoon.physics.motion import sphere_mesh
from povballoon.physics.step import GAS_DENSITY, Body, Controls, Dynamics, Tie, World
from povballoon.storyboard import loads

UNIT = 0.1           # metres per storyboard unit
FPS = 24.0
G = np.array([0.0, -9.81, 0.0])

BOARD = """\
version: 1
output: {{width: 32, height: 24, frames: 2, fps: 24}}
camera: {{location: [0, 0, -5], look_at: [0, 0, 0], angle: 40}}
balloons:
  - id: b
    axis: {{base: [0, 0, 0], direction: [0, 1, 0]}}
    resolution: {{around: {around}, along: {along}}}
    physics: {{model: neo-hookean, shear_modulus: 3.0e+5, thickness: {thickness}}}
    keyframes:
      - {{at: 0.0, points: [[0.06, 0], [0, 0.06], [-0.06, 0], [0, -0.06]]}}
      - {{at: 0.3, points: [[0.45, 0], [0, 0.45], [-0.45, 0], [0, -0.45]]}}
      - {{at: 0.9, points: [[0.6, 0], [0, 0.6], [-0.6, 0], [0, -0.6]]}}
      - {{at: 1.4, pole: true}}
"""


def balloon_body(gas="air", thickness=0.002, around=10, along=8, drag=0.47, damping=0.0, offset=(0, 0, 0),
                 turn=None):
    """A small swept balloon with a neck, in SI, its neck lip held; moved by ``offset`` (m),
    turned by ``turn`` (3 x 3) about its base first."""
    board = loads(BOARD.format(around=around, along=along, thickness=thickness))
    balloon = board.balloons[0]
    physics = BalloonPhysics(balloon, sweep(balloon))
    body = Body.scaled(physics.membrane, UNIT, physics.fixed, density=950.0, gas_density=GAS_DENSITY[gas],
                       gamma=1.66 if gas == "helium" else 1.4, drag=drag, damping=damping)
    rest = body.membrane.rest
    if turn is not None:
        rest = rest @ np.asarray(turn).T
    rest = rest + np.asarray(offset, dtype=np.float64)
    from povballoon.physics.membrane import Membrane
    moved = Membrane(rest, body.membrane.faces, body.membrane.weight / body.membrane.rest_area, body.membrane.law)
    return Body(moved, body.density, body.gas_density, body.gamma, body.drag, body.damping, body.held, body.neck)


class Script:
    """Controls over time: each body held and inflated from its rest volume to ``ratio`` times it
    over [0, inflate] s, held until ``release`` s, then let go (sealed); strings from ``ties``."""

    def __init__(self, dynamics: Dynamics, ratio=3.0, inflate=0.25, release=0.3, ties=None, obstacles=None):
        self.d, self.ratio, self.inflate, self.release = dynamics, ratio, inflate, release
        self.v0 = [b.membrane.volume(b.membrane.rest) for b in dynamics.bodies]
        self.ties = ties or tuple(None for _ in dynamics.bodies)
        self.obstacles = np.zeros((0, 3)) if obstacles is None else obstacles

    def __call__(self, t: float) -> Controls:
        n = len(self.d.bodies)
        if t <= self.release + 1e-12:
            share = min(t / self.inflate, 1.0)
            volumes = tuple(v * (1.0 + (self.ratio - 1.0) * share) for v in self.v0)
            return Controls(volumes, (True,) * n, (None,) * n, self.ties, self.obstacles)
        return Controls((None,) * n, (False,) * n, (None,) * n, self.ties, self.obstacles)


def run(dynamics, script, seconds, each=None):
    state = dynamics.rest_state(script(0.0))
    for f in range(int(round(seconds * FPS))):
        state = dynamics.advance(state, 1.0 / FPS, script)
        if each is not None:
            each(f + 1, state)
    return state


def centroid(dynamics, state, i=0):
    sl = dynamics.body_slice(i)
    return state.x[sl].mean(axis=0)


def mass_centre(dynamics, state, script, i=0):
    """(centre of mass, its velocity) of body i."""
    sl = dynamics.body_slice(i)
    m = dynamics.masses(state, script(state.t))[sl]
    return m @ state.x[sl] / m.sum(), m @ state.v[sl] / m.sum()


def test_free_fall_in_vacuum_follows_g_t2_over_2():
    body = balloon_body()
    floor = ((np.array([0.0, 1.0, 0.0]), np.array([0.0, -50.0, 0.0])),)
    d = Dynamics((body,), World(gravity=G, air_density=0.0, planes=floor))
    script = Script(d, inflate=0.2, release=0.25)
    state = run(d, script, 0.25)
    c0, v0 = mass_centre(d, state, script)
    t0 = state.t
    for f in range(24):
        state = d.advance(state, 1.0 / FPS, script)
        t = state.t - t0
        c, _ = mass_centre(d, state, script)
        fall = c0[1] + v0[1] * t - c[1]
        assert fall == pytest.approx(0.5 * 9.81 * t * t, rel=0.01), (t, fall)


def projected_area(points: np.ndarray, faces: np.ndarray, direction: np.ndarray) -> float:
    """The skin's area facing ``direction`` (the frontal area of a closed skin moving that way)."""
    a, b, c = (points[faces[:, k]] for k in range(3))
    return float(np.sum(np.maximum(0.5 * np.cross(b - a, c - a) @ direction, 0.0)))


def test_a_helium_balloon_rises_at_its_terminal_speed():
    """sqrt(2F / (rho_air C_d A)), F = (rho_air - rho_gas) V g - m g, from its own V, A and m."""
    body = balloon_body(gas="helium", thickness=0.0004, damping=1e-3)
    d = Dynamics((body,), World(gravity=G, air_density=1.2))
    script = Script(d, ratio=4.0, inflate=0.2, release=0.3)
    state = run(d, script, 1.6)
    _, v = mass_centre(d, state, script)
    controls = script(state.t)
    x = state.x
    volume = body.membrane.volume(x)
    rubber, gas = d.rubber.sum(), d.gas_mass(0, state, controls)
    force = 1.2 * volume * 9.81 - (rubber + gas) * 9.81
    area = projected_area(x, body.membrane.faces, v / np.linalg.norm(v))
    terminal = np.sqrt(2.0 * force / (1.2 * 0.47 * area))
    assert v[1] > 0 and abs(v[0]) + abs(v[2]) < 0.02 * v[1]
    assert np.linalg.norm(v) == pytest.approx(terminal, rel=0.05), (np.linalg.norm(v), terminal)


def test_a_dropped_balloon_never_goes_below_the_floor_bounces_and_comes_to_rest_on_it():
    body = balloon_body(damping=2e-3, offset=(0.0, 0.25, 0.0))
    floor = 0.0
    d = Dynamics((body,), World(gravity=G, air_density=1.2,
                                planes=((np.array([0.0, 1.0, 0.0]), np.array([0.0, floor, 0.0])),)))
    script = Script(d, ratio=3.0, inflate=0.2, release=0.3)
    lowest, speeds = [], []

    def each(f, s):
        lowest.append(float(s.x[:, 1].min()) - floor)
        speeds.append(mass_centre(d, s, script)[1][1])
    state = run(d, script, 3.0, each)
    assert min(lowest) > 0.0                                 # a barrier's distance, not a tolerance
    touched = int(np.argmax(np.array(lowest) < d.contact.d_hat))
    assert touched > 0 and max(speeds[touched:touched + 12]) > 0.2   # it comes back up
    assert lowest[-1] < d.contact.d_hat                      # at rest, touching
    assert abs(speeds[-1]) < 0.01 and np.abs(state.v).max() < 0.05


def test_a_whole_frames_step_that_would_meet_the_floor_starts_at_the_level_ending_before_the_contact():
    # the skin 16 mm above the floor, falling at 2.7 m/s: its free flight meets the floor a seventh of
    # the way through a frame at 24 fps, so the first step is an eighth (level 3), not a whole frame
    # solved and refused (physics/step.py Dynamics._impact_level)
    body = balloon_body(offset=(0.0, 0.25, 0.0))
    d = Dynamics((body,), World(gravity=G, air_density=1.2,
                                planes=((np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.0])),)))
    script = Script(d)
    free = script(1.0)                                         # let go
    state = d.rest_state(free)
    state = dataclasses.replace(state, x=state.x - [0.0, state.x[:, 1].min() - 0.016, 0.0],
                                v=np.tile([0.0, -2.7, 0.0], (d.n, 1)), accelerations=(np.zeros(3),))
    h = 1.0 / FPS
    assert d._impact_level(state, h, free) == 3
    assert d._impact_level(dataclasses.replace(state, v=-state.v), h, free) == 0     # flying away
    assert d._impact_level(state, h / 16.0, free) == 0                             # ends before it
    assert d._impact_level(state, h, script(0.0)) == 0                             # held by the hand
    touching = dataclasses.replace(state, x=state.x - [0.0, 0.016 - 0.5 * d.contact.d_hat, 0.0])
    assert d._impact_level(touching, h, free) == 0                                 # touching already


def _degrees_from(up: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The angle (degrees) of each row of v from the unit direction ``up``."""
    v = np.atleast_2d(v)
    return np.degrees(np.arccos(np.clip(v @ up / np.linalg.norm(v, axis=1), -1.0, 1.0)))


def test_a_string_never_lets_the_neck_past_its_length_and_a_helium_balloon_stands_above_its_anchor():
    body = balloon_body(gas="helium", thickness=0.0004, damping=2e-3)
    d = Dynamics((body,), World(gravity=G, air_density=1.2))
    neck = body.membrane.rest[body.neck]
    anchor = neck + np.array([0.08, -0.05, 0.0])         # off to one side and below: it swings
    length = float(np.linalg.norm(neck - anchor)) + 0.02
    script = Script(d, ratio=4.0, inflate=0.2, release=0.3, ties=(Tie(anchor, length),))
    reach, centres, necks, speeds = [], [], [], []

    def each(f, s):
        reach.append(float(np.linalg.norm(s.x[body.neck] - anchor)))
        c, v = mass_centre(d, s, script)
        centres.append(c - anchor)
        necks.append(s.x[body.neck] - anchor)
        speeds.append(float(np.linalg.norm(v)))
    run(d, script, 3.0, each)
    assert max(reach) < length                               # never farther than the string
    assert max(reach) > length - 1e-3                        # and the string did go taut
    # Tied off to one side (the string starts 58 degrees from the vertical), it rises, the string
    # catches it, and it swings about the vertical through the anchor, and only the air damps the swing (drag ~ v^2: slowly).  Where it
    # comes to rest is the swing's centre: over the last second (two swings) the mean of the
    # centre of mass, of the neck and of the balloon's axis (neck -> centre of mass) each stand
    # within 2 degrees of straight above the anchor (measured: 0.6, 0.6, 0.7), above it, on a
    # taut string; and the swing dies down (the largest angle of the last second against the
    # first second after the catch: measured 6.3 against 11.7 degrees).
    up = -G / np.linalg.norm(G)
    centres, necks, last, caught = np.array(centres), np.array(necks), slice(-int(FPS), None), slice(12, 36)
    assert _degrees_from(up, centres[last].mean(axis=0))[0] < 2.0
    assert _degrees_from(up, necks[last].mean(axis=0))[0] < 2.0
    assert _degrees_from(up, (centres - necks)[last].mean(axis=0))[0] < 2.0
    assert np.all(centres[last] @ up > 0.0) and min(reach[-int(FPS):]) > length - 1e-3
    swing = _degrees_from(up, centres)
    assert swing[last].max() < 0.75 * swing[caught].max(), (swing[last].max(), swing[caught].max())
    assert max(speeds[-int(FPS):]) < 0.5 * max(speeds), (max(speeds[-int(FPS):]), max(speeds))


def energy_drift(seconds=2.0):
    """A balloon on a string, let go 30 degrees from hanging straight down, in vacuum without
    damping or contact: it swings, and wobbles from the jolt of the release.  (Total energy
    per frame from the first frame after the release, kinetic energy per frame.)  The jolt's
    ripples, faster than a step resolves, are gone within that frame (TR-BDF2 is L-stable)."""
    flip = np.diag([1.0, -1.0, -1.0])                        # neck up: it hangs from its string
    body = balloon_body(turn=flip, offset=(0.0, 1.0, 0.0), around=8, along=6)
    d = Dynamics((body,), World(gravity=G, air_density=0.0))
    neck = body.membrane.rest[body.neck]
    length = 0.3
    anchor = neck + length * np.array([np.sin(np.pi / 6), np.cos(np.pi / 6), 0.0]) * 1.0005
    script = Script(d, ratio=2.5, inflate=0.1, release=0.125, ties=(Tie(anchor, length * 1.0005 + 1e-4),))
    state = run(d, script, 0.125 + 1.0 / FPS)                # the first frame let go: the jolt
    controls = script(1.0)
    totals, kinetic = [], []
    for _ in range(int(round(seconds * FPS)) + 1):
        e = d.energy(state, controls)
        totals.append(e["total"])
        kinetic.append(e["kinetic"])
        state = d.advance(state, 1.0 / FPS, script)
    return np.array(totals), np.array(kinetic)


def test_without_damping_or_contact_a_swinging_wobbling_balloon_keeps_its_energy():
    totals, kinetic = energy_drift()
    assert kinetic.max() > 1e-3                              # it does swing
    drift = np.max(np.abs(totals - totals[0]))
    assert drift <= 0.01 * abs(totals[0]), (drift, totals[0])
    assert drift <= 0.1 * kinetic.max(), (drift, kinetic.max())   # and a tenth of the motion's


def skins_intersect(dynamics: Dynamics, x: np.ndarray) -> bool:
    """The exact test (ipctk's robust predicates): does any edge of any skin pierce any triangle
    of any skin, its own included?"""
    from povballoon.physics.energies import Contact
    return Contact(x, dynamics.faces, dynamics.n).intersects(x)


def crowd(jitter: int | None, seconds: float, around=8, along=6):
    """Three small balloons blown up one above the other, 23 cm apart (so that the hand fills
    them without pressing one into the next: each neck is held where it is, and a balloon blown
    into another held one would be squeezed by two hands), let go together above a box 24 cm
    wide and fall into it, onto each other."""
    rng = np.random.default_rng(jitter)
    bodies = []
    for k in range(3):
        shift = (0.0, 0.0, 0.0) if jitter is None else tuple(rng.uniform(-0.02, 0.02, 3))
        bodies.append(balloon_body(around=around, along=along, damping=2e-3,
                                   offset=(0.03 * (k - 1) + shift[0], 0.05 + 0.23 * k + shift[1], shift[2])))
    walls = [((0.0, 1.0, 0.0), (0.0, 0.0, 0.0))]
    for axis in (0, 2):
        for side in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = -side
            point = np.zeros(3)
            point[axis] = 0.12 * side
            walls.append((normal, point))
    d = Dynamics(tuple(bodies), World(gravity=G, air_density=1.2, planes=tuple(walls)))
    script = Script(d, ratio=2.5, inflate=0.15, release=0.2)
    states = []
    run(d, script, seconds, lambda f, s: states.append(s))
    return d, states


def touching_pairs(dynamics: Dynamics, x: np.ndarray) -> set[tuple[int, int]]:
    """The pairs of skins (i < j) the contact barrier holds apart at x: those with a primitive
    of each within d_hat of the other (ipctk's collision set of the scene)."""
    contact = dynamics.contact
    owner = np.searchsorted(dynamics.starts, np.arange(dynamics.n), side="right") - 1
    pairs = set()
    collisions = contact.collisions(x)
    for k in range(len(collisions)):
        ids = [int(v) for v in collisions[k].vertex_ids(contact.mesh.edges, contact.mesh.faces) if 0 <= v < dynamics.n]
        bodies = sorted({int(owner[v]) for v in ids})
        if len(bodies) == 2:
            pairs.add(tuple(bodies))
    return pairs


def test_the_crowd_starts_apart_and_a_crowd_started_through_itself_is_refused():
    """The crowd's start passes the exact test; three balloons stacked 13 cm apart (the old
    crowd: a neck inside the balloon below) are refused at their first step, not left to
    Newton (which stalled on them for 15 CPU minutes)."""
    from povballoon.physics.solver import SolveError
    apart = [balloon_body(around=6, along=5, offset=(0.03 * (k - 1), 0.05 + 0.23 * k, 0.0)) for k in range(3)]
    d = Dynamics(tuple(apart), World(gravity=G))
    assert not skins_intersect(d, d.rest)
    through = [balloon_body(around=6, along=5, offset=(0.03 * (k - 1), 0.05 + 0.13 * k, 0.0)) for k in range(3)]
    d = Dynamics(tuple(through), World(gravity=G))
    with pytest.raises(SolveError, match="intersect at the start"):
        d.advance(d.rest_state(Script(d)(0.0)), 1.0 / FPS, Script(d))


def test_a_crowd_falling_into_a_box_never_intersects():
    d, states = crowd(None, 1.0, around=6, along=5)
    assert not skins_intersect(d, d.rest)
    for s in states:
        assert not skins_intersect(d, s.x), s.t
    # they did fall and meet: the lowest lies on the floor, the middle one landed on it and the
    # top one on the middle one (the barrier held those skins apart at some frame)
    last = states[-1].x
    lows = [float(last[d.body_slice(i), 1].min()) for i in range(3)]
    starts = [float(d.rest[d.body_slice(i), 1].min()) for i in range(3)]
    assert 0.0 < lows[0] < 2 * d.contact.d_hat, lows
    assert all(low < start - 0.04 for low, start in zip(lows, starts)), (lows, starts)
    met = set().union(*(touching_pairs(d, s.x) for s in states))
    assert {(0, 1), (1, 2)} <= met, met


@pytest.mark.parametrize("jitter", range(10))
def test_a_jittered_crowd_never_intersects(jitter):
    d, states = crowd(jitter, 0.5, around=6, along=5)
    assert not skins_intersect(d, d.rest)
    for s in states:
        assert not skins_intersect(d, s.x), s.t
    lowest = min(float(s.x[:, 1].min()) for s in states)
    assert 0.0 < lowest < 2 * d.contact.d_hat, lowest          # the lowest did land


# --- the tether's string, drawn --------------------------------------------------------------

def test_a_string_is_drawn_straight_when_taut_and_sagging_as_long_as_it_is_when_slack():
    from povballoon.physics.motion import string_curve
    anchor, neck, down = np.array([0.8, 0.0, 0.0]), np.array([0.0, 2.0, 0.0]), np.array([0.0, -1.0, 0.0])
    span = float(np.linalg.norm(neck - anchor))
    taut = string_curve(anchor, neck, span, down)
    assert np.allclose(taut[0], anchor) and np.allclose(taut[-1], neck)
    chord = (neck - anchor) / span
    off_line = (taut - anchor) - np.outer((taut - anchor) @ chord, chord)
    assert np.abs(off_line).max() < 1e-12                      # a straight line
    for length in (1.05 * span, 1.5 * span, 4.0 * span):
        slack = string_curve(anchor, neck, length, down)
        assert np.allclose(slack[0], anchor) and np.allclose(slack[-1], neck)
        drawn = float(np.sum(np.linalg.norm(np.diff(slack, axis=0), axis=1)))
        assert drawn == pytest.approx(length, rel=0.03), (length, drawn)   # as long as the string
        middle = slack[len(slack) // 2]
        line_middle = 0.5 * (anchor + neck)
        assert middle[1] < line_middle[1]                      # it sags under gravity


def _sweep_points(pov: str) -> np.ndarray:
    import re
    block = pov[pov.index("sphere_sweep"):]
    block = block[:block.index("texture")]
    return np.array([[float(v) for v in m] for m in re.findall(r"<([-\d.e]+), ([-\d.e]+), ([-\d.e]+)>", block)])


def test_the_frame_draws_a_tethers_string_from_its_anchor_to_the_neck_and_none_without_one():
    from test_motion import board

    from povballoon.scene.build import FrameBuilder
    tied = board(tracks="  - {balloon: b, action: tether, frames: [1, 5], anchor: [0.5, 0.2, 0], length: 1.2}")
    builder = FrameBuilder(tied)
    pov = builder.frame_pov(1)
    assert pov.count("sphere_sweep") == 1
    points = _sweep_points(pov)
    system = builder.motion_system()
    neck = system.positions(builder.motion_at(1), "b")[system.dynamics.bodies[0].neck]
    assert np.allclose(points[0], [0.5, 0.2, 0.0], atol=1e-5) and np.allclose(points[-1], neck, atol=1e-5)
    assert np.linalg.norm(neck - [0.5, 0.2, 0.0]) < 1.15                # slack at frame 1
    drawn = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    assert drawn == pytest.approx(1.2, rel=0.03)               # the whole string, hanging
    assert points[len(points) // 2][1] < 0.5 * (0.2 + neck[1]) - 0.05    # sagging below its chord
    assert FrameBuilder(tied).frame_pov(1) == pov              # the same bytes again
    assert "sphere_sweep" not in FrameBuilder(board()).frame_pov(1)


# --- a burst under dynamics ------------------------------------------------------------------

def test_a_burst_balloons_shreds_fly_on_with_the_momentum_its_skin_had():
    """Let go at frame 3, burst at frame 5 while it falls: every shred is where the kinematic
    pop puts it plus the skin's own motion carried on (its velocity at the burst, the shred's
    mean, times the air's drag-limited travel), so the cloud of shreds is lower than a pop of
    the same skin standing still, by the distance the fall carries it."""
    from test_motion import board

    from povballoon.deform.burst import T_DRAG, carried, cut_pieces, shreds_at
    from povballoon.deform import seed_for
    from povballoon.scene.build import FrameBuilder
    sb = board(tracks="  - {balloon: b, action: release, frame: 3}\n  - {balloon: b, action: burst, frame: 5}")
    builder = FrameBuilder(sb)
    balloon = sb.balloons[0]
    shreds = builder.shreds(balloon, 5)
    skin = builder.intact_skin(balloon, 5)
    system = builder.motion_system()
    v = builder.motion_at(5).state.v / system.unit                     # storyboard units / s
    assert v[:, 1].mean() < -0.1                                        # it was falling
    still = cut_pieces(skin, seed_for(balloon.id), skin.vertices[builder.burst(balloon).vertex])
    age = 1.0 / sb.output.fps
    at_rest = shreds_at(skin, still, age)
    assert shreds.vertices.shape == at_rest.vertices.shape
    travel = T_DRAG * (1.0 - np.exp(-np.maximum(0.0, age - still.delay) / T_DRAG))
    moved = carried(skin, still, v).velocity - still.velocity            # each piece's share of the skin's
    assert np.allclose(moved.mean(axis=0), v.mean(axis=0), atol=0.1 * np.linalg.norm(v.mean(axis=0)))  # the skin's
    drop = at_rest.vertices[:, 1].mean() - shreds.vertices[:, 1].mean()
    expected = -float(np.average(moved[:, 1] * travel))
    assert drop > 0 and drop == pytest.approx(expected, rel=0.5), (drop, expected)
    # from the burst on the skin is out of the integration: parked far away, still, and the
    # state says so (stored and read back)
    from povballoon.physics.motion import decode, encode
    later = [builder.motion_at(f) for f in (5, 6, 7)]
    assert [m.input.gone for m in later] == [(False,), (True,), (True,)]
    assert later[0].state.x[:, 1].min() > -1.0
    assert later[1].state.x[:, 1].max() < -1e5 and np.array_equal(later[1].state.x, later[2].state.x)
    assert decode(encode(later[2])).input.gone == (True,)
    assert builder.shreds(balloon, 7).vertices.shape == shreds.vertices.shape


def test_a_balloon_burst_by_its_stretch_leaves_the_integration_at_the_frame_the_scan_finds():
    """``burst_stretch`` between the skin's largest stretch at frames 1 and 2 of its inflation:
    the dynamics chain finds the burst at frame 2 in its own skin, as the build's burst scan
    does, and from frame 3 on the skin is parked out of the integration (stored and read back)."""
    from test_motion import BOARD, DYNAMICS, TRACKS, board

    from povballoon.physics.motion import decode, encode
    from povballoon.scene.build import FrameBuilder
    sb = board()
    free = FrameBuilder(sb)
    balloon = sb.balloons[0]
    peaks = [free.motion_system().membranes[0].peak(free.intact_skin(balloon, f).vertices)[0] for f in (1, 2)]
    assert peaks[1] > peaks[0] * 1.05                                    # the inflation stretches it
    limit = 0.5 * (peaks[0] + peaks[1])
    sb = loads(BOARD.format(dynamics=DYNAMICS, tracks=TRACKS).replace("    physics:", f"    burst_stretch: {limit!r}\n    physics:"))
    builder = FrameBuilder(sb)
    balloon = sb.balloons[0]
    burst = builder.burst(balloon)
    assert (burst.frame, burst.cause, burst.stretch) == (2, "stretch", pytest.approx(peaks[1], rel=1e-12))
    states = [builder.motion_at(f) for f in (1, 2, 3, 4)]
    assert [m.burst for m in states] == [(0,), (2,), (2,), (2,)]
    assert np.array_equal(states[1].state.x, free.motion_at(2).state.x)   # intact up to its burst
    assert states[1].state.x[:, 1].min() > -1.0
    assert states[2].state.x[:, 1].max() < -1e5 and not states[2].state.v.any()
    assert np.array_equal(states[2].state.x, states[3].state.x)
    assert decode(encode(states[3])).burst == (2,)
    assert builder.shreds(balloon, 4) is not None


class Burst(Script):
    """Body 0 let go at ``release``; body 1 held by its neck throughout, gone (burst) from then."""

    def __call__(self, t: float) -> Controls:
        c = super().__call__(t)
        if t <= self.release + 1e-12:
            return c
        return dataclasses.replace(c, held=(False, True), gone=(False, True))


def test_a_burst_balloons_skin_leaves_the_integration_and_holds_nothing_off():
    """A balloon let go just above another that bursts at that moment falls through where the
    other was, as in free fall (in vacuum), and the burst skin stands still far away: it is no
    longer an obstacle, nor a mass, nor a string's load."""
    above = balloon_body(around=6, along=5, offset=(0.0, 0.28, 0.0))
    below = balloon_body(around=6, along=5, offset=(0.0, 0.05, 0.0))
    d = Dynamics((above, below), World(gravity=G, air_density=0.0))
    script = Burst(d, inflate=0.2, release=0.25)
    state = run(d, script, 0.25)
    a, b = d.body_slice(0), d.body_slice(1)
    top = float(state.x[b, 1].max())
    assert float(state.x[a, 1].min()) - top < 0.05                  # just above it
    c0, v0 = mass_centre(d, state, script)
    t0, parked = state.t, None
    for f in range(6):
        state = d.advance(state, 1.0 / FPS, script)
        t = state.t - t0
        c, _ = mass_centre(d, state, script)
        assert c0[1] + v0[1] * t - c[1] == pytest.approx(0.5 * 9.81 * t * t, rel=0.01), t
        assert d.contact.active(state.x) == 0
        if parked is None:
            parked = state.x[b].copy()
            assert parked[:, 1].max() < -1e5
        assert np.array_equal(state.x[b], parked) and not state.v[b].any()
    assert float(state.x[a, 1].max()) < top                          # wholly below where its top was


def test_a_finger_moving_on_its_track_pushes_a_free_balloon_away_and_dents_a_held_one_never_through_it():
    """A finger (a sphere, a moving obstacle of the contact) comes at 0.5 m/s along -x into a
    balloon blown up in the hand at the height of its middle, in vacuum without gravity: let go,
    the balloon is pushed away and flies off; held at its neck, it is pushed aside about the
    neck and the neck stays where the hand holds it.  In every frame no triangle of the skin
    passes through the finger's (an exact test)."""
    body = balloon_body(around=8, along=6)
    finger, points = sphere_mesh((0.0, 0.0, 0.0), 0.02, subdivisions=1)
    speed, travel, height = 0.5, 0.06, 0.07
    start, arrive = 0.11, 0.125 + 1.0 / FPS          # clear of the blown skin (x <= 0.08 m) till then

    def track(t):
        return points + [start - speed * min(max(t - arrive, 0.0), travel / speed), height, 0.0]

    class Finger(Script):
        def __call__(self, t):
            return dataclasses.replace(super().__call__(t), obstacles=track(t))

    results = {}
    for held in (False, True):
        d = Dynamics((body,), World(gravity=np.zeros(3), air_density=0.0, obstacles=(finger,)))
        script = Finger(d, ratio=2.5, inflate=0.1, release=10.0 if held else 0.125)
        probe = Contact(np.vstack([d.rest, points]), d.faces, d.n, (finger,))
        frames = []

        def each(f, s):
            probe.place_obstacles(track(s.t))
            c, v = mass_centre(d, s, script)
            frames.append((probe.intersects(s.x), c, v, s.x[:, 0].max(), track(s.t)[:, 0].min(), s.x[body.held]))
        run(d, script, 0.5 if not held else 0.35, each)
        assert not any(f[0] for f in frames), [i + 1 for i, f in enumerate(frames) if f[0]]
        results[held] = frames
    free, kept = results[False], results[True]
    # let go: pushed off at the finger's speed or more (a light body off a moving wall), within
    # 30 degrees of the push (the round, faceted finger meets the skin below its centre of mass
    # and not quite on its meridian: measured 0.86 m/s, 22 degrees), and gone from the finger
    # once it stops (t = 0.29 s)
    v_end = free[-1][2]
    assert v_end[0] < -speed and np.degrees(np.arctan2(np.hypot(v_end[1], v_end[2]), -v_end[0])) < 30.0
    assert free[-1][3] < free[-1][4] - 0.1                 # the skin 10 cm clear of the finger
    # held: the hand's vertices never move, the balloon is pushed aside less than the free one
    rest_held = body.membrane.rest[body.held]
    assert all(np.array_equal(f[5], rest_held) for f in kept)
    assert kept[-1][1][0] > free[len(kept) - 1][1][0] + 0.02
    assert kept[7][1][0] < -0.03                             # but it is pushed: by 3 cm or more




def test_the_newton_matrix_is_scipys_sum_to_the_bit():
    """physics/step.py's _Linear.matrix sums the fixed terms in buffers and merges the contacts'
    entries by their keys: the same numbers and pattern as scipy's A + sum(w m) (zeros dropped,
    cancellations, explicit zeros, pinned dofs; CSR, CSC and COO terms)."""
    import scipy.sparse as sp

    from povballoon.physics.energies.base import block_indices
    from povballoon.physics.step import _diagonal_indices, _Linear

    rng = np.random.default_rng(1)
    n = 20
    n3 = 3 * n
    system = dataclasses.make_dataclass("System", ["n", "order", "position"])(n, None, None)
    faces = np.array([[i, (i + 1) % n, (i + 2) % n] for i in range(0, n, 2)])
    rows, cols = block_indices((3 * faces[:, :, None] + np.arange(3)).reshape(-1, 9), n3)
    diagonal = _diagonal_indices(n3)
    for trial in range(60):
        a, b = rng.standard_normal((2, len(faces) * 81))
        a[rng.random(a.shape) < 0.2] = 0.0
        b[rng.random(b.shape) < 0.5] = 0.0
        fixed = [(1.0, *diagonal, rng.random(n3)), (0.5, rows, cols, a), (1.0, rows, cols, b), (0.25, rows, cols, -b)]
        varying = []
        for k in range(trial % 4):
            m = sp.random(n3, n3, density=0.02, random_state=trial * 7 + k, format=("csr", "csc", "coo")[k % 3])
            if k == 2:
                m = sp.csr_matrix(-varying[0][0] * varying[0][1])         # cancels the first
            elif trial % 5 == 0:
                m.data[:3] = 0.0
            varying.append((1.0 if k == 2 else float(rng.choice([1.0, 0.5, 3.0])), m))
        free = np.ones(n3) if trial % 5 else (rng.random(n3) < 0.9).astype(float)
        shift = rng.random(n3) if trial % 3 == 0 else np.zeros(n3)
        linear = _Linear(system)
        got = linear.matrix(fixed, varying, free, shift)
        # the sums as scipy made them (main before 2026-12-18 14:00): each group's w values summed,
        # masked, bincount into the CSC data, then + sum(w m) by scipy's sparse sums
        groups, belongs, inverses, places, indices, indptr = linear._scatter_map(fixed)[:6]
        sums = [None] * len(groups)
        for (w, _, _, values), g in zip(fixed, belongs):
            sums[g] = w * values if sums[g] is None else sums[g] + w * values
        data = np.zeros(len(indices))
        for g, (r, c) in enumerate(groups):
            data += np.bincount(inverses[g], weights=sums[g] * (free[r] * free[c]), minlength=len(indices))
        data[places] += (1.0 - free) + shift * free
        want = sp.csc_matrix((data, indices, indptr), shape=(n3, n3))
        if varying:
            mask = sp.diags(free)
            want = want + (mask @ sum(w * m for w, m in varying) @ mask).tocsc()
            want.sort_indices()
        assert np.array_equal(got.indptr, want.indptr) and np.array_equal(got.indices, want.indices), trial
        assert got.data.tobytes() == want.data.tobytes(), trial
