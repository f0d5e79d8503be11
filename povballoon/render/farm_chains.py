"""Membrane chains solved on a Dask farm (``render --scheduler``; issue 20 item 4; docs/farm.md).

The physics balloons' independent groups (``scene/parallel.py`` :func:`groups`) are solved
as the farm's tasks instead of in local processes.  There is no shared filesystem: a task
solves into a store in memory (``memo.MemoryStore``) and hands its entries back as bytes,
which the client writes into its own stores (``memo.Store.put``); the client's pass over
the frames then reads them instead of solving, frame by frame as they come
(:meth:`FarmChains.wait`, as ``parallel.Chains.wait``).
"""

from __future__ import annotations

import collections
import threading
import uuid

from ..errors import SolveError
from ..memo import MemoryStore, StageCache, Store
from ..scene.parallel import Progress, groups, state_at
from ..storyboard.model import Storyboard
from .farm import require_dask


def start_farm_chains(farm, storyboard: Storyboard, stores: tuple[Store, ...], last: int,
                      known: dict[str, int] | None = None) -> "FarmChains | None":
    """Start solving the groups' chains through frame ``last`` on ``farm`` (a Dask client or
    a scheduler's address), into ``stores``.  ``known``: balloon id -> the last frame of its
    states already in ``stores`` (``FrameBuilder.known_frames``; None: none); a group goes on
    from its balloons' least, its first task handed the stored entries that frame's states
    read (:func:`stored_entries`).  None: nothing for the farm (every state at hand, a scene
    ``scene.dynamics`` moves -- its one chain is solved by the caller --, no store, or workers
    that would make other bits: :func:`_farm_client`), nothing started."""
    known = known or {}
    starts = {ids: min(known.get(i, 0) for i in ids) for ids in groups(storyboard)}
    todo = {ids: start for ids, start in starts.items() if start < last}
    if not todo or not stores or storyboard.scene.dynamics is not None:
        return None
    client, own = _farm_client(farm)
    if client is None:
        return None
    return FarmChains(client, storyboard, stores, todo, last, own=own)


class _Reading:
    """A store over ``stores`` that keeps a copy of every entry read from them (``copies``, a
    :class:`memo.MemoryStore`) and writes nothing."""

    def __init__(self, stores: tuple[Store, ...]):
        self.stores, self.copies = stores, MemoryStore()

    def has(self, key: str) -> bool:
        return any(store.has(key) for store in self.stores)

    def read(self, key: str) -> dict | None:
        for store in self.stores:
            data = store.read(key)
            if data is not None:
                self.copies.write(key, data)
                return data
        return None

    def write(self, key: str, data: dict) -> None:
        pass

    def adopt(self, key: str, other) -> None:
        pass


def stored_entries(storyboard: Storyboard, stores: tuple[Store, ...], ids: tuple[str, ...], frame: int) -> dict[str, bytes]:
    """The entries of ``stores`` that the states of ``ids`` at ``frame`` read (their bytes, key
    -> bytes): what a task going on from ``frame`` is handed.  Read, not solved (the caller
    knows the states are there; one that is not is solved on the worker, the same bits)."""
    from ..scene.build import FrameBuilder

    reading = _Reading(stores)
    builder = FrameBuilder(storyboard, StageCache((reading,)))
    for balloon_id in ids:
        state_at(builder, balloon_id, frame)
    return reading.copies.entries


def _solver_identity() -> tuple[str, str]:
    """What a membrane state's bits depend on beyond its inputs: povballoon's code and
    libraries (the stores' salt) and the sparse factorisation at hand (``physics/linear.py``)."""
    from ..physics.linear import default_backend
    from .cache import code_fingerprint

    return code_fingerprint(), default_backend()


def _farm_client(farm):
    """(a Dask client of ``farm`` -- a client, or a scheduler's address -- whether it was
    opened here) when every worker solves as this process does (:func:`_solver_identity`), else
    (None, False): a worker with other code or another factorisation would make other bits,
    so the chains are solved here then (and the farm only renders)."""
    distributed = require_dask()
    own = isinstance(farm, str)
    try:
        client = distributed.Client(farm, timeout="10s", set_as_default=False) if own else farm
    except (OSError, TimeoutError):
        return None, False                      # the render says why, when it connects itself
    try:
        theirs = set(client.run(_solver_identity).values())
    except Exception:                           # a worker without povballoon, or none at all
        theirs = set()
    if theirs == {_solver_identity()}:
        return client, own
    if own:
        client.close()
    return None, False


#: frames of a group's chain one farm task solves: the client hears of them (and a streamed
#: render renders them) as each task ends, so fewer mean earlier frames, more mean fewer
#: round trips (a task also leaves its solver's factorisation behind: the next one makes it
#: again, the same bits)
CHUNK = 8


def solve_chunk(storyboard: Storyboard, ids: tuple[str, ...], first: int, last: int,
                before: tuple[int, dict, dict] | None) -> tuple[int, dict[str, bytes], dict[str, int]]:
    """On a farm's worker: a group's states for frames first..last, going on from the task
    before's answer ``before`` (its states, as bytes); the answer is (the last frame solved,
    the entries written -- key -> a stored result's bytes, :meth:`memo.Store.put` -- the
    results made, by stage).  A failure stops it quietly where it failed, and a chunk whose
    task before stopped short starts nothing (the client meets the failure in its own pass)."""
    from ..scene.build import FrameBuilder

    if before is not None and before[0] < first - 1:
        return before[0], {}, {}
    store = MemoryStore(before[1] if before is not None else None)
    cache = StageCache((store,))
    builder = FrameBuilder(storyboard, cache)
    reached = first - 1
    for frame in range(first, last + 1):
        try:
            for balloon_id in ids:
                state_at(builder, balloon_id, frame)
        except SolveError:
            break
        reached = frame
    return reached, {key: store.entries[key] for key in store.written}, dict(cache.made)


class FarmChains(Progress):
    """Groups' chains solved on a Dask cluster with no shared filesystem: each group's frames
    in chunks of :data:`CHUNK`, one task each (:func:`solve_chunk`), chunk k+1 depending on
    chunk k (it starts from its last states, handed over worker to worker as bytes).  As a
    chunk's task ends, a thread here writes its entries into ``stores`` (the client's builder
    then reads them instead of solving) and :meth:`wait` lets its frames go.  The tasks run
    the code a local solve runs on the same inputs (one BLAS thread: ``physics/solver.py``;
    a chain resumed from a stored state steps to the same bits, ``memo.py``), so the frames
    are byte-identical to a serial solve's (tests/test_parallel.py).  A chunk that fails, or
    a task the cluster lost, ends its group there: the caller's own pass solves on from the
    states it has, and fails where the farm failed, as a serial solve would.  ``todo``: each
    group and the last frame of its states stored here already (0: none), which its first
    task goes on from."""

    def __init__(self, client, storyboard: Storyboard, stores: tuple[Store, ...], todo: dict[tuple[str, ...], int],
                 last: int, chunk: int | None = None, own: bool = False):
        distributed = require_dask()
        self.client, self._own = client, own        # own: opened for these chains, closed with them
        super().__init__(i for ids in todo for i in ids)
        self._stores = stores
        self.made: collections.Counter = collections.Counter()    # results made on the farm, by stage
        board = self.client.scatter(storyboard, broadcast=False, hash=False)
        self._futures: dict[str, object] = {}      # key -> a chunk's future, until its answer is in
        self._chunks: dict[str, tuple[tuple[str, ...], int]] = {}      # key -> (its group, its last frame)
        self.collected = 0                  # chunks whose answers are in
        chunk = chunk or CHUNK
        for n, (ids, start) in enumerate(todo.items()):      # start: its states through it are stored here
            self._reach(ids, start)
            before = None
            if start > 0:
                before = self.client.scatter((start, stored_entries(storyboard, stores, ids, start), {}),
                                             broadcast=False, hash=False)
            for first in range(start + 1, last + 1, chunk):
                end = min(last, first + chunk - 1)
                before = self.client.submit(solve_chunk, board, ids, first, end, before, pure=False,
                                            key=f"povballoon-chain-{n}-{first:04d}-{uuid.uuid4().hex[:8]}")
                self._futures[before.key] = before
                self._chunks[before.key] = (ids, end)
        self._thread = threading.Thread(target=self._collect, args=(distributed,), name="farm-chains", daemon=True)
        self._thread.start()

    def _collect(self, distributed) -> None:
        try:
            for future in distributed.as_completed(list(self._futures.values()), loop=self.client.loop):
                ids, end = self._chunks[future.key]
                try:
                    reached, entries, made = future.result()
                except Exception:           # cancelled, or the cluster lost it: the caller solves on
                    reached, entries, made = 0, {}, {}
                first, *others = self._stores
                for key, blob in entries.items():
                    first.put(key, blob)
                    for other in others:
                        other.adopt(key, first)
                with self._changed:
                    # let go of the answer (the farm frees it once the next chunk has read it)
                    self._futures.pop(future.key, None)
                    self.collected += 1
                    self.made.update(made)
                    self._reach(ids, reached)
                    if reached < end:
                        self._end(ids)
        finally:
            self._end(i for ids, _ in self._chunks.values() for i in ids)

    def close(self, stop: bool = False) -> None:
        """Wait for the tasks (``stop``: cancel those not done) and disconnect a client opened here."""
        if stop:
            with self._changed:
                running = list(self._futures.values())
            self.client.cancel(running)
        self._thread.join(timeout=10.0 if stop else None)
        self._futures = {}
        if self._own:
            self.client.close()
