"""Results keyed by what they were made from: stages, chains, a bounded memory and a disk store.

A frame is a pure function of the storyboard and its number, and so is every
part of it: a balloon's rest skin, its membrane, the gas of a join, the
equilibrium of frame f.  Each such part is a **stage** (:class:`Stage`): a
function and the inputs it is called with.  Its result is kept under the
digest of exactly those inputs (:func:`key_of`) — the storyboard objects it
reads, plain values, and the keys of the stage results it reads
(:class:`Ref`) — so a result can never be served for inputs it was not made
from, whoever asks, after whatever edits.  Nobody decides by hand what is
still valid (trimesh's ``Cache``; make, for files).

A **chain** (:class:`Chain`) is a sequential stage: state_i = step(context,
state_{i-1}, input_i), state_0 given.  The key of state i is the running
digest key_i = H(key_{i-1}, input_i) over the root key (the context and the
start), so it covers exactly the inputs of steps 1..i: an edit that changes
the input of step k leaves states 0..k-1 valid, and from k on nothing old can
be picked up.  A step must be a pure function of (context, state, input): the
state holds everything the next step reads (a solver's warm data included),
so a chain resumes from any stored state — in this process, in the next
command, on another machine — with the same bits as one run from the start.
A step may also hand the next step a *live* helper (a solver holding its
factorisation) that saves work when the chain goes straight on; it must
change no bit of the result (:attr:`Chain.step`).

Where results live (:class:`StageCache`):

* small, frame-independent results (a membrane, a join's flow, a frame's
  burst peak) are kept for the cache's life;
* per-frame results (skins, chain states) in a least-recently-used memory
  bounded in bytes (:data:`MEMORY_BUDGET`), so memory stays flat however many
  frames are built;
* results of stages with a :class:`Codec` — the membrane chains' states, the
  joins' flows — also in a :class:`Store` on disk: the output folder's and the
  user's cache (:func:`user_cache_dir`), so a second command reuses the first
  one's solves; of those, memory keeps only the newest few per-frame ones
  (:attr:`StageCache.RECENT_KEPT`), the disk the rest.  A stored entry's name
  is the digest of its key and of the
  code's fingerprint: a changed storyboard or a changed povballoon never reads
  an old one.

Adding a stage: declare a :class:`Stage` (or :class:`Chain`) with its compute
function in ``scene/graph.py``, list it in ``graph.STAGES``, and ask for it
through ``StageCache.ref`` with the exact inputs the function takes
(docs/stages.md walks through one).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from .atomic import write_atomic
from .digests import digest, file_digest
from .errors import Uncached

__all__ = ["canonical", "key_of", "Stage", "Chain", "Codec", "Ref", "At", "ChainRun", "StageCache",
           "Store", "MemoryStore", "Event", "Uncached", "MEMORY_BUDGET", "user_cache_dir", "nbytes"]

#: bytes of per-frame results (skins, chain states) kept in memory; older ones are dropped
#: (and read back from the disk store, or made again, when asked for again)
MEMORY_BUDGET = 16 << 20
#: bytes the user's state cache may hold; the least recently used entries go first
USER_CACHE_BUDGET = 2 << 30


def canonical(value, files: dict[str, str] | None = None):
    """A JSON-able canonical form of a value: storyboard objects (dataclasses; their
    location fields, ``compare=False``, left out), arrays (by dtype, shape and bytes),
    paths (by name; a file's digest goes into ``files``), numbers (floats by ``repr``,
    exact), strings, sequences and mappings; a :class:`Ref` by its key."""
    files = {} if files is None else files
    if isinstance(value, (Ref, At)):
        return {"ref": value.key}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {"@": type(value).__name__}
        for f in dataclasses.fields(value):
            if f.compare:                          # path/loc/key_locs are compare=False
                out[f.name] = canonical(getattr(value, f.name), files)
        return out
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        return {"array": str(a.dtype), "shape": list(a.shape), "sha256": digest(a.tobytes())}
    if isinstance(value, Path):
        if value.is_file() and str(value) not in files:
            files[str(value)] = file_digest(value)
        return {"path": str(value)}
    if isinstance(value, (list, tuple)):
        return [canonical(v, files) for v in value]
    if isinstance(value, dict):
        return {str(k): canonical(v, files) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, float):
        return repr(value)
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, np.generic):
        return canonical(value.item(), files)
    raise TypeError(f"no canonical form for {type(value).__name__} (a stage input must be data)")


def key_of(*parts) -> str:
    """The digest of ``parts`` in canonical form (files named by a path: by their content)."""
    files: dict[str, str] = {}
    tree = canonical(list(parts), files)
    return digest(json.dumps([tree, files], sort_keys=True, ensure_ascii=False).encode("utf-8"))


def nbytes(value) -> int:
    """About how many bytes ``value`` holds (its arrays; for the memory budget)."""
    if isinstance(value, np.ndarray):
        return value.nbytes
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return 64 + sum(nbytes(getattr(value, f.name)) for f in dataclasses.fields(value))
    if isinstance(value, (list, tuple)):
        return 64 + sum(nbytes(v) for v in value)
    if isinstance(value, dict):
        return 64 + sum(nbytes(v) for v in value.values())
    return 32


# --- declarations ----------------------------------------------------------------------


@dataclass(frozen=True)
class Codec:
    """How a stage's result goes to disk and back: ``encode(value) -> {name: array or
    number}`` and ``decode(that) -> value``, exact to the bit (float64 arrays as they are)."""

    encode: Callable[[Any], dict]
    decode: Callable[[dict], Any]


@dataclass(frozen=True)
class Stage:
    """One stage: ``compute(*inputs)`` -> its result, a pure function of its inputs.

    name:      what it makes (part of every key; docs and events use it)
    compute:   the function; it receives exactly the inputs that are hashed (a
               :class:`Ref` among them is replaced by its value)
    per_frame: one result per frame (kept in the bounded memory), not one per storyboard
    codec:     persisted on disk too (see :class:`Codec`), or None: memory only
    version:   bump when the function changes what it returns for the same inputs
               (the code fingerprint covers stored results anyway)
    doc:       one line for the stage table (docs/stages.md)
    """

    name: str
    compute: Callable[..., Any]
    per_frame: bool = False
    codec: Codec | None = None
    version: int = 1
    doc: str = ""


@dataclass(frozen=True)
class Chain:
    """A sequential stage: state_i = step(context, state_{i-1}, input_i, i, live).

    step returns (state_i, live_i): the new state — everything step i+1 reads, so
    it can be stored and resumed from — and an optional live helper handed to step
    i+1 when the chain goes straight on (``None`` otherwise; a step given no live
    helper must come to the same bits from the state alone).  States are kept as
    per-frame results; ``codec`` persists them on disk."""

    name: str
    step: Callable[[Any, Any, Any, int, Any], tuple[Any, Any]]
    codec: Codec | None = None
    version: int = 1
    doc: str = ""


@dataclass(frozen=True)
class Event:
    """What the stages report while they work: ``kind`` (``"step"`` before a chain step,
    ``"stepped"`` after it), the chain's ``name``, its ``label`` (e.g. the balloon id),
    the ``index`` of the step (the frame), and the seconds it took."""

    kind: str
    name: str
    label: str
    index: int
    seconds: float = 0.0


_MISSING = object()


# --- references to results ----------------------------------------------------------------


class Ref:
    """A stage's result for given inputs: its key now, its value when asked (made once)."""

    __slots__ = ("cache", "stage", "inputs", "key", "_value")

    def __init__(self, cache: "StageCache", stage: Stage, inputs: tuple):
        self.cache, self.stage, self.inputs = cache, stage, inputs
        self.key = key_of(stage.name, stage.version, *inputs)
        self._value = _MISSING

    @property
    def value(self):
        if self._value is _MISSING:
            self._value = self.cache.value(self)
        return self._value

    def cached(self) -> bool:
        """Is the value at hand without making it (memory or disk)?"""
        return self._value is not _MISSING or self.cache.has(self.key, self.stage.codec)


class At:
    """State ``i`` of a :class:`ChainRun` as a stage input: keyed by the chain's key at i."""

    __slots__ = ("run", "index", "key")

    def __init__(self, run: "ChainRun", index: int):
        self.run, self.index = run, index
        self.key = run.key_at(index)

    @property
    def value(self):
        return self.run.state(self.index)


def _resolved(x):
    """``x`` with every :class:`Ref` and :class:`At` in it (also inside tuples) replaced by its value."""
    if isinstance(x, (Ref, At)):
        return x.value
    if type(x) is tuple and any(isinstance(v, (Ref, At, tuple)) for v in x):
        return tuple(_resolved(v) for v in x)
    return x


class ChainRun:
    """One run of a :class:`Chain`: its context, its start and its per-step inputs.

    context:  a :class:`Ref` (or value) handed to every step (e.g. the membrane)
    start:    a callable giving state 0, and ``start_key`` the digest of what it reads
    input_of: input_of(i) -> the input of step i (data, or a :class:`Ref` / :class:`At` the step
              takes the value of if it needs it; its canonical form enters the key)
    label:    names the run in events (a balloon id); frame_of(i) the frame step i makes
    context_key: what the root key digests in place of ``context``, for a context that holds
              more than the first steps read, when each step's input says the rest it reads
              (a modelling balloon's later tracks): an edit of those keeps the states before
    """

    def __init__(self, cache: "StageCache", chain: Chain, context, start: Callable[[], Any], start_key: str,
                 input_of: Callable[[int], Any], label: str = "", frame_of: Callable[[int], int] = lambda i: i,
                 context_key=None):
        self.cache, self.chain, self.context = cache, chain, context
        self.start, self.input_of, self.label, self.frame_of = start, input_of, label, frame_of
        self.key = key_of(chain.name, chain.version, context if context_key is None else context_key,
                          start_key)                                            # the root: state 0
        self._keys = [self.key]

    def key_at(self, i: int) -> str:
        """The key of state i: the running digest of the inputs of steps 1..i."""
        while len(self._keys) <= i:
            n = len(self._keys)
            self._keys.append(key_of(self._keys[-1], self.input_of(n)))
        return self._keys[i]

    def state(self, i: int):
        """State i (0: the start), from memory, the disk or by stepping on from the
        latest state at hand before it."""
        cache = self.cache
        found = cache.lookup(self.key_at(i), self.chain.codec)
        if found is not _MISSING:
            return found
        with cache.lock:
            found = cache.lookup(self.key_at(i), self.chain.codec)    # made meanwhile by another thread
            if found is not _MISSING:
                return found
            j, state = i - 1, _MISSING
            while j > 0:
                state = cache.lookup(self.key_at(j), self.chain.codec)
                if state is not _MISSING:
                    break
                j -= 1
            if state is _MISSING:
                j, state = 0, self._start()
            context = _resolved(self.context)
            live = cache.take_live(self.key_at(j))
            while j < i:
                j += 1
                step_input = self.input_of(j)
                cache.emit(Event("step", self.chain.name, self.label, self.frame_of(j)))
                t0 = time.perf_counter()
                state, live = self.chain.step(context, state, step_input, j, live)
                cache.store(self.key_at(j), state, self.chain.codec, per_frame=True)
                cache.made[self.chain.name] += 1
                cache.emit(Event("stepped", self.chain.name, self.label, self.frame_of(j),
                                 time.perf_counter() - t0))
            cache.give_live(self.key_at(i), live)
            return state

    def _start(self):
        found = self.cache.lookup(self.key, self.chain.codec)
        if found is not _MISSING:
            return found
        state = self.start()
        self.cache.store(self.key, state, self.chain.codec, per_frame=True)
        return state

    def known(self, limit: int) -> int:
        """The last i <= limit such that states 1..i are all at hand (nothing is made to tell)."""
        i = 0
        with self.cache.peeking():
            try:
                while i < limit and self.cache.has(self.key_at(i + 1), self.chain.codec):
                    i += 1
            except Uncached:
                pass
        return i


# --- the cache ------------------------------------------------------------------------------


class StageCache:
    """Every stage result of one workspace, across storyboards and drafts (see the module
    docstring).  Thread-safe; chains step under :attr:`lock` (one at a time)."""

    def __init__(self, stores: tuple["Store", ...] = (), budget: int = MEMORY_BUDGET):
        self.stores = tuple(stores)
        self.budget = budget
        self.lock = threading.RLock()            # chains step under it, one at a time
        self._mem_lock = threading.Lock()        # the memory's own bookkeeping
        self._kept: dict[str, Any] = {}
        self._frames: collections.OrderedDict[str, tuple[Any, int]] = collections.OrderedDict()
        self._recent: collections.OrderedDict[str, tuple[Any, int]] = collections.OrderedDict()
        self._bytes = 0
        self._live: collections.OrderedDict[str, Any] = collections.OrderedDict()
        self._peek = threading.local()
        self.listeners: list[Callable[[Event], None]] = []
        self.made: collections.Counter = collections.Counter()     # results made, by stage name

    # --- asking ------------------------------------------------------------------------
    def ref(self, stage: Stage, *inputs) -> Ref:
        return Ref(self, stage, inputs)

    def chain(self, chain: Chain, context, start: Callable[[], Any], start_key: str,
              input_of: Callable[[int], Any], label: str = "",
              frame_of: Callable[[int], int] = lambda i: i, context_key=None) -> ChainRun:
        return ChainRun(self, chain, context, start, start_key, input_of, label, frame_of, context_key)

    def value(self, ref: Ref):
        stage = ref.stage
        found = self.lookup(ref.key, stage.codec, stage.per_frame)
        if found is not _MISSING:
            return found
        if getattr(self._peek, "on", False):
            raise Uncached(stage.name)
        args = [_resolved(x) for x in ref.inputs]
        value = stage.compute(*args)
        self.made[stage.name] += 1
        self.store(ref.key, value, stage.codec, stage.per_frame)
        return value

    @contextlib.contextmanager
    def peeking(self) -> Iterator[None]:
        """Within: a result that is not at hand raises :class:`Uncached` instead of being made."""
        before = getattr(self._peek, "on", False)
        self._peek.on = True
        try:
            yield
        finally:
            self._peek.on = before

    # --- memory and disk -----------------------------------------------------------------
    def has(self, key: str, codec: Codec | None) -> bool:
        if key in self._kept or key in self._frames or key in self._recent:
            return True
        return codec is not None and any(store.has(key) for store in self.stores)

    def lookup(self, key: str, codec: Codec | None, per_frame: bool = True):
        if key in self._kept:
            return self._kept[key]
        with self._mem_lock:
            for held in (self._recent, self._frames):
                if key in held:
                    held.move_to_end(key)
                    return held[key][0]
        if codec is not None:
            for store in self.stores:
                data = store.read(key)
                if data is not None:
                    value = codec.decode(data)
                    self._remember(key, value, per_frame, stored=True)
                    for other in self.stores:          # a copy where it is missing (the output folder)
                        if other is not store:
                            other.adopt(key, store)
                    return value
        return _MISSING

    def store(self, key: str, value, codec: Codec | None, per_frame: bool) -> None:
        stored = codec is not None and bool(self.stores)
        self._remember(key, value, per_frame, stored)
        if stored:
            data = codec.encode(value)
            first = self.stores[0]
            first.write(key, data)
            for other in self.stores[1:]:
                other.adopt(key, first)

    def _remember(self, key: str, value, per_frame: bool, stored: bool) -> None:
        """Keep ``value`` in memory: for good (frame-independent results), among the last
        RECENT_KEPT (per-frame results the disk store has too: read back when asked again),
        or within the byte budget (the other per-frame results)."""
        if not per_frame:
            self._kept[key] = value
            return
        with self._mem_lock:
            held = self._recent if stored else self._frames
            if key in held:
                self._bytes -= held.pop(key)[1]
            size = nbytes(value)
            held[key] = (value, size)
            self._bytes += size
            while len(self._recent) > self.RECENT_KEPT:
                self._bytes -= self._recent.popitem(last=False)[1][1]
            while self._bytes > self.budget and len(self._frames) > 1:
                self._bytes -= self._frames.popitem(last=False)[1][1]

    #: per-frame results kept in memory that the disk store holds too (the chains' newest states)
    RECENT_KEPT = 16

    @property
    def memory(self) -> int:
        """Bytes of per-frame results held in memory now."""
        return self._bytes

    # --- live helpers of chains ---------------------------------------------------------------
    #: live helpers kept (a membrane solver holds its factorisation: a few MB each)
    LIVE_KEPT = 4

    def take_live(self, key: str):
        with self._mem_lock:
            return self._live.pop(key, None)

    def give_live(self, key: str, live) -> None:
        if live is None:
            return
        with self._mem_lock:
            self._live[key] = live
            while len(self._live) > self.LIVE_KEPT:
                self._live.popitem(last=False)

    # --- events ----------------------------------------------------------------------------
    def emit(self, event: Event) -> None:
        for listener in list(self.listeners):
            listener(event)


# --- the disk store ----------------------------------------------------------------------------


def user_cache_dir() -> Path:
    """The user's povballoon cache: ``$XDG_CACHE_HOME/povballoon`` (default ``~/.cache``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "povballoon"


#: a stored result's file: ``MAGIC``, the header's length (8 bytes, little endian), the header
#: (JSON: each array's name, dtype, shape and offset), then the arrays' bytes, each at a
#: multiple of 64 from the data's start.  Exact to the bit, and read with one read and no
#: per-array parsing (a frame's state is a dozen arrays; ``.npz``'s zip cost more than the
#: state's bytes when a command reads a whole chain back)
MAGIC = b"povballoon-state-1\n"
STATE_SUFFIX = ".state"
_ALIGN = 64


def _pack(arrays: dict[str, np.ndarray]) -> bytes:
    header, chunks, offset = {}, [], 0
    for name, array in arrays.items():
        array = np.asarray(array)
        if array.dtype.hasobject:
            raise TypeError(f"{name}: an object array cannot be stored")
        header[name] = [array.dtype.str, list(array.shape), offset]
        raw = array.tobytes(order="C")
        pad = -len(raw) % _ALIGN
        chunks.append(raw + b"\0" * pad)
        offset += len(raw) + pad
    head = json.dumps(header, sort_keys=True, separators=(",", ":")).encode("ascii")
    head += b" " * (-(len(MAGIC) + 8 + len(head)) % _ALIGN)
    return b"".join([MAGIC, len(head).to_bytes(8, "little"), head, *chunks])


def _unpack(blob: bytes) -> dict[str, np.ndarray]:
    """The arrays of :func:`_pack`'s ``blob``, writable (they share one buffer); ValueError if
    it is not one."""
    if not blob.startswith(MAGIC):
        raise ValueError("not a stored state")
    start = len(MAGIC) + 8
    size = int.from_bytes(blob[len(MAGIC):start], "little")
    header = json.loads(blob[start:start + size])
    buffer, base = bytearray(blob), start + size
    out = {}
    for name, (dtype, shape, offset) in header.items():
        dtype = np.dtype(dtype)
        count = int(np.prod(shape, dtype=np.int64))
        if base + offset + count * dtype.itemsize > len(buffer):
            raise ValueError("a stored state cut short")
        out[name] = np.frombuffer(buffer, dtype, count, base + offset).reshape(shape)
    return out


def _entry(key: str, data: dict) -> bytes:
    """A stored result's bytes: its arrays and its key (checked when read back)."""
    return _pack({"__key__": np.array(key), **{k: np.asarray(v) for k, v in data.items()}})


@dataclass
class Store:
    """A folder of stored stage results, one file per key (:func:`_pack`'s format).

    The file name is the digest of (salt, key); ``salt`` is povballoon's code
    fingerprint, so results of another version are never read.  Files are written
    atomically (a temporary name, then a rename): a killed run leaves none half
    written.  ``budget`` (bytes) bounds the folder: when a write takes it over, the
    least recently used files are deleted (None: unbounded, e.g. an output folder)."""

    folder: Path
    salt: str
    budget: int | None = None
    _written: int = field(default=0, repr=False)

    def path(self, key: str) -> Path:
        name = digest(f"{self.salt}:{key}".encode("ascii"))
        return self.folder / name[:2] / f"{name}{STATE_SUFFIX}"

    def has(self, key: str) -> bool:
        return self.path(key).is_file()

    def read(self, key: str) -> dict | None:
        path = self.path(key)
        try:
            data = _unpack(path.read_bytes())
            os.utime(path)                              # recently used
        except (OSError, ValueError, KeyError, TypeError):
            return None
        if data.get("__key__") is None or str(data.pop("__key__")) != key:
            return None                                 # not what the name promises: ignore it
        return data

    def write(self, key: str, data: dict) -> None:
        self.put(key, _entry(key, data))

    def put(self, key: str, blob: bytes) -> None:
        """Keep ``blob``, the bytes of an entry for ``key`` (:meth:`write`'s, or made elsewhere:
        a farm's worker's :class:`MemoryStore`); read back, it is checked like any file."""
        try:
            write_atomic(self.path(key), blob)
        except OSError:
            return                                      # a cache: a full or read-only disk loses nothing
        self._written += len(blob)
        if self.budget is not None and self._written > self.budget // 16:
            self._written = 0
            self.prune()

    def adopt(self, key: str, other: "Store") -> None:
        """Make ``other``'s entry for ``key`` one of this store's too (a hard link where the
        two folders share a file system, else a copy)."""
        mine, theirs = self.path(key), other.path(key)
        if mine.is_file() or not theirs.is_file():
            return
        try:
            mine.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(theirs, mine)
            except OSError:
                write_atomic(mine, theirs.read_bytes())
        except (OSError, FileExistsError):
            pass

    def prune(self) -> None:
        """Delete the least recently used files until the folder is within its budget."""
        if self.budget is None:
            return
        try:
            files = [(p.stat().st_mtime, p.stat().st_size, p) for p in self.folder.glob(f"*/*{STATE_SUFFIX}")]
        except OSError:
            return
        total = sum(size for _, size, _ in files)
        for _, size, path in sorted(files):
            if total <= self.budget:
                break
            path.unlink(missing_ok=True)
            total -= size


class MemoryStore:
    """A store in memory, as a worker with no shared filesystem has it: ``entries`` (key ->
    the bytes a :class:`Store` file holds) are what it was given and what it wrote;
    ``written`` the keys written here.  The bytes go back to a client, whose
    :meth:`Store.put` makes them entries of its own stores (``scene/parallel.py``)."""

    def __init__(self, entries: dict[str, bytes] | None = None):
        self.entries = dict(entries or {})
        self.written: list[str] = []

    def has(self, key: str) -> bool:
        return key in self.entries

    def read(self, key: str) -> dict | None:
        blob = self.entries.get(key)
        if blob is None:
            return None
        data = _unpack(blob)
        return data if str(data.pop("__key__", "")) == key else None

    def write(self, key: str, data: dict) -> None:
        self.entries[key] = _entry(key, data)
        self.written.append(key)

    def adopt(self, key: str, other) -> None:
        if key not in self.entries and isinstance(other, MemoryStore) and key in other.entries:
            self.entries[key] = other.entries[key]

    def prune(self) -> None:
        pass
