"""Storyboard descriptors: one per key; validator, JSON Schema and reference derive from them.

A storyboard mapping (the top level, ``output``, a balloon, a keyframe, a timeline
track ...) is declared by a :class:`Keys` subclass bound to its model dataclass
(``povballoon/storyboard/model.py``), with one :class:`Option` per key, in the
style of mkdocs' ``config_options``::

    class OutputKeys(Keys, model=Output):
        "Size, length and frame rate of the animation."
        width = Integer("Image width in pixels.", ge=1, le=MAX_SIDE)
        fps = Number("Frames per second of the GIF / MP4.", gt=0)

The key is the attribute name; the model attribute it fills is the same name
(or ``attr=`` / ``attrs=``); the **default is read from the model field**, so it
is written in exactly one place (an explicit ``default=`` is only for fields
that have none in the model).  A key whose model field has no default is
required.  From these declarations come

* the validator: :meth:`Option.validate` (scalars, lists) and
  :func:`validate_keys` (a mapping: unknown keys with a "did you mean",
  missing required keys, the :meth:`Keys.check` hook for checks that involve
  several keys, then the model object);
* :func:`json_schema` -- a JSON Schema (draft 2020-12) with descriptions,
  defaults, enums and bounds, ``additionalProperties: false`` everywhere;
* :func:`reference_markdown` -- the key-by-key reference.

Adding an optional key
----------------------
1. add the field, with its default, to the dataclass in ``model.py``;
2. add one line to the matching ``Keys`` class in ``keys.py``, e.g.
   ``gain = Number("Scale of the puff displacement in scene units.", ge=0)``.

That is all: validation, ``povballoon schema`` and the README reference follow
(``tests/test_storyboard.py`` checks that every model field has a descriptor).
A new kind of mapping is a new ``Keys`` subclass used through :class:`Section`;
a new timeline action is a new track model class (with its ``action`` name)
plus a ``Keys`` subclass listed in the :class:`Tagged` option of ``timeline``.

Validation reports every problem through :class:`Ctx` and returns
:data:`INVALID` for a value it could not build, so that one run finds every
error of a file; messages read ``what is wrong (what was expected)``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ..errors import Diagnostic, Loc
from .yamlloc import YInvalid, YMap, YNode, YScalar, YSeq, describe


class _Invalid:
    """The type of :data:`INVALID`."""

    def __repr__(self) -> str:
        return "INVALID"


#: every number of a storyboard lies within +-MAX_MAGNITUDE unless its own bounds
#: are tighter: scene sizes, positions, angles and moduli are far smaller in any
#: real storyboard, and beyond it squares and products in the geometry overflow
MAX_MAGNITUDE = 1e6
#: a number declared positive (``gt=0``) is at least MIN_POSITIVE: scene files
#: print 6 decimals, so anything smaller would reach POV-Ray as 0
MIN_POSITIVE = 1e-6

#: the value of something already reported as an error (compare with ``is``)
INVALID: Any = _Invalid()
_UNSET: Any = object()


def valid(value: Any) -> bool:
    """True unless ``value`` is (or, for a list, contains) :data:`INVALID`."""
    if value is INVALID:
        return False
    if isinstance(value, tuple):
        return all(valid(v) for v in value)
    return True


def key_path(parent: str, key: str) -> str:
    return f"{parent}.{key}" if parent else key


def index_path(parent: str, i: int) -> str:
    return f"{parent}[{i}]"


def fmt(x: float) -> str:
    """A number as messages show it: ``1``, ``0.25``, ``1e-06``."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and abs(x) < 1e15):
        return str(int(x))
    return repr(float(x))


def suggest(name: str, choices: list[str]) -> str:
    """`` (did you mean 'x'?)`` or `` (expected one of: a, b)``."""
    close = difflib.get_close_matches(name, choices, n=1, cutoff=0.6)
    if close:
        return f" (did you mean '{close[0]}'?)"
    return f" (expected one of: {', '.join(choices)})"


@dataclass
class Ctx:
    """What validation needs to know and where it reports."""

    file: str                      # the storyboard path as the caller wrote it
    base: Path                     # folder relative paths are relative to (absolute)
    source: Path                   # the storyboard file (absolute)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: the entries of every mapping validated, by key path: checks across mappings
    #: read key values here, which exist even when a sibling key made the object invalid
    entries: dict[str, "Entries"] = field(default_factory=dict)

    def value(self, path: str, key: str) -> Any:
        """The valid value of ``key`` in the mapping at ``path``, else None.

        A mapping that was not written has its model default (read from its
        parent's entries); a mapping written wrong, or an invalid value, gives None.
        """
        e = self.entries.get(path)
        if e is not None:
            return e[key] if e.ok(key) else None
        parent_path, _, name = path.rpartition(".")
        parent = self.entries.get(parent_path)
        if parent is None or name not in parent.keys.options or parent.given(name):
            return None
        default = parent[name]                 # the model default of an absent mapping
        return getattr(default, key) if default is not None and valid(default) else None

    def error(self, loc: Loc, path: str, message: str) -> Any:
        self.diagnostics.append(Diagnostic(loc, path, message))
        return INVALID

    def wrong_type(self, node: YNode, path: str, expected: str) -> Any:
        return self.error(node.loc, path, f"wrong type: got {describe(node)} (expected {expected})")


# --- options ----------------------------------------------------------------


class Option:
    """One storyboard key (or one item of a list): how to check it and document it.

    ``doc`` is the key's description.  ``default``/``required`` override what
    the model field says (only for fields without a model default).  ``attr``
    names the model field filled (default: the key); ``attrs`` fills several
    fields from one value (``frames: [a, b]`` -> ``first``, ``last``).
    """

    expected = "a value"           # as in "wrong type: got ... (expected a number)"
    stored = True                  # False: the key fills no model field (e.g. ``action``)

    def __init__(self, doc: str = "", *, default: Any = _UNSET, required: bool | None = None,
                 attr: str | None = None, attrs: tuple[str, ...] | None = None,
                 requirement: str | None = None):
        self.doc = doc
        self.requirement = requirement      # how the reference words it, e.g. "unless `pole`"
        self._default = default
        self._required = required
        self.attr = attr
        self.attrs = attrs
        self.key: str | None = None
        self.required = False
        self.default: Any = None

    # -- binding to a Keys class -----------------------------------------------

    def bound(self, key: str, model: type | None) -> "Option":
        """A copy for key ``key`` of ``model``, with its default read from the model."""
        opt = copy.copy(self)
        opt.key = key
        opt.attr = self.attr or key
        model_fields = {f.name: f for f in dataclasses.fields(model)} if model else {}
        f = model_fields.get((self.attrs or (opt.attr,))[0])
        if self._required:
            opt.required, opt.default = True, None
        elif self._default is not _UNSET:
            opt.default = self._default
        elif f is not None and f.default is not dataclasses.MISSING:
            opt.default = f.default
        elif f is not None and f.default_factory is not dataclasses.MISSING:
            opt.default = f.default_factory()
        elif self._required is False or not self.stored:
            opt.default = None
        else:
            opt.required = True
        return opt

    def model_kwargs(self, value: Any) -> dict[str, Any]:
        if not self.stored:
            return {}
        if self.attrs:
            values = value if isinstance(value, tuple) else (value,) * len(self.attrs)
            return dict(zip(self.attrs, values))
        return {self.attr: value}

    # -- validation ------------------------------------------------------------

    def validate(self, node: YNode, ctx: Ctx, path: str) -> Any:
        """The normalised value of ``node``, or :data:`INVALID` (reported)."""
        if isinstance(node, YInvalid):
            return INVALID
        return self.check(node, ctx, path)

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- documentation ---------------------------------------------------------

    def json_schema(self, defs: dict) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:
        """A short type text for the reference, e.g. ``number > 0``."""
        return self.expected

    def sections(self) -> list[tuple[str, type["Keys"], str]]:
        """Nested mappings documented under this key: (path suffix, Keys, note)."""
        return []


def _scalar(node: YNode) -> Any:
    return node.value if isinstance(node, YScalar) else _UNSET


class Number(Option):
    """A finite real number (an integer is accepted; a boolean is not), with bounds."""

    expected = "a number"
    kind = "number"

    def __init__(self, doc: str = "", *, gt: float | None = None, ge: float | None = None,
                 lt: float | None = None, le: float | None = None,
                 one_of: tuple[float, ...] | None = None, **kw: Any):
        super().__init__(doc, **kw)
        self.gt, self.ge, self.lt, self.le = gt, ge, lt, le
        self.one_of = one_of

    def range_text(self) -> str:
        """``> 0``, ``in [0, 1]``, ``in (0, 180)``, or ``''`` when unbounded."""
        lo = self.gt if self.gt is not None else self.ge
        hi = self.lt if self.lt is not None else self.le
        open_lo, open_hi = self.gt is not None, self.lt is not None
        if lo is not None and hi is not None:
            return f"in {'(' if open_lo else '['}{fmt(lo)}, {fmt(hi)}{')' if open_hi else ']'}"
        if lo is not None:
            return f"{'>' if open_lo else '>='} {fmt(lo)}"
        if hi is not None:
            return f"{'<' if open_hi else '<='} {fmt(hi)}"
        return ""

    def in_range(self, x: float) -> bool:
        return ((self.gt is None or x > self.gt) and (self.ge is None or x >= self.ge)
                and (self.lt is None or x < self.lt) and (self.le is None or x <= self.le))

    def convert(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = _scalar(node)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return ctx.wrong_type(node, path, self.expected)
        if not math.isfinite(v):
            return ctx.error(node.loc, path, f"must be a finite number (got {node.text})")
        return float(v)

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        x = self.convert(node, ctx, path)
        if x is INVALID:
            return x
        if self.one_of is not None and x not in self.one_of:
            allowed = " or ".join(map(fmt, self.one_of))
            return ctx.error(node.loc, path, f"must be {allowed} (got {node.text})")
        if not self.in_range(x):
            return ctx.error(node.loc, path, f"must be {self.range_text()} (got {node.text})")
        if self.gt == 0 and x < MIN_POSITIVE:
            return ctx.error(node.loc, path, f"too small: got {node.text} (expected a number "
                                             f">= {fmt(MIN_POSITIVE)})")
        if not self.within_magnitude(x):
            return ctx.error(node.loc, path, f"out of range: got {node.text} (expected a number in "
                                             f"[{fmt(-MAX_MAGNITUDE)}, {fmt(MAX_MAGNITUDE)}], "
                                             "the limit for storyboard numbers)")
        return x

    def within_magnitude(self, x: float) -> bool:
        """Within +-MAX_MAGNITUDE, on each side the declared bounds leave open."""
        high_open = self.lt is None and self.le is None
        low_open = self.gt is None and self.ge is None
        return not ((high_open and x > MAX_MAGNITUDE) or (low_open and x < -MAX_MAGNITUDE))

    def json_schema(self, defs: dict) -> dict:
        s: dict[str, Any] = {"type": self.kind}
        for name, bound in (("exclusiveMinimum", self.gt), ("minimum", self.ge),
                            ("exclusiveMaximum", self.lt), ("maximum", self.le)):
            if bound is not None:
                s[name] = bound
        if self.lt is None and self.le is None:
            s["maximum"] = MAX_MAGNITUDE
        if self.gt is None and self.ge is None:
            s["minimum"] = -MAX_MAGNITUDE
        if self.gt == 0 and self.kind == "number":
            s["minimum"] = MIN_POSITIVE
        if self.one_of is not None:
            s["enum"] = list(self.one_of)
        return s

    def describe(self) -> str:
        if self.one_of is not None:
            return f"{self.kind}, " + " or ".join(map(fmt, self.one_of))
        r = self.range_text()
        return f"{self.kind} {r}" if r else self.kind


class Integer(Number):
    """A whole number (``3`` or ``3.0``; ``2.5`` is refused), with bounds."""

    expected = "an integer"
    kind = "integer"

    def convert(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = _scalar(node)
        if isinstance(v, float) and math.isfinite(v) and not v.is_integer():
            return ctx.wrong_type(node, path, self.expected)
        x = super().convert(node, ctx, path)
        return x if x is INVALID else int(v)


class Boolean(Option):
    expected = "true or false"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = _scalar(node)
        return v if isinstance(v, bool) else ctx.wrong_type(node, path, self.expected)

    def json_schema(self, defs: dict) -> dict:
        return {"type": "boolean"}

    def describe(self) -> str:
        return "boolean"


class String(Option):
    """A string (a number is not converted); ``nonempty`` refuses ``''``."""

    expected = "a string"

    def __init__(self, doc: str = "", *, nonempty: bool = False, max_length: int | None = None, **kw: Any):
        super().__init__(doc, **kw)
        self.nonempty = nonempty
        self.max_length = max_length

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = _scalar(node)
        if not isinstance(v, str):
            return ctx.wrong_type(node, path, self.expected)
        surrogate = next((i for i, ch in enumerate(v) if 0xD800 <= ord(ch) <= 0xDFFF), None)
        if surrogate is not None:
            return ctx.error(node.loc, path, f"invalid character U+{ord(v[surrogate]):04X} at character "
                                             f"{surrogate + 1} (a lone surrogate; expected Unicode text)")
        if self.nonempty and not v.strip():
            return ctx.error(node.loc, path, f"must not be empty (got {v!r}; expected some text)")
        if self.max_length is not None and len(v) > self.max_length:
            return ctx.error(node.loc, path, f"too long: {len(v)} characters (limit {self.max_length})")
        return v

    def json_schema(self, defs: dict) -> dict:
        return _string_schema(min_length=1 if self.nonempty else None, max_length=self.max_length,
                              patterns=(_NOT_BLANK,) if self.nonempty else ())

    def describe(self) -> str:
        return "string"


#: JSON Schema patterns (ECMA-262 and Python ``re`` alike) for what :class:`String` checks
_NOT_BLANK = r"\S"                                       # nonempty: more than white space
_NO_NUL = r"^[^\u0000]*$"                                # a file name
#: :class:`Text`: no control characters but tabs and line breaks (CR, VT, FF, FS-RS, NEL)
_PRINTABLE = r"^[^\u0000-\u0008\u000e-\u001b\u001f\u007f-\u0084\u0086-\u009f]*$"


def _string_schema(*, min_length: int | None = None, max_length: int | None = None,
                   patterns: tuple[str, ...] = ()) -> dict:
    s: dict[str, Any] = {"type": "string"}
    if min_length is not None:
        s["minLength"] = min_length
    if max_length is not None:
        s["maxLength"] = max_length
    if len(patterns) == 1:
        s["pattern"] = patterns[0]
    elif patterns:
        s["allOf"] = [{"pattern": p} for p in patterns]
    return s


class Text(String):
    """Text to draw into an image: every kind of line break (CR, CR LF, NEL, U+2028 ...)
    becomes ``\\n``; other control characters are refused (tabs are kept)."""

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = super().check(node, ctx, path)
        if v is INVALID:
            return v
        lines = v.splitlines()
        text = "\n".join(lines) + ("\n" if v.endswith(tuple("\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"))
                                   and lines else "")
        bad = next(((i, ch) for i, ch in enumerate(text)
                    if ch not in "\n\t" and (ord(ch) < 0x20 or 0x7F <= ord(ch) < 0xA0)), None)
        if bad is not None:
            i, ch = bad
            return ctx.error(node.loc, path, f"control character U+{ord(ch):04X} at character {i + 1} "
                                             "(expected printable text; line breaks and tabs are allowed)")
        return text

    def json_schema(self, defs: dict) -> dict:
        return _string_schema(min_length=1 if self.nonempty else None, max_length=self.max_length,
                              patterns=((_NOT_BLANK,) if self.nonempty else ()) + (_PRINTABLE,))


class Identifier(String):
    """A name usable in generated code: ``[A-Za-z_][A-Za-z0-9_]*``."""

    PATTERN = "[A-Za-z_][A-Za-z0-9_]*"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = super().check(node, ctx, path)
        if v is not INVALID and not re.fullmatch(self.PATTERN, v):
            return ctx.error(node.loc, path, f"invalid id {v!r} (expected letters, digits and _, "
                                             "not starting with a digit)")
        return v

    def json_schema(self, defs: dict) -> dict:
        return {**super().json_schema(defs), "pattern": f"^{self.PATTERN}$"}

    def describe(self) -> str:
        return f"identifier `{self.PATTERN}`"


class Choice(String):
    """One of a fixed set of words."""

    def __init__(self, doc: str = "", *, choices: tuple[str, ...], **kw: Any):
        super().__init__(doc, **kw)
        self.choices = tuple(choices)

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = super().check(node, ctx, path)
        if v is not INVALID and v not in self.choices:
            return ctx.error(node.loc, path, f"unknown value {v!r}" + suggest(v, list(self.choices)))
        return v

    def json_schema(self, defs: dict) -> dict:
        return {"type": "string", "enum": list(self.choices)}

    def describe(self) -> str:
        return "one of " + ", ".join(f"`{c}`" for c in self.choices)


class Discriminator(Option):
    """The key that selects a mapping's variant (a track's ``action``); no model field."""

    stored = False
    expected = "a string"
    const: str | None = None           # the variant's value, read from the model when bound

    def bound(self, key: str, model: type | None) -> "Option":
        opt = super().bound(key, model)
        opt.const = getattr(model, key, None) if model else None
        opt.required = True
        return opt

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        return _scalar(node)               # already checked by Tagged

    def json_schema(self, defs: dict) -> dict:
        return {"const": self.const}

    def describe(self) -> str:
        return f"`{self.const}`"


class Vector(Option):
    """A fixed-length list of numbers, e.g. ``[x, y, z]``; normalised to a tuple of floats."""

    def __init__(self, doc: str = "", *, item: Option | None = None, names: tuple[str, ...] = ("x", "y", "z"),
                 nonzero: bool = False, **kw: Any):
        super().__init__(doc, **kw)
        self.item = item or Number()
        self.names = names
        self.nonzero = nonzero

    @property
    def shape(self) -> str:
        return "[" + ", ".join(self.names) + "]"

    @property
    def expected(self) -> str:  # type: ignore[override]
        kind = "integers" if isinstance(self.item, Integer) else "numbers"
        return f"a list of {len(self.names)} {kind} {self.shape}"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        if not isinstance(node, YSeq):
            return ctx.wrong_type(node, path, self.expected)
        n = len(self.names)
        if len(node.items) != n:
            return ctx.error(node.loc, path, f"wrong length: got {len(node.items)} "
                                             f"item{'s' if len(node.items) != 1 else ''} "
                                             f"(expected {n}: {self.shape})")
        values = tuple(self.item.validate(it, ctx, index_path(path, i)) for i, it in enumerate(node.items))
        if not valid(values):
            return INVALID
        if self.nonzero and math.hypot(*values) <= 1e-12:
            return ctx.error(node.loc, path, f"must not be zero (got [{', '.join(map(fmt, values))}])")
        return self.check_values(values, node, ctx, path)

    def check_values(self, values: tuple, node: YSeq, ctx: Ctx, path: str) -> Any:
        return values

    def json_schema(self, defs: dict) -> dict:
        n = len(self.names)
        s = {"type": "array", "items": self.item.json_schema(defs), "minItems": n, "maxItems": n}
        if self.nonzero:
            s["not"] = {"items": {"const": 0}}
        return s

    def describe(self) -> str:
        r = self.item.range_text() if isinstance(self.item, Number) else ""
        kind = "integers" if isinstance(self.item, Integer) else "numbers"
        text = f"{self.shape}, {kind}" + (f" {r}" if r else "")
        return text + (", not all zero" if self.nonzero else "")


def Color(doc: str = "", **kw: Any) -> Vector:
    """An RGB colour ``[r, g, b]``, each in [0, 1]."""
    return Vector(doc, item=Number(ge=0, le=1), names=("r", "g", "b"), **kw)


class Pair(Vector):
    """``[a, b]`` (a range over time or over the skin); ``order`` '<' or '<=' between them."""

    def __init__(self, doc: str = "", *, item: Option | None = None, names: tuple[str, str] = ("a", "b"),
                 order: str | None = None, **kw: Any):
        super().__init__(doc, item=item, names=names, **kw)
        self.order = order

    def check_values(self, values: tuple, node: YSeq, ctx: Ctx, path: str) -> Any:
        a, b = values
        if (self.order == "<" and not a < b) or (self.order == "<=" and not a <= b):
            return ctx.error(node.loc, path, f"must have {self.names[0]} {self.order} {self.names[1]} "
                                             f"(got [{fmt(a)}, {fmt(b)}])")
        return values

    def describe(self) -> str:
        text = super().describe()
        return text + (f", {self.names[0]} {self.order} {self.names[1]}" if self.order else "")


class ListOf(Option):
    """A list of ``item``; ``min_items``/``max_items`` bound its length (``noun`` names them)."""

    def __init__(self, doc: str = "", *, item: Option, noun: str = "items", min_items: int = 0,
                 max_items: int | None = None, **kw: Any):
        super().__init__(doc, **kw)
        self.item, self.noun, self.min_items, self.max_items = item, noun, min_items, max_items

    @property
    def expected(self) -> str:  # type: ignore[override]
        return f"a list of {self.noun}"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        if not isinstance(node, YSeq):
            return ctx.wrong_type(node, path, self.expected)
        n = len(node.items)
        if self.max_items is not None and n > self.max_items:
            return ctx.error(node.loc, path, f"too many {self.noun}: {n} (limit {self.max_items})")
        values = tuple(self.item.validate(it, ctx, index_path(path, i)) for i, it in enumerate(node.items))
        if n < self.min_items:
            noun = self.noun[:-1] if self.min_items == 1 and self.noun.endswith("s") else self.noun
            return ctx.error(node.loc, path, f"must have at least {self.min_items} {noun} (got {n})")
        return values

    def json_schema(self, defs: dict) -> dict:
        s: dict[str, Any] = {"type": "array", "items": self.item.json_schema(defs)}
        if self.min_items:
            s["minItems"] = self.min_items
        if self.max_items is not None:
            s["maxItems"] = self.max_items
        return s

    def describe(self) -> str:
        text = "list of mappings" if self.item.sections() else f"list of {self.item.describe()}"
        if self.min_items:
            text += f", at least {self.min_items}"
        if self.max_items is not None:
            text += f", at most {self.max_items}"
        return text

    def sections(self) -> list[tuple[str, type["Keys"], str]]:
        return [("[]" + suffix, keys, note) for suffix, keys, note in self.item.sections()]


class OneOrMany(Option):
    """A single ``item`` or a non-empty list of them (a tuple)."""

    def __init__(self, doc: str = "", *, item: Option, noun: str = "values", **kw: Any):
        super().__init__(doc, **kw)
        self.item, self.noun = item, noun

    @property
    def expected(self) -> str:  # type: ignore[override]
        return f"{self.item.expected} or a list of {self.noun}"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        if isinstance(node, YSeq):
            if not node.items:
                return ctx.error(node.loc, path, f"must not be empty (expected {self.expected})")
            return tuple(self.item.validate(it, ctx, index_path(path, i)) for i, it in enumerate(node.items))
        if isinstance(node, YMap):
            return ctx.wrong_type(node, path, self.expected)
        return self.item.validate(node, ctx, path)

    def json_schema(self, defs: dict) -> dict:
        one = self.item.json_schema(defs)
        return {"anyOf": [one, {"type": "array", "items": one, "minItems": 1}]}

    def describe(self) -> str:
        return f"{self.item.describe()}, or a list of them"


class File(String):
    """An existing file; a relative path is relative to the storyboard's folder.

    Normalised to an absolute :class:`~pathlib.Path`.
    """

    def __init__(self, doc: str = "", **kw: Any):
        super().__init__(doc, nonempty=True, **kw)

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        v = super().check(node, ctx, path)
        if v is INVALID:
            return v
        if "\0" in v:
            return ctx.error(node.loc, path, f"invalid file name {v!r} (expected a path without NUL characters)")
        p = Path(os.path.normpath(ctx.base / v))
        hint = (" (expected an existing file)" if Path(v).is_absolute()
                else " (expected an existing file; relative paths are relative to the storyboard's folder)")
        if not p.exists():
            return ctx.error(node.loc, path, f"file not found: {v!r}{hint}")
        if not p.is_file():
            return ctx.error(node.loc, path, f"not a file: {v!r} (expected a file, not a folder)")
        return p

    def json_schema(self, defs: dict) -> dict:
        return _string_schema(min_length=1, patterns=(_NOT_BLANK, _NO_NUL))

    def describe(self) -> str:
        return "file path"


class ImageFile(File):
    """An existing image file that can be decoded and is at most ``max_pixels`` large.

    The whole image is decoded here, once, so that a corrupt or truncated file
    is a located storyboard error before anything is written.
    """

    def __init__(self, doc: str = "", *, max_pixels: int, **kw: Any):
        super().__init__(doc, **kw)
        self.max_pixels = max_pixels

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        p = super().check(node, ctx, path)
        if p is INVALID:
            return p
        problem = image_problem(p, self.max_pixels)
        return p if problem is None else ctx.error(node.loc, path, problem)


def image_problem(path: Path, max_pixels: int) -> str | None:
    """Why the image at ``path`` cannot be used (None: it can)."""
    import warnings

    from PIL import Image

    def too_large(w: int, h: int) -> str:
        return f"image too large: {w} x {h} = {w * h} pixels (limit {max_pixels})"

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                w, h = im.size
                if w * h > max_pixels:
                    return too_large(w, h)
                im.load()
    except Image.DecompressionBombError as exc:
        m = re.search(r"\((\d+) pixels\)", str(exc))
        return (f"image too large: {m.group(1)} pixels (limit {max_pixels})" if m
                else f"image too large (limit {max_pixels} pixels)")
    except Image.UnidentifiedImageError:
        return f"cannot read image {path.name!r}: not an image format Pillow knows " \
               "(expected a PNG, JPEG, GIF, BMP, TIFF or WebP image)"
    except Exception as exc:                # PIL parses untrusted bytes: any failure means unusable
        reason = (str(exc) or type(exc).__name__).replace(str(path), path.name)
        return f"cannot read image {path.name!r}: {reason} (expected a PNG, JPEG, GIF, BMP, TIFF or WebP image)"
    return None


class Nullable(Option):
    """``null`` or ``inner``."""

    def __init__(self, inner: Option, doc: str = "", **kw: Any):
        super().__init__(doc, **kw)
        self.inner = inner

    @property
    def expected(self) -> str:  # type: ignore[override]
        return f"{self.inner.expected} or null"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        if isinstance(node, YScalar) and node.value is None:
            return None
        return self.inner.validate(node, ctx, path)

    def json_schema(self, defs: dict) -> dict:
        return {"anyOf": [self.inner.json_schema(defs), {"type": "null"}]}

    def describe(self) -> str:
        return f"{self.inner.describe()}, or null"

    def sections(self) -> list[tuple[str, type["Keys"], str]]:
        return self.inner.sections()


class Either(Option):
    """A word (``word``, e.g. a :class:`Choice`) or a list (``listed``, e.g. a :class:`Vector`),
    told apart by the YAML node: ``facing: camera`` or ``facing: [0, 0, -1]``."""

    def __init__(self, word: Option, listed: Option, doc: str = "", **kw: Any):
        super().__init__(doc, **kw)
        self.word, self.listed = word, listed

    @property
    def expected(self) -> str:  # type: ignore[override]
        word = self.word.describe() if isinstance(self.word, Choice) else self.word.expected
        return f"{word.removeprefix('one of ')} or {self.listed.expected}"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        if isinstance(node, YSeq):
            return self.listed.validate(node, ctx, path)
        if isinstance(node, YScalar) and isinstance(node.value, str):
            return self.word.validate(node, ctx, path)
        return ctx.wrong_type(node, path, self.expected)

    def json_schema(self, defs: dict) -> dict:
        return {"anyOf": [self.word.json_schema(defs), self.listed.json_schema(defs)]}

    def describe(self) -> str:
        return f"{self.word.describe()}, or {self.listed.describe()}"


class Section(Option):
    """A nested mapping declared by a :class:`Keys` class (and built into its model)."""

    def __init__(self, keys: type["Keys"], doc: str = "", **kw: Any):
        super().__init__(doc, **kw)
        self.keys = keys

    expected = "a mapping"

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        return validate_keys(self.keys, node, ctx, path)

    def json_schema(self, defs: dict) -> dict:
        return self.keys.json_ref(defs)

    def describe(self) -> str:
        return "mapping"

    def sections(self) -> list[tuple[str, type["Keys"], str]]:
        return [("", self.keys, "")]


class Tagged(Option):
    """A mapping whose variant is chosen by one key (a track by its ``action``).

    ``variants`` are ``Keys`` classes whose models carry the discriminating
    value as a class attribute (``PuffTrack.action == "puff"``).
    """

    expected = "a mapping"

    def __init__(self, doc: str = "", *, by: str, variants: tuple[type["Keys"], ...], **kw: Any):
        super().__init__(doc, **kw)
        self.by = by
        self.variants = {getattr(v.model, by): v for v in variants}
        self.choice = Choice(choices=tuple(self.variants))

    def check(self, node: YNode, ctx: Ctx, path: str) -> Any:
        if not isinstance(node, YMap):
            return ctx.wrong_type(node, path, self.expected)
        tag_node = node.get(self.by)
        if tag_node is None:
            return ctx.error(node.loc, path, f"missing required key '{self.by}' "
                                             f"(expected one of: {', '.join(self.variants)})")
        tag = self.choice.validate(tag_node, ctx, key_path(path, self.by))
        if tag is INVALID:
            return INVALID
        return validate_keys(self.variants[tag], node, ctx, path, what=f"{self.by} '{tag}'")

    def json_schema(self, defs: dict) -> dict:
        return {"oneOf": [v.json_ref(defs) for v in self.variants.values()]}

    def describe(self) -> str:
        return f"mapping, by `{self.by}`"

    def sections(self) -> list[tuple[str, type["Keys"], str]]:
        return [("", keys, f"{self.by}: {name}") for name, keys in self.variants.items()]


# --- mappings -------------------------------------------------------------------


class Entries:
    """The validated entries of one mapping, as :meth:`Keys.check` and :meth:`Keys.build` see them.

    ``e[key]`` is the normalised value (the default when the key is absent, or
    :data:`INVALID`); :meth:`error` reports at the key's value and marks the
    mapping invalid.
    """

    def __init__(self, keys: type["Keys"], node: YMap, ctx: Ctx, path: str):
        self.keys, self.node, self.ctx, self.path = keys, node, ctx, path
        self.values: dict[str, Any] = {}
        self.nodes: dict[str, YNode] = {}
        self.failed = False

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def ok(self, *keys: str) -> bool:
        return all(valid(self.values.get(k, INVALID)) for k in keys)

    def given(self, key: str) -> bool:
        return key in self.nodes

    def chosen(self, key: str) -> bool:
        """``key`` is written with a value other than null or false (``pole: false`` is no
        pole, ``keys: null`` no camera move); an invalid value counts as chosen."""
        return key in self.nodes and self.values.get(key) is not None and self.values.get(key) is not False

    def loc(self, key: str | None = None) -> Loc:
        return self.nodes[key].loc if key in self.nodes else self.node.loc

    def key_path(self, key: str | None = None) -> str:
        return key_path(self.path, key) if key else self.path

    def error(self, key: str | None, message: str, *,
              loc: Loc | None = None, path: str | None = None) -> None:
        """Report at ``key``'s value (or the mapping), or at ``loc``/``path`` when given."""
        self.failed = True
        self.ctx.error(loc or self.loc(key), self.key_path(key) if path is None else path, message)


# --- rules across the keys of one mapping ------------------------------------------------


def _chosen_schema(keys: type["Keys"], key: str) -> dict:
    """JSON Schema of :meth:`Entries.chosen`: the key is there, and not null or false."""
    s: dict[str, Any] = {"required": [key]}
    if isinstance(keys.options[key], (Nullable, Boolean)):
        s["properties"] = {key: {"not": {"enum": [None, False]}}}
    return s


@dataclass(frozen=True)
class Exclusive:
    """Keys of a mapping that exclude each other, in ``groups``: the keys of one group
    go together, keys of two groups never (a still camera's ``location``/``look_at``/
    ``angle``, or its ``keys``).  ``required``: one group must be chosen.

    The one declaration both the validator (:meth:`check`) and the JSON Schema
    (:meth:`json_schema`, a ``oneOf`` of the groups) come from.  Groups are in order
    of precedence: when two are chosen, each key of the later one is reported,
    "``'angle' cannot be combined with 'keys' (expected ...)``"; ``expected`` words
    the "(expected ...)" and ``missing`` the whole message when none is chosen.
    """

    groups: tuple[tuple[str, ...], ...]
    required: bool = True
    expected: str | None = None
    missing: str | None = None

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(k for group in self.groups for k in group)

    def check(self, e: "Entries") -> None:
        chosen = [[k for k in group if e.chosen(k)] for group in self.groups]
        first = next((ks[0] for ks in chosen if ks), None)
        if first is None:
            if self.required:
                e.error(None, self.missing or f"missing one of: {', '.join(self.keys)} (expected exactly one)")
            return
        expected = self.expected or f"exactly one of: {', '.join(self.keys)}"
        winner = next(i for i, ks in enumerate(chosen) if ks)
        for ks in chosen[winner + 1:]:
            for k in ks:
                e.error(k, f"'{k}' cannot be combined with '{first}' (expected {expected})")

    def json_schema(self, keys: type["Keys"]) -> dict:
        def group(g: tuple[str, ...]) -> dict:
            return _chosen_schema(keys, g[0]) if len(g) == 1 else {"anyOf": [_chosen_schema(keys, k) for k in g]}

        branches = [group(g) for g in self.groups]
        if not self.required:
            branches.append({"not": {"anyOf": [group(g) for g in self.groups]}})
        return {"oneOf": branches}

    def describe(self, keys: type["Keys"]) -> str:
        def group(g: tuple[str, ...]) -> str:
            return "/".join(f"`{k}: true`" if isinstance(keys.options[k], Boolean) else f"`{k}`" for k in g)

        alternatives = [group(g) for g in self.groups]
        if self.required:
            return f"Exactly one of {', '.join(alternatives)} is given."
        if len(alternatives) == 2:
            return f"{alternatives[0]} or {alternatives[1]}, not both."
        return f"At most one of {', '.join(alternatives)} is given."


@dataclass(frozen=True)
class Requires:
    """``key`` is only read beside ``other`` (chosen), or beside ``other: value``
    when ``value`` is given: ``scale`` only with ``svg``, ``alpha`` only with
    ``model: mooney-rivlin``.  Checked by :meth:`check`, published by :meth:`json_schema`."""

    key: str
    other: str
    value: Any = _UNSET
    expected: str | None = None

    def check(self, e: "Entries") -> None:
        if not e.chosen(self.key):
            return
        if self.value is _UNSET:
            if not e.chosen(self.other):
                e.error(self.key, f"'{self.key}' only goes with '{self.other}' "
                                  f"(expected {self.expected or self.other + ' beside it'})")
        elif e.ok(self.other) and e[self.other] != self.value:
            e.error(self.key, f"only for {self.other}: {self.value} (got {self.other}: {e[self.other]})")

    def json_schema(self, keys: type["Keys"]) -> dict:
        if self.value is _UNSET:
            then = _chosen_schema(keys, self.other)
        else:
            then = {"properties": {self.other: {"const": self.value}}}
            if keys.options[self.other].default != self.value:
                then["required"] = [self.other]
        return {"if": _chosen_schema(keys, self.key), "then": then}

    def describe(self, keys: type["Keys"]) -> str:
        other = f"`{self.other}`" if self.value is _UNSET else f"`{self.other}: {self.value}`"
        return f"`{self.key}` only with {other}."


Rule = Exclusive | Requires


class Keys:
    """Declaration of one storyboard mapping: one :class:`Option` per key.

    Subclass with ``model=`` the dataclass it builds; the class docstring is the
    mapping's description.  Class attributes:

    * ``rules`` -- :class:`Exclusive` and :class:`Requires` declarations across keys
      (the validator checks them, the JSON Schema states them, the reference lists them);
    * ``extra_fields`` -- model fields that :meth:`build` fills from elsewhere;
    * ``model_only`` -- model fields with no key here (their model default holds).
    """

    model: ClassVar[type | None] = None
    options: ClassVar[dict[str, Option]] = {}
    rules: ClassVar[tuple[Rule, ...]] = ()
    extra_fields: ClassVar[tuple[str, ...]] = ()
    model_only: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, model: type | None = None, **kw: Any):
        super().__init_subclass__(**kw)
        # A storyboard key may itself be called `model` (physics.model): its Option is
        # read from the class body before the attribute becomes the model dataclass.
        body = dict(vars(cls))
        if model is not None:
            cls.model = model
        declared: dict[str, Option] = {}
        for klass in reversed(cls.__mro__):
            items = body if klass is cls else vars(klass)
            declared.update({k: v for k, v in items.items() if isinstance(v, Option)})
        cls.options = {k: opt.bound(k, cls.model) for k, opt in declared.items()}

    @classmethod
    def check(cls, e: Entries) -> None:
        """Checks involving several keys beyond :attr:`rules` (values against each other);
        report with ``e.error``.  Values may be INVALID."""

    @classmethod
    def exclusive(cls) -> Exclusive | None:
        """The required :class:`Exclusive` rule (the mapping is one of several kinds), if any."""
        return next((r for r in cls.rules if isinstance(r, Exclusive) and r.required), None)

    @classmethod
    def build(cls, e: Entries) -> dict[str, Any]:
        """Constructor arguments of the model from the (all valid) entries."""
        kwargs: dict[str, Any] = {}
        for key, opt in cls.options.items():
            kwargs.update(opt.model_kwargs(e[key]))
        return kwargs

    # -- documentation -------------------------------------------------------

    @classmethod
    def name(cls) -> str:
        return cls.model.__name__ if cls.model else cls.__name__

    @classmethod
    def description(cls) -> str:
        return " ".join((cls.__doc__ or "").split())

    @classmethod
    def json_ref(cls, defs: dict) -> dict:
        name = cls.name()
        if name not in defs:
            defs[name] = {}                     # reserve (recursive structures)
            defs[name] = cls.json_object(defs)
        return {"$ref": f"#/$defs/{name}"}

    @classmethod
    def json_object(cls, defs: dict) -> dict:
        props = {}
        for key, opt in cls.options.items():
            prop = dict(opt.json_schema(defs))
            if opt.doc:
                prop["description"] = opt.doc
            if not opt.required and (opt.default is not None or isinstance(opt, Nullable)):
                prop["default"] = plain(opt.default)
            props[key] = prop
        s: dict[str, Any] = {"type": "object"}
        if cls.description():
            s["description"] = cls.description()
        s["properties"] = props
        required = [k for k, o in cls.options.items() if o.required]
        if required:
            s["required"] = required
        s["additionalProperties"] = False
        rules = [rule.json_schema(cls) for rule in cls.rules]
        if len(rules) == 1:
            s.update(rules[0])
        elif rules:
            s["allOf"] = rules
        return s


def plain(value: Any) -> Any:
    """A default as JSON / YAML data: tuples -> lists, paths -> strings, objects -> mappings."""
    if isinstance(value, (tuple, list)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if dataclasses.is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.init and f.compare and getattr(value, f.name) is not None}
    return value


def validate_keys(keys: type[Keys], node: YNode, ctx: Ctx, path: str, *, what: str | None = None) -> Any:
    """Validate a mapping against ``keys`` and build its model object (or INVALID).

    Every problem is reported: unknown keys (``what`` names a variant in the
    message: a puff key on a twist track is unknown "for action 'twist'"), wrong
    values, missing required keys, the exactly-one rule and :meth:`Keys.check`.
    The entries are kept in ``ctx.entries`` for checks across mappings.
    """
    if isinstance(node, YInvalid):
        return INVALID
    if not isinstance(node, YMap):
        return ctx.wrong_type(node, path, "a mapping")
    e = ctx.entries[path] = Entries(keys, node, ctx, path)
    names = list(keys.options)
    for key_node, value_node in node.entries:
        name = key_node.text
        opt = keys.options.get(name)
        if opt is None:
            for_what = f" for {what}" if what else ""
            ctx.error(key_node.loc, path, f"unknown key '{name}'{for_what}" + suggest(name, names))
            e.failed = True
            continue
        e.nodes[name] = value_node
        e.values[name] = opt.validate(value_node, ctx, key_path(path, name))
    for name, opt in keys.options.items():
        if name in e.nodes:
            continue
        if opt.required:
            ctx.error(node.loc, path, f"missing required key '{name}' (expected {name}: {opt.expected})")
            e.values[name] = INVALID
        else:
            e.values[name] = opt.default
    for rule in keys.rules:
        rule.check(e)
    keys.check(e)
    if e.failed or not all(valid(v) for v in e.values.values()):
        return INVALID
    assert keys.model is not None, keys
    return keys.model(**keys.build(e), path=path, loc=node.loc,
                      key_locs={k: n.loc for k, n in e.nodes.items()})


# --- schema and reference ---------------------------------------------------------


def json_schema(root: type[Keys], *, title: str, schema_id: str) -> dict:
    """The JSON Schema (draft 2020-12) of mappings declared from ``root``."""
    defs: dict[str, dict] = {}
    body = root.json_object(defs)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": schema_id,
            "title": title, **body, "$defs": dict(sorted(defs.items()))}


def _yaml_text(value: Any) -> str:
    """A default written as YAML flow text."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return fmt(value)
    if isinstance(value, str):
        return value if value and re.fullmatch(r"[\w./-]+", value) else json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_yaml_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_yaml_text(v)}" for k, v in value.items()) + "}"
    return str(value)


def _status(opt: Option) -> str:
    """``required`` / ``optional`` / ``default `x``` for the reference."""
    if opt.requirement:
        return opt.requirement
    if opt.required:
        return "required"
    d = opt.default
    if dataclasses.is_dataclass(d):
        # a nested mapping's own keys say their defaults; a mapping of several kinds cannot
        kinds = isinstance(opt, Section) and opt.keys.exclusive()
        return f"optional, default `{_yaml_text(plain(d))}`" if kinds else "optional"
    if d is None and not isinstance(opt, Nullable):
        return "optional"
    return f"default `{_yaml_text(plain(d))}`"


def reference_markdown(root: type[Keys], *, heading: str = "###") -> str:
    """A key-by-key reference of the mappings declared from ``root``."""
    out: list[str] = []
    seen: set[tuple[str, type[Keys], str]] = set()

    def section(prefix: str, keys: type[Keys], note: str) -> None:
        if (prefix, keys, note) in seen:
            return
        seen.add((prefix, keys, note))
        title = f"`{prefix}`" if prefix else "Top level"
        out.append(f"{heading} {title}" + (f" with `{note}`" if note else ""))
        out.append("")
        if keys.description():
            out.append(keys.description())
            out.append("")
        for rule in keys.rules:
            out.append(rule.describe(keys))
            out.append("")
        nested: list[tuple[str, type[Keys], str]] = []
        for key, opt in keys.options.items():
            line = f"- `{key}` ({opt.describe()}; {_status(opt)})"
            if opt.doc:
                line += f": {opt.doc}"
            out.append(line)
            nested += [(key_path(prefix, key) + suffix, sub, sub_note or note)
                       for suffix, sub, sub_note in opt.sections()]
        out.append("")
        for args in nested:
            section(*args)

    section("", root, "")
    return "\n".join(out).rstrip() + "\n"
