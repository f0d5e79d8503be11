"""Dynamics benchmark (``make bench``): the CPU one frame of ``scene.dynamics`` takes to
integrate, beside POV-Ray's CPU for rendering that frame, and the substeps and Newton
iterations per frame (physics/step.py: TR-BDF2, two Newton solves per substep): 'Newton' those
of the substeps kept, 'tried' every iteration done, those of substeps refused and retried
smaller too.

Storyboards: specs/drop.yaml (one balloon, falling onto the floor: contact from about frame
24 on) and specs/helium.yaml (a string), at their own mesh and picture resolution.  Frames
are integrated in order from the start, one process, one BLAS thread, as a render does.
Target: the integration's CPU per frame with contact at most 2x POV-Ray's for that frame.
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
        t0, work = clock(), d.iterations
        state = builder.motion_at(f).state
        cpu = clock() - t0
        # a frame with contact: a skin within d_hat of something at its start or its end (its
        # end alone misses the frame a bounce leaves the floor in)
        contact = d.contact.active(previous.x) > 0 or d.contact.active(state.x) > 0
        rows.append((f, cpu, state.substeps - previous.substeps, state.newton - previous.newton, contact,
                     d.iterations - work))
        previous = state
    touching = [r for r in rows if r[4]] or rows
    sample = [touching[len(touching) // 2][0]]
    pov = povray_cpu(board, sample, folder / spec.stem)
    mean = lambda rs, k: sum(r[k] for r in rs) / len(rs)                 # noqa: E731
    balloons = [b for b in board.balloons if b.physics is not None]
    print(f"\n{spec.name}: {len(balloons)} balloon(s), {d.n} vertices, {len(d.faces)} triangles, "
          f"{board.output.width} x {board.output.height} px, frames 2-{frames}")
    print(f"  {'':18s}{'frames':>7s}{'CPU s/frame':>13s}{'substeps':>10s}{'Newton':>8s}{'tried':>7s}{'max CPU':>9s}")
    for label, rs in (("all", rows), ("with contact", [r for r in rows if r[4]]),
                      ("without contact", [r for r in rows if not r[4]])):
        if rs:
            print(f"  {label:18s}{len(rs):7d}{mean(rs, 1):13.3f}{mean(rs, 2):10.2f}{mean(rs, 3):8.1f}"
                  f"{mean(rs, 5):7.1f}{max(r[1] for r in rs):9.3f}")
    ratio = mean(touching, 1) / pov
    print(f"  POV-Ray CPU for frame {sample[0]}: {pov:.3f} s;  dynamics / POV-Ray (with contact): {ratio:.2f}  "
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
