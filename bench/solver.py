"""Issue 20's figures: what the membrane solve costs beside the render, SuperLU against CHOLMOD.

Run by ``make bench`` (after bench/run.py), or alone: ``python bench/solver.py [--quick]``.
Both linear back ends of ``povballoon/physics/linear.py`` solve the same problems in the
same process, one after the other (``superlu``: SciPy's SuperLU, the solver's reference;
``cholmod``: the sparse Cholesky of scikit-sparse, the default where it is installed), and
every figure is printed beside its target with PASS or MISS.  CPU seconds of this process
(``time.process_time``; BLAS is held to one thread by the solver), so the load of a shared
machine changes them little.

1. unpressed: specs/membrane.yaml at its default resolution (96 x 72), frames 1-16 as a
   render solves them (in order, each from the one before); the mean of frames 3-16 against
   POV-Ray's CPU per frame of the same storyboard (final quality, one thread) -- target
   <= 25%;
2. the first frame from rest (frame 2: frame 1 is at the rest volume, frame 2 the first
   the balloon leaves its stress-free shape for) -- target <= 1 s;
3. pressed: specs/membrane_squash.yaml, the pinch's first 8 pressed frames after the
   unpressed ones it starts from; the mean per pressed frame against POV-Ray's -- target
   <= 100%;
4. growth: 8 frames of specs/membrane.yaml at 96 x 72 and at 192 x 144 (4x the vertices);
   the ratio of their solve CPU, each the least of GROWTH_REPEATS interleaved runs (each
   run's own ratio printed beside it) -- target <= 4.5x.
5. parallel: two independent copies of specs/membrane.yaml's balloon, frames 1-16, solved
   as ``render`` solves them before its frames (``Workspace.rehearse``), in one process and
   in two (``scene/parallel.py``); wall seconds (the figure that parallelism changes), with
   the states of both runs compared bit for bit.

Newton iterations and sparse factorisations per frame are printed beside the seconds (the
iterations are the render mesh's; the factorisations of the first frame include those of the
coarse twin it starts from, ``physics/balloon.py``; the one at its equilibrium that the next
frame's warm start and chord steps read, ``VolumeSolver._refreshed``, is owed to the next frame
and counted in frame 3, which makes it: a render of frame 2 alone never pays it).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.physics import linear                                                  # noqa: E402
from povballoon.physics.solver import VolumeSolver                                     # noqa: E402
from povballoon.scene.build import FrameBuilder                                       # noqa: E402
from dynamics import povray_cpu                        # bench/dynamics.py, beside this file  # noqa: E402
from povballoon.render.backend import available_cores                                 # noqa: E402
from povballoon.storyboard import load, loads                                         # noqa: E402
from povballoon.workspace import Workspace                                            # noqa: E402

MEMBRANE_SPEC = ROOT / "specs" / "membrane.yaml"
PRESS_SPEC = ROOT / "specs" / "membrane_squash.yaml"
DEFAULT_RESOLUTION = "resolution: {around: 96, along: 72}"
FINE_RESOLUTION = "resolution: {around: 192, along: 144}"
TARGETS = {"unpressed": 0.25, "pressed": 1.00, "first_s": 1.0, "growth": 4.5}
#: part 4 solves each mesh's 8 frames this many times and takes the least CPU of each: the coarse
#: mesh's 1.3-1.7 s are short, and on a shared VM one run's ratio moved 4.15-4.69x between runs of
#: the same commit with the same iterations and factorisations (2026-12-18); the least is what the
#: work costs, the rest is the machine's interference (as Python's timeit advises)
GROWTH_REPEATS = 3


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


@dataclasses.dataclass
class Frames:
    """CPU seconds, Newton iterations and factorisations of each frame solved, in order."""

    seconds: list[float]
    iterations: list[int]
    factorisations: list[int]

    def mean(self, start: int = 0) -> float:
        return float(np.mean(self.seconds[start:]))


class Backend:
    """Within: every solver made uses the linear back end ``name`` (the process default
    otherwise), and ``count`` holds the factorisations made since entering."""

    def __init__(self, name: str):
        self.name = name
        self.count = 0

    def __enter__(self):
        self._default, self._factor = linear.default_backend, VolumeSolver._factor
        linear.default_backend = lambda: self.name
        bench = self

        def counting(solver, *args, **kwargs):
            bench.count += 1
            return bench._factor(solver, *args, **kwargs)
        VolumeSolver._factor = counting
        return self

    def __exit__(self, *exc):
        linear.default_backend, VolumeSolver._factor = self._default, self._factor


def solve_frames(board, frames: list[int], backend: str, press: bool = False) -> Frames:
    """Solve the first balloon's membrane at ``frames`` (in order) with a fresh builder (no stored
    states): membrane_state for a press (the frames before the first solved first, not counted)."""
    builder = FrameBuilder(board)
    balloon = board.balloons[0]
    clock = time.process_time
    out = Frames([], [], [])
    with Backend(backend) as counted:
        builder.physics(balloon)                          # the membrane's set-up, not counted
        if frames[0] > 1:
            builder.membrane_state(balloon, frames[0] - 1)
        for frame in frames:
            before, t = counted.count, clock()
            state = builder.membrane_state(balloon, frame) if press else builder.equilibrium(balloon, frame)
            out.seconds.append(clock() - t)
            out.iterations.append(state.iterations)
            out.factorisations.append(counted.count - before)
    return out


def with_resolution(spec: Path, resolution: str, folder: Path) -> Path:
    text = spec.read_text(encoding="utf-8")
    assert DEFAULT_RESOLUTION in text
    text = text.replace(DEFAULT_RESOLUTION, resolution)
    path = folder / f"{spec.stem}_fine.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def two_balloons(frames: int) -> str:
    """specs/membrane.yaml with a second, independent copy of its balloon beside the first."""
    data = yaml.safe_load(MEMBRANE_SPEC.read_text(encoding="utf-8"))
    data["output"]["frames"] = frames
    red = data["balloons"][0]
    blue = copy.deepcopy(red)
    blue["id"], blue["axis"]["base"] = "blue", [1.8, 0.15, 0.0]
    data["balloons"].append(blue)
    track = dict(data["timeline"][0], balloon="blue", frames=[1, frames])
    data["timeline"] = [dict(data["timeline"][0], frames=[1, frames]), track]
    return yaml.safe_dump(data, allow_unicode=True)


def rehearsal_wall(text: str, frames: int, workers: int, folder: Path) -> tuple[float, list]:
    """Wall seconds of solving both balloons through ``frames`` (fresh stores), and the states."""
    os.environ["XDG_CACHE_HOME"] = str(folder / "cache")
    ws = Workspace(out_dir=folder / "out")
    ws.use(loads(text))
    t = time.perf_counter()
    ws.rehearse(list(range(1, frames + 1)), workers=workers)
    wall = time.perf_counter() - t
    return wall, [ws.builder.equilibrium(b, frames) for b in ws.storyboard.balloons]


def line(name: str, f: Frames, start: int = 0) -> str:
    its, facs = f.iterations[start:], f.factorisations[start:]
    return (f"{name:8s} mean {f.mean(start):6.2f} s, max {max(f.seconds[start:]):6.2f} s; "
            f"iterations {np.mean(its):5.1f} (max {max(its)}), factorisations {np.mean(facs):4.2f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames, and no 4x-vertices run")
    parser.add_argument("--backends", default="superlu,cholmod",
                        help="the linear back ends to measure, comma-separated (default: both)")
    args = parser.parse_args(argv)
    backends = [b for b in args.backends.split(",") if b in linear.available()]
    print("\n== issue 20: the membrane solve beside the render (CPU seconds; "
          + " vs ".join(backends) + (", scikit-sparse absent" if "cholmod" not in linear.available() else "") + ")")
    # the figures are ratios to POV-Ray's CPU measured in this run, but a loaded machine (shared
    # caches, memory) slows both, and not always alike: the load is part of the figure
    print("  load average at the start: {:.1f} {:.1f} {:.1f} ({} cores)".format(*os.getloadavg(), available_cores()))
    frames = 8 if args.quick else 16
    board = load(MEMBRANE_SPEC)
    press_board = load(PRESS_SPEC)
    results: dict[str, dict] = {b: {} for b in backends}
    with tempfile.TemporaryDirectory(prefix="povballoon-bench-solver-") as tmp:
        work = Path(tmp)
        povray = povray_cpu(board, [frames // 2, frames], work / "pov")
        print(f"  POV-Ray per frame, specs/membrane.yaml (final, 1 thread): {povray:.2f} s")
        first_press = press_board.timeline[1].first
        for b in backends:
            unpressed = solve_frames(board, list(range(1, frames + 1)), b)
            pressed = solve_frames(press_board, list(range(first_press, first_press + (4 if args.quick else 8))), b,
                                   press=True)
            results[b].update(unpressed=unpressed, pressed=pressed)
        if not args.quick:
            fine = load(with_resolution(MEMBRANE_SPEC, FINE_RESOLUTION, work))
            for b in backends:
                # interleaved, so a drift of the machine's load weighs on both meshes alike
                for _ in range(GROWTH_REPEATS):
                    results[b].setdefault("coarse8", []).append(solve_frames(board, list(range(1, 9)), b))
                    results[b].setdefault("fine8", []).append(solve_frames(fine, list(range(1, 9)), b))
            text = two_balloons(frames)
            serial, serial_states = rehearsal_wall(text, frames, 1, work / "serial")
            parallel, parallel_states = rehearsal_wall(text, frames, 2, work / "parallel")
            same = all(np.array_equal(a.x, b.x) and a.pressure == b.pressure
                       for a, b in zip(serial_states, parallel_states))

    print(f"\n  1. unpressed, specs/membrane.yaml 96 x 72, frames 3-{frames} (target <= "
          f"{100 * TARGETS['unpressed']:.0f}% of POV-Ray)")
    for b in backends:
        f = results[b]["unpressed"]
        share = f.mean(2) / povray
        print(f"     {line(b, f, 2)}; {100 * share:4.0f}% of POV-Ray  {verdict(share <= TARGETS['unpressed'])}")
    print(f"  2. the first frame from rest: frame 2, the first whose gas is not the rest volume "
          f"(target <= {TARGETS['first_s']:g} s)")
    for b in backends:
        f = results[b]["unpressed"]
        print(f"     {b:8s} {f.seconds[1]:6.2f} s, {f.iterations[1]} iterations, {f.factorisations[1]} "
              f"factorisations  {verdict(f.seconds[1] <= TARGETS['first_s'])}")
    last_press = first_press + len(results[backends[0]]["pressed"].seconds) - 1
    print(f"  3. pressed, specs/membrane_squash.yaml frames {first_press}-{last_press} (a pinch going in; "
          f"target <= {100 * TARGETS['pressed']:.0f}% of POV-Ray)")
    for b in backends:
        f = results[b]["pressed"]
        share = f.mean() / povray
        print(f"     {line(b, f)}; {100 * share:4.0f}% of POV-Ray  {verdict(share <= TARGETS['pressed'])}")
    if not args.quick:
        print(f"  4. 4x the vertices: 8 frames at 96 x 72 and 192 x 144 (target <= {TARGETS['growth']:g}x)")
        for b in backends:
            coarse = [sum(f.seconds) for f in results[b]["coarse8"]]
            fine = [sum(f.seconds) for f in results[b]["fine8"]]
            growth = min(fine) / min(coarse)
            pairs = ", ".join(f"{f / c:.2f}" for c, f in zip(coarse, fine))
            same = all(r.iterations == runs[0].iterations and r.factorisations == runs[0].factorisations
                       for runs in (results[b]["coarse8"], results[b]["fine8"]) for r in runs)
            print(f"     {b:8s} {min(coarse):6.1f} s -> {min(fine):6.1f} s (the least of {GROWTH_REPEATS}): "
                  f"{growth:.2f}x  {verdict(growth <= TARGETS['growth'])}; each run's {pairs}; "
                  f"iterations and factorisations {'the same in every run' if same else 'DIFFER between runs'}")
            # frame by frame (the first run's): where the two meshes part (a factorisation in
            # another frame, a few chord steps more) is where the ratio's last per cent is
            for name, runs in (("96 x 72", results[b]["coarse8"]), ("192 x 144", results[b]["fine8"])):
                f = runs[0]
                print(f"       {name:9s} frames 1-8: iterations {' '.join(map(str, f.iterations))}, "
                      f"factorisations {' '.join(map(str, f.factorisations))}")
        print(f"  5. two independent balloons, frames 1-{frames} (specs/membrane.yaml's twice; wall seconds, "
              f"{available_cores()} cores here)")
        print(f"     1 process {serial:6.1f} s, 2 processes {parallel:6.1f} s: {serial / parallel:.2f}x; "
              f"states {'bit-identical' if same else 'DIFFER'}")
    print("  load average at the end: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
