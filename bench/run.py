"""povballoon benchmarks (``make bench``): where the time goes, against issue 5's targets.

Prints, with the machine it ran on:

1. mesh2 emission speed: povtext against a naive f-string loop and vapory's
   Mesh2, on the same 200k-triangle mesh;
2. render wall time of the default storyboard at final quality with
   ``--jobs 1`` and the default plan, the ratio wall / (POV-Ray CPU / cores),
   and the parallel strategies compared on a subset of the frames;
3. povballoon's own CPU per frame (build, deform, appearance, emit) beside
   POV-Ray's parse and trace CPU, for the default storyboard and the stress
   storyboard (the default at resolution 400 x 250, ~200k triangles);
4. an unchanged re-render's time as a fraction of the first render's;
5. peak memory of compiling a 100- and a 1,000-frame storyboard;
6. membrane physics: solve per frame, and a finger's press;
7. a second command on a physics storyboard (issue 18): ``report`` after a
   ``render`` of specs/membrane.yaml, against the first solve;
8. the builder's peak memory over 100 and 1,000 frames (atan law and membrane);
9. issue 14's figures (bench/cost.py): POV-Ray CPU and PSNR per frame against
   the scene before issue 14, own CPU at 200k triangles, start-up, disk.

Wall times are only as good as the machine is quiet: the CPU other processes
used during each measurement is printed beside it.  Runs in a few minutes.
Usage: python bench/run.py [--skip-strategies] [--only-physics | --only-stages | --only-cost]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.scene import emit, povtext                                  # noqa: E402
from povballoon.scene.build import FrameBuilder                                  # noqa: E402
from povballoon.geometry.surface import triangulate                         # noqa: E402
from povballoon.memo import MEMORY_BUDGET                                      # noqa: E402
from povballoon.pipeline import render_frames, render_settings                   # noqa: E402
from povballoon.render.backend import LocalBackend, RenderPlan, available_cores, default_plan  # noqa: E402
from povballoon.render.povray import povray_version, render_frame                  # noqa: E402
from povballoon.storyboard import load                                      # noqa: E402

DEFAULT_SPEC = ROOT / "specs" / "puff.yaml"
MEMBRANE_SPEC = ROOT / "specs" / "membrane.yaml"
PRESS_SPEC = ROOT / "specs" / "membrane_squash.yaml"
STRESS_RESOLUTION = "resolution: {around: 400, along: 250}"
#: the strategies are compared on every third frame of the default storyboard
STRATEGY_FRAMES = list(range(1, 49, 3))
#: --jobs 1 renders these (a quarter of the frames: it is the slow baseline)
JOBS1_FRAMES = list(range(1, 49, 4))
TARGETS = {"ratio": 1.15, "own": 0.10, "mb_s": 200.0, "x_naive": 10.0, "x_vapory": 15.0,
           "rerender": 0.05, "memory_mb": 200.0, "second_command": 0.10}


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


# --- the machine and its load -------------------------------------------------------


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def busy_seconds() -> float:
    """CPU seconds the whole machine has been busy (all cores), from /proc/stat."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return float("nan")
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def own_seconds() -> float:
    self_, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return self_.ru_utime + self_.ru_stime + children.ru_utime + children.ru_stime


class Meter:
    """Wall time of a block, and the CPU other processes used meanwhile."""

    def __enter__(self):
        self.t0, self.busy0, self.own0 = time.perf_counter(), busy_seconds(), own_seconds()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.t0
        self.others = max(0.0, (busy_seconds() - self.busy0) - (own_seconds() - self.own0))

    def note(self) -> str:
        return f"other processes: {self.others:.1f} CPU-s"


# --- 1. emission ------------------------------------------------------------------------


def naive_mesh2(mesh) -> str:
    """What one writes first: an f-string per vector."""
    out = []
    for block, fmt in ((mesh.vertices, "{:.6f}"), (mesh.normals, "{:.5f}"), (mesh.uv, "{:.6f}")):
        out.append(",\n".join("<" + ",".join(fmt.format(x) for x in row) + ">" for row in block.tolist()))
    for block in (mesh.faces, mesh.uv_faces):
        out.append(",\n".join(f"<{a},{b},{c}>" for a, b, c in block.tolist()))
    return "\n".join(out)


def vapory_mesh2(mesh) -> str | None:
    try:
        import vapory
        from vapory.vapory import POVRayElement
    except ImportError:
        return None
    uv_vectors = type("UvVectors", (POVRayElement,), {})
    m = vapory.Mesh2(
        vapory.VertexVectors(len(mesh.vertices), *mesh.vertices.tolist()),
        vapory.NormalVectors(len(mesh.normals), *mesh.normals.tolist()),
        uv_vectors(len(mesh.uv), *mesh.uv.tolist()),
        vapory.FaceIndices(len(mesh.faces), *mesh.faces.tolist()),
        vapory.UvIndices(len(mesh.uv_faces), *mesh.uv_faces.tolist()),
    )
    return str(m)


def povtext_mesh2(mesh) -> str:
    return "\n".join([povtext.vector_list(mesh.vertices, 6), povtext.vector_list(mesh.normals, 5),
                      povtext.vector_list(mesh.uv, 6), povtext.vector_list(mesh.faces),
                      povtext.vector_list(mesh.uv_faces)])


def best_time(fn, repeat: int):
    best, result = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t)
    return best, result


def bench_emission(stress_board) -> dict:
    builder = FrameBuilder(stress_board)
    balloon = stress_board.balloons[0]
    mesh = triangulate(builder.intact_skin(balloon, 24))
    print(f"\n== 1. mesh2 emission — the stress mesh at frame 24: {len(mesh.faces):,} triangles, "
          f"{len(mesh.vertices):,} vertices")
    t_pov, text_pov = best_time(lambda: povtext_mesh2(mesh), 5)
    t_naive, text_naive = best_time(lambda: naive_mesh2(mesh), 2)
    t_vap, text_vap = best_time(lambda: vapory_mesh2(mesh), 1)
    mb = lambda text: len(text.encode()) / 1e6  # noqa: E731
    rows = [("povtext (numpy lookup tables)", t_pov, text_pov), ("naive f-string loop", t_naive, text_naive)]
    if text_vap is not None:
        rows.append(("vapory Mesh2", t_vap, text_vap))
    for name, t, text in rows:
        extra = "" if text is text_pov else f"   povtext is {t / t_pov:5.1f}x faster"
        print(f"  {name:32s} {mb(text):6.1f} MB in {t:7.3f} s = {mb(text) / t:7.1f} MB/s{extra}")
    if text_vap is None:
        print("  vapory Mesh2                     (vapory not installed: pip install -e '.[bench]')")
    # the frame's whole mesh2 block as emitted (with per-corner textures when the skin varies)
    t_view, view = best_time(lambda: emit.balloon_view(balloon.id, mesh, balloon.material), 3)
    view_mb = sum(len(getattr(view, k)) for k in ("vertices", "normals", "uv", "faces", "uv_faces")) / 1e6
    print(f"  {'emit.balloon_view (all blocks)':32s} {view_mb:6.1f} MB in {t_view:7.3f} s = "
          f"{view_mb / t_view:7.1f} MB/s")
    x_naive = t_naive / t_pov
    x_vap = (t_vap / t_pov) if text_vap is not None else float("nan")
    mb_s = mb(text_pov) / t_pov
    ok = mb_s >= TARGETS["mb_s"] and x_naive >= TARGETS["x_naive"] and (text_vap is None or x_vap >= TARGETS["x_vapory"])
    print(f"  target: >= 200 MB/s, >= 10x naive, >= 15x vapory (same mesh, time ratio): "
          f"{mb_s:.0f} MB/s, {x_naive:.1f}x, {x_vap:.1f}x  {verdict(ok)}")
    return {"mb_s": mb_s, "x_naive": x_naive, "x_vapory": x_vap}


# --- 3. own CPU per frame -----------------------------------------------------------------


@dataclass
class OwnCpu:
    build: float       # sweep of the keyframes (once per storyboard)
    deform: float      # per frame: fill, puff, twist, squash
    appearance: float  # per frame: triangulate, thinning, texture palette
    emit: float        # per frame: number blocks and templates
    triangles: int

    @property
    def per_frame(self) -> float:
        return self.deform + self.appearance + self.emit


def own_cpu(board, frames: list[int]) -> OwnCpu:
    builder = FrameBuilder(board)
    balloon = board.balloons[0]
    clock = time.process_time
    t = clock()
    builder.rest_surface(balloon)
    build = clock() - t
    deform = appearance = emit_t = 0.0
    triangles = 0
    for frame in frames:
        t0 = clock()
        skin = builder.intact_skin(balloon, frame)
        t1 = clock()
        mesh = triangulate(skin)
        look = builder.appearance(balloon, skin, mesh)
        t2 = clock()
        view = emit.balloon_view(balloon.id, mesh, balloon.material, appearance=look, decal=balloon.decal)
        emit.frame_text(board, frame, [view], shreds=[])
        t3 = clock()
        deform += t1 - t0
        appearance += t2 - t1
        emit_t += t3 - t2
        triangles = len(mesh.faces)
    n = len(frames)
    return OwnCpu(build, deform / n, appearance / n, emit_t / n, triangles)


def povray_cpu(board, frames: list[int], folder: Path) -> tuple[float, float, float]:
    """Mean POV-Ray parse and trace CPU, and wall, per frame (final quality, 1 thread)."""
    from povballoon.pipeline import compile_frames

    povs = compile_frames(board, folder, frames)
    settings = dataclasses.replace(render_settings(board, "final"), threads=1)
    stats = [render_frame(p, p.with_suffix(".png"), settings, f) for p, f in zip(povs, frames)]
    n = len(stats)
    return (sum(s.parse_cpu for s in stats) / n, sum(s.trace_cpu for s in stats) / n,
            sum(s.wall for s in stats) / n)


def bench_own_cpu(boards: dict, default_povray: tuple[float, float] | None, work: Path) -> dict:
    print("\n== 3. povballoon's own CPU per frame beside POV-Ray's (final quality, CPU seconds)")
    print(f"  {'storyboard':22s} {'triangles':>9s} {'build*':>7s} {'deform':>7s} {'appear.':>7s} {'emit':>7s} "
          f"{'own':>7s} | {'parse':>7s} {'trace':>7s} {'POV-Ray':>7s} | own/POV-Ray")
    results = {}
    for name, (board, frames) in boards.items():
        cpu = own_cpu(board, frames)
        if name == "default" and default_povray is not None:
            parse, trace = default_povray
        else:
            parse, trace, _wall = povray_cpu(board, frames[:2], work / name)
        share = cpu.per_frame / (parse + trace)
        results[name] = share
        print(f"  {name:22s} {cpu.triangles:9,d} {cpu.build:7.3f} {cpu.deform:7.3f} {cpu.appearance:7.3f} "
              f"{cpu.emit:7.3f} {cpu.per_frame:7.3f} | {parse:7.3f} {trace:7.3f} {parse + trace:7.3f} | "
              f"{100 * share:5.1f}%")
    print("  * build (the sweep) runs once per storyboard; own = deform + appearance + emit per frame")
    print(f"  target: own <= 10% of POV-Ray's at the default resolution: "
          f"{100 * results['default']:.1f}%  {verdict(results['default'] <= TARGETS['own'])}")
    return results


# --- 2. render wall time -------------------------------------------------------------------


def timed_render(board, folder: Path, frames, plan: RenderPlan, assemble: bool = False, tries: int = 1):
    """Render from scratch; with ``tries`` > 1, again while other processes took
    more than 10% of the CPU POV-Ray used — the least disturbed run is kept."""
    best = None
    for _ in range(tries):
        shutil.rmtree(folder, ignore_errors=True)
        with Meter() as meter:
            report = render_frames(board, folder, frames, backend=LocalBackend(plan), force=True,
                                   assemble=assemble)
        if best is None or meter.others < best[1].others:
            best = (report, meter)
        if meter.others <= 0.1 * report.povray_cpu:
            break
    return best


def bench_render(board, work: Path, skip_strategies: bool) -> dict:
    cores = available_cores()
    plan = default_plan()
    print(f"\n== 2. render wall time, default storyboard, final quality "
          f"({board.output.width}x{board.output.height}, antialias {board.output.antialias})")
    print(f"  default plan: {plan.describe()}")
    report, meter = timed_render(board, work / "first", None, plan, assemble=True)
    cpu = report.povray_cpu
    ratio = report.wall / (cpu / cores)
    n = len(report.rendered)
    print(f"  default, all {n} frames:  compile+render {report.wall:6.1f} s wall, POV-Ray CPU {cpu:6.1f} s "
          f"({cpu / n:.2f} s/frame), wall/(CPU/{cores} cores) = {ratio:.3f}   "
          f"[+ GIF/MP4/sheet {report.assembly_wall:.1f} s; {meter.note()}]")
    print(f"  target: wall <= 1.15 x (POV-Ray CPU / cores): {ratio:.3f}  {verdict(ratio <= TARGETS['ratio'])}")
    first = {"wall": report.wall + report.assembly_wall, "dir": work / "first", "ratio": ratio,
             "parse": sum(s.stats.parse_cpu for s in report.stats) / n,
             "trace": sum(s.stats.trace_cpu for s in report.stats) / n}

    one = default_plan(1)
    r1, m1 = timed_render(board, work / "jobs1", JOBS1_FRAMES, one)
    c1 = r1.povray_cpu
    print(f"  --jobs 1 ({one.describe()}), {len(JOBS1_FRAMES)} of 48 frames (every 4th): "
          f"{r1.wall:6.1f} s wall, {r1.wall / len(JOBS1_FRAMES):.2f} s/frame against "
          f"{report.wall / n:.2f} s/frame by default ({r1.wall / len(JOBS1_FRAMES) / (report.wall / n):.2f}x); "
          f"wall/(CPU/1 core) = {r1.wall / c1:.3f}   [{m1.note()}]")

    if not skip_strategies:
        print(f"\n  parallel strategies on {len(STRATEGY_FRAMES)} of the 48 frames (every third; a run disturbed "
              f"by other processes is repeated, up to 3 times), {cores} cores; ratio = wall / (POV-Ray CPU / {cores}):")
        c = cores
        strategies = [
            (f"a  1 process x +WT{c} (POV-Ray's own threads)", RenderPlan(c, 1, c, 1)),
            (f"a  {c} processes x +WT1 (one per core)", RenderPlan(c, c, 1, 1)),
            (f"b  {2 * c} processes x +WT1 (two per core)", RenderPlan(c, 2 * c, 1, 1)),
            (f"b  {3 * c} processes x +WT1 (three per core)", RenderPlan(c, 3 * c, 1, 1)),
            (f"c  {c} processes x +WT1, animation-mode batches <= 6", RenderPlan(c, c, 1, 6)),
            (f"c  {2 * c} processes x +WT1, animation-mode batches <= 3", RenderPlan(c, 2 * c, 1, 3)),
        ]
        strategies = [(label + ("   [default]" if p == plan else ""), p) for label, p in strategies]
        for label, p in strategies:
            r, m = timed_render(board, work / "strategy", STRATEGY_FRAMES, p, tries=3)
            print(f"    {label:62s} {r.wall:6.1f} s  CPU {r.povray_cpu:6.1f} s  ratio "
                  f"{r.wall / (r.povray_cpu / cores):.3f}   [{m.note()}]")
    return first


# --- 4. unchanged re-render -------------------------------------------------------------------


def bench_rerender(first: dict) -> float:
    print("\n== 4. unchanged re-render (nothing to render, outputs up to date)")
    folder = first["dir"]
    with Meter() as inproc:
        report = render_frames(load(DEFAULT_SPEC), folder)
    assert report.rendered == [], report.rendered
    cli = [str(Path(sys.executable).with_name("povballoon")), "render", str(DEFAULT_SPEC), "-o", str(folder), "--quiet"]
    with Meter() as whole:
        subprocess.run(cli, check=True)
    share_cli = whole.wall / first["wall"]
    print(f"  first render (compile + render + GIF/MP4/sheet): {first['wall']:6.1f} s")
    print(f"  re-render, render_frames() in this process:     {inproc.wall:6.2f} s = "
          f"{100 * inproc.wall / first['wall']:4.1f}% of the first")
    print(f"  re-render, `povballoon render` command:          {whole.wall:6.2f} s = "
          f"{100 * share_cli:4.1f}% of the first (interpreter start and imports included)")
    print(f"  target: <= 5% of the first: {100 * share_cli:.1f}%  {verdict(share_cli <= TARGETS['rerender'])}")
    return share_cli


# --- 5. memory ---------------------------------------------------------------------------------


# VmHWM, not ru_maxrss: Linux carries ru_maxrss across exec, so a child of this
# (big) process would report the parent's size
_MEMORY_CHILD = """
import sys
from povballoon.cli import main
main(["compile", sys.argv[1], "-o", sys.argv[2]])
print([l.split()[1] for l in open("/proc/self/status") if l.startswith("VmHWM")][0])
"""


def long_storyboard(frames: int, folder: Path) -> Path:
    text = DEFAULT_SPEC.read_text(encoding="utf-8")
    text = re.sub(r"frames: 48\b", f"frames: {frames}", text, count=1)
    text = text.replace("frames: [1, 48]", f"frames: [1, {frames}]")
    path = folder / f"long_{frames}.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def bench_memory(work: Path) -> float:
    print("\n== 5. peak memory of `povballoon compile` (resident set, whole process)")
    peaks = {}
    for frames in (100, 1000):
        spec = long_storyboard(frames, work)
        out = work / f"long_{frames}"
        with Meter() as meter:
            proc = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(spec), str(out)],
                                  capture_output=True, text=True, check=True)
        peaks[frames] = int(proc.stdout.split()[-1]) / 1024           # KiB on Linux
        size = sum(p.stat().st_size for p in out.iterdir()) / 1e9
        print(f"  {frames:5d} frames: peak {peaks[frames]:6.1f} MB   ({meter.wall:5.1f} s, {size:.2f} GB of .pov written)")
        shutil.rmtree(out, ignore_errors=True)
    print(f"  target: <= 200 MB for 1,000 frames: {peaks[1000]:.0f} MB  {verdict(peaks[1000] <= TARGETS['memory_mb'])}"
          f" (100 -> 1,000 frames: {peaks[1000] - peaks[100]:+.1f} MB)")
    return peaks[1000]


def _counting_factorisations() -> list[int]:
    """[n]: the sparse factorisations every membrane solver has made since (counted from now)."""
    from povballoon.physics.solver import VolumeSolver

    count = [0]
    real = VolumeSolver._factor

    def counting(self, *args, **kwargs):
        count[0] += 1
        return real(self, *args, **kwargs)
    VolumeSolver._factor = counting
    return count


def bench_physics(work: Path, frames: int = 16) -> dict:
    """Membrane physics (issue 12): solve CPU per frame of specs/membrane.yaml at the default
    resolution, frames 1..N in order as the builder does, beside POV-Ray's CPU per frame."""
    print(f"\n== 6. membrane physics: solve per frame (specs/membrane.yaml, frames 1-{frames}, CPU seconds)")
    board = load(MEMBRANE_SPEC)
    builder = FrameBuilder(board)
    balloon = board.balloons[0]
    clock = time.process_time
    t = clock()
    physics = builder.physics(balloon)
    setup = clock() - t
    times, iterations, factorisations = [], [], []
    factored = _counting_factorisations()
    for frame in range(1, frames + 1):
        before = factored[0]
        t = clock()
        eq = builder.equilibrium(balloon, frame)
        times.append(clock() - t)
        iterations.append(eq.iterations)
        factorisations.append(factored[0] - before)
    n_vertices = len(physics.membrane.rest)
    steady = times[2:] if len(times) > 3 else times
    parse, trace, _wall = povray_cpu(board, [frames // 2, frames], work / "membrane")
    share = float(np.mean(steady)) / (parse + trace)
    print(f"  {n_vertices:,d} vertices, {len(physics.membrane.faces):,d} triangles; set-up {setup:.2f} s")
    print(f"  solve per frame: first {times[1]:.2f} s ({iterations[1]} iterations, from rest), then mean "
          f"{np.mean(steady):.2f} s, max {np.max(steady):.2f} s; iterations per frame "
          f"{np.mean(iterations[2:]):.1f} (min {min(iterations[2:])}, max {max(iterations[2:])}), "
          f"sparse factorisations per frame {np.mean(factorisations[2:]):.2f} (modified Newton)")
    print(f"  POV-Ray per frame (final, 1 thread): {parse + trace:.2f} s")
    print(f"  target: solve <= 50% of POV-Ray's CPU per frame: {100 * share:.0f}%  {verdict(share <= 0.5)}")
    press = bench_press(parse + trace)
    return {"solve": float(np.mean(steady)), "povray": parse + trace, "share": share, "press": press}


def bench_press(povray: float, frames: int = 8) -> float:
    """The fingers' contact solve per frame of specs/membrane_squash.yaml (its pinch's first
    frames, after the unpressed frames it starts from), beside POV-Ray's CPU per frame."""
    board = load(PRESS_SPEC)
    builder = FrameBuilder(board)
    balloon = board.balloons[0]
    first = board.timeline[1].first                     # the squash track's first frame
    builder.membrane_state(balloon, first)              # the unpressed frames 1..first and its touch
    solver = builder.physics(balloon).press_solver
    clock = time.process_time
    times, factorisations = [], []
    for frame in range(first + 1, first + frames + 1):
        before, t = solver.factorisations, clock()
        builder.membrane_state(balloon, frame)
        times.append(clock() - t)
        factorisations.append(solver.factorisations - before)
    print(f"  press (specs/membrane_squash.yaml, frames {first + 1}-{first + frames}: a pinch going in): "
          f"mean {np.mean(times):.2f} s per frame, max {np.max(times):.2f} s, "
          f"{np.mean(factorisations):.1f} factorisations per frame; "
          f"{np.mean(times) / povray:.1f}x POV-Ray's CPU per frame (no target)")
    return float(np.mean(times))


def _command(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of ``python -m povballoon ARGV`` in a process of its own."""
    before = os.times()
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "povballoon", *argv], env=env, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = os.times()
    return time.perf_counter() - t, (after.children_user - before.children_user
                                     + after.children_system - before.children_system)


def bench_second_command(work: Path) -> float:
    """Issue 18: the stage cache persists solved states, so a second command reuses the first
    one's solves.  specs/membrane.yaml: ``report`` with nothing stored (the first solve), then
    ``render`` (preview) of a fresh cache, then ``report`` after it."""
    print("\n== 7. a second command on a physics storyboard (specs/membrane.yaml, separate processes)")
    # as an installed povballoon runs: its modules compiled once (pip writes the .pyc files),
    # not compiled again by every command as under PYTHONDONTWRITEBYTECODE
    base = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "povballoon")], env=base, check=True,
                   stdout=subprocess.DEVNULL)
    env = dict(base, XDG_CACHE_HOME=str(work / "cache-first"))
    first_wall, first_cpu = _command(["report", str(MEMBRANE_SPEC), "--balloon", "red"], env)
    print(f"  report, nothing stored (the first solve): {first_wall:5.1f} s wall, {first_cpu:5.1f} CPU-s")
    env = dict(base, XDG_CACHE_HOME=str(work / "cache-second"))
    render_wall, render_cpu = _command(["render", str(MEMBRANE_SPEC), "-o", str(work / "membrane-render"),
                                        "--quality", "preview", "--quiet"], env)
    print(f"  render --quality preview, nothing stored: {render_wall:5.1f} s wall, {render_cpu:5.1f} CPU-s")
    again_wall, again_cpu = _command(["report", str(MEMBRANE_SPEC), "--balloon", "red"], env)
    share = again_cpu / first_cpu
    print(f"  report after the render:                  {again_wall:5.1f} s wall, {again_cpu:5.1f} CPU-s")
    print(f"  target: report after render <= 10% of the first solve: {100 * share:.1f}%  "
          f"{verdict(share <= TARGETS['second_command'])}")
    shutil.rmtree(work / "membrane-render", ignore_errors=True)
    return share


_BUILDER_MEMORY_CHILD = """
import sys, tracemalloc
from povballoon.storyboard import load
from povballoon.workspace import Workspace
ws = Workspace()
ws.use(load(sys.argv[1]))
tracemalloc.start()
for frame in range(1, ws.storyboard.output.frames + 1):
    ws.builder.frame_pov(frame)
print(tracemalloc.get_traced_memory()[1], ws.cache.memory)
"""


def membrane_storyboard(frames: int, folder: Path) -> Path:
    """specs/membrane.yaml over ``frames`` frames at a coarse resolution (a long physics run)."""
    text = MEMBRANE_SPEC.read_text(encoding="utf-8")
    text = re.sub(r"frames: \d+\n", f"frames: {frames}\n", text, count=1)
    text = re.sub(r"resolution: \{around: \d+, along: \d+\}", "resolution: {around: 24, along: 16}", text)
    text = re.sub(r"frames: \[1, \d+\]", f"frames: [1, {frames}]", text)
    path = folder / f"membrane_{frames}.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def bench_builder_memory(work: Path) -> dict:
    """Issue 18: the builder's peak memory (Python heap, tracemalloc) over a workspace's frames
    1..N, for the default storyboard (atan law) and a long membrane run: results of past
    frames are kept in a memory bounded in bytes, the membrane's states on disk."""
    print("\n== 8. the builder's peak memory over frames 1..N (tracemalloc; frame_pov of every frame)")
    env = dict(os.environ, XDG_CACHE_HOME=str(work / "cache-memory"))
    peaks = {}
    for name, make in (("membrane, 24 x 16", membrane_storyboard), ("default storyboard", long_storyboard)):
        for frames in (100, 1000):
            spec = make(frames, work)
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", _BUILDER_MEMORY_CHILD, str(spec)], env=env,
                                  capture_output=True, text=True, check=True)
            peak, kept = (int(x) for x in proc.stdout.split())
            peaks[name, frames] = peak / 1e6
            print(f"  {name}: {frames:5d} frames: peak {peak / 1e6:6.1f} MB, per-frame results kept "
                  f"{kept / 1e6:5.1f} MB  ({time.perf_counter() - t:5.1f} s)")
        grow = peaks[name, 1000] - peaks[name, 100]
        bound = MEMORY_BUDGET / 1e6
        print(f"  {name}: 100 -> 1,000 frames {grow:+.1f} MB  {verdict(grow <= bound)}"
              f" (target: flat — what grows is bounded by the memory budget, {bound:.0f} MB, not by the frames)")
    return peaks


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--skip-strategies", action="store_true", help="do not compare the parallel strategies")
    parser.add_argument("--only-cost", action="store_true", help="only issue 14's figures (bench/cost.py)")
    parser.add_argument("--only-physics", action="store_true", help="only the membrane physics section")
    parser.add_argument("--only-stages", action="store_true",
                        help="only the stage cache's figures (a second command, the builder's memory)")
    args = parser.parse_args()
    if args.only_cost:
        import cost
        return cost.main([])
    if args.only_physics:
        with tempfile.TemporaryDirectory(prefix="povballoon-bench-") as tmp:
            bench_physics(Path(tmp))
        return 0
    if args.only_stages:
        with tempfile.TemporaryDirectory(prefix="povballoon-bench-") as tmp:
            bench_second_command(Path(tmp))
            bench_builder_memory(Path(tmp))
        return 0
    start = time.perf_counter()
    print("povballoon bench (issue 5)")
    print(f"  machine: {cpu_model()}, {available_cores()} cores, {platform.system()} {platform.release()}")
    print(f"  {povray_version()}; Python {platform.python_version()}, numpy {np.__version__}")
    with Meter() as probe:
        time.sleep(2.0)
    busy = probe.others / (2.0 * available_cores())
    print(f"  other processes at start: {100 * busy:.0f}% of the CPUs"
          + ("  (the machine is busy: wall times suffer)" if busy > 0.1 else ""))

    with tempfile.TemporaryDirectory(prefix="povballoon-bench-") as tmp:
        work = Path(tmp)
        default = load(DEFAULT_SPEC)
        stress_spec = work / "stress.yaml"
        text = DEFAULT_SPEC.read_text(encoding="utf-8")
        assert "resolution: {around: 96, along: 72}" in text
        stress_spec.write_text(text.replace("resolution: {around: 96, along: 72}", STRESS_RESOLUTION), encoding="utf-8")
        stress = load(stress_spec)

        bench_emission(stress)
        first = bench_render(default, work, args.skip_strategies)
        bench_own_cpu({"default": (default, [4, 16, 28, 40]), "stress (400 x 250)": (stress, [12, 36])},
                      (first["parse"], first["trace"]), work)
        bench_rerender(first)
        bench_memory(work)
        bench_physics(work)
        bench_second_command(work)
        bench_builder_memory(work)
    import cost                                  # bench/cost.py, beside this file
    cost.main([])
    print(f"\nbench finished in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
