"""A third-party module imported at its first use, not when the module naming it is.

Every storyboard goes through the physics package's modules (their result types
are what the stage store decodes), but a command that only reads stored states —
``report`` after a ``render`` — never builds a sparse matrix.  scipy.sparse alone
costs such a command about 0.25 s of its ~1 s (it imports numpy.testing and
importlib.metadata on its way); so the physics modules name it through
:func:`lazy_module` and pay for it when they first build a matrix.

The module is imported by :func:`importlib.import_module` under the import
system's own per-module lock, so threads that first touch it together all see it
whole.  Our own modules are never imported this way: a lazy import of
``povballoon.x`` would hide a dependency from ``tests/test_layout.py``; inside
the package, defer an import by writing it in the function that needs it.
"""

from __future__ import annotations

import importlib
import sys
import types

__all__ = ["lazy_module"]


class _LazyModule(types.ModuleType):
    """Stands in for a module until an attribute is asked for, then for the module itself
    (each attribute is fetched once and kept, so later lookups cost what a module's do)."""

    def __getattr__(self, attr: str):
        if attr.startswith("__"):                 # introspection (copy, pickle, doctest) stays here
            raise AttributeError(attr)
        value = getattr(importlib.import_module(self.__name__), attr)
        setattr(self, attr, value)
        return value


def lazy_module(name: str) -> types.ModuleType:
    """``name`` (an absolute module name, e.g. ``"scipy.sparse"``) imported at the first
    attribute looked up on the result; the module itself if it is imported already."""


    return sys.modules.get(name) or _LazyModule(name)
