"""Issue 14's figures: render cost at the same picture, own CPU, start-up, disk.

Run by ``make bench`` (bench/run.py) after the figures of issue 5, or alone:
``python bench/cost.py [--repeat N]``.  Every figure is printed beside its
target with PASS or MISS.

CPU, not wall time: the machine is shared, so the render cost is POV-Ray's
own CPU seconds (user + sys of the child processes, ``RUSAGE_CHILDREN``),
which load changes far less than wall time; each render is repeated and the
least is kept.  Start-up figures are wall times (that is what a user waits);
their CPU time is printed beside them, and the load of the machine with them.

1. POV-Ray CPU of frames 37-48 of the default storyboard at final quality,
   today's defaults against the scene as povballoon wrote it before issue 14
   (the reference: ``thinning.blend: true`` and ``output.adc_bailout: 1/255``,
   the same storyboard otherwise), and the PSNR of every new frame against
   its reference;
2. povballoon's own CPU for a 200k-triangle frame, beside POV-Ray's for the
   same frame at thumbnail size;
3. ``povballoon check`` and an unchanged ``povballoon render``, as commands;
4. the bytes of ``.pov`` text a render keeps, with and without ``--pov-files gzip``
   / ``drop``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from povballoon.pipeline import compile_frames, render_settings                        # noqa: E402
from povballoon.render.povray import render_frame                                     # noqa: E402
from povballoon.scene.emit import POVRAY_ADC_BAILOUT                                  # noqa: E402
from povballoon.storyboard import load                                                # noqa: E402

DEFAULT_SPEC = ROOT / "specs" / "puff.yaml"
COST_FRAMES = list(range(37, 49))
STRESS_RESOLUTION = "resolution: {around: 400, along: 250}"
THUMBNAIL = (160, 120)
TARGETS = {"cpu_share": 0.50, "psnr_db": 45.0, "own_share": 0.05, "check_s": 0.5, "rerender_s": 0.8}


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def busy_share(seconds: float = 1.0) -> float:
    """Share of all cores busy over ``seconds`` (from /proc/stat; this process sleeps)."""
    def busy():
        fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
        return sum(fields) - fields[3] - fields[4], sum(fields)
    b0, t0 = busy()
    time.sleep(seconds)
    b1, t1 = busy()
    return (b1 - b0) / max(t1 - t0, 1)


def reference_board(board):
    """The storyboard as povballoon rendered it before issue 14: blended textures, POV-Ray's adc_bailout."""
    balloons = tuple(dataclasses.replace(b, thinning=dataclasses.replace(b.thinning, blend=True))
                     for b in board.balloons)
    output = dataclasses.replace(board.output, adc_bailout=POVRAY_ADC_BAILOUT)
    return dataclasses.replace(board, balloons=balloons, output=output)


def psnr(a: Path, b: Path) -> float:
    from PIL import Image

    x = np.asarray(Image.open(a).convert("RGB"), dtype=np.float64)
    y = np.asarray(Image.open(b).convert("RGB"), dtype=np.float64)
    mse = float(np.mean((x - y) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0 ** 2 / mse)


def povray_cpu(pov: Path, settings, repeat: int) -> tuple[float, Path]:
    """Least POV-Ray CPU (children user + sys) of ``repeat`` renders of ``pov``, and its PNG."""
    png = pov.with_suffix(".png")
    best = float("inf")
    for _ in range(repeat):
        c0 = children_cpu()
        render_frame(pov, png, settings)
        best = min(best, children_cpu() - c0)
    return best, png


# --- 1. render cost ---------------------------------------------------------------


def bench_render_cost(work: Path, repeat: int) -> dict:
    board = load(DEFAULT_SPEC)
    settings = dataclasses.replace(render_settings(board, "final"), threads=1)
    print(f"\n== 14.1 POV-Ray CPU, frames {COST_FRAMES[0]}-{COST_FRAMES[-1]} of the default storyboard, final "
          f"quality ({settings.width}x{settings.height}, +A{settings.antialias}, 1 thread; least of {repeat})")
    print("  reference: the scene before issue 14 (thinning.blend: true, adc_bailout 1/255); "
          "new: today's defaults")
    ref_povs = compile_frames(reference_board(board), work / "reference", COST_FRAMES)
    new_povs = compile_frames(board, work / "new", COST_FRAMES)
    print(f"  {'frame':>5s} {'ref CPU-s':>9s} {'new CPU-s':>9s} {'new/ref':>7s} {'PSNR dB':>8s}")
    ref_total = new_total = 0.0
    worst = float("inf")
    for frame, ref_pov, new_pov in zip(COST_FRAMES, ref_povs, new_povs):
        ref_cpu, ref_png = povray_cpu(ref_pov, settings, repeat)
        new_cpu, new_png = povray_cpu(new_pov, settings, repeat)
        db = psnr(ref_png, new_png)
        worst = min(worst, db)
        ref_total += ref_cpu
        new_total += new_cpu
        print(f"  {frame:5d} {ref_cpu:9.2f} {new_cpu:9.2f} {new_cpu / ref_cpu:7.2f} {db:8.1f}")
    share = new_total / ref_total
    print(f"  {'all':>5s} {ref_total:9.2f} {new_total:9.2f} {share:7.2f}")
    print(f"  target: new <= 50% of the reference's POV-Ray CPU: {100 * share:.1f}%  "
          f"{verdict(share <= TARGETS['cpu_share'])}")
    print(f"  target: every frame PSNR >= 45 dB against its reference: worst {worst:.1f} dB  "
          f"{verdict(worst >= TARGETS['psnr_db'])}")
    return {"share": share, "worst_psnr": worst}


# --- 2. own CPU at 200k triangles ------------------------------------------------------


def bench_own_cpu(work: Path, repeat: int) -> float:
    from povballoon.scene.build import FrameBuilder

    text = DEFAULT_SPEC.read_text(encoding="utf-8")
    stress = work / "stress.yaml"
    stress.write_text(text.replace("resolution: {around: 96, along: 72}", STRESS_RESOLUTION), encoding="utf-8")
    board = load(stress)
    frame = 40
    builder = FrameBuilder(board)
    builder.rest_surface(board.balloons[0])          # the sweep: once per storyboard, not per frame
    own = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        pov_text = builder.frame_pov(frame)
        own = min(own, time.process_time() - t)
    w, h = THUMBNAIL
    settings = dataclasses.replace(render_settings(board, "final"), width=w, height=h, threads=1)
    folder = work / "stress"
    [pov] = compile_frames(board, folder, [frame])
    assert pov.read_text(encoding="utf-8") == pov_text
    pov_cpu, _png = povray_cpu(pov, settings, repeat)
    triangles = pov_text.count("\n<", pov_text.index("face_indices"), pov_text.index("uv_indices"))
    share = own / pov_cpu
    print(f"\n== 14.2 own CPU for a {triangles:,}-triangle frame (the default storyboard at 400 x 250, "
          f"frame {frame}; least of {repeat})")
    print(f"  povballoon (timeline, deformations, appearance, emission): {own:6.3f} CPU-s; "
          f"{len(pov_text) / 1e6:.1f} MB of .pov")
    print(f"  POV-Ray at {w}x{h} (parse + trace, final quality):        {pov_cpu:6.3f} CPU-s")
    print(f"  target: own <= 5% of POV-Ray's: {100 * share:.1f}%  {verdict(share <= TARGETS['own_share'])}")
    return share


# --- 3. start-up -------------------------------------------------------------------------


#: a user's Python keeps compiled modules (__pycache__); a session that turned it off
#: would time the compiler, not povballoon
USER_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _command(argv: list[str], repeat: int) -> tuple[float, float]:
    """Least wall time and least CPU (user + sys) of ``repeat`` runs of a command (after
    one run that fills the bytecode cache, as any earlier use would have)."""
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=USER_ENV)
    wall = cpu = float("inf")
    for _ in range(repeat):
        c0, t0 = children_cpu(), time.perf_counter()
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, env=USER_ENV)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, children_cpu() - c0)
    return wall, cpu


def bench_startup(work: Path, repeat: int) -> dict:
    exe = str(Path(sys.executable).with_name("povballoon"))
    load_now = busy_share()
    print(f"\n== 14.3 start-up (wall time a user waits, least of {repeat}; "
          f"{100 * load_now:.0f}% of the CPUs busy before)")
    if "PYTHONDONTWRITEBYTECODE" in os.environ:
        print("  (this shell sets PYTHONDONTWRITEBYTECODE: the commands run without it, "
              "with compiled modules cached as in a user's Python)")
    check_wall, check_cpu = _command([exe, "check", str(DEFAULT_SPEC)], repeat)
    folder = work / "rerender"
    subprocess.run([exe, "render", str(DEFAULT_SPEC), "-o", str(folder), "--quiet", "--quality", "preview"],
                   check=True)
    rerender_wall, rerender_cpu = _command(
        [exe, "render", str(DEFAULT_SPEC), "-o", str(folder), "--quiet", "--quality", "preview"], repeat)
    print(f"  povballoon check specs/puff.yaml:                  {check_wall:5.2f} s wall ({check_cpu:.2f} CPU-s)  "
          f"target <= 0.5 s  {verdict(check_wall <= TARGETS['check_s'])}")
    print(f"  povballoon render, unchanged (48 frames, preview): {rerender_wall:5.2f} s wall ({rerender_cpu:.2f} CPU-s)  "
          f"target <= 0.8 s  {verdict(rerender_wall <= TARGETS['rerender_s'])}")
    return {"check": check_wall, "rerender": rerender_wall, "folder": folder}


# --- 4. disk -----------------------------------------------------------------------------


def bench_disk(work: Path, rendered: Path) -> None:
    exe = str(Path(sys.executable).with_name("povballoon"))
    print("\n== 14.4 disk: the .pov text a render keeps (default storyboard, 48 frames)")

    def pov_bytes(folder: Path) -> int:
        return sum(p.stat().st_size for p in folder.iterdir() if p.name.startswith("frame_") and ".pov" in p.name)

    print(f"  --pov-files keep (default): {pov_bytes(rendered) / 1e6:7.1f} MB")
    for mode in ("gzip", "drop"):
        t = time.perf_counter()
        subprocess.run([exe, "render", str(DEFAULT_SPEC), "-o", str(rendered), "--quiet", "--quality", "preview",
                        "--pov-files", mode], check=True)
        wall = time.perf_counter() - t
        print(f"  --pov-files {mode:4s}:           {pov_bytes(rendered) / 1e6:7.1f} MB   "
              f"(from the kept files, nothing re-rendered: {wall:.2f} s)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=2, help="renders and runs per figure (the least is kept)")
    args = parser.parse_args(argv)
    print(f"povballoon bench, issue 14 ({os.cpu_count()} cores; {100 * busy_share():.0f}% of the CPUs busy "
          "at start: CPU figures are little affected, wall times are)")
    with tempfile.TemporaryDirectory(prefix="povballoon-cost-") as tmp:
        work = Path(tmp)
        bench_render_cost(work, args.repeat)
        bench_own_cpu(work, max(args.repeat, 2))
        start = bench_startup(work, max(args.repeat, 3))
        bench_disk(work, start["folder"])
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
