"""The storyboard as the editor holds it: the user's text, edited in place.

The editor never re-serialises a storyboard.  An edit names a key path
(``["balloons", 0, "keyframes", 2, "points", 1, 0]``) and a new value; the
text of exactly the YAML node at that path is replaced (or a sequence item is
inserted or deleted), and everything else — comments, key order, flow or block
style, alignment, quoting, how each untouched number was written — stays as it
was, byte for byte.  A round-tripping dumper cannot promise that: ruamel.yaml
re-flows a flow mapping that spans two lines (specs/squash.yaml's tracks) and
drops the alignment inside flow mappings (specs/life.yaml), so the edits are
spliced into the text at the nodes' own marks instead (PyYAML's composer gives
the start and end of every node).

Values shown to the page come from the loader's located tree (the YAML 1.2
core schema the storyboard is read with), and every draft is validated by the
storyboard loader itself, so the editor's errors are the compiler's errors.

    doc = Document.read(path)
    doc = doc.apply([{"op": "set", "path": [...], "value": 0.3}])   # a new Document
    doc.problems()          # [] or the loader's located diagnostics
    doc.save(path, expected_digest)      # atomic; refuses an invalid draft or an outside edit

Undo and redo keep whole texts (:class:`History`), not inverse edits: a value
set back is not always spelled as it was (``0.70`` would come back ``0.7``), a
text restored is, byte for byte.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from ..atomic import write_atomic
from ..digests import digest
from ..errors import Diagnostic, EditError, InvalidStoryboard, SaveConflict
from ..storyboard.load import check_text
from ..storyboard.model import Storyboard
from ..storyboard.yamlloc import MAX_BYTES, YMap, YScalar, YSeq

__all__ = ["Document", "History", "EditError", "SaveConflict", "InvalidStoryboard", "digest", "format_number"]

#: decimals kept of a number the page sends (a dragged point): 1e-4 of a scene unit
DECIMALS = 4


def format_number(value: float) -> str:
    """A number as the editor writes it: at most DECIMALS decimals, no trailing zeros.

    ``0.07500001`` -> ``0.075``; ``2.0`` -> ``2``; ``-0.0`` -> ``0``.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if not math.isfinite(value):
        raise EditError(f"not a finite number: {value!r}")
    text = f"{value:.{DECIMALS}f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _scalar_text(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, (bool, int, float)):
        return format_number(value)
    if isinstance(value, str):
        return _quoted(value)
    raise EditError(f"cannot write {type(value).__name__} values")


def _quoted(text: str) -> str:
    """A YAML double-quoted string (JSON's escapes are YAML's)."""
    return json.dumps(text, ensure_ascii=False)


def _same(old, new) -> bool:
    """The written value ``old`` already says ``new`` (bool is not a number here)."""
    if isinstance(old, bool) or isinstance(new, bool):
        return type(old) is type(new) and old == new
    if isinstance(old, (int, float)) and isinstance(new, (int, float)):
        return float(old) == float(new)
    return type(old) is type(new) and old == new


def plain(node):
    """The located tree as plain Python data (for the page)."""
    if isinstance(node, YMap):
        return {k.text: plain(v) for k, v in node.entries}
    if isinstance(node, YSeq):
        return [plain(v) for v in node.items]
    if isinstance(node, YScalar):
        v = node.value
        return None if isinstance(v, float) and not math.isfinite(v) else v
    return None


#: libyaml's composer when PyYAML has it (same marks, ~20x faster); only the node
#: graph's marks are used from it, values come from the loader's own tree
_COMPOSER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

Splice = tuple[int, int, str]       # replace text[start:end] by the string


@dataclass(frozen=True)
class Document:
    """One version of the storyboard text (immutable; an edit makes a new one).

    file: the name used in messages (as the user wrote it on the command line);
    base: the folder its relative paths (images, fonts, SVG sections) start from
    (default: the folder of ``file``).
    """

    text: str
    file: str
    bom: bool = False
    base: str | None = None

    @classmethod
    def read(cls, path: str | Path, file: str | None = None) -> "Document":
        data = Path(path).read_bytes()
        if len(data) > MAX_BYTES:
            raise EditError(f"{path}: file too large for the editor (limit {MAX_BYTES} bytes)")
        bom = data.startswith(b"\xef\xbb\xbf")
        text = data[3:].decode("utf-8") if bom else data.decode("utf-8")
        return cls(text, str(path) if file is None else file, bom, base=str(Path(path).resolve().parent))

    @property
    def data(self) -> bytes:
        return (b"\xef\xbb\xbf" if self.bom else b"") + self.text.encode("utf-8")

    @cached_property
    def digest(self) -> str:
        return digest(self.data)

    # --- reading ---------------------------------------------------------------------

    @cached_property
    def _checked(self):
        """One parse and validation by the storyboard loader: (tree, storyboard, problems)."""
        return check_text(self.text, self.file, self.base)

    @property
    def storyboard(self) -> Storyboard | None:
        """The validated storyboard, or None when the draft does not load."""
        return self._checked[1]

    def problems(self) -> list[Diagnostic]:
        """The loader's own located diagnostics ([] when the draft loads)."""
        return self._checked[2]

    @cached_property
    def values(self):
        """The document as plain data (YAML 1.2 core schema, merges applied), or None
        when it does not even parse."""
        root = self._checked[0]
        return None if root is None else plain(root)

    @cached_property
    def _graph(self) -> yaml.Node:
        """PyYAML's node graph of the text: every node with its start and end marks."""
        try:
            node = yaml.compose(self.text, Loader=_COMPOSER)
        except yaml.YAMLError as err:
            raise EditError(f"the text does not parse as YAML: {err}") from None
        if node is None:
            raise EditError("the storyboard is empty")
        return node

    def _node(self, path: list) -> yaml.Node:
        node = self._graph
        for step in path:
            node = _child(node, step, path)
        return node

    def _value_at(self, path: list):
        value = self.values
        for step in path:
            try:
                value = value[step]
            except (KeyError, IndexError, TypeError):
                raise EditError(f"{_shown(path)}: no such value in the storyboard") from None
        return value

    # --- editing ---------------------------------------------------------------------

    def apply(self, ops: list[dict]) -> "Document":
        """A new Document with ``ops`` applied in order.

        Each op is ``{"op": "set", "path": P, "value": V}`` (replace the value at P;
        only the scalars that differ are rewritten), ``{"op": "insert", "path": P + [i],
        "value": V}`` (a new item before index i of the sequence at P; i = its length
        appends) or ``{"op": "delete", "path": P + [i]}``.
        """
        doc = self
        for op in ops:
            kind, path = op.get("op"), op.get("path")
            if not isinstance(path, list) or not all(isinstance(s, (str, int)) and not isinstance(s, bool)
                                                     for s in path):
                raise EditError(f"edit {op!r}: path must be a list of keys and indices")
            if kind == "set":
                splices = doc._set(path, op.get("value"))
            elif kind == "insert":
                splices = doc._insert(path, op.get("value"))
            elif kind == "delete":
                splices = doc._delete(path)
            else:
                raise EditError(f"edit {op!r}: op must be set, insert or delete")
            doc = Document(_spliced(doc.text, splices), doc.file, doc.bom, doc.base)
        return doc

    def _set(self, path: list, value) -> list[Splice]:
        if not path:
            raise EditError("the whole storyboard cannot be replaced by an edit")
        missing = self._missing_mapping(path)
        if missing is not None:              # material.color on a balloon without material:
            nested = value                   # the whole missing branch is added as one key
            for key in reversed(path[missing + 1:]):
                nested = {key: nested}
            path, value = path[:missing + 1], nested
        parent = self._node(path[:-1])
        if (isinstance(parent, MappingNode) and isinstance(path[-1], str)
                and _key_index(parent, path[-1]) is None and not _has_merge(parent)):
            return self._add_key(parent, path, value)
        return _replacement(self._node(path), self._value_at(path), value, self.text)

    def _missing_mapping(self, path: list) -> int | None:
        """The index of the first key of ``path`` that its (existing) mapping lacks, when that
        is not the last step and every step after it is a key too; else None."""
        node = self._graph
        for j, step in enumerate(path[:-1]):
            if (isinstance(node, MappingNode) and isinstance(step, str)
                    and _key_index(node, step) is None and not _has_merge(node)):
                return j if all(isinstance(s, str) for s in path[j:]) else None
            try:
                node = _child(node, step, path)
            except EditError:
                return None
        return None

    def _add_key(self, mapping: MappingNode, path: list, value) -> list[Splice]:
        """A key the mapping does not have yet, appended (flow) or on a new line (block)."""
        key = path[-1]
        if not key.isidentifier():
            raise EditError(f"{_shown(path)}: cannot add the key {key!r}")
        if mapping.flow_style:
            if mapping.value:
                return [(mapping.value[-1][1].end_mark.index,) * 2 + (f", {key}: {_flow(value)}",)]
            return [(mapping.start_mark.index + 1,) * 2 + (f"{key}: {_flow(value)}",)]
        if not mapping.value:
            raise EditError(f"{_shown(path)}: cannot add a key to an empty block mapping")
        first_key = mapping.value[0][0]
        indent = " " * first_key.start_mark.column
        at = _line_end(self.text, mapping.value[-1][1].end_mark)
        return [(at, at, f"{indent}{key}: {_flow(value)}\n")]

    def _sequence_and_index(self, path: list) -> tuple[SequenceNode, int]:
        if not path or not isinstance(path[-1], int):
            raise EditError(f"{_shown(path)}: insert and delete need a path ending in an index")
        seq = self._node(path[:-1])
        if not isinstance(seq, SequenceNode):
            raise EditError(f"{_shown(path[:-1])}: not a sequence")
        return seq, path[-1]

    def _insert(self, path: list, value) -> list[Splice]:
        seq, i = self._sequence_and_index(path)
        items = seq.value
        if not 0 <= i <= len(items):
            raise EditError(f"{_shown(path)}: index outside 0..{len(items)}")
        new = _flow(value)
        if seq.flow_style:
            if not items:
                return [(seq.start_mark.index + 1,) * 2 + (new,)]
            if i < len(items):
                return [(items[i].start_mark.index,) * 2 + (new + ", ",)]
            return [(items[-1].end_mark.index,) * 2 + (", " + new,)]
        if not items:
            raise EditError(f"{_shown(path[:-1])}: cannot insert into an empty block sequence")
        ref = items[min(i, len(items) - 1)]
        dash = self._dash(ref)
        prefix = self.text[self._line_start(dash):dash]
        line = f"{prefix}- {new}\n"
        if i < len(items):
            at = self._line_start(dash)
        else:
            at = _line_end(self.text, items[-1].end_mark)
        return [(at, at, line)]

    def _delete(self, path: list) -> list[Splice]:
        seq, i = self._sequence_and_index(path)
        items = seq.value
        if not 0 <= i < len(items):
            raise EditError(f"{_shown(path)}: index outside 0..{len(items) - 1}")
        if seq.flow_style:
            if i + 1 < len(items):
                return [(items[i].start_mark.index, items[i + 1].start_mark.index, "")]
            if i > 0:
                return [(items[i - 1].end_mark.index, items[i].end_mark.index, "")]
            return [(items[i].start_mark.index, items[i].end_mark.index, "")]
        start = self._line_start(self._dash(items[i]))
        if i + 1 < len(items):
            end = self._line_start(self._dash(items[i + 1]))
        else:
            end = _line_end(self.text, items[i].end_mark)
        return [(start, end, "")]

    def _dash(self, item: yaml.Node) -> int:
        """Index of the ``-`` that opens a block sequence item."""
        dash = self.text.rfind("-", 0, item.start_mark.index)
        if dash < 0:
            raise EditError("cannot find the item's '-' in the text")
        return dash

    def _line_start(self, index: int) -> int:
        return self.text.rfind("\n", 0, index) + 1

    # --- saving ----------------------------------------------------------------------

    def save(self, path: str | Path, expected_digest: str) -> None:
        """Write the draft to ``path`` atomically.

        Refused (nothing written) when the draft does not load
        (:class:`InvalidStoryboard`, the loader's messages) or when the file on
        disk is no longer the one the editor read (:class:`SaveConflict`).
        """
        if self.problems():
            raise InvalidStoryboard(self.problems())
        try:
            on_disk = digest(Path(path).read_bytes())
        except OSError as err:
            raise SaveConflict(f"{path}: cannot read it back before saving: {err.strerror or err}") from None
        if on_disk != expected_digest:
            raise SaveConflict(f"{path} changed on disk since the editor read it; reload it first "
                               "(your edits are not saved over it)")
        write_atomic(Path(path), self.data)


def _shown(path: list) -> str:
    out = ""
    for step in path:
        out += f"[{step}]" if isinstance(step, int) else (f".{step}" if out else step)
    return out or "<root>"


def _key_index(mapping: MappingNode, key: str) -> int | None:
    for i, (k, _v) in enumerate(mapping.value):
        if isinstance(k, ScalarNode) and k.value == key:
            return i
    return None


def _has_merge(mapping: MappingNode) -> bool:
    return any(isinstance(k, ScalarNode) and k.tag.endswith(":merge") for k, _ in mapping.value)


def _child(node: yaml.Node, step, path: list) -> yaml.Node:
    if isinstance(node, MappingNode) and isinstance(step, str):
        i = _key_index(node, step)
        if i is None:
            hint = " (it comes through a merge key '<<'; edit it where it is written)" if _has_merge(node) else ""
            raise EditError(f"{_shown(path)}: no key {step!r} in the text{hint}")
        return node.value[i][1]
    if isinstance(node, SequenceNode) and isinstance(step, int):
        if not 0 <= step < len(node.value):
            raise EditError(f"{_shown(path)}: index {step} outside 0..{len(node.value) - 1}")
        return node.value[step]
    raise EditError(f"{_shown(path)}: no such value in the storyboard")


def _line_end(text: str, mark: yaml.Mark) -> int:
    """The index just past the line a node ends on (a block node's end mark already
    sits at the start of the following line)."""
    if mark.column == 0:
        return mark.index
    nl = text.find("\n", mark.index)
    return len(text) if nl < 0 else nl + 1


def _replacement(node: yaml.Node, old, new, text: str) -> list[Splice]:
    """Splices that make ``node`` (whose value is ``old``) say ``new``, touching only
    the scalars that differ; a change of shape rewrites the node in flow style, its
    unchanged scalars as they were written."""
    if isinstance(node, ScalarNode) and not isinstance(new, (list, dict)):
        if _same(old, new):
            return []
        return [(node.start_mark.index, node.end_mark.index, _scalar_text(new))]
    if (isinstance(node, SequenceNode) and isinstance(new, list) and isinstance(old, list)
            and len(new) == len(node.value) == len(old)):
        return [s for n, o, v in zip(node.value, old, new) for s in _replacement(n, o, v, text)]
    if (isinstance(node, MappingNode) and isinstance(new, dict) and isinstance(old, dict)
            and len(node.value) == len(old) and set(new) == set(old)
            and all(isinstance(k, ScalarNode) and k.value in new for k, _ in node.value)):
        return [s for k, n in node.value for s in _replacement(n, old[k.value], new[k.value], text)]
    return [(node.start_mark.index, node.end_mark.index, _flow(new, node, old, text))]


def _flow(value, node: yaml.Node | None = None, old=None, text: str = "") -> str:
    """``value`` in YAML flow style; where ``node`` (holding ``old``) already says a
    part of it, that part is copied from ``text`` as written."""
    if node is not None and old is not None and _same_shape_equal(old, value):
        return text[node.start_mark.index:node.end_mark.index]
    if isinstance(value, list):
        items = node.value if isinstance(node, SequenceNode) else []
        olds = old if isinstance(old, list) else []
        return "[" + ", ".join(
            _flow(v, items[i] if i < len(items) and i < len(olds) else None,
                  olds[i] if i < len(items) and i < len(olds) else None, text)
            for i, v in enumerate(value)) + "]"
    if isinstance(value, dict):
        nodes = {k.value: v for k, v in node.value} if isinstance(node, MappingNode) else {}
        olds = old if isinstance(old, dict) else {}
        parts = []
        for k, v in value.items():
            if not isinstance(k, str) or not k.isidentifier():
                raise EditError(f"cannot write the key {k!r}")
            parts.append(f"{k}: {_flow(v, nodes.get(k), olds.get(k), text)}")
        return "{" + ", ".join(parts) + "}"
    return _scalar_text(value)


def _same_shape_equal(old, new) -> bool:
    if isinstance(old, list) and isinstance(new, list):
        return len(old) == len(new) and all(_same_shape_equal(a, b) for a, b in zip(old, new))
    if isinstance(old, dict) and isinstance(new, dict):
        return list(old) == list(new) and all(_same_shape_equal(old[k], new[k]) for k in old)
    if isinstance(old, (list, dict)) or isinstance(new, (list, dict)):
        return False
    return _same(old, new)


def _spliced(text: str, splices: list[Splice]) -> str:
    for start, end, new in sorted(splices, key=lambda s: s[0], reverse=True):
        text = text[:start] + new + text[end:]
    return text


@dataclass
class _Step:
    before: Document            # the draft before the step (undo gives it back)
    label: str                  # what the step did, as the page names it ("move point 1")
    group: str | None           # edits of one gesture (a drag) are one step


@dataclass
class History:
    """Undo and redo over whole drafts, exact on the text (the document's bytes come back).

    ``record(before, after, label, group)`` after every change of the draft; consecutive
    records of the same ``group`` (the moves of one drag) make one step, and a gesture
    that ends where it began leaves none.  ``undo(current)`` / ``redo(current)`` return
    the draft to show, or None when there is nothing to undo / redo.  At most ``limit``
    steps are kept (the oldest are forgotten).
    """

    limit: int = 500
    _past: list[_Step] = field(default_factory=list)
    _future: list[_Step] = field(default_factory=list)
    _open: str | None = None            # the group the newest step may still grow by

    def record(self, before: Document, after: Document, label: str, group: str | None = None) -> None:
        if group is not None and group == self._open and self._past:
            self._future.clear()
            if self._past[-1].before.data == after.data:   # dragged back where it started
                self._past.pop()
                self._open = None
            return
        if before.data == after.data:
            return
        self._past.append(_Step(_bare(before), label, group))
        del self._past[:-self.limit]
        self._future.clear()
        self._open = group

    def undo(self, current: Document) -> Document | None:
        return self._move(self._past, self._future, current)

    def redo(self, current: Document) -> Document | None:
        return self._move(self._future, self._past, current)

    def _move(self, source: list[_Step], target: list[_Step], current: Document) -> Document | None:
        self._open = None                 # a gesture after an undo is a step of its own
        if not source:
            return None
        step = source.pop()
        target.append(_Step(_bare(current), step.label, step.group))
        return step.before

    @property
    def undo_label(self) -> str | None:
        return self._past[-1].label if self._past else None

    @property
    def redo_label(self) -> str | None:
        return self._future[-1].label if self._future else None

    def __len__(self) -> int:
        return len(self._past)


def _bare(doc: Document) -> Document:
    """The same text without its cached parse (a history of 500 drafts holds texts, not
    500 validated storyboards)."""
    return Document(doc.text, doc.file, doc.bom, doc.base)
