"""``povballoon design TARGET.yaml --balloon ID --ratio R -o DESIGNED.yaml`` (docs/design.md).

Reads the target storyboard, designs the rest keyframes of one physics balloon
(``inverse.py``), writes them into a copy of the target's text (``write.py``),
and checks the result the way a render would make it: the written storyboard
is loaded again and its balloon inflated frame by frame along its inflate
track (``physics/balloon.py``, the renderer's own path), and its last frame is
measured against the target's swept skin.  Only a design within the tolerance
is written (atomically); otherwise the error names the target keyframe nearest
the largest miss, how close the design came, and nothing is written.
"""

from __future__ import annotations

import difflib
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..atomic import write_atomic
from ..errors import Diagnostic, SolveError, StoryboardError, UsageError
from ..geometry.sweep import sweep
from ..storyboard import load
from ..storyboard.load import loads
from ..storyboard.model import Balloon, Storyboard
from .inverse import Design, design
from .optimise import MAX_ITERATIONS, Progress
from .shape import section_coordinates
from .target import MeshSurface
from .write import designed_text

#: a design is written when its last frame is this close to the target: RMS and largest
#: distance (both ways), as shares of the target's bounding-box diagonal
ACCEPT_RMS, ACCEPT_MAX = 0.01, 0.03


@dataclass(frozen=True)
class Match:
    """How the designed balloon's last frame matches the target (shares of the diagonal)."""

    rms: float
    max: float
    worst: np.ndarray          # (3,) the target point missed most (world)
    worst_vertex: int          # its vertex in the target skin


def compare(inflated: np.ndarray, faces: np.ndarray, target: MeshSurface) -> Match:
    """RMS and largest distance between an inflated skin and the target, both ways
    (area-weighted by the target's vertex areas)."""
    forward = target.closest(inflated)
    backward = MeshSurface(inflated, faces).closest(target.vertices)
    w = target.vertex_area / target.vertex_area.sum()
    rms = np.sqrt(0.5 * (np.dot(w, forward.distance ** 2) + np.dot(w, backward.distance ** 2)))
    # where it misses most, as a point of the target: a target vertex far from the skin, or
    # the target point nearest to a skin vertex far from the target
    j, i = int(np.argmax(backward.distance)), int(np.argmax(forward.distance))
    if backward.distance[j] >= forward.distance[i]:
        worst, vertex = target.vertices[j], j
    else:
        worst = forward.points[i]
        vertex = int(target.faces[forward.faces[i], np.argmax(forward.weights[i])])
    d = target.diagonal
    return Match(float(rms / d), float(max(forward.distance.max(), backward.distance.max()) / d), worst, vertex)


def last_frame(storyboard: Storyboard, balloon: Balloon) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3), faces (m, 3)): the balloon's membrane at the storyboard's last
    frame, solved frame by frame along its tracks exactly as the renderer solves it."""
    from ..scene.build import FrameBuilder

    builder = FrameBuilder(storyboard)
    state = builder.equilibrium(balloon, storyboard.output.frames)
    return state.x, builder.physics(balloon).membrane.faces


def _nearest_keyframe(target: Balloon, vertex: int) -> int:
    """The target keyframe nearest (along the axis) to one of its skin's vertices."""
    s = section_coordinates(target, sweep(target))[vertex, 2]
    ats = np.array([kf.at for kf in target.keyframes])
    return int(np.argmin(np.abs(ats - s)))


def _unreachable(target: Balloon, ratio: float, match: Match) -> StoryboardError:
    """The located refusal: at the target keyframe nearest the largest miss, how close it came."""
    kf = target.keyframes[_nearest_keyframe(target, match.worst_vertex)]
    where = ", ".join(f"{c:.3g}" for c in match.worst)
    return StoryboardError([Diagnostic(
        kf.loc, kf.path,
        f"cannot be reached at --ratio {ratio:g}: the closest design found inflates to within RMS "
        f"{100 * match.rms:.2f}% and at most {100 * match.max:.2f}% of the target's size (expected at most "
        f"{100 * ACCEPT_RMS:g}% and {100 * ACCEPT_MAX:g}%); it misses most near this keyframe, at ({where}): "
        "a membrane under pressure cannot hold a flat face or a sharp corner, nor a waist deeper than "
        "its rubber can pull in; round the shape there or try another --ratio")])


def run(target_path: str, balloon_id: str, ratio: float, output: Path, max_iterations: int = MAX_ITERATIONS,
        report: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True)) -> Match:
    """Design ``balloon_id`` of ``target_path`` for ``ratio`` and write ``output``; the
    progress lines go to ``report``.  Raises StoryboardError (located) when the target
    cannot be reached, or is not a physics balloon."""
    storyboard = load(target_path)
    ids = [b.id for b in storyboard.balloons]
    if balloon_id not in ids:
        close = difflib.get_close_matches(balloon_id, ids, n=1)
        hint = f"did you mean '{close[0]}'?" if close else "expected one of: " + ", ".join(ids)
        raise UsageError(f"--balloon: no balloon '{balloon_id}' ({hint})")
    index = ids.index(balloon_id)
    target = storyboard.balloons[index]
    if target.physics is None:
        raise StoryboardError.at(target.loc, target.path, f"balloon '{balloon_id}' has no physics: "
                                 "design needs the rubber it designs for (expected physics: {model: ..., "
                                 "shear_modulus: ..., thickness: ...})")
    progress = Progress(report)
    try:
        result: Design = design(target, ratio, progress, budget=max_iterations, frames=storyboard.output.frames)
    except SolveError as err:
        raise StoryboardError.at(target.loc, target.path, f"balloon '{balloon_id}' could not be designed: its "
                                 f"membrane would not blow up to --ratio {ratio:g} ({err}); a dent or a fold "
                                 "in the drawn shape, or a ratio past what the rubber holds, are the usual "
                                 "causes") from None
    surface = result.target
    found = compare(result.fit.state.x, result.fit.physics.membrane.faces, surface)
    if found.rms > ACCEPT_RMS or found.max > ACCEPT_MAX:     # hopeless: no need to check it as a render
        raise _unreachable(target, ratio, found)
    text = Path(target_path).read_text(encoding="utf-8-sig")
    command = " ".join(shlex.quote(str(a)) for a in (target_path, "--balloon", balloon_id, "--ratio",
                                                      f"{ratio:g}", "-o", output))
    header = [f"Designed by `povballoon design {command}`:",
              f"balloon '{balloon_id}' rests as the keyframes below and, blown to {ratio:g} times its rest "
              f"volume over all {storyboard.output.frames} frames,",
              f"comes out as {Path(target_path).name} draws it."]
    draft = designed_text(text, storyboard, index, result.balloon.keyframes, ratio, header)
    designed = loads(draft, str(output), base=Path(target_path).resolve().parent)
    progress("design: checking the last frame the way a render solves it")
    try:
        x, faces = last_frame(designed, designed.balloons[index])
    except SolveError as err:
        raise StoryboardError.at(target.loc, target.path, f"the designed balloon's inflation failed ({err}); "
                                 "try a smaller --ratio") from None
    match = compare(x, faces, surface)
    progress(f"design: last frame RMS {100 * match.rms:.2f}%, max {100 * match.max:.2f}% of the target's size")
    if match.rms > ACCEPT_RMS or match.max > ACCEPT_MAX:
        raise _unreachable(target, ratio, match)
    header[-1] = (f"comes out as {Path(target_path).name} draws it (RMS {100 * match.rms:.2f}%, "
                  f"max {100 * match.max:.2f}% of its size).")
    draft = designed_text(text, storyboard, index, result.balloon.keyframes, ratio, header)
    write_atomic(output, draft.encode("utf-8"))
    return match
