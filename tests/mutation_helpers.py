"""Mutating a storyboard's plain data, for the loader's and the schema's property tests."""

from __future__ import annotations

import copy

#: an edit's value that deletes the entry instead of replacing it
DELETE = "DELETE"


def tree_paths(obj, path=()):
    """Every key path into nested dicts and lists (the root excluded), depth first."""
    if path:
        yield path
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
    for k, v in items:
        yield from tree_paths(v, path + (k,))


def entry_at(doc, path):
    """(the container, the key or index) of the entry at key path ``path`` in ``doc``."""
    *parent_path, last = path
    parent = doc
    for k in parent_path:
        parent = parent[k]
    return parent, last


def mutate(doc, edits):
    """A copy of ``doc`` with each edit ``(index, value)`` or ``(index, value, merge)`` applied
    at path ``index`` (modulo the paths there are then): the entry replaced by ``value``,
    deleted by :data:`DELETE`, or, with ``merge`` and a mapping on both sides, updated by it."""
    doc = copy.deepcopy(doc)
    for index, value, *merge in edits:
        paths = list(tree_paths(doc))
        if not paths:
            break
        parent, last = entry_at(doc, paths[index % len(paths)])
        if value == DELETE:
            del parent[last]
        elif merge and merge[0] and isinstance(value, dict) and isinstance(parent[last], dict):
            parent[last].update(copy.deepcopy(value))
        else:
            parent[last] = copy.deepcopy(value)
    return doc
