"""The command line (docs/contract.md#command-line).

    povballoon check SPEC.yaml [--strict]
    povballoon compile SPEC.yaml -o DIR
    povballoon render SPEC.yaml -o DIR [--frames 1-10,20] [--jobs N] [--quality preview|final]
                                       [--force] [--quiet] [--scheduler ADDRESS] [--onion [STAGES]]
                                       [--pov-files keep|gzip|drop]
    povballoon export-mesh SPEC.yaml --frame N --balloon ID -o FILE.obj   (+ FILE.mtl, FILE_skin.png)
    povballoon export-mesh SPEC.yaml (--frame N | --all-frames) --balloon ID -o FILE.glb
    povballoon schema
    povballoon import-svg FILE.svg [--scale S] [--at A] [--moduli M]
    povballoon design TARGET.yaml --balloon ID --ratio R -o DESIGNED.yaml
    povballoon edit SPEC.yaml [--port N] [--no-browser]
    povballoon render SPEC.yaml -o DIR --watch            (re-render on every save)

Errors a user can cause are printed as messages (never tracebacks): storyboard
errors as ``FILE:LINE:COL: key.path: message`` with exit status 2.
"""

from __future__ import annotations

import argparse
import difflib
import json
import re
import sys
import tempfile
from pathlib import Path

from .errors import PovballoonError, RenderError, StoryboardError, UsageError, one_line

__all__ = ["UsageError", "build_parser", "main", "parse_frames"]


_FRAME_NUMBER = re.compile(r"[0-9]{1,9}\Z")
#: CPU seconds ``check`` spends solving membranes (physics balloons) before it says how far it got
CHECK_BUDGET = 8.0


def parse_frames(text: str | None, total: int, option: str = "--frames") -> list[int]:
    """``"1-10,20"`` → [1..10, 20], checked against 1..total; None → all frames."""
    if text is None:
        return list(range(1, total + 1))
    frames: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        lo_s, dash, hi_s = part.partition("-")
        if not (_FRAME_NUMBER.match(lo_s) and (not dash or _FRAME_NUMBER.match(hi_s))):
            raise UsageError(f"{option}: cannot read {part!r} (expected frame numbers, e.g. 1-10,20)")
        lo = int(lo_s)
        hi = int(hi_s) if dash else lo
        if lo > hi:
            raise UsageError(f"{option}: reversed range {part!r} (expected first <= last)")
        if lo < 1 or hi > total:
            raise UsageError(f"{option}: {part!r} is outside the storyboard's frames "
                             f"(expected frames within 1-{total})")
        frames.update(range(lo, hi + 1))
    return sorted(frames)


def output_dir(text: str) -> Path:
    """``-o DIR`` for compile and render, checked before anything is written.

    DIR may exist (a folder) or not (it is created later, with its parents); the
    nearest existing folder above it must be one we can write in.
    """
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"-o: {text!r} is a file (expected a folder for the frames; "
                         "it is created if missing)")
    _check_writable(path if path.is_dir() else path.parent, text)
    return path


def output_file(text: str, option: str = "-o", example: str = "balloon.obj") -> Path:
    """``-o FILE`` for export-mesh (``--plot FILE`` for report): not a folder, in a folder
    we can write in."""
    path = Path(text)
    if path.is_dir():
        raise UsageError(f"{option}: {text!r} is a folder (expected a file name, e.g. {example})")
    _check_writable(path.parent, text)
    return path


def _check_writable(folder: Path, text: str) -> None:
    """The nearest existing ancestor of ``folder`` must be a folder we can create files in
    (probed with a temporary file, removed at once: permission bits do not tell for root
    or for read-only file systems)."""
    existing = folder
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        raise UsageError(f"-o: cannot create {text!r}: {str(existing)!r} is a file (expected a folder)")
    try:
        with tempfile.TemporaryFile(dir=existing, prefix=".povballoon-probe-"):
            pass
    except OSError as err:
        raise UsageError(f"-o: cannot write in {str(existing)!r}: {err.strerror or err} "
                         "(expected a folder you can write in)") from None


def _open(args, workspace=None):
    """The workspace (:mod:`povballoon.workspace`) of ``args.spec``: the storyboard loaded
    and checked, its warnings printed on stderr.  With ``--strict`` a warning is an error:
    they are raised together (exit 2) before anything is written."""
    from .workspace import Workspace

    workspace = workspace or Workspace()
    for warning in workspace.open(args.spec, strict=getattr(args, "strict", False)):
        print(warning, file=sys.stderr)
    return workspace


def _say_bursts(ws) -> None:
    """Print on stderr at which frame each balloon of the workspace bursts (``lint.burst_notes``;
    nothing is built when none can burst)."""
    from .scene.lint import burst_notes, can_burst

    if can_burst(ws.storyboard):
        for note in burst_notes(ws.builder):
            print(note, file=sys.stderr)


def cmd_check(args) -> int:
    ws = _open(args)
    sb = ws.storyboard
    # what render would fail on: the membranes solved (for CHECK_BUDGET CPU-s, or all with --full)
    done = ws.rehearse(list(range(1, sb.output.frames + 1)), None if args.full else CHECK_BUDGET)
    _say_bursts(ws)
    n = len(sb.balloons)
    note = done.note() if done is not None else None
    print(f"{args.spec}: ok ({n} balloon{'s' if n != 1 else ''}, {sb.output.frames} frames)"
          + (f"; {note}" if note else ""))
    return 0


def cmd_compile(args) -> int:
    ws = _open(args)
    frames = parse_frames(args.frames, ws.storyboard.output.frames)
    ws.set_output(output_dir(args.output))
    paths = ws.compile(frames)
    print(f"wrote {len(paths)} frame(s) to {args.output}")
    return 0


def cmd_render(args) -> int:
    from .progress import Progress
    from .workspace import Workspace

    if args.jobs is not None and args.jobs < 1:
        raise UsageError("--jobs: must be >= 1")
    if args.onion is not None and args.onion < 2:
        raise UsageError("--onion: needs at least 2 stages")
    if args.scheduler is not None:
        from .render.farm import require_dask
        require_dask()
    ws = Workspace(output_dir(args.output))      # --watch: one workspace, its cache kept across saves

    def render_once(_warnings=None) -> None:
        if not args.quiet:
            _say_bursts(ws)
        frames = parse_frames(args.frames, ws.storyboard.output.frames)
        with Progress(len(frames), mode="quiet" if args.quiet else "auto") as progress:
            report = ws.render(frames, jobs=args.jobs, quality=args.quality, force=args.force, progress=progress,
                               scheduler=args.scheduler, onion=args.onion, pov_files=args.pov_files)
        if not args.quiet:
            made = [p.name for p in report.outputs] + [f"{p.name} (unchanged)" for p in report.outputs_cached]
            tail = f"; {', '.join(made)}" if made else ""
            print(f"rendered {len(report.rendered)} frame(s), {len(report.cached)} unchanged, "
                  f"in {args.output}{tail}", flush=True)

    if args.watch:
        from .editor.watch import watch
        return watch(args.spec, lambda: _open(args, ws), render_once)
    render_once(_open(args, ws))
    return 0


def cmd_edit(args) -> int:
    from .editor import serve

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port: {args.port} is not a port (expected 0-65535; 0 = any free port)")
    return serve(args.spec, port=args.port, open_browser=not args.no_browser)


def _check_balloon(sb, balloon: str) -> None:
    ids = [b.id for b in sb.balloons]
    if balloon not in ids:
        close = difflib.get_close_matches(balloon, ids, n=1)
        hint = f"did you mean '{close[0]}'?" if close else "expected one of: " + ", ".join(ids)
        raise UsageError(f"--balloon: no balloon '{balloon}' ({hint})")


def cmd_export_mesh(args) -> int:
    ws = _open(args)
    total = ws.storyboard.output.frames
    if args.all_frames and args.frame is not None:
        raise UsageError("--frame and --all-frames: give one of them (a frame, or the whole animation)")
    if not args.all_frames and args.frame is None:
        raise UsageError("--frame: missing (expected --frame N, or --all-frames with -o FILE.glb)")
    if args.frame is not None and not 1 <= args.frame <= total:
        raise UsageError(f"--frame: {args.frame} is outside the storyboard's frames (expected 1-{total})")
    _check_balloon(ws.storyboard, args.balloon)
    path = output_file(args.output)
    kind = path.suffix.lower()
    if kind not in (".obj", ".glb"):
        raise UsageError(f"-o: {args.output!r} is neither .obj nor .glb (expected FILE.obj or FILE.glb)")
    if args.all_frames and kind != ".glb":
        raise UsageError("--all-frames: an OBJ holds one frame (expected -o FILE.glb for the animation)")
    if kind == ".obj":
        written = ws.export_obj(args.balloon, args.frame, path)
        print("wrote " + ", ".join(str(p) for p in written))
        return 0
    note = ws.export_glb(args.balloon, None if args.all_frames else args.frame, path)
    print(f"wrote {args.output}" + (f" ({note})" if note else ""))
    return 0


def cmd_report(args) -> int:
    from .output.report import report_csv, write_plot

    ws = _open(args)
    _check_balloon(ws.storyboard, args.balloon)
    plot = output_file(args.plot, "--plot", "pressure.png") if args.plot else None
    rows = ws.report_rows(args.balloon)
    png = ws.plot(args.balloon, rows) if plot is not None else None
    sys.stdout.write(report_csv(rows))
    if png is not None:
        write_plot(plot, png)
    return 0


def cmd_design(args) -> int:
    from .design.command import run

    if not args.ratio > 1.0:
        raise UsageError(f"--ratio: must be > 1 (got {args.ratio:g}; the balloon is blown up from its rest "
                         "shape to this many times its rest volume)")
    if args.max_iterations < 1:
        raise UsageError(f"--max-iterations: must be >= 1 (got {args.max_iterations})")
    output = output_file(args.output, example="designed.yaml")
    match = run(args.spec, args.balloon, args.ratio, output, args.max_iterations)
    print(f"wrote {args.output} (its last frame is within RMS {100 * match.rms:.2f}%, "
          f"max {100 * match.max:.2f}% of the target's size)")
    return 0


def cmd_schema(args) -> int:
    from .storyboard import schema

    json.dump(schema(), sys.stdout, indent=2, ensure_ascii=False, sort_keys=True)
    sys.stdout.write("\n")
    return 0


def cmd_import_svg(args) -> int:
    """Print the keyframe of an SVG file's first closed path as storyboard YAML."""
    from .errors import Loc
    from .storyboard.svg import SvgError, keyframe_yaml, svg_section

    path = Path(args.svg)
    if not path.is_file():
        why = "not a file" if path.exists() else "file not found"
        raise StoryboardError.at(Loc(args.svg, 0, 0), "", f"{why}: {args.svg!r} (expected an SVG file)")
    if not args.scale > 0:
        raise UsageError(f"--scale: must be > 0 (got {args.scale:g})")
    if not args.moduli > 0:
        raise UsageError(f"--moduli: must be > 0 (got {args.moduli:g})")
    try:
        points = svg_section(path, args.scale)
    except SvgError as err:
        raise StoryboardError.at(Loc(args.svg, *err.position), "", str(err)) from None
    sys.stdout.write(f"# from {path.name}: its first closed path, centred, y up, scale {args.scale:g}\n")
    sys.stdout.write(keyframe_yaml(points, args.at, args.moduli))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="povballoon", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    strict = {"action": "store_true", "help": "treat warnings as errors (exit 2, nothing written)"}
    p = sub.add_parser("check", help="validate a storyboard")
    p.add_argument("spec", metavar="SPEC.yaml")
    p.add_argument("--strict", **strict)
    p.add_argument("--full", action="store_true",
                   help=f"solve every frame's membrane, however long it takes (default: for {CHECK_BUDGET:g} "
                        "CPU seconds, saying how far it got)")
    p.set_defaults(func=cmd_check)

    for name, func, help_ in (("compile", cmd_compile, "write frame_NNNN.pov files, no rendering"),
                              ("render", cmd_render, "compile and render the frames with POV-Ray")):
        p = sub.add_parser(name, help=help_)
        p.add_argument("spec", metavar="SPEC.yaml")
        p.add_argument("-o", "--output", required=True, metavar="DIR")
        p.add_argument("--frames", metavar="LIST", help="e.g. 1-10,20 (default: all)")
        p.add_argument("--strict", **strict)
        if name == "render":
            p.add_argument("--jobs", type=int, metavar="N",
                           help="cores to keep busy with POV-Ray (default and at most: all cores)")
            p.add_argument("--quality", choices=("preview", "final"), default="final")
            p.add_argument("--force", action="store_true",
                           help="render every frame, even those whose scene is unchanged")
            p.add_argument("--quiet", action="store_true", help="no progress bar or messages")
            p.add_argument("--scheduler", metavar="ADDRESS",
                           help="render on a Dask distributed cluster, e.g. tcp://host:8786 (docs/farm.md)")
            p.add_argument("--onion", type=int, nargs="?", const=5, metavar="STAGES",
                           help="also write onion_skin.png: STAGES stages overlaid, fading (default 5)")
            p.add_argument("--watch", action="store_true",
                           help="keep running: re-render the changed frames whenever SPEC.yaml is saved")
            p.add_argument("--pov-files", choices=("keep", "gzip", "drop"), default="keep",
                           help="what to keep of each frame's .pov once it is rendered: keep it (default), "
                                "gzip it to frame_NNNN.pov.gz, or drop it; unchanged frames stay cached")
        p.set_defaults(func=func)

    p = sub.add_parser("export-mesh", help="write one balloon as OBJ (+ MTL) or glTF binary (GLB)")
    p.add_argument("spec", metavar="SPEC.yaml")
    p.add_argument("--frame", type=int, metavar="N")
    p.add_argument("--all-frames", action="store_true",
                   help="the whole animation (GLB only): morph targets played at the storyboard's fps")
    p.add_argument("--balloon", required=True, metavar="ID")
    p.add_argument("-o", "--output", required=True, metavar="FILE.obj|FILE.glb")
    p.add_argument("--strict", **strict)
    p.set_defaults(func=cmd_export_mesh)

    p = sub.add_parser("edit", help="shape the balloons in the browser (a local editor)")
    p.add_argument("spec", metavar="SPEC.yaml")
    p.add_argument("--port", type=int, default=0, metavar="N", help="port on 127.0.0.1 (default: any free one)")
    p.add_argument("--no-browser", action="store_true", help="only print the URL")
    p.set_defaults(func=cmd_edit)

    p = sub.add_parser("report", help="CSV per frame: volume ratio, pressure, max stretch of one balloon")
    p.add_argument("spec", metavar="SPEC.yaml")
    p.add_argument("--balloon", required=True, metavar="ID")
    p.add_argument("--plot", metavar="FILE.png", help="also draw pressure against volume (matplotlib)")
    p.add_argument("--strict", **strict)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("design", help="the rest keyframes that inflate into a balloon drawn as it should "
                                      "look blown up (docs/design.md)")
    p.add_argument("spec", metavar="TARGET.yaml")
    p.add_argument("--balloon", required=True, metavar="ID", help="the physics balloon to design")
    p.add_argument("--ratio", required=True, type=float, metavar="R",
                   help="inflated volume over rest volume at the last frame (> 1)")
    p.add_argument("-o", "--output", required=True, metavar="DESIGNED.yaml")
    p.add_argument("--max-iterations", type=int, default=80, metavar="N",
                   help="give up after N outer iterations in all (default 80)")
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("schema", help="print the storyboard's JSON Schema")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("import-svg", help="print an SVG's first closed path as a keyframe (YAML)")
    p.add_argument("svg", metavar="FILE.svg")
    p.add_argument("--scale", type=float, default=1.0, help="storyboard units per SVG unit (default 1)")
    p.add_argument("--at", type=float, default=0.0, help="the keyframe's `at` (default 0)")
    p.add_argument("--moduli", type=float, default=1.0, help="the keyframe's modulus (default 1)")
    p.set_defaults(func=cmd_import_svg)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except StoryboardError as err:
        print(err, file=sys.stderr)
        return err.exit_code
    except PovballoonError as err:
        # a located error is a diagnostic (FILE:LINE:COL: key.path: ...), the rest are prefixed
        text = str(err) if err.loc is not None else f"povballoon: {err}"
        # a RenderError is its message, then POV-Ray's own lines; anything else is one line
        lines = text.split("\n") if isinstance(err, RenderError) else [text]
        print("\n".join(one_line(line) for line in lines), file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("povballoon: interrupted", file=sys.stderr)
        return 130
    except OSError as err:
        # the machine refused a read or write the checks above could not foresee
        # (disk full, a folder removed or made read-only while running)
        where = f"{err.filename}: " if err.filename else ""
        print(f"povballoon: {where}{err.strerror or err}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
