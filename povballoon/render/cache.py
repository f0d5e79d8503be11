"""Incremental rendering: a manifest of content hashes next to the frames.

A frame's **key** is the SHA-256 of everything its render depends on:

* the bytes of ``frame_NNNN.pov``,
* the bytes of every file it reads from the output folder — ``scene.inc`` and
  any texture or include named in a string literal of the scene (found by
  :func:`scene_inputs`, recursively through included text files),
* the POV-Ray options that shape the picture (size, antialiasing, quality;
  not the thread count, which does not change a pixel) and POV-Ray's version,
* :data:`CACHE_FORMAT`, bumped when the recipe itself changes.

The ``.pov`` text is deterministic (docs/contract.md#output-and-determinism), so the key of an
unchanged frame is unchanged and the frame is not rendered again.  The
manifest ``DIR/povballoon-manifest.json`` maps each frame to its key and the
SHA-256 of the PNG rendered from it; a frame is current when both match
(a PNG edited or deleted by hand is rendered again).  The manifest is written
atomically; a frame finished after the last write is simply rendered again
next time — never taken as done when it is not.

Animation outputs (GIF, MP4, contact sheet) get keys too, from the PNG hashes
of all frames and their own options, so an unchanged re-render skips them.

Generating a frame's text costs more than hashing it, so the manifest also
remembers, per frame, a **source key** — the storyboard's content (every
value, and the bytes of every file it names), the frame number and a
fingerprint of povballoon's own code and templates — and the digest of the
text made from it.  When the source key is unchanged and the ``.pov`` on disk
still has that digest, the text is read back instead of generated (a frame is
a pure function of storyboard and frame number, so it would come out the
same).  The render decision is still made on the text's own key above, computed
from the text's digest and the files it reads (both remembered with the source
key): an unchanged frame is decided without reading its ``.pov`` at all, so a
render whose ``.pov`` files were compressed or dropped (``--pov-files``) keeps
its cache.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.resources
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping

import numpy as np

from ..atomic import write_atomic
from ..digests import digest, file_digest
from ..memo import canonical

CACHE_FORMAT = 2
MANIFEST_NAME = "povballoon-manifest.json"

#: a POV-Ray string literal: "..." without escapes or line breaks
_STRING = re.compile(rb'"([^"\\\r\n]{1,255})"')
#: referenced files whose contents are scanned for further references
_TEXT_SUFFIXES = (".inc", ".pov", ".mcr", ".ini")


def _inside(folder: Path, name: str) -> Path | None:
    """``folder/name`` if ``name`` is a relative path to a file inside ``folder``."""
    if not name or name.startswith(("/", "\\")) or ".." in Path(name).parts:
        return None
    path = folder / name
    return path if path.is_file() else None


class SceneInputs:
    """The files of the output folder a scene reads, and their digests.

    Memoised per instance (one render run: the shared files do not change
    while frames are generated), so ``scene.inc`` and textures are read and
    hashed once however many frames name them.
    """

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self._refs: dict[str, tuple[str, ...]] = {}
        self._digests: dict[str, str] = {}

    def _references(self, text: bytes) -> list[str]:
        names = []
        for m in _STRING.finditer(text):
            try:
                name = m.group(1).decode("utf-8")
            except UnicodeDecodeError:
                continue
            if _inside(self.folder, name) is not None:
                names.append(name)
        return names

    def _file_refs(self, name: str) -> tuple[str, ...]:
        if name not in self._refs:
            self._refs[name] = ()            # guards against include cycles
            path = self.folder / name
            if name.endswith(_TEXT_SUFFIXES):
                self._refs[name] = tuple(self._references(path.read_bytes()))
        return self._refs[name]

    def of(self, pov_text: bytes) -> list[str]:
        """Every file ``pov_text`` reads (directly or through includes), sorted."""
        seen: set[str] = set()
        todo = self._references(pov_text)
        while todo:
            name = todo.pop()
            if name in seen:
                continue
            seen.add(name)
            todo.extend(self._file_refs(name))
        return sorted(seen)

    def digest(self, name: str) -> str:
        if name not in self._digests:
            self._digests[name] = file_digest(self.folder / name)
        return self._digests[name]

    def digests(self, names: Iterable[str]) -> dict[str, str]:
        return {name: self.digest(name) for name in names}


def _package_sources(folder, prefix: str = ""):
    """(relative name, bytes) of every ``.py`` file under ``folder`` (a Traversable:
    a directory, or a folder inside a wheel or zip), sorted by name."""
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        name = prefix + entry.name
        if entry.is_dir():
            if entry.name != "__pycache__":
                yield from _package_sources(entry, name + "/")
        elif entry.name.endswith(".py"):
            yield name, entry.read_bytes()


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Digest of povballoon's modules and templates, and the numeric libraries' versions."""
    from ..scene.templates import template_sources

    h = hashlib.sha256()
    for name, data in _package_sources(importlib.resources.files("povballoon")):
        h.update(name.encode() + b"\0" + data + b"\0")
    for name, text in template_sources().items():
        h.update(name.encode() + b"\0" + text.encode() + b"\0")
    # from the installed distributions: importing scipy and jinja2 for their
    # __version__ would cost an unchanged re-render ~0.15 s
    from importlib.metadata import version

    versions = [sys.version, np.__version__, version("scipy"), version("jinja2"), version("pillow")]
    h.update(json.dumps(versions).encode())
    return h.hexdigest()


def _default_font_identity() -> list | None:
    """Which default CJK font text textures use (path, size, time; not its 5 MB of bytes)."""
    try:
        from ..storyboard.fonts import default_font

        font = default_font()
        st = Path(font).stat()
        return [str(font), st.st_size, st.st_mtime_ns]
    except Exception:                       # no font: text textures fail on their own
        return None


def storyboard_digest(storyboard) -> str:
    """Digest of everything a storyboard says, the files it names (and the default
    font), and povballoon's code."""
    files: dict[str, str] = {}
    tree = canonical(storyboard, files)
    head = {"format": CACHE_FORMAT, "code": code_fingerprint(), "files": files,
            "default_font": _default_font_identity()}
    return digest(json.dumps([head, tree], sort_keys=True).encode("utf-8"))


def source_key(storyboard_digest_: str, frame: int) -> str:
    return digest(f"{storyboard_digest_}:{frame}".encode("ascii"))


def frame_key(pov_digest: str, inputs: Mapping[str, str], options: Iterable[str],
              povray_version: str) -> str:
    """The cache key of one frame (see the module docstring); ``pov_digest``: the text's :func:`digest`."""
    head = json.dumps({"format": CACHE_FORMAT, "povray": povray_version, "options": list(options),
                       "inputs": sorted(inputs.items()), "pov": pov_digest}, sort_keys=True)
    return digest(head.encode("utf-8"))


def outputs_key(frame_pngs: Iterable[str], options: Mapping[str, object]) -> str:
    """The key of an animation output: the PNG digests in order, and its options."""
    h = hashlib.sha256(json.dumps({"format": CACHE_FORMAT, "options": options},
                                  sort_keys=True, default=str).encode("utf-8"))
    for d in frame_pngs:
        h.update(d.encode("ascii"))
    return h.hexdigest()


@dataclass
class FrameEntry:
    key: str          # frame_key of the scene the PNG was rendered from
    png: str          # SHA-256 of the PNG bytes


class Manifest:
    """``DIR/povballoon-manifest.json``: what was rendered from what."""

    def __init__(self, path: Path, frames: dict[int, FrameEntry] | None = None,
                 outputs: dict[str, str] | None = None,
                 made: dict[str, tuple[str, dict[str, str]]] | None = None,
                 povray: dict[str, str] | None = None):
        self.path = Path(path)
        self.frames: dict[int, FrameEntry] = frames or {}
        self.outputs: dict[str, str] = outputs or {}
        #: generated files by what made them: name ("frame_0001", "scene") ->
        #: (source key, {file name: digest})
        self.made: dict[str, tuple[str, dict[str, str]]] = made or {}
        #: the output-folder files each generated frame text reads (SceneInputs.of)
        self.inputs: dict[str, tuple[str, ...]] = {}
        #: [size, mtime_ns] of kept .pov files when last known to hold their text
        self.stats: dict[str, list[int]] = {}
        #: POV-Ray versions by binary ("path|mtime_ns|size"): asking costs ~0.2 s
        self.povray: dict[str, str] = povray or {}
        self._dirty = False

    @classmethod
    def load(cls, folder: Path) -> "Manifest":
        """The manifest in ``folder``; empty when missing, unreadable or of another format."""
        path = Path(folder) / MANIFEST_NAME
        try:
            data = json.loads(path.read_text("utf-8"))
            if data.get("format") != CACHE_FORMAT:
                return cls(path)
            frames = {int(f): FrameEntry(e["key"], e["png"]) for f, e in data["frames"].items()}
            outputs = {str(k): str(v) for k, v in data.get("outputs", {}).items()}
            made = {str(k): (str(e["source"]), {str(n): str(d) for n, d in e["files"].items()})
                    for k, e in data.get("made", {}).items()}
            povray = {str(k): str(v) for k, v in data.get("povray", {}).items()}
            manifest = cls(path, frames, outputs, made, povray)
            manifest.inputs = {str(k): tuple(str(n) for n in e["inputs"])
                               for k, e in data.get("made", {}).items() if "inputs" in e}
            manifest.stats = {str(k): [int(x) for x in v] for k, v in data.get("stats", {}).items()}
            return manifest
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return cls(path)

    # --- generated files, by the source they were made from ---------------------
    def known_files(self, name: str, source: str, folder: Path) -> dict[str, bytes] | None:
        """The files made as ``name`` from ``source`` before, if every one is still as made."""
        entry = self.made.get(name)
        if entry is None or entry[0] != source:
            return None
        found = {}
        for file, expected in entry[1].items():
            try:
                data = (Path(folder) / file).read_bytes()
            except OSError:
                return None
            if digest(data) != expected:
                return None
            found[file] = data
        return found

    def record_files(self, name: str, source: str, files: Mapping[str, bytes],
                     inputs: Iterable[str] | None = None) -> None:
        """Remember what ``files`` were made from; ``inputs``: the folder's files they read."""
        entry = (source, {file: digest(data) for file, data in sorted(files.items())})
        if self.made.get(name) != entry:
            self.made[name] = entry
            self._dirty = True
        if inputs is not None and self.inputs.get(name) != tuple(inputs):
            self.inputs[name] = tuple(inputs)
            self._dirty = True

    def made_from(self, name: str, source: str) -> tuple[dict[str, str], tuple[str, ...]] | None:
        """({file: digest}, inputs) of what was made as ``name`` from ``source``, without
        looking at the files (they may since have been compressed or dropped)."""
        entry = self.made.get(name)
        if entry is None or entry[0] != source or name not in self.inputs:
            return None
        return entry[1], self.inputs[name]

    def note_stat(self, path: Path) -> None:
        """Remember ``path``'s size and modification time (it holds what it should)."""
        st = Path(path).stat()
        value = [st.st_size, st.st_mtime_ns]
        if self.stats.get(Path(path).name) != value:
            self.stats[Path(path).name] = value
            self._dirty = True

    def same_stat(self, path: Path) -> bool:
        """Has ``path`` the size and modification time noted by :meth:`note_stat`?"""
        try:
            st = Path(path).stat()
        except OSError:
            return False
        return self.stats.get(Path(path).name) == [st.st_size, st.st_mtime_ns]

    def povray_version(self, exe: str, ask: Callable[[], str]) -> str:
        """POV-Ray's version, asked only when the binary changed since it was last asked."""
        try:
            st = Path(exe).stat()
        except OSError:
            return ask()
        ident = f"{exe}|{st.st_mtime_ns}|{st.st_size}"
        if ident not in self.povray:
            self.povray = {ident: ask()}
            self._dirty = True
        return self.povray[ident]

    def is_current(self, frame: int, key: str, png: Path) -> bool:
        """Was ``png`` rendered from a scene with ``key``, and is it untouched?"""
        entry = self.frames.get(frame)
        if entry is None or entry.key != key:
            return False
        try:
            return file_digest(png) == entry.png
        except OSError:
            return False

    def record(self, frame: int, key: str, png_digest: str) -> None:
        self.frames[frame] = FrameEntry(key, png_digest)
        self._dirty = True

    def forget(self, frame: int) -> None:
        if self.frames.pop(frame, None) is not None:
            self._dirty = True

    def output_current(self, name: str, key: str, path: Path) -> bool:
        return self.outputs.get(name) == key and Path(path).is_file()

    def record_output(self, name: str, key: str) -> None:
        self.outputs[name] = key
        self._dirty = True

    def save(self, force: bool = False) -> None:
        """Write the manifest atomically (only when something changed, unless ``force``)."""
        if not (self._dirty or force):
            return
        data = {
            "format": CACHE_FORMAT,
            "frames": {f"{f:04d}": {"key": e.key, "png": e.png} for f, e in sorted(self.frames.items())},
            "outputs": dict(sorted(self.outputs.items())),
            "made": {k: {"source": src, "files": files,
                         **({"inputs": list(self.inputs[k])} if k in self.inputs else {})}
                     for k, (src, files) in sorted(self.made.items())},
            "povray": dict(sorted(self.povray.items())),
            "stats": dict(sorted(self.stats.items())),
        }
        write_atomic(self.path, json.dumps(data, indent=1, sort_keys=True) + "\n")
        self._dirty = False
