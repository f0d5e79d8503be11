"""Two balloons joined by a tube: the gas flows from the higher pressure to the lower.

The classic demonstration: two rubber balloons blown to different sizes, both past
their pressure peak, so the smaller one has the higher pressure; the valve opens,
the small one empties into the large one (down past its peak onto the rising
branch of its curve) until the pressures are equal.

Model.  The gauge pressure is small beside the atmosphere's, so the gas is as good
as incompressible (as under a finger, solver.press): while the valve is open the
total volume V_a + V_b is kept, and the volume q that has moved from the giving
balloon to the taking one follows the tube's law (slow, viscous flow: the volume
rate is proportional to the pressure difference, Poiseuille)

    dq/dt = c G(q),     G(q) = p_giver(V_giver0 - q) - p_taker(V_taker0 + q),

c the track's conductance, t = (frame - first) / fps.  Each balloon stands in
quasi-static equilibrium at its own volume (the flow is slow beside the skin's
own motion), so p(V) is the pressure of a volume-prescribed membrane solve
(VolumeSolver), and the flow is a scalar autonomous ODE: q(t) is monotone, and
it never passes a zero of G.  Starting from G(0) > 0 it creeps towards the first
zero q* of G, where G crosses from + to -, which is the stable shared state
(d(p_a - p_b)/dq < 0: a little more gas in the taker would push it back); the
symmetric state of two equal balloons past their peak, a zero where G crosses
from - to +, is unstable, and the flow never heads into it.  (An instant valve,
the quasi-static path of equal pressures, would jump there in one frame: the
flow is the demonstration.)

Numerics, deterministic and exact for the table: G is tabulated at gas moved
q_0 = 0 < q_1 < ... by continuation (both membranes solved by solvers of their
own, steps of at most STEP of either volume), until G changes sign; the zero is
then refined by regula falsi with Illinois' halving, each guess a pair of solves.
The table always runs to the end state, whenever the valve closes, so the warnings
(scene/lint.py) can say how long the flow takes.  Between table points G is
linear, G = G_k + s (q - q_k), and the ODE is integrated in closed form:

    t_{k+1} - t_k = ln(G_{k+1} / G_k) / (c s),      q(t) = q_k + G_k expm1(c s (t - t_k)) / s

(s = 0: the straight line q_k + c G_k (t - t_k)); the last interval ends in the
zero and is approached exponentially, never passed.  The frames then solve each
balloon at its volume as any other frame (BalloonPhysics: in order, warm-started
from the previous one), so a frame stays a pure function of (storyboard, frame):
the flow's table comes from the two balloons' frames before the valve opens,
which are themselves such, and from solvers no frame solve shares.

Not modelled: the gas's own inertia (the flow is viscous), a finger squashing a
joined balloon pushing gas through the tube, the flow out of a balloon that bursts.

The gas volume of a balloon at frame f is that of its gas channel, inflate and
join tracks together (the timeline's rule: the most recently started track
speaks; a join's end value holds after it; a join before any other gas track
starts from the rest volume).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..storyboard.model import InflateTrack, JoinTrack, Storyboard
from ..storyboard.actions import lerp, progress
from .balloon import BalloonPhysics
from .solver import Equilibrium, VolumeSolver

#: largest relative change of either balloon's volume between two points of the flow's table
STEP = 0.04
#: regula falsi refinements of the end state's zero, and when it is found (|G| below this share
#: of the pressures)
MAX_REFINE = 8
ZERO_TOL = 1e-7
#: the giving balloon is never emptied past this share of the way to its rest volume (at rest
#: its pressure is 0, below the taker's, so the zero always comes before)
REST_MARGIN = 1e-3


@dataclass(frozen=True)
class Flow:
    """The solved flow of one join.

    volumes:  (V_a0, V_b0), the balloons' volumes when the valve opens (storyboard units)
    sign:     +1 gas goes from balloons[0] to balloons[1], -1 the other way, 0 no flow
    q:        (k,) float — gas moved at the table points, increasing from 0
    g:        (k,) float — the pressure difference G there (giver minus taker), > 0, the
              last one 0 when the table ends in the equal-pressure state
    t:        (k,) float — the time (s) the flow reaches q (inf at the equal-pressure state)
    conductance, duration: the track's c and the time the valve is open (s)
    """

    volumes: tuple[float, float]
    sign: float
    q: np.ndarray
    g: np.ndarray
    t: np.ndarray
    conductance: float
    duration: float

    def moved(self, time: float) -> float:
        """The gas moved from the giver to the taker after ``time`` seconds of open valve."""
        time = min(max(time, 0.0), self.duration)
        if self.sign == 0 or len(self.q) == 1:
            return 0.0
        k = int(np.searchsorted(self.t, time, side="right")) - 1
        if k >= len(self.q) - 1:                 # past the table (the flow has stopped there)
            return float(self.q[-1])
        dq = self.q[k + 1] - self.q[k]
        s = (self.g[k + 1] - self.g[k]) / dq
        tau = time - self.t[k]
        c, g = self.conductance, self.g[k]
        step = c * g * tau if s == 0.0 else g * math.expm1(c * s * tau) / s
        return float(self.q[k] + min(max(step, 0.0), dq))

    def volume_pair(self, time: float) -> tuple[float, float]:
        """(V_a, V_b) after ``time`` seconds (their sum is the start's)."""
        q = self.sign * self.moved(time)
        return self.volumes[0] - q, self.volumes[1] + q

    def time_to(self, share: float) -> float:
        """Seconds the flow takes to move ``share`` (< 1) of the gas it moves by the end
        state (nan if the table does not reach the end state)."""
        if self.sign == 0 or not self.g[-1] == 0.0:
            return math.nan
        target = share * self.q[-1]
        k = int(np.searchsorted(self.q, target, side="right")) - 1
        s = (self.g[k + 1] - self.g[k]) / (self.q[k + 1] - self.q[k])
        c, g = self.conductance, self.g[k]
        dq = target - self.q[k]
        return float(self.t[k] + (dq / (c * g) if s == 0.0 else math.log1p(s * dq / g) / (c * s)))


def _interval_time(q0: float, q1: float, g0: float, g1: float, c: float) -> float:
    """Time for dq/dt = c G, G linear from g0 at q0 to g1 at q1 (both > 0), to go from q0 to q1."""
    x = (g1 - g0) / g0
    ratio = 1.0 if abs(x) < 1e-12 else math.log1p(x) / x     # ln(g1/g0) / (g1/g0 - 1)
    return (q1 - q0) * ratio / (c * g0)


def solve_flow(a: BalloonPhysics, b: BalloonPhysics, start_a: Equilibrium, start_b: Equilibrium,
               volumes: tuple[float, float], conductance: float, duration: float) -> Flow:
    """The flow's table (module docstring) from the balloons' states ``start_a``/``start_b`` just
    before the valve opens, their volumes then ``volumes``."""
    solvers = [VolumeSolver(p.membrane, p.fixed) for p in (a, b)]
    states = [s.advance(e, v) for s, e, v in zip(solvers, (start_a, start_b), volumes)]
    g0 = states[0].pressure - states[1].pressure
    scale = max(abs(states[0].pressure), abs(states[1].pressure), 1e-300)
    if abs(g0) <= ZERO_TOL * scale:
        return Flow(volumes, 0.0, np.zeros(1), np.zeros(1), np.zeros(1), conductance, duration)
    sign = 1.0 if g0 > 0 else -1.0
    giver = 0 if sign > 0 else 1
    rest = (a, b)[giver].rest_volume
    cap = (volumes[giver] - rest) * (1.0 - REST_MARGIN)     # most gas the giver can give
    if cap <= 0.0:                                # a giver at rest (the taker below it): nothing to give
        return Flow(volumes, 0.0, np.zeros(1), np.zeros(1), np.zeros(1), conductance, duration)

    def at(q: float) -> float:
        """Solve both membranes with ``q`` moved; G there."""
        targets = (volumes[0] - sign * q, volumes[1] + sign * q)
        for i in (0, 1):
            states[i] = solvers[i].advance(states[i], targets[i])
        return sign * (states[0].pressure - states[1].pressure)

    tol = ZERO_TOL * scale
    q, g, t = [0.0], [abs(g0)], [0.0]
    while True:
        va, vb = volumes[0] - sign * q[-1], volumes[1] + sign * q[-1]
        q_next = min(q[-1] + STEP * min(va, vb), cap)
        g_next = at(q_next)
        if g_next > tol:
            t.append(t[-1] + _interval_time(q[-1], q_next, g[-1], g_next, conductance))
            q.append(q_next)
            g.append(g_next)
            if q_next >= cap:                     # cannot happen for inflated balloons: hold there
                break
            continue
        # the zero lies in (q[-1], q_next]: regula falsi with Illinois' halving of the end that
        # stays; guesses above the zero join the table (in order), the first one below it
        # becomes the bracket's end
        hi, g_hi = q_next, g_next
        weight_lo = weight_hi = 1.0
        for _ in range(MAX_REFINE):
            if g_hi >= -tol or hi - q[-1] <= 1e-12 * hi:
                break
            lo, g_lo = q[-1], g[-1]
            guess = lo + weight_lo * g_lo * (hi - lo) / (weight_lo * g_lo - weight_hi * g_hi)
            g_guess = at(guess)
            if g_guess > tol:
                t.append(t[-1] + _interval_time(lo, guess, g_lo, g_guess, conductance))
                q.append(guess)
                g.append(g_guess)
                weight_lo, weight_hi = 1.0, weight_hi * 0.5
            else:
                hi, g_hi = guess, g_guess
                weight_lo, weight_hi = weight_lo * 0.5, 1.0
        # the end state: the zero of G, linear between the last table point and the bracket's end
        end = hi if g_hi >= -tol else q[-1] + g[-1] * (hi - q[-1]) / (g[-1] - g_hi)
        if end - q[-1] <= 1e-12 * end:            # the last table point is the zero itself
            g[-1], t[-1] = 0.0, math.inf
        else:
            q.append(end)
            g.append(0.0)
            t.append(math.inf)
        break
    return Flow(volumes, sign, np.array(q), np.array(g), np.array(t), conductance, duration)


def gas_tracks(storyboard: Storyboard, balloon_id: str) -> tuple:
    """The balloon's gas channel: its inflate and join tracks, in timeline order."""
    return tuple(t for t in storyboard.tracks_for(balloon_id) if isinstance(t, (InflateTrack, JoinTrack)))


def gas_volume(tracks: tuple, balloon_id: str, frame: int, fps: float, rest_volume: float,
               flow_of: Callable[[JoinTrack], Flow], before: int | None = None) -> float:
    """The gas volume of ``balloon_id`` at ``frame`` over its rest volume (module docstring).

    tracks: its gas channel (:func:`gas_tracks`); flow_of(join) -> that join's :class:`Flow`
    (asked only for a join that speaks at ``frame``); with ``before``, as if only the
    tracks that start before that frame were written.  Without a join it reads the
    inflate tracks exactly as the timeline does (``storyboard.timeline``)."""
    if before is not None:
        tracks = tuple(t for t in tracks if t.first < before)
    started = [t for t in tracks if t.first <= frame]
    if not started:                           # before the first: its start value holds
        first = min(tracks, key=lambda t: t.first, default=None)
        return float(first.volume[0]) if isinstance(first, InflateTrack) else 1.0
    track = max(started, key=lambda t: t.first)
    if isinstance(track, InflateTrack):       # as the timeline reads it
        return lerp(track.volume, progress(track, frame))
    pair = flow_of(track).volume_pair((min(frame, track.last) - track.first) / fps)
    return pair[track.balloons.index(balloon_id)] / rest_volume
