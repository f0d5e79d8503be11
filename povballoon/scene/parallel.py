"""Independent balloons' membrane chains, solved side by side in processes (issue 20 item 4).

A physics balloon's chains (its equilibria frame by frame, its presses) read that balloon
alone; another balloon enters them only through a join (the flow reads both balloons'
states the frame before the valve opens) or the scene's dynamics (one chain moves every
balloon together).  So the balloons fall into groups -- joined balloons in one, each other
balloon alone -- and the groups' chains can be solved at the same time.

:func:`start_chains` solves each group in a process of its own, with a frame builder of the
same storyboard over a stage cache on the same stores (the disk folders of the workspace):
the states it makes are written there under the keys the caller's builder asks for, which
then reads them instead of solving.  Each process says on its stdout every frame it has
stored, so the caller reads frame f as soon as every group is past it (a streamed render
starts on frame 1 while the groups solve on), not after the last group's last frame.  A
process runs the same code on the same inputs (one BLAS thread: ``physics/solver.py``), so
the states are the bits a serial solve makes and the frames byte-identical
(tests/test_parallel.py).  A group that fails stops where it
fails and says nothing: the caller's own pass in storyboard order meets the same failure
at its place (``physics.diagnose.rehearse``) and reports it as a serial solve would.

With a Dask farm (``render --scheduler``) the groups' chains are its tasks instead
(``render/farm_chains.py``, docs/farm.md): no shared filesystem, so a task solves into a store in
memory and hands its entries back as bytes, which the caller writes into its own stores.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from ..errors import SolveError
from ..memo import StageCache, Store
from ..storyboard.model import JoinTrack, Storyboard


def state_at(builder, balloon_id: str, frame: int):
    """What a render solves of a physics balloon at ``frame``: its membrane state (pressed,
    if a finger presses it), the scene's motion when dynamics moves it, None once it burst."""
    balloon = builder.storyboard.balloon(balloon_id)
    if builder.moves(balloon):                  # scene.dynamics: the scene's motion, once a frame
        return builder.motion_at(frame)
    if frame > 1 and builder.is_burst(balloon, frame - 1):     # shreds: no membrane to solve
        return None
    return builder.membrane_state(balloon, frame)


def groups(storyboard: Storyboard) -> list[tuple[str, ...]]:
    """The physics balloons in groups whose chains are independent of each other's (joined
    balloons together), in storyboard order; one group of all when the scene moves
    (``scene.dynamics``: one chain for every balloon)."""
    ids = [b.id for b in storyboard.balloons if b.physics is not None]
    if storyboard.scene.dynamics is not None:
        return [tuple(ids)] if ids else []
    group = {i: {i} for i in ids}
    for track in storyboard.timeline:
        if isinstance(track, JoinTrack) and all(i in group for i in track.balloons):
            pair = track.balloons
            merged = group[pair[0]] | group[pair[1]]
            for i in merged:
                group[i] = merged
    out, seen = [], set()
    for i in ids:
        if i not in seen:
            seen |= group[i]
            out.append(tuple(j for j in ids if j in group[i]))
    return out


def start_chains(storyboard: Storyboard, stores: tuple[Store, ...], last: int, workers: int) -> "Chains | None":
    """Start solving the physics balloons' chains through frame ``last``, the groups
    (:func:`groups`) in up to ``workers`` processes at a time, into ``stores``; the answer
    tells how far each balloon's group has got (:meth:`Chains.wait`).  None: nothing to
    gain (one group, one worker or no store), and nothing started.

    Each process is a fresh interpreter (``python -m povballoon.scene.parallel``, its task
    pickled on its stdin): a forked one would inherit the BLAS thread pool CHOLMOD's
    supernodal factorisation waits on (it hangs there), and multiprocessing's spawn runs the
    caller's main script again (a script without a ``__main__`` guard does not survive it)."""
    todo = groups(storyboard)
    workers = min(workers, len(todo))
    if workers < 2 or not stores:
        return None
    root = str(Path(__file__).resolve().parents[2])           # the folder povballoon is in
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))
    tasks = [(ids, pickle.dumps((storyboard, stores, ids, last), protocol=pickle.HIGHEST_PROTOCOL)) for ids in todo]
    return Chains(tasks, [sys.executable, "-m", __name__], env, workers)


class Progress:
    """How far the groups solved elsewhere (processes here, a farm's tasks) have got: per
    balloon the last frame whose states are in the stores, or that its group has ended.
    :meth:`wait` holds the caller's pass back until a frame's states are there; the solvers
    report by :meth:`_reach` and :meth:`_end`.  ``solving``: the balloons tracked (another is
    not waited for)."""

    def __init__(self, solving):
        self._changed = threading.Condition()       # (an RLock: the reports may nest in it)
        self._reached: dict[str, int] = {}          # balloon id -> its group's last frame stored
        self._ended: set[str] = set()               # balloons whose group has ended
        self._solving = set(solving)

    def _reach(self, ids: tuple[str, ...], frame: int) -> None:
        with self._changed:
            for i in ids:
                self._reached[i] = max(self._reached.get(i, 0), frame)
            self._changed.notify_all()

    def _end(self, ids) -> None:
        with self._changed:
            self._ended.update(ids)
            self._changed.notify_all()

    def wait(self, balloon_id: str, frame: int) -> None:
        """Return once ``balloon_id``'s group has stored its states through ``frame``, or has
        ended (failed short of it: the caller then solves, and fails, where it failed); at once
        for a balloon not solved elsewhere."""
        if balloon_id not in self._solving:
            return
        with self._changed:
            self._changed.wait_for(lambda: self._reached.get(balloon_id, 0) >= frame or balloon_id in self._ended)


class Chains(Progress):
    """Groups' chains being solved in processes, ``workers`` at a time: ``tasks`` is (the
    group's balloon ids, the pickled task its process reads on stdin), ``command`` the
    process; each writes the number of every frame it has stored on a line of its own."""

    def __init__(self, tasks: list[tuple[tuple[str, ...], bytes]], command: list[str], env: dict, workers: int):
        super().__init__(i for ids, _ in tasks for i in ids)
        self._running: list[subprocess.Popen] = []
        self._stopped = False
        self._pool = ThreadPoolExecutor(workers, thread_name_prefix="chains")
        for ids, task in tasks:
            self._pool.submit(self._run, ids, task, command, env)

    def _run(self, ids: tuple[str, ...], task: bytes, command: list[str], env: dict) -> None:
        try:
            with self._changed:
                if self._stopped:
                    return
                process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                           stderr=subprocess.DEVNULL, env=env)
                self._running.append(process)
            try:
                process.stdin.write(task)
                process.stdin.close()
            except OSError:                     # it ended before reading its task (stopped)
                pass
            for line in process.stdout:
                if line.strip().isdigit():
                    self._reach(ids, int(line))
            process.wait()
        finally:
            self._end(ids)          # a process that failed left its states so far; the caller goes on

    def close(self, stop: bool = False) -> None:
        """Wait for the processes to end; with ``stop`` (the caller stopped early: a failure,
        an interrupt) those still solving are ended (a store writes atomically: a killed one
        leaves no half state) and those not started yet never start."""
        with self._changed:
            self._stopped = stop
            if stop:
                for process in self._running:
                    if process.poll() is None:
                        process.kill()
        self._pool.shutdown(wait=True)


def _solve_group(storyboard: Storyboard, stores: tuple[Store, ...], ids: tuple[str, ...], last: int) -> int:
    """In a worker: the group's states for frames 1..last, in the order a render takes them,
    written to ``stores``, each frame's number on stdout once they are; the last frame
    solved (a failure stops it quietly)."""
    from .build import FrameBuilder

    builder = FrameBuilder(storyboard, StageCache(stores))
    for frame in range(1, last + 1):
        for balloon_id in ids:
            try:
                state_at(builder, balloon_id, frame)
            except SolveError:
                return frame - 1
        print(frame, flush=True)                # every state of the frame is in the stores
    return last


if __name__ == "__main__":                      # a worker of start_chains: its task on stdin
    _solve_group(*pickle.loads(sys.stdin.buffer.read()))
