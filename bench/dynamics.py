"""Dynamics benchmark (``make bench``): the CPU one frame of ``scene.dynamics`` takes to
integrate, beside POV-Ray's CPU for rendering that frame, and the substeps and Newton
iterations per frame (physics/step.py: TR-BDF2, two Newton solves per substep): 'Newton' those
of the substeps kept, 'tried' every iteration done, those of substeps refused and retried
smaller too; 'steps tried' the substeps tried, kept or refused; 'factorised' the matrices
factorised (a chord step none), 'halvings' the line search's, 'CCD cuts' the Newton steps
continuous collision detection cut short.  Counts do not blur with the machine's load; CPU does.

Storyboards: specs/drop.yaml (one balloon, falling onto the floor: contact from about frame
24 on) and specs/helium.yaml (a string), at their own mesh and picture resolution.  Frames
are integrated in order from the start, one process, one BLAS thread, as a render does.
Target: the integration's CPU per frame with contact at most 2x POV-Ray's for that frame.
Measured (2026-12-18 11:15-11:17, load 3.6-4.2, specs/drop.yaml --frames 30, the floor a plane):
frames 26-27 1.77-1.84 CPU s a frame, 6.5 substeps kept of 7.0 tried, 105.5 Newton iterations
tried, 87 factorised; 3.95-4.20 times POV-Ray's 0.44-0.45 s measured in the same runs
(docs/dynamics.md 'Cost').
Usage: python bench/dynamics.py [SPEC ...] [--frames N]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.pipeline import render_settings                               # noqa: E402
from povballoon.render.povray import render_frame                              # noqa: E402
from povballoon.scene.build import FrameBuilder                                # noqa: E402
from povballoon.storyboard import load                                         # noqa: E402

TARGET_RATIO = 2.0


@dataclasses.dataclass(frozen=True)
class Row:
    """One frame integrated: its CPU, whether a skin touched something, the kept substeps and
    their Newton iterations (the state's counts), and every piece of work done (physics/step.py
    ``Work``: refused substeps' too)."""

    frame: int
    cpu: float
    contact: bool
    substeps: int
    newton: int
    work: object


#: the table's columns: (heading, width, decimals); their values per frame, :func:`_columns`
COLUMNS = (("frames", 7, 0), ("CPU s/frame", 13, 3), ("max CPU", 9, 3), ("substeps", 10, 2), ("Newton", 8, 1),
           ("tried", 7, 1), ("steps tried", 13, 2), ("factorised", 12, 1), ("halvings", 10, 1),
           ("CCD cuts", 10, 1))


def _columns():
    def mean(get):
        return lambda rs: sum(get(r) for r in rs) / len(rs)
    return (len, mean(lambda r: r.cpu), lambda rs: max(r.cpu for r in rs), mean(lambda r: r.substeps),
            mean(lambda r: r.newton), mean(lambda r: r.work.iterations), mean(lambda r: r.work.substeps),
            mean(lambda r: r.work.factorisations), mean(lambda r: r.work.halvings), mean(lambda r: r.work.ccd_cuts))


def povray_cpu(board, frames: list[int], folder: Path) -> float:
    """Mean POV-Ray CPU (parse + trace, final quality, one thread) per frame."""
    from povballoon.pipeline import compile_frames

    povs = compile_frames(board, folder, frames)
    settings = dataclasses.replace(render_settings(board, "final"), threads=1)
    stats = [render_frame(p, p.with_suffix(".png"), settings, f) for p, f in zip(povs, frames)]
    return sum(s.parse_cpu + s.trace_cpu for s in stats) / len(stats)


def bench(spec: Path, frames: int, folder: Path) -> dict:
    board = load(spec)
    frames = min(frames, board.output.frames)
    builder = FrameBuilder(board)
    system = builder.motion_system()
    d = system.dynamics
    rows = []
    clock = time.process_time
    previous = builder.motion_at(1).state
    for f in range(2, frames + 1):
        t0, work = clock(), d.work.copy()
        state = builder.motion_at(f).state
        cpu = clock() - t0
        # a frame with contact: a skin within d_hat of something at its start or its end (its
        # end alone misses the frame a bounce leaves the floor in)
        contact = d.contact.active(previous.x) > 0 or d.contact.active(state.x) > 0
        rows.append(Row(f, cpu, contact, state.substeps - previous.substeps, state.newton - previous.newton,
                        d.work.since(work)))
        previous = state
    touching = [r for r in rows if r.contact] or rows
    sample = [touching[len(touching) // 2].frame]
    pov = povray_cpu(board, sample, folder / spec.stem)
    balloons = [b for b in board.balloons if b.physics is not None]
    print(f"\n{spec.name}: {len(balloons)} balloon(s), {d.n} vertices, {len(d.faces)} triangles, "
          f"{board.output.width} x {board.output.height} px, frames 2-{frames}")
    print("  " + " " * 16 + "".join(f"{name:>{width}s}" for name, width, _ in COLUMNS))
    for label, rs in (("all", rows), ("with contact", [r for r in rows if r.contact]),
                      ("without contact", [r for r in rows if not r.contact])):
        if rs:
            print(f"  {label:16s}" + "".join(f"{value(rs):{width}.{digits}f}" for (_, width, digits), value
                                              in zip(COLUMNS, _columns())))
    print("  (per frame; substeps/Newton: the kept substeps' only; tried ... CCD cuts: every substep tried, "
          "refused ones too)")
    for r in touching if touching is not rows else []:
        w = r.work
        print(f"  frame {r.frame}: {r.cpu:.3f} CPU s, {r.substeps} substeps kept of {w.substeps} tried, "
              f"{w.iterations} Newton, {w.factorisations} factorised, {w.halvings} halvings, {w.ccd_cuts} CCD cuts")
    ratio = sum(r.cpu for r in touching) / len(touching) / pov
    which = "with contact" if touching is not rows else "no frame has contact: all frames"
    print(f"  POV-Ray CPU for frame {sample[0]}: {pov:.3f} s;  dynamics / POV-Ray ({which}): {ratio:.2f}  "
          f"{'ok' if ratio <= TARGET_RATIO else 'SLOW'} (target <= {TARGET_RATIO:g})")
    return {"ratio": ratio}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="*", type=Path,
                        default=[ROOT / "specs" / "drop.yaml", ROOT / "specs" / "helium.yaml"])
    parser.add_argument("--frames", type=int, default=72)
    args = parser.parse_args(argv)
    print("dynamics: CPU per frame of integration beside POV-Ray's for the same frame")
    with tempfile.TemporaryDirectory() as folder:
        for spec in args.specs:
            bench(spec, args.frames, Path(folder))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
