"""The workspace: one storyboard at a time, its stage cache, stores, lock and progress.

Every command and the editor work through a :class:`Workspace`, between them and
the stages:

* it holds the storyboard (loaded and checked, its warnings) and a frame builder
  for it; :meth:`Workspace.use` swaps in another storyboard — the editor's next
  draft, the next save under ``render --watch`` — with a new builder over the
  **same stage cache**, so whatever the new storyboard shares with the old one
  (a membrane's solves when only a colour changed, the frames before an edit of
  the gas) is reused, and nothing it does not (results are keyed by their inputs:
  :mod:`povballoon.memo`, ``scene/graph.py``);
* its cache persists the membranes' solved states and the joins' flows on disk: in
  the user's cache (``$XDG_CACHE_HOME/povballoon/states``) and, for a command with
  ``-o DIR``, beside the output (``DIR/povballoon-states``), so ``report`` or
  ``export-mesh`` after a ``render`` solves nothing again;
* the output folder's lock and manifest are the render pipeline's
  (:mod:`povballoon.pipeline`), which it calls with its builder;
* progress: the stages report each chain step (:class:`~povballoon.memo.Event`);
  the workspace keeps what a page shows (:meth:`Workspace.progress`: frames solved per
  balloon, the frame a finger's press is being solved for) and hands the events on
  to its listeners — nobody polls a solver.

    ws = Workspace(out_dir=Path("out/membrane"))
    warnings = ws.open("specs/membrane.yaml")
    ws.render(frames, quality="final")
"""

from __future__ import annotations

import dataclasses
import shutil
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from .errors import Diagnostic, SolveError, StoryboardError
from .memo import USER_CACHE_BUDGET, Event, StageCache, Store, user_cache_dir
from .storyboard.model import Storyboard

if TYPE_CHECKING:
    from .pipeline import RenderReport
    from .scene.build import FrameBuilder

__all__ = ["Workspace", "STATES_DIR"]

#: the folder of stored stage results beside a command's output (``-o DIR``)
STATES_DIR = "povballoon-states"


class Workspace:
    """A storyboard, the frame builder for it, and the stage cache every builder shares.

    out_dir: the output folder of the command, if any (stored states go beside its
    frames too); persist: store states on disk at all (False: memory only).
    """

    def __init__(self, out_dir: Path | None = None, *, persist: bool = True):
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.persist = persist
        self.lock = threading.RLock()          # one storyboard change, one builder walk at a time
        self.storyboard: Storyboard | None = None
        self._cache: StageCache | None = None
        self._builder: FrameBuilder | None = None
        self._progress_lock = threading.Lock()
        self._solved: dict[str, int] = {}
        self._pressing: dict[str, int] = {}
        self.listeners: list[Callable[[Event], None]] = []

    # --- the storyboard ----------------------------------------------------------------
    def open(self, spec: str | Path, strict: bool = False) -> list[Diagnostic]:
        """Load and check ``spec``, use it; returns its warnings (with ``strict`` they are
        raised as errors instead, before anything is written)."""
        from .storyboard import load

        self.use(load(spec))
        return self.warnings(strict)

    def use(self, storyboard: Storyboard) -> None:
        """Work on ``storyboard`` from now on (a new builder over the same cache)."""
        with self.lock:
            self.storyboard = storyboard
            self._builder = None
            with self._progress_lock:
                self._solved, self._pressing = {}, {}

    def warnings(self, strict: bool = False) -> list[Diagnostic]:
        """The storyboard's warnings (scene/lint.py; they build balloons only where a check
        needs them, through this workspace's builder)."""
        from .scene.lint import lint

        found, _ = lint(self.storyboard, make=lambda: self.builder)
        if found and strict:
            raise StoryboardError(found)
        return found

    def set_output(self, out_dir: Path) -> None:
        """The command's output folder (``-o DIR``): stored states go beside its frames too."""
        with self.lock:
            self.out_dir = Path(out_dir)
            if self._cache is not None and self.persist:
                self._cache.stores = self._stores()

    @property
    def cache(self) -> StageCache:
        if self._cache is None:
            self._cache = StageCache(self._stores())
            self._cache.listeners.append(self._on_event)
        return self._cache

    def _stores(self) -> tuple[Store, ...]:
        if not self.persist:
            return ()
        from .render.cache import code_fingerprint

        salt = code_fingerprint()
        stores = [Store(user_cache_dir() / "states", salt, USER_CACHE_BUDGET)]
        if self.out_dir is not None:
            stores.append(Store(self.out_dir / STATES_DIR, salt))
        return tuple(stores)

    @property
    def builder(self) -> FrameBuilder:
        """The frame builder of the current storyboard (made on first use: a ``check`` that
        builds no balloon imports no deformation stage)."""
        with self.lock:
            if self._builder is None:
                if self.storyboard is None:
                    raise ValueError("the workspace has no storyboard yet (open or use one)")
                from .scene.build import FrameBuilder

                self._builder = FrameBuilder(self.storyboard, self.cache)
                known = {b.id: self._builder.known_frames(b) for b in self.storyboard.balloons
                         if b.physics is not None}
                with self._progress_lock:
                    self._solved = known
            return self._builder

    def fresh_builder(self) -> FrameBuilder:
        """Another builder of the current storyboard over the same cache (for a thread of its
        own, e.g. the editor's render: it shares every result, no builder state)."""
        from .scene.build import FrameBuilder

        with self.lock:
            return FrameBuilder(self.storyboard, self.cache)

    # --- progress ------------------------------------------------------------------------
    def _on_event(self, event: Event) -> None:
        with self._progress_lock:
            if event.name == "equilibria" and event.kind == "stepped":
                self._solved[event.label] = max(self._solved.get(event.label, 0), event.index)
            elif event.name == "pressed":
                if event.kind == "step":
                    self._pressing[event.label] = event.index
                else:
                    self._pressing.pop(event.label, None)
        for listener in list(self.listeners):
            listener(event)

    def progress(self) -> dict:
        """{"solved": {balloon id: last frame of its membrane at hand}, "pressing": {balloon id:
        the frame a finger's press is being solved for}} (only while one is)."""
        with self._progress_lock:
            out = {"solved": dict(self._solved)}
            if self._pressing:
                out["pressing"] = dict(self._pressing)
        return out

    # --- what the commands do ---------------------------------------------------------------
    def rehearse(self, frames: list[int], budget: float | None = None, workers: int | None = None,
                 builder: FrameBuilder | None = None, on_frame: Callable[[int], None] | None = None,
                 farm=None):
        """Solve the membranes of the physics balloons through the last of ``frames``, in order,
        before anything is written (``physics.diagnose.rehearse``): a frame one cannot reach
        raises its located SolveError here (exit 2).  ``budget``: CPU seconds to stop after
        (the answer says how far it got).  The states solved are the stage cache's, so the
        frames that follow reuse them.  None when no balloon has physics (nothing is built).

        Without a budget, balloons whose chains do not depend on each other are solved in up to
        ``workers`` processes (default: the cores this process may use; ``scene/parallel.py``),
        into the stores this pass reads them from, each frame as soon as every process is
        past it.  ``builder``: the one to solve through (default: the workspace's; a thread of
        its own gets another); ``on_frame(f)``: told as every balloon's states through frame f
        exist (a streamed render then renders frame f).  ``farm`` (a Dask client or scheduler
        address): the chains are solved there instead, as tasks, and their states come back
        into the stores (``render/farm_chains.py``)."""
        balloons = [b for b in self.storyboard.balloons if b.physics is not None]
        if not balloons:
            return None
        from .physics.diagnose import rehearse
        from .scene.parallel import start_chains, state_at

        builder = builder or self.builder
        chains = None
        if budget is None and (len(balloons) > 1 or farm is not None):
            from .render.backend import available_cores

            known = {b.id: builder.known_frames(b) for b in balloons}
            last = max(frames, default=0)
            if min(known.values()) < last:
                if farm is not None:
                    from .render.farm_chains import start_farm_chains

                    chains = start_farm_chains(farm, self.storyboard, self.cache.stores, last, known)
                if chains is None:
                    chains = start_chains(self.storyboard, self.cache.stores, last, workers or available_cores())
        last_id = balloons[-1].id

        def at(balloon_id: str, frame: int):
            if chains is not None:
                chains.wait(balloon_id, frame)      # its process has stored it: read, not solved
            state = state_at(builder, balloon_id, frame)
            if on_frame is not None and balloon_id == last_id:
                on_frame(frame)
            return state
        try:
            answer = rehearse([b.id for b in balloons], at, frames, budget)
        except BaseException:
            if chains is not None:
                chains.close(stop=True)
            raise
        if chains is not None:
            chains.close()
        return answer

    def _solve_first(self, frames: list[int], workers: int | None = None) -> None:
        """:meth:`rehearse` before a command writes frames: a membrane that cannot do what the
        storyboard asks stops it with nothing written (the states it stored beside the frames
        on the way are taken away again, where their folder is new)."""
        states = None if self.out_dir is None else self.out_dir / STATES_DIR
        fresh = states is not None and not states.exists()
        try:
            self.rehearse(frames, workers=workers)
        except SolveError:
            if fresh:
                shutil.rmtree(states, ignore_errors=True)
            raise

    def compile(self, frames: list[int], out_dir: Path | None = None) -> list[Path]:
        from .pipeline import compile_frames

        self._solve_first(frames)
        return compile_frames(self.storyboard, out_dir or self.out_dir, frames, self.builder)

    def render(self, frames: list[int] | None = None, out_dir: Path | None = None, **options) -> RenderReport:
        """``pipeline.render_frames`` with this workspace's builder (options: its keywords).

        Where membranes (or the scene's motion) still have states to solve, the render streams:
        the states are solved in a thread of their own, frame by frame, and each frame is made
        and rendered as soon as its states exist (on this machine's POV-Ray or on the farm),
        while the next ones are solved.  A solve can still fail after frames are rendered, so
        the frames go to a staging folder (``atomic.Staging``), committed into the output
        folder once every state is solved and every frame rendered: a solve's failure leaves
        the output folder as it was (the located SolveError, exit 2, nothing written).  An
        interrupted render, or one POV-Ray failed, keeps the frames it finished, as before."""
        from .pipeline import render_frames

        asked = list(range(1, self.storyboard.output.frames + 1)) if frames is None else frames
        out = Path(out_dir or self.out_dir)
        if self._to_solve(asked):
            return self._render_streamed(asked, out, frames, options)
        self._solve_first(asked, options.get("jobs"))
        return render_frames(self.storyboard, out, frames, builder=self.builder, **options)

    def _to_solve(self, frames: list[int]) -> bool:
        """Some physics balloon's states for ``frames`` are not at hand yet (nothing is solved to tell)."""
        last = max(frames, default=0)
        return any(b.physics is not None and self.builder.known_frames(b) < last for b in self.storyboard.balloons)

    def _render_streamed(self, asked: list[int], out: Path, frames: list[int] | None, options: dict) -> RenderReport:
        from .atomic import Staging
        from .pipeline import _exclusive, render_frames
        from .render.cache import MANIFEST_NAME

        existed = out.exists()
        states = out / STATES_DIR
        fresh = not states.exists()
        farm = options.get("scheduler") or getattr(options.get("backend"), "client", None)
        solving = _Solving(self, asked, options.get("jobs"), farm)
        try:
            with _exclusive(out):
                staging = Staging(out, skip=(STATES_DIR,))
                solving.start()
                try:
                    report = render_frames(self.storyboard, staging.path, frames, builder=self.builder,
                                           ready=solving.wait, **options)
                    solving.finish()
                except BaseException as exc:
                    solving.stop(interrupted=isinstance(exc, KeyboardInterrupt))
                    failed = solving.error
                    if failed is not None and not isinstance(failed, _Stopped):
                        # the solve's own error (located: exit 2), whatever the render was doing:
                        # nothing written, and the states it stored beside the frames go too,
                        # where their folder is new
                        staging.discard()
                        if fresh:
                            shutil.rmtree(states, ignore_errors=True)
                        raise failed from None
                    # interrupted, or POV-Ray failed: the frames rendered so far are good (their
                    # states solved, the manifest saved with them) and kept, as a render that
                    # solved first keeps them, for the next run to go on from
                    staging.commit(last=(MANIFEST_NAME,))
                    raise
                staging.commit(last=(MANIFEST_NAME,))
        finally:
            if not existed and out.is_dir() and not any(out.iterdir()):
                out.rmdir()                     # made for this run, which wrote nothing
        return _moved(report, staging.path, out)

    def report_rows(self, balloon_id: str):
        from .output.report import report_rows

        return report_rows(self.storyboard, balloon_id, self.builder)

    def plot(self, balloon_id: str, rows) -> bytes:
        from .output.report import plot_png

        return plot_png(self.storyboard, balloon_id, rows, self.builder)

    def export_obj(self, balloon_id: str, frame: int, path: Path) -> list[Path]:
        from .output.export import export_obj

        return export_obj(self.storyboard, balloon_id, frame, path, self.builder)

    def export_glb(self, balloon_id: str, frame: int | None, path: Path) -> str:
        from .output.gltf import export_glb

        return export_glb(self.storyboard, balloon_id, frame, path, self.builder)


class _Solved(Exception):
    """The render thread's word that the solve thread stopped short of a frame (its error is
    ``_Solving.error``)."""


class _Stopped(BaseException):
    """Raised in the solve thread at its next frame once the render has stopped."""


class _Solving(threading.Thread):
    """A streamed render's solve: :meth:`Workspace.rehearse` through the last frame asked, in a
    thread of its own with a builder of its own (over the workspace's stage cache, which is
    thread-safe and steps one chain at a time); :meth:`wait` holds the render thread back
    until a frame's states exist."""

    def __init__(self, workspace: Workspace, frames: list[int], workers: int | None, farm=None):
        super().__init__(name="povballoon-solve", daemon=True)
        self._workspace, self._frames, self._workers, self._farm = workspace, frames, workers, farm
        self._builder = workspace.fresh_builder()
        self._changed = threading.Condition()
        self.solved = 0                         # every balloon's states exist through this frame
        self.done = False
        self.error: BaseException | None = None
        self._stopping = False

    def run(self) -> None:
        try:
            self._workspace.rehearse(self._frames, workers=self._workers, builder=self._builder,
                                     on_frame=self._on_frame, farm=self._farm)
            last = max(self._frames, default=0)
            self._on_frame(last)
        except BaseException as exc:            # handed to the render thread
            self.error = exc
        finally:
            with self._changed:
                self.done = True
                self._changed.notify_all()

    def _on_frame(self, frame: int) -> None:
        if self._stopping:
            raise _Stopped()
        with self._changed:
            self.solved = max(self.solved, frame)
            self._changed.notify_all()

    def wait(self, frame: int) -> None:
        """Return once every balloon's states through ``frame`` exist; raise where the solve stopped before."""
        with self._changed:
            self._changed.wait_for(lambda: self.solved >= frame or self.done)
            if self.solved < frame:
                raise _Solved(f"the physics solve stopped before frame {frame}")

    def finish(self) -> None:
        """Wait for the solve to end; raise its error, if it had one."""
        self.join()
        if self.error is not None:
            raise _Solved("the physics solve failed")

    def stop(self, interrupted: bool = False) -> None:
        """Stop at the next frame and wait for it (an interrupted user waits at most a few seconds)."""
        self._stopping = True
        self.join(timeout=5.0 if interrupted else None)


def _moved(report: RenderReport, staging: Path, out: Path) -> RenderReport:
    """``report`` with its paths in ``staging`` made the same paths in ``out``."""
    def there(path: Path) -> Path:
        return out / Path(path).relative_to(staging)
    return dataclasses.replace(report, pngs=[there(p) for p in report.pngs], outputs=[there(p) for p in report.outputs],
                               outputs_cached=[there(p) for p in report.outputs_cached])
