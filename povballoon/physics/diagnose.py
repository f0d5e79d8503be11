"""Why a membrane cannot do what a storyboard asks: causes found before or after a solve fails.

Pure functions of the membrane and its states; ``balloon.py`` and ``join.py`` call them and
raise a :class:`~povballoon.errors.SolveError` located at the track that asked (its
``volume`` or ``depth``), so ``check`` and ``render`` stop with ``FILE:LINE:COL: key.path: ...``
(exit 2) instead of a generic "Newton did not converge".

The causes told apart:

- **A Gent skin at its lock.**  Gent's energy is finite only while I1 - 3 < Jm, so a skin
  stretched equally both ways stops at the stretch l* with 2 l*^2 + l*^-4 - 3 = Jm, its area at
  J* = l*^2 times the rest area.  No skin of area A encloses more than A^(3/2) / (6 sqrt(pi))
  (the isoperimetric inequality), so ``gent_volume_bound`` is a hard ceiling, computed before
  anything is solved.  Below it the balloon may still lock sooner (its least stretched parts
  cannot take up the slack of the most stretched); near the lock the pressure grows like 1/s
  as s = 1 - (I1 - 3)/Jm -> 0 while the volume approaches its limit linearly in s, so
  V ~ V_max - a / p, and two solved states near it give V_max (``gent_reachable``).
- **A finger through the skin.**  A press deeper than the balloon is wide along the press
  line (one finger), or two fingers pressing in from both sides that would meet inside, asks
  the skin to pass through the rubber (``finger_through``).
- **Resolution.**  Where a solve stalls with nothing else to blame, the force it leaves is
  largest somewhere on the skin; if the mesh is coarser there than the skin's curvature (a
  ring of few segments around a thin neck, long thin triangles), that is where to refine
  (``where_on_skin``, ``coarse_there``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .laws import Law
from .membrane import Membrane

#: a skin whose largest (I1 - 3)/Jm passed this share is at its Gent lock
LOCK_SHARE = 0.9
#: a mesh is coarse where a ring has fewer segments than this per radian of the section's turn,
#: or where a rest triangle is this many times longer than it is wide
SEGMENTS_PER_RADIAN = 1.5
ASPECT_LIMIT = 8.0


def gent_lock_stretch(jm: float) -> float:
    """The equibiaxial stretch l* at which a Gent skin locks: 2 l^2 + l^-4 - 3 = jm."""
    from scipy.optimize import brentq

    return float(brentq(lambda l: 2.0 * l * l + l ** -4 - 3.0 - jm, 1.0, 1.0 + 10.0 * (1.0 + jm),
                        xtol=1e-15, rtol=4.0 * np.finfo(float).eps))


def gent_volume_bound(membrane: Membrane) -> float | None:
    """The most any state of this Gent membrane can enclose (storyboard volume units): its
    largest area J* A0 (module docstring) in the isoperimetric inequality; None if not Gent."""
    law = membrane.law
    if law.model != "gent":
        return None
    area = gent_lock_stretch(law.jm) ** 2 * float(np.sum(membrane.rest_area))
    return area ** 1.5 / (6.0 * math.sqrt(math.pi))


def lock_share(membrane: Membrane, x: np.ndarray) -> float:
    """The largest (I1 - 3)/Jm of any element at x (0 for a law without a lock)."""
    if membrane.law.model != "gent":
        return 0.0
    i1 = membrane.stretch_invariant(x) if membrane.relaxed else _i1(membrane, x)
    return float(np.max(i1 - 3.0) / membrane.law.jm)


def _i1(membrane: Membrane, x: np.ndarray) -> np.ndarray:
    t, d = membrane.invariants(x)
    return t + 1.0 / np.maximum(d, 1e-300)


def gent_reachable(points: list[tuple[float, float]]) -> float | None:
    """V_max from solved (volume, pressure) pairs near the lock, V ~ V_max - a/p through the
    two with the highest pressures (None if they do not rise)."""
    points = sorted(points, key=lambda vp: vp[1])[-2:]
    if len(points) < 2:
        return None
    (v1, p1), (v2, p2) = points
    if not (p2 > p1 > 0.0 and v2 > v1):
        return None
    return (v2 * p2 - v1 * p1) / (p2 - p1)


def gent_cause(law: Law, ratio_asked: float, reachable_ratio: float | None, bound_ratio: float | None) -> str:
    """The message of a Gent lock: what was asked, what the skin holds at most."""
    most = reachable_ratio if reachable_ratio is not None else bound_ratio
    held = f"; it holds at most about {most:.3g} times its rest volume" if most is not None else ""
    return (f"a Gent skin (jm: {law.jm:g}) locks before it holds {ratio_asked:.4g} times its rest volume"
            f"{held} (a larger jm lets it stretch further, or ask for less gas)")


def finger_through(skin: np.ndarray, fingers, touching) -> str | None:
    """Why fingers at ``fingers`` (paired with where they just touch the skin, ``touching``)
    would have to pass through the skin ``skin`` ((n, 3) vertices), or None.

    One finger: pressed deeper than the skin is wide along its line; several: two of them
    closer than their radii (they would meet inside)."""
    for i, (f, t) in enumerate(zip(fingers, touching)):
        push = f.centre - t.centre
        depth = float(np.linalg.norm(push))
        if depth == 0.0:
            continue
        along = push / depth
        # the skin's extent along the press line: vertices within a finger's radius of the line
        # through the first touch point
        rel = skin - (t.centre + t.radius * along)
        s = rel @ along
        near = np.linalg.norm(rel - np.outer(s, along), axis=1) < max(0.25 * t.radius, 1e-12)
        if near.any():
            width = float(np.max(s[near]) - min(0.0, float(np.min(s[near]))))
            if depth >= width:
                return (f"the finger would pass through the skin: pressed {depth:.3g} deep where the "
                        f"balloon is {width:.3g} wide along its line")
        for j in range(i + 1, len(fingers)):
            gap = float(np.linalg.norm(fingers[j].centre - f.centre)) - f.radius - fingers[j].radius
            if gap < 0.0:
                return (f"the fingers would meet inside the balloon: pressed so deep that they overlap "
                        f"by {-gap:.3g} (a shallower press, or one finger)")
    return None


def where_on_skin(n_rings: int, n_around: int, vertex: int) -> tuple[float, float]:
    """(u, v) of a vertex of the ring grid (u around from the first point, v along from the base)."""
    if vertex == 0:
        return 0.0, 0.0
    if vertex == 1 + n_rings * n_around:
        return 0.0, 1.0
    ring, k = divmod(vertex - 1, n_around)
    return k / n_around, (ring + 1) / (n_rings + 1)


def coarse_there(membrane: Membrane, vertex: int) -> str | None:
    """Why the mesh is too coarse around ``vertex``, or None: its triangles long and thin, or
    the skin turning by more than 1/SEGMENTS_PER_RADIAN radians between neighbours."""
    faces = np.flatnonzero(np.any(membrane.faces == vertex, axis=1))
    if not len(faces):
        return None
    corners = membrane.rest[membrane.faces[faces]]
    edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)
    aspect = float(np.max(edges.max(axis=1) ** 2 / (2.0 * membrane.rest_area[faces])))
    if aspect > ASPECT_LIMIT:
        return f"its rest triangles there are {aspect:.0f} times longer than wide"
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    turn = float(np.max(np.arccos(np.clip(normals @ normals.T, -1.0, 1.0))))
    if turn > 1.0 / SEGMENTS_PER_RADIAN:
        return f"the skin turns by {math.degrees(turn):.0f} degrees between neighbouring triangles there"
    return None


@dataclass(frozen=True)
class Rehearsal:
    """What solving a storyboard's membranes ahead of its frames found (``rehearse``).

    solved:  {balloon id: the last frame solved}, every physics balloon
    wanted:  the last frame asked for
    stopped: True when the time budget ran out before every frame was solved
    seconds: CPU seconds spent
    """

    solved: dict[str, int]
    wanted: int
    stopped: bool
    seconds: float

    def note(self) -> str | None:
        """A line for ``check`` when not every frame was solved, else None."""
        if not self.stopped:
            return None
        short = ", ".join(f"'{b}' through frame {f}" for b, f in self.solved.items() if f < self.wanted)
        return (f"membranes solved for {self.seconds:.0f} s: {short} of {self.wanted} "
                f"(the frames after were not tried; `check --full` solves them all, as render will)")


def rehearse(balloons: list[str], state_at: Callable[[str, int], object], frames: list[int],
             budget: float | None = None) -> Rehearsal:
    """Solve every physics balloon's frames up to the last of ``frames``, in order, as a render
    would (``state_at(id, f)`` is the frame builder's membrane state): a frame the membrane
    cannot reach raises its located SolveError here, before anything is written.  Frames
    alternate between the balloons, so a budget (CPU seconds) spreads over all of them."""
    start = time.process_time()
    last = max(frames, default=0)
    solved = {b: 0 for b in balloons}
    for f in range(1, last + 1):
        for b in balloons:
            if budget is not None and time.process_time() - start > budget:
                return Rehearsal(solved, last, True, time.process_time() - start)
            state_at(b, f)
            solved[b] = f
    return Rehearsal(solved, last, False, time.process_time() - start)
