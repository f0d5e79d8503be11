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
    def rehearse(self, frames: list[int], budget: float | None = None, workers: int | None = None):
        """Solve the membranes of the physics balloons through the last of ``frames``, in order,
        before anything is written (``physics.diagnose.rehearse``): a frame one cannot reach
        raises its located SolveError here (exit 2).  ``budget``: CPU seconds to stop after
        (the answer says how far it got).  The states solved are the stage cache's, so the
        frames that follow reuse them.  None when no balloon has physics (nothing is built).

        Without a budget, balloons whose chains do not depend on each other are solved first
        in up to ``workers`` processes (default: the cores this process may use;
        ``scene/parallel.py``), into the stores this pass then reads them from."""
        balloons = [b for b in self.storyboard.balloons if b.physics is not None]
        if not balloons:
            return None
        from .physics.diagnose import rehearse
        from .scene.parallel import solve_chains, state_at

        builder = self.builder
        if budget is None and len(balloons) > 1:
            from .render.backend import available_cores

            known = min((builder.known_frames(b) for b in balloons), default=0)
            last = max(frames, default=0)
            if known < last:
                solve_chains(self.storyboard, self.cache.stores, last, workers or available_cores())
        return rehearse([b.id for b in balloons], lambda i, f: state_at(builder, i, f), frames, budget)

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
        """``pipeline.render_frames`` with this workspace's builder (options: its keywords)."""
        from .pipeline import render_frames

        self._solve_first(list(range(1, self.storyboard.output.frames + 1)) if frames is None else frames,
                          options.get("jobs"))
        return render_frames(self.storyboard, out_dir or self.out_dir, frames, builder=self.builder, **options)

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
