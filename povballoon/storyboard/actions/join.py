"""join: membrane physics — two balloons joined by a tube; the gas flows from the higher
pressure to the lower (physics/join.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..fields import Discriminator, Integer, Keys, ListOf, Number, Pair, String, fmt
from ..model import Node
from .base import Action, warn
from .inflate import InflateTrack


@dataclass(frozen=True)
class JoinTrack(Node):
    """Membrane physics: two balloons joined by a tube whose valve is open over frames
    [first, last]; the gas flows from the higher pressure to the lower (physics/join.py)."""

    balloons: tuple[str, str]
    first: int
    last: int
    conductance: float                   # volume per second per unit of pressure difference
    action = "join"

    def acts_on(self, balloon_id: str) -> bool:
        return balloon_id in self.balloons


class JoinKeys(Keys, model=JoinTrack):
    """Membrane physics: two balloons joined by a tube with a valve, open over `frames`. The gas
    flows from the higher pressure to the lower (a smaller balloon past its pressure peak empties
    into a larger one) until the pressures are equal; the gas, as good as incompressible, keeps
    its total volume. Before the valve opens each balloon holds the volume its own tracks gave
    it; when it closes each keeps what it has (until an inflate track of its own speaks)."""

    balloons = ListOf("The `id`s of the two balloons joined; both need `physics`, and no inflate "
                      "or fill track of either may overlap the join's frames.",
                      item=String(), noun="balloons", min_items=2, max_items=2)
    action = Discriminator("What the track does.")
    frames = Pair("First and last frame the valve is open, inclusive: the flow starts at the first "
                  "and stops at the last.",
                  item=Integer(ge=1), names=("first", "last"), order="<", attrs=("first", "last"))
    conductance = Number("How freely the tube lets the gas through: the volume (storyboard length "
                         "units cubed) flowing per second per unit of pressure difference (the units "
                         "of `shear_modulus`, as `povballoon report` prints them); time is frames / "
                         "`output.fps`. Larger settles sooner; `povballoon check` warns when the "
                         "flow has not settled by the last frame, or settles in the first few.",
                         gt=0)


#: a join's flow has settled when it has moved this share of the gas it moves by equal pressures;
#: it warns when the valve closes before SETTLED_WARN of it, or when it settles within FAST_FRAMES
SETTLED, SETTLED_WARN, FAST_FRAMES = 0.99, 0.9, 2


def join_flow_timing(lint) -> list:
    """Joins whose conductance makes the flow too slow to settle before the valve closes, or so
    fast that it is over within a couple of frames (a jump, not a flow)."""
    out = []
    fps = lint.storyboard.output.fps
    for track in lint.storyboard.timeline:
        if not isinstance(track, JoinTrack):
            continue
        flow = lint.builder.flow(track)
        if flow.sign == 0:
            a, b = track.balloons
            out.append(warn(track, "frames", (
                f"balloons '{a}' and '{b}' have the same pressure when the valve opens at frame "
                f"{track.first}: no gas flows, the join changes nothing (expected balloons blown to "
                "different pressures; two equal balloons past their peak balance, unstably, as they are)")))
            continue
        settle = flow.time_to(SETTLED)
        if not math.isfinite(settle):
            continue
        moved = flow.moved(flow.duration) / flow.q[-1]
        c = track.conductance
        if moved < SETTLED_WARN:
            out.append(warn(track, "conductance", (
                f"the valve closes at frame {track.last} when the flow has moved {moved:.0%} of the gas "
                f"it moves until the pressures are equal (expected a conductance of about "
                f"{c * settle / flow.duration:.3g}, which settles it by then, or a later last frame)")))
        elif settle * fps < FAST_FRAMES:
            out.append(warn(track, "conductance", (
                f"the flow is over within {FAST_FRAMES} frames of the valve opening at frame {track.first}: "
                f"the balloons jump to their shared state (expected a conductance of about "
                f"{c * settle / (0.8 * flow.duration):.3g}, which settles it near frame "
                f"{track.first + round(0.8 * (track.last - track.first))})")))
    return out


#: an inflate track after a join that starts this far (relative) from the join's end volume jumps
JUMP_TOL = 0.01


def after_join(lint) -> list:
    """Inflate tracks that start, after a join, from another volume than the one the join
    left (the balloon jumps), and joined balloons that burst by their stretch while the valve
    is open (the flow out of a burst balloon is not modelled: the other goes on as if joined)."""
    board = lint.storyboard
    out = []
    for track in board.timeline:
        if not isinstance(track, JoinTrack):
            continue
        for balloon_id in track.balloons:
            balloon = board.balloon(balloon_id)
            if balloon.burst_stretch is not None:
                burst = lint.builder.burst(balloon)
                if burst is not None and track.first <= burst.frame <= track.last:
                    out.append(warn(track, "frames", (
                        f"balloon '{balloon_id}' {burst.describe(balloon.burst_stretch)}, while the valve "
                        f"is open: the flow out of a burst balloon is not modelled, balloon "
                        f"'{track.balloons[1 - track.balloons.index(balloon_id)]}' goes on as if joined "
                        f"(expected the join to end before frame {burst.frame})")))
            later = [t for t in board.tracks_for(balloon_id) if t.first > track.last]
            following = min(later, key=lambda t: t.first, default=None)
            if not isinstance(following, InflateTrack):
                continue
            left = lint.builder.gas_volume(balloon, track.last)
            start = following.volume[0]
            if abs(start - left) > JUMP_TOL * left:
                out.append(warn(following, "volume", (
                    f"the inflate track starts from volume {fmt(start)}, but the join (frames "
                    f"{track.first}-{track.last}) leaves balloon '{balloon_id}' at {left:.4g} times its "
                    f"rest volume: it jumps at frame {following.first} (expected volume: [{left:.4g}, …])")))
    return out


#: a new join's conductance until the user sets one (`povballoon check` says when the flow
#: settles too soon or not at all)
CONDUCTANCE = 50.0


def starter(storyboard, balloon) -> dict | None:
    """A new join (the editor's "+ track") joins ``balloon`` to the next other membrane balloon
    (None: there is none)."""
    partner = next((b.id for b in storyboard.balloons if b.physics is not None and b.id != balloon.id), None)
    return None if partner is None else {"balloons": [balloon.id, partner], "conductance": CONDUCTANCE}


JOIN = Action("join", JoinTrack, JoinKeys, colour="#ffcc80", physics=True, lint=(join_flow_timing, after_join),
              starter=starter)
