"""YAML with source locations: a tree of located nodes, and the YAML traps refused.

:class:`LocatingLoader` is a subclass of :class:`yaml.SafeLoader` (the global
loaders are never patched, an unsafe loader is never used).  PyYAML composes
the document into its node graph, which already carries marks; the loader then
converts that graph into a small tree of :class:`YMap`, :class:`YSeq` and
:class:`YScalar`, each with a 1-based :class:`~povballoon.errors.Loc`, and
mapping keys located on their own.  The conversion is where the traps are
caught:

* syntax errors (including tabs in indentation) -- located at PyYAML's mark;
* an empty file, several documents, a document that is not a mapping;
* duplicate keys in a mapping (the first one is kept, so validation goes on);
* tags that would construct objects (``!!python/...``, ``!!binary``, ``!!set``,
  any application tag such as ``!foo``) -- only plain YAML data is accepted;
* alias bombs ("billion laughs") and recursive aliases: aliases are expanded
  while nodes are counted, and more than :data:`MAX_NODES` nodes or
  :data:`MAX_DEPTH` levels of nesting is refused at the node that crossed the
  limit, so nothing can hang or exhaust memory;
* implicit typing follows the YAML 1.2 *core* schema rather than PyYAML's
  YAML 1.1 one: ``yes``/``no``/``on``/``off`` stay strings (no "Norway
  problem"), dates stay strings, ``1e3`` is a number, ``1:30`` is not a
  sexagesimal integer.  ``.nan`` and ``.inf`` are read as floats so the
  validator can refuse them as out of range; a quoted number stays a string.

Merge keys (``<<: *anchor``) are supported; merged keys keep the location
where they were written.

Fatal problems raise :class:`~povballoon.errors.StoryboardError` at once;
recoverable ones (duplicate keys, refused tags) are returned with the tree so
that validation can report everything in one run.  A node whose tag was refused
becomes a :class:`YInvalid`, which validators skip silently.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Union

import yaml
from yaml.events import AliasEvent, StreamEndEvent
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from ..errors import Diagnostic, Loc, StoryboardError

#: refuse a document that expands (aliases included) to more nodes than this
MAX_NODES = 100_000
#: refuse nesting deeper than this (aliases included)
MAX_DEPTH = 64
#: refuse files larger than this many bytes
MAX_BYTES = 8 * 1024 * 1024

_TAG = "tag:yaml.org,2002:"
_NULL, _BOOL, _INT, _FLOAT, _STR = (_TAG + t for t in ("null", "bool", "int", "float", "str"))
_SEQ, _MAP, _MERGE = _TAG + "seq", _TAG + "map", _TAG + "merge"
_SCALAR_TAGS = {_NULL, _BOOL, _INT, _FLOAT, _STR}


# --- the located tree ------------------------------------------------------


@dataclass(frozen=True, eq=False)
class YScalar:
    """A scalar: ``value`` is None, bool, int, float or str; ``text`` is as written."""

    value: None | bool | int | float | str
    text: str
    loc: Loc


@dataclass(frozen=True, eq=False)
class YSeq:
    """A sequence of located nodes."""

    items: tuple["YNode", ...]
    loc: Loc


@dataclass(frozen=True, eq=False)
class YMap:
    """A mapping: ``entries`` are (key, value) in written order, keys unique.

    A key's name is its text as written (``1:`` is the key ``'1'``).
    """

    entries: tuple[tuple[YScalar, "YNode"], ...]
    loc: Loc
    _index: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._index.update({k.text: i for i, (k, _) in enumerate(self.entries)})

    def get(self, name: str) -> "YNode | None":
        i = self._index.get(name)
        return None if i is None else self.entries[i][1]

    def key(self, name: str) -> YScalar | None:
        i = self._index.get(name)
        return None if i is None else self.entries[i][0]

    def __contains__(self, name: str) -> bool:
        return name in self._index


@dataclass(frozen=True, eq=False)
class YInvalid:
    """A node already reported as an error (e.g. a refused tag): skip it."""

    loc: Loc


YNode = Union[YScalar, YSeq, YMap, YInvalid]


def describe(node: YNode) -> str:
    """How a node reads in a ``wrong type: got ...`` message."""
    if isinstance(node, YMap):
        return "a mapping"
    if isinstance(node, YSeq):
        return "a list"
    if isinstance(node, YScalar):
        v = node.value
        if v is None:
            return "null"
        if isinstance(v, bool):
            return f"boolean {node.text}"
        if isinstance(v, (int, float)):
            return f"number {node.text}"
        shown = v if len(v) <= 40 else v[:37] + "..."
        return "string " + repr(shown)
    return "an invalid value"


# --- YAML 1.2 core schema -------------------------------------------------

_CORE_RESOLVERS = [
    (_NULL, r"^(?:~|null|Null|NULL|)$", list("~nN") + [""]),
    (_BOOL, r"^(?:true|True|TRUE|false|False|FALSE)$", list("tTfF")),
    (_INT, r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", list("-+0123456789")),
    (_FLOAT, r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
             r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$", list("-+0123456789.")),
    (_MERGE, r"^<<$", ["<"]),
]


def _scalar_value(tag: str, text: str) -> None | bool | int | float | str:
    """Convert a scalar's text for its (resolved or explicit) tag; ValueError if invalid."""
    if tag == _STR:
        return text
    if tag == _NULL:
        if re.fullmatch(r"~|null|Null|NULL|", text):
            return None
    elif tag == _BOOL:
        if re.fullmatch(r"true|True|TRUE|false|False|FALSE", text):
            return text.lower() == "true"
    elif tag == _INT:
        if re.fullmatch(r"[-+]?[0-9]+", text):
            return int(text)          # ValueError past Python's digit limit: reported
        if re.fullmatch(r"0o[0-7]+", text):
            return int(text[2:], 8)
        if re.fullmatch(r"0x[0-9a-fA-F]+", text):
            return int(text[2:], 16)
    elif tag == _FLOAT:
        low = text.lower()
        if low in (".inf", "+.inf", "-.inf"):
            return float(low.replace(".", ""))
        if low == ".nan":
            return float("nan")
        return float(text)
    raise ValueError(text)


def _shown_tag(tag: str) -> str:
    return "!!" + tag[len(_TAG):] if tag.startswith(_TAG) else tag


class _Refused(Exception):
    """A fatal problem at a YAML mark (raised while composing)."""

    def __init__(self, mark: yaml.Mark, message: str):
        super().__init__(message)
        self.mark = mark
        self.message = message


class _AliasNode(yaml.Node):
    """An alias as written: the anchored node plus the alias's own mark."""

    id = "alias"

    def __init__(self, target: yaml.Node, mark: yaml.Mark):
        super().__init__(target.tag, target.value, mark, mark)
        self.target = target


class LocatingLoader(yaml.SafeLoader):
    """A :class:`yaml.SafeLoader` that builds a located tree (see the module docstring).

    Use :func:`parse`; the loader is single-use, like every PyYAML loader.
    """

    # YAML 1.2 core schema instead of SafeLoader's YAML 1.1 resolvers.
    # (Defining the dict here keeps add_implicit_resolver from copying the parent's.)
    yaml_implicit_resolvers: dict = {}

    def __init__(self, stream: str, filename: str):
        super().__init__(stream)
        self.filename = filename
        self.diagnostics: list[Diagnostic] = []
        self._depth = 0
        self._count = 0

    def loc(self, mark: yaml.Mark) -> Loc:
        return Loc(self.filename, mark.line + 1, mark.column + 1)

    # -- composing: keep aliases visible, bound the nesting -----------------

    def compose_node(self, parent, index):
        if self.check_event(AliasEvent):
            mark = self.peek_event().start_mark
            return _AliasNode(super().compose_node(parent, index), mark)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _Refused(self.peek_event().start_mark,
                           f"nested too deeply (limit {MAX_DEPTH} levels)")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_stream(self) -> yaml.Node | None:
        """The single document's root node, or None for an empty stream."""
        self.get_event()                                   # StreamStartEvent
        if self.check_event(StreamEndEvent):
            return None
        node = self.compose_document()
        if not self.check_event(StreamEndEvent):
            raise _Refused(self.peek_event().start_mark,
                           "a second YAML document (expected one storyboard per file)")
        return node

    # -- converting to the located tree ------------------------------------

    def located(self, node: yaml.Node, path: str = "", depth: int = 0,
                active: frozenset = frozenset(), via: yaml.Mark | None = None) -> YNode:
        """Convert a composed node at key ``path``, expanding aliases, counting nodes.

        ``active`` holds the nodes being converted (a cycle is a recursive alias);
        ``via`` is the mark of the outermost alias being expanded, where a too
        large expansion is reported.
        """
        mark = node.start_mark
        if isinstance(node, _AliasNode):
            if id(node.target) in active:
                raise _Refused(mark, "alias refers to a node that contains it (recursive structure)")
            via = via or mark
            node = node.target
        self._count += 1
        if self._count > MAX_NODES:
            raise _Refused(via or mark, "document too large once aliases are expanded "
                                        f"(limit {MAX_NODES} nodes)")
        if depth > MAX_DEPTH:
            raise _Refused(mark, f"nested too deeply (limit {MAX_DEPTH} levels)")
        loc = self.loc(mark)
        tag = node.tag
        if isinstance(node, ScalarNode):
            if tag not in _SCALAR_TAGS:
                return self._refuse_tag(tag, loc, path)
            try:
                value = _scalar_value(tag, node.value)
            except ValueError:
                shown = node.value if len(node.value) <= 40 else node.value[:37] + "..."
                self.diagnostics.append(Diagnostic(
                    loc, path, f"invalid {_shown_tag(tag)} value {shown!r}"))
                return YInvalid(loc)
            return YScalar(value, node.value, loc)
        inner = active | {id(node)}
        if isinstance(node, SequenceNode):
            if tag != _SEQ:
                return self._refuse_tag(tag, loc, path)
            return YSeq(tuple(self.located(n, f"{path}[{i}]", depth + 1, inner, via)
                              for i, n in enumerate(node.value)), loc)
        if isinstance(node, MappingNode):
            if tag != _MAP:
                return self._refuse_tag(tag, loc, path)
            return self._located_map(node, loc, path, depth, inner, via)
        raise AssertionError(node)  # pragma: no cover

    def _located_map(self, node: MappingNode, loc: Loc, path: str, depth: int,
                     active: frozenset, via: yaml.Mark | None) -> YMap:
        entries: list[tuple[YScalar, YNode]] = []
        merged: list[tuple[YScalar, YNode]] = []
        seen: dict[str, Loc] = {}
        for key_node, value_node in node.value:
            key_target = key_node.target if isinstance(key_node, _AliasNode) else key_node
            key_loc = self.loc(key_node.start_mark)
            if isinstance(key_target, ScalarNode) and key_target.tag == _MERGE:
                merged.extend(self._merge_entries(value_node, path, depth, active, via))
                continue
            if not isinstance(key_target, ScalarNode):
                self.diagnostics.append(Diagnostic(
                    key_loc, path, "complex mapping key (expected a plain key name)"))
                continue
            key = self.located(key_node, path, depth + 1, active, via)
            name = key_target.value
            value_path = f"{path}.{name}" if path else name
            value = self.located(value_node, value_path, depth + 1, active, via)
            if not isinstance(key, YScalar):
                continue                                    # refused tag, reported
            key = YScalar(key.text, key.text, key_loc)      # a key is its written name
            if key.text in seen:
                first = seen[key.text]
                self.diagnostics.append(Diagnostic(
                    key_loc, path, f"duplicate key '{key.text}' (first at line {first.line})"))
                continue
            seen[key.text] = key_loc
            entries.append((key, value))
        # Explicit keys win over merged ones; among merged ones the first wins (YAML merge spec).
        for key, value in merged:
            if key.text not in seen:
                seen[key.text] = key.loc
                entries.append((key, value))
        return YMap(tuple(entries), loc)

    def _merge_entries(self, value_node: yaml.Node, path: str, depth: int, active: frozenset,
                       via: yaml.Mark | None):
        value = self.located(value_node, path, depth + 1, active, via)
        sources = value.items if isinstance(value, YSeq) else (value,)
        out = []
        for src in sources:
            if isinstance(src, YMap):
                out.extend(src.entries)
            elif not isinstance(src, YInvalid):
                self.diagnostics.append(Diagnostic(
                    src.loc, path, "'<<' merges mappings only (expected a mapping or a list of mappings)"))
        return out

    def _refuse_tag(self, tag: str, loc: Loc, path: str) -> YInvalid:
        self.diagnostics.append(Diagnostic(
            loc, path, f"tag '{_shown_tag(tag)}' is not allowed "
                     "(expected plain YAML: mappings, lists, strings, numbers, booleans, null)"))
        return YInvalid(loc)


for _tag, _regexp, _first in _CORE_RESOLVERS:
    LocatingLoader.add_implicit_resolver(_tag, re.compile(_regexp), _first)


# --- entry point -----------------------------------------------------------


def _lines_above(lines: list[str], row: int) -> list[tuple[int, int, str]]:
    """The lines a line at ``row`` could line up with: (indent, row, first word) of the nearest
    line above, then of each line further up indented less than the last (its parents)."""
    out: list[tuple[int, int, str]] = []
    for r in range(row - 1, -1, -1):
        text = lines[r]
        body = text.lstrip(" ")
        if not body.strip() or body.startswith("#"):
            continue
        indent = len(text) - len(body)
        if out and indent >= out[-1][0]:
            continue
        word = body.split(":")[0].strip() if ":" in body else body.split()[0]
        out.append((indent, r, word[:40]))
        if indent == 0:
            break
    return out


def _indentation_hint(err: yaml.MarkedYAMLError, text: str) -> tuple[str, int] | None:
    """Plain words for a key indented where no key above it is (PyYAML says "expected <block
    end>, but found '<block mapping start>'", or "mapping values are not allowed here" for a
    key indented deeper than a key that already has its value), and the column (0-based) of
    the line's first character, where it is reported; None for other errors."""
    mark = err.problem_mark
    if mark is None or not text:
        return None
    lines = text.split("\n")
    if mark.line >= len(lines):
        return None
    line = lines[mark.line]
    indent = len(line) - len(line.lstrip(" "))
    problem = err.problem or ""
    above = _lines_above(lines, mark.line)
    if not above:
        return None
    if problem.startswith("expected <block end>") and mark.column == indent:
        choices = [f"{i} like `{w}` (line {r + 1})" for i, r, w in above if i != indent]
        if not choices:
            return None
        return (f"invalid YAML: this line is indented {indent} spaces, which lines up with no key "
                f"above it: keys of one mapping start in the same column, so indent it "
                + " or ".join(choices[:3]), indent)
    if problem == "mapping values are not allowed here" and indent > above[0][0]:
        i, r, w = above[0]
        return (f"invalid YAML: this line is indented deeper ({indent} spaces) than `{w}` on line "
                f"{r + 1}, which already has its value: line it up with `{w}` ({i} spaces) to give "
                f"the same mapping another key, or move `{w}`'s value below it to make a mapping "
                f"under `{w}`", indent)
    return None


def _syntax_message(err: yaml.MarkedYAMLError, text: str = "") -> str:
    problem = err.problem or "invalid YAML"
    if "'\\t'" in problem:
        mark = err.problem_mark
        if mark is not None and text:
            line = text.split("\n")[mark.line] if mark.line < text.count("\n") + 1 else ""
            if line[:mark.column].strip(" \t-"):
                return "tab character between tokens (expected spaces: YAML does not allow tabs here)"
        return "tab character in indentation (indent with spaces)"
    if problem == "second occurrence" and "duplicate anchor" in (err.context or ""):
        # PyYAML's composer swaps the two: the context names the anchor, the problem is the mark
        name = err.context.split(";")[0].replace("found ", "")
        m = err.context_mark
        first = f"first at line {m.line + 1}, column {m.column + 1}; " if m is not None else ""
        return f"{name} ({first}expected each anchor name once)"
    hint = _indentation_hint(err, text)
    if hint is not None:
        return hint[0]
    message = f"invalid YAML: {problem}"
    if err.context and err.context_mark is not None and err.context_mark is not err.problem_mark:
        m = err.context_mark
        message += f" ({err.context} at line {m.line + 1}, column {m.column + 1})"
    elif err.context:
        message += f" ({err.context})"
    return message


def parse(text: str, filename: str) -> tuple[YMap, list[Diagnostic]]:
    """Parse one storyboard document into a located tree.

    ``filename`` is used verbatim in every :class:`~povballoon.errors.Loc`.
    Returns the root mapping and the recoverable diagnostics found on the way;
    raises :class:`~povballoon.errors.StoryboardError` for fatal ones.
    """
    top = Loc(filename, 1, 1)
    loader = LocatingLoader(text, filename)
    try:
        node = loader.compose_stream()
        root = None if node is None else loader.located(node)
    except _Refused as err:
        raise StoryboardError.at(loader.loc(err.mark), "", err.message) from None
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        loc = loader.loc(mark) if mark is not None else top
        hint = _indentation_hint(err, text)
        if hint is not None:                            # at the start of the misplaced line
            loc = Loc(loc.file, loc.line, hint[1] + 1)
        raise StoryboardError.at(loc, "", _syntax_message(err, text)) from None
    except yaml.YAMLError as err:                           # e.g. a reader error
        raise StoryboardError.at(top, "", f"invalid YAML: {err}") from None
    finally:
        loader.dispose()
    if root is None or (isinstance(root, YScalar) and root.value is None):
        raise StoryboardError.at(top, "", "empty storyboard (expected a mapping of keys such as "
                                          "version, output, balloons, timeline)")
    if not isinstance(root, YMap):
        if isinstance(root, YInvalid):
            raise StoryboardError(loader.diagnostics)
        raise StoryboardError.at(root.loc, "", f"the storyboard must be a mapping of keys "
                                               f"(got {describe(root)})")
    return root, loader.diagnostics
