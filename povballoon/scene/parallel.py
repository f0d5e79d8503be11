"""Independent balloons' membrane chains, solved side by side in processes (issue 20 item 4).

A physics balloon's chains (its equilibria frame by frame, its presses) read that balloon
alone; another balloon enters them only through a join (the flow reads both balloons'
states the frame before the valve opens) or the scene's dynamics (one chain moves every
balloon together).  So the balloons fall into groups -- joined balloons in one, each other
balloon alone -- and the groups' chains can be solved at the same time.

:func:`solve_chains` solves each group in a process of its own, with a frame builder of the
same storyboard over a stage cache on the same stores (the disk folders of the workspace):
the states it makes are written there under the keys the caller's builder asks for, which
then reads them instead of solving.  A process runs the same code on the same inputs (one
BLAS thread: ``physics/solver.py``), so the states are the bits a serial solve makes and
the frames byte-identical (tests/test_parallel.py).  A group that fails stops where it
fails and says nothing: the caller's own pass in storyboard order meets the same failure
at its place (``physics.diagnose.rehearse``) and reports it as a serial solve would.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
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


def solve_chains(storyboard: Storyboard, stores: tuple[Store, ...], last: int, workers: int) -> int:
    """Solve the physics balloons' chains through frame ``last``, the groups (:func:`groups`)
    in up to ``workers`` processes, into ``stores``.  Returns the number of processes used
    (0: nothing to gain -- one group, one worker or no store -- and nothing done).

    Each process is a fresh interpreter (``python -m povballoon.scene.parallel``, its task
    pickled on its stdin): a forked one would inherit the BLAS thread pool CHOLMOD's
    supernodal factorisation waits on (it hangs there), and multiprocessing's spawn runs the
    caller's main script again (a script without a ``__main__`` guard does not survive it)."""
    todo = groups(storyboard)
    workers = min(workers, len(todo))
    if workers < 2 or not stores:
        return 0
    root = str(Path(__file__).resolve().parents[2])           # the folder povballoon is in
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p))

    def run(ids: tuple[str, ...]) -> int:
        task = pickle.dumps((storyboard, stores, ids, last), protocol=pickle.HIGHEST_PROTOCOL)
        done = subprocess.run([sys.executable, "-m", __name__], input=task, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        return done.returncode

    with ThreadPoolExecutor(workers, thread_name_prefix="chains") as pool:
        list(pool.map(run, todo))          # a process that failed left its states so far; the caller goes on
    return workers


def _solve_group(storyboard: Storyboard, stores: tuple[Store, ...], ids: tuple[str, ...], last: int) -> int:
    """In a worker: the group's states for frames 1..last, in the order a render takes them,
    written to ``stores``; the last frame solved (a failure stops it quietly)."""
    from .build import FrameBuilder

    builder = FrameBuilder(storyboard, StageCache(stores))
    for frame in range(1, last + 1):
        for balloon_id in ids:
            try:
                state_at(builder, balloon_id, frame)
            except SolveError:
                return frame - 1
    return last


if __name__ == "__main__":                      # a worker of solve_chains: its task on stdin
    _solve_group(*pickle.loads(sys.stdin.buffer.read()))
