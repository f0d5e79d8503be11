"""Dynamics benchmark (``make bench``): the CPU one frame of ``scene.dynamics`` takes to
integrate, beside POV-Ray's CPU for rendering frames of the same storyboard, and the substeps and
Newton iterations per frame (physics/step.py: TR-BDF2, two Newton solves per substep): 'Newton'
those of the substeps kept, 'tried' every iteration done, those of substeps refused and retried
smaller too; 'steps tried' the substeps tried, kept or refused; 'factorised' the matrices
factorised (a chord step none), 'halvings' the line search's, 'CCD cuts' the Newton steps
continuous collision detection cut short.  Counts do not blur with the machine's load; CPU does.

Storyboards (frames 2-72 by default, at their own mesh and picture resolution): specs/drop.yaml
(one balloon falling onto the floor: the impact at frame 26, landing again at 38, 47 and 52,
resting from ~60; its frames 73-96, resting, would dilute the contact frames' mean further),
specs/helium.yaml (a string: no contact) and specs/crowd.yaml (six balloons falling into a box and
piling up, the contact-heavy one: all its 60 frames, 3 min 15 s wall, 173 CPU s at load 0.1-2.2,
so no shorter window; the three 4-4.5 min).  Frames are integrated in order from the start, one
process, one BLAS thread, as a render does.

Target (issue 19): the integration's CPU per frame with contact at most 2x POV-Ray's.  A run's
frames with contact are uneven (drop.yaml's impact 2.5 CPU s, its resting frames 0.07), so no
one number tells it: per storyboard the bench prints the frames with contact's mean (the target's
figure, 'ok'/'SLOW'), their median and the dearest frame (for drop.yaml and crowd.yaml an
impact), and the whole run's CPU a frame; POV-Ray's CPU is timed on up to four of the
storyboard's frames at its own final settings, one thread (the first with contact, the dearest,
the middle one with contact and the middle one without), and every ratio is against their mean.
Measured (2026-12-18 15:25-15:29, main eb0224b, nice 5, load 1.5-2.4; the ratios, CPU s in
docs/dynamics.md 'Cost'):

  storyboard   frames with contact: mean (target <= 2)  median  dearest      whole run
  drop.yaml    37 of 71             1.22 ok             0.92    4.70 (f26)   0.95
  helium.yaml  none                 0.84 (all frames)   0.53    6.33 (f2)    0.84
  crowd.yaml   50 of 59             1.95 ok             1.30    11.10 (f13)  1.86

(main 618d51e, 13:50, before the session's cheaper iteration and friction Hessian: drop 1.06,
helium 0.82, crowd 2.10 SLOW.)

Usage: python bench/dynamics.py [SPEC ...] [--frames N]   (frames 2-N of each, at most its own)
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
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


def povray_cpus(board, frames, folder: Path, builder=None) -> dict[int, float]:
    """POV-Ray's CPU (parse + trace, the storyboard's own final quality and size, one thread)
    for each of ``frames``, by frame; ``builder``: the storyboard's, if its states are at hand."""
    from povballoon.pipeline import compile_frames

    frames = list(frames)
    povs = compile_frames(board, folder, frames, builder)
    settings = dataclasses.replace(render_settings(board, "final"), threads=1)
    stats = [render_frame(p, p.with_suffix(".png"), settings, f) for p, f in zip(povs, frames)]
    return {f: s.parse_cpu + s.trace_cpu for f, s in zip(frames, stats)}


def povray_cpu(board, frames: list[int], folder: Path) -> float:
    """Mean POV-Ray CPU per frame of ``frames`` (bench/solver.py's figure)."""
    cpus = povray_cpus(board, frames, folder)
    return sum(cpus.values()) / len(cpus)


def integrate(builder, frames: int) -> list[Row]:
    """Frames 2..``frames`` integrated in order, one :class:`Row` each."""
    d = builder.motion_system().dynamics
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
    return rows


def dearest(rows: list[Row]) -> Row:
    return max(rows, key=lambda r: r.cpu)


def samples(rows: list[Row], touching: list[Row]) -> dict[int, str]:
    """The frames POV-Ray is timed on, each with why: the first frame with contact, the dearest one,
    the middle one with contact, and the middle one without (where no frame has contact: the
    first, the dearest and the middle frame)."""
    kind = " with contact" if touching is not rows else ""
    apart = [r for r in rows if not r.contact] if kind else []
    picks = ((f"first{kind}", touching[0]), ("dearest", dearest(touching)),
             (f"middle{kind}", touching[len(touching) // 2]),
             ("without contact", apart[len(apart) // 2] if apart else None))
    out: dict[int, str] = {}
    for why, r in picks:
        if r is not None:
            out[r.frame] = f"{out[r.frame]}, {why}" if r.frame in out else why
    return dict(sorted(out.items()))


def print_table(rows: list[Row]) -> None:
    print("  " + " " * 16 + "".join(f"{name:>{width}s}" for name, width, _ in COLUMNS))
    for label, rs in (("all", rows), ("with contact", [r for r in rows if r.contact]),
                      ("without contact", [r for r in rows if not r.contact])):
        if rs:
            print(f"  {label:16s}" + "".join(f"{value(rs):{width}.{digits}f}" for (_, width, digits), value
                                              in zip(COLUMNS, _columns())))
    print("  (per frame; substeps/Newton: the kept substeps' only; tried ... CCD cuts: every substep tried, "
          "refused ones too)")


def print_frames(touching: list[Row]) -> None:
    for r in touching:
        w = r.work
        print(f"  frame {r.frame}: {r.cpu:.3f} CPU s, {r.substeps} substeps kept of {w.substeps} tried, "
              f"{w.iterations} Newton, {w.factorisations} factorised, {w.halvings} halvings, {w.ccd_cuts} CCD cuts")


def summary(rows: list[Row], touching: list[Row], pov: dict[int, float], why: dict[int, str]) -> dict:
    """Print the figures, each against POV-Ray's mean CPU over the sampled frames; return the ratios."""
    mean_pov = sum(pov.values()) / len(pov)
    mean, median = (sum(r.cpu for r in touching) / len(touching), statistics.median(r.cpu for r in touching))
    worst, whole, run_worst = dearest(touching), sum(r.cpu for r in rows) / len(rows), dearest(rows)
    ratio = {"mean": mean / mean_pov, "median": median / mean_pov, "worst": worst.cpu / mean_pov,
             "all": whole / mean_pov}
    label = "frames with contact" if touching is not rows else "all frames (none has contact)"
    print("  POV-Ray CPU: " + ", ".join(f"frame {f} ({why[f]}) {s:.3f} s" for f, s in pov.items())
          + f"; their mean {mean_pov:.3f} s is every ratio's denominator")
    print(f"  {label} ({len(touching)} of {len(rows)}): mean {mean:.3f} CPU s a frame, median {median:.3f}, "
          f"the dearest frame {worst.frame} {worst.cpu:.3f}")
    print(f"  the whole run (frames 2-{rows[-1].frame}): {whole:.3f} CPU s a frame, {ratio['all']:.2f} x POV-Ray's; "
          f"its dearest frame {run_worst.frame} {run_worst.cpu:.3f}")
    print(f"  dynamics / POV-Ray, {label}: mean {ratio['mean']:.2f}  "
          f"{'ok' if ratio['mean'] <= TARGET_RATIO else 'SLOW'} (the target's figure: <= {TARGET_RATIO:g});  "
          f"median {ratio['median']:.2f};  the dearest frame, {worst.frame}: {ratio['worst']:.2f} (not the target's)")
    return ratio


def bench(spec: Path, frames: int, folder: Path) -> dict:
    board = load(spec)
    frames = min(frames, board.output.frames)
    builder = FrameBuilder(board)
    d = builder.motion_system().dynamics
    rows = integrate(builder, frames)
    touching = [r for r in rows if r.contact] or rows
    why = samples(rows, touching)
    pov = povray_cpus(board, why, folder / spec.stem, builder)
    balloons = [b for b in board.balloons if b.physics is not None]
    print(f"\n{spec.name}: {len(balloons)} balloon(s), {d.n} vertices, {len(d.faces)} triangles, "
          f"{board.output.width} x {board.output.height} px, frames 2-{frames}")
    print_table(rows)
    print_frames(touching if touching is not rows else [])
    return summary(rows, touching, pov, why)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("specs", nargs="*", type=Path,
                        default=[ROOT / "specs" / name for name in ("drop.yaml", "helium.yaml", "crowd.yaml")])
    parser.add_argument("--frames", type=int, default=72)
    args = parser.parse_args(argv)
    print("dynamics: CPU per frame of integration beside POV-Ray's for frames of the same storyboard")
    with tempfile.TemporaryDirectory() as folder:
        for spec in args.specs:
            bench(spec, args.frames, Path(folder))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
