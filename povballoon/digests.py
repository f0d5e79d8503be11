"""Content digests: the one SHA-256 helper behind every cache key, manifest entry
and editor version (a result keyed by the digest of what it read cannot be stale)."""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["digest", "file_digest"]


def digest(data: bytes) -> str:
    """SHA-256 of ``data``, as 64 lower-case hex digits."""
    return hashlib.sha256(data).hexdigest()


def file_digest(path: Path) -> str:
    """:func:`digest` of a file's bytes, read in blocks (a frame PNG need not fit twice in memory)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
