import math

import pytest

from povballoon.storyboard.model import (
    Balloon, BurstTrack, FillTrack, Indenter, Keyframe, PuffTrack, SquashTrack, Storyboard, TwistTrack,
)
from povballoon.storyboard.timeline import LAWS, balloon_state, progress

import numpy as np


def _storyboard(*tracks):
    pts = np.array([[1.0, 0], [0, 1], [-1, 0], [0, -1]])
    kf = (Keyframe(at=0.0, points=pts, moduli=np.ones(4)), Keyframe(at=1.0, points=None, moduli=np.ones(1), pole=True))
    return Storyboard(source=None, balloons=(Balloon(id="b", keyframes=kf),), timeline=tuple(tracks))


@pytest.mark.parametrize("law, expected", [
    ("linear", lambda f: f),
    ("acceleration", lambda f: 1 - math.cos(math.pi * f / 2)),
    ("deceleration", lambda f: math.sin(math.pi * f / 2)),
])
def test_laws_match_thesis_formulas(law, expected):
    for fract in np.linspace(0, 1, 11):
        assert LAWS[law](fract) == pytest.approx(expected(fract), abs=1e-15)
    assert LAWS[law](0.0) == pytest.approx(0.0, abs=1e-15) and LAWS[law](1.0) == pytest.approx(1.0)


def test_progress_holds_before_and_after():
    t = PuffTrack(balloon="b", first=10, last=20, law="linear")
    assert [progress(t, f) for f in (1, 10, 15, 20, 30)] == [0.0, 0.0, 0.5, 1.0, 1.0]
    one = BurstTrack(balloon="b", first=5, last=5)
    assert [progress(one, f) for f in (4, 5, 6)] == [0.0, 1.0, 1.0]


def test_state_defaults_without_tracks():
    s = balloon_state(_storyboard(), "b", 7)
    assert (s.fill, s.pressure, s.twist, s.squeeze, s.burst_at) == (1.0, 0.0, 0.0, None, None)


def test_puff_pressure_follows_law_and_holds():
    sb = _storyboard(PuffTrack(balloon="b", first=3, last=7, law="deceleration", pressure=(0.2, 0.8)))
    assert balloon_state(sb, "b", 1).pressure == pytest.approx(0.2)
    assert balloon_state(sb, "b", 5).pressure == pytest.approx(0.2 + 0.6 * math.sin(math.pi / 4))
    assert balloon_state(sb, "b", 99).pressure == pytest.approx(0.8)


def test_fill_starts_limp_and_later_tracks_take_over():
    sb = _storyboard(FillTrack(balloon="b", first=1, last=4),
                     TwistTrack(balloon="b", first=2, last=4, angle=(0, 90)),
                     TwistTrack(balloon="b", first=6, last=8, angle=(90, 0)))
    assert balloon_state(sb, "b", 1).fill == 0.0
    assert balloon_state(sb, "b", 4).fill == 1.0
    assert [balloon_state(sb, "b", f).twist for f in (1, 3, 5, 7, 9)] == [0, 45, 90, 45, 0]


def test_squash_and_burst_state():
    ind = Indenter(radius=0.3, direction=(1, 0, 0), at=0.5)
    sb = _storyboard(SquashTrack(balloon="b", first=2, last=6, indenter=ind, depth=(0.0, 0.4)),
                     BurstTrack(balloon="b", first=9, last=9))
    s = balloon_state(sb, "b", 4)
    assert s.squeeze.depth == pytest.approx(0.2) and s.squeeze.indenter is ind and s.squeeze.mirror
    assert s.burst_at == 9
