"""Load a storyboard file: read, parse with locations, validate, build the model.

``load(path)`` reports **every** problem of the file in one
:class:`~povballoon.errors.StoryboardError` (sorted by position), each as
``FILE:LINE:COL: key.path: what is wrong (what was expected)`` with FILE the
path exactly as the caller wrote it.  Nothing is printed here; the CLI prints
``str(err)`` and exits with ``err.exit_code`` (2).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import yaml

from ..errors import Diagnostic, Loc, StoryboardError
from .checks import geometry_problems
from .fields import Ctx, validate_keys
from .keys import StoryboardKeys
from .model import Storyboard
from .yamlloc import MAX_BYTES, YMap, parse


def _decode(data: bytes, file: str) -> str:
    """UTF-8 text (a BOM is dropped); a bad byte is reported where it is."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        col = err.start - (data.rfind(b"\n", 0, err.start) + 1) + 1
        raise StoryboardError.at(Loc(file, line, col), "",
                                 f"not UTF-8 text (byte 0x{data[err.start]:02x}; expected UTF-8)") from None


def _check_printable(text: str, file: str) -> None:
    """PyYAML refuses control characters without a line and column: locate them here."""
    try:
        yaml.reader.Reader(text).check_printable(text)
    except yaml.reader.ReaderError as err:
        before = text[:err.position]
        line = before.count("\n") + 1
        col = err.position - (before.rfind("\n") + 1) + 1
        raise StoryboardError.at(Loc(file, line, col), "",
                                 f"control character {chr(err.character)!r} in the file "
                                 "(expected printable text)") from None


def loads(text: str, file: str = "<string>", base: str | Path | None = None) -> Storyboard:
    """Validate storyboard ``text``; ``file`` names it in messages, ``base`` anchors relative paths.

    ``base`` defaults to the folder of ``file`` (the current folder for ``<string>``).
    """
    _root, board, diagnostics = check_text(text, file, base)
    if diagnostics:
        raise StoryboardError(diagnostics)
    return board


def check_text(text: str, file: str = "<string>", base: str | Path | None = None
               ) -> tuple[YMap | None, Storyboard | None, list[Diagnostic]]:
    """:func:`loads` without raising, for tools that show the text beside its problems
    (the editor): (located tree or None when the text does not parse, storyboard or
    None, every diagnostic)."""
    source = Path(os.path.abspath(file))
    base_dir = Path(os.path.abspath(base)) if base is not None else source.parent
    try:
        _check_printable(text, file)
        root, diagnostics = parse(text, file)
    except StoryboardError as err:
        return None, None, list(err.diagnostics)
    ctx = Ctx(file=file, base=base_dir, source=source, diagnostics=list(diagnostics))
    board = validate_keys(StoryboardKeys, root, ctx, "")
    if ctx.diagnostics:
        return root, None, StoryboardError(ctx.diagnostics).diagnostics
    problems = geometry_problems(board)          # needs the built balloons
    if problems:
        return root, None, StoryboardError(problems).diagnostics
    return root, board, []


def load(path: str | Path) -> Storyboard:
    """Load and validate the storyboard at ``path``.

    Relative paths inside it are relative to its folder and come out absolute.
    Raises :class:`~povballoon.errors.StoryboardError` with every problem found.
    """
    file = str(path)
    top = Loc(file, 1, 1)
    unread = Loc(file, 0, 0)                     # the file as a whole: no line to point at
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused below
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as err:
        raise StoryboardError.at(unread, "", f"cannot read the storyboard: {err.strerror or err}") from None
    try:
        info = os.fstat(fd)
    except OSError as err:
        os.close(fd)
        raise StoryboardError.at(unread, "", f"cannot read the storyboard: {err.strerror or err}") from None
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        what = "is a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise StoryboardError.at(unread, "", f"cannot read the storyboard: {what} "
                                          "(expected a YAML file)")
    with os.fdopen(fd, "rb") as f:
        try:
            if info.st_size > MAX_BYTES:
                raise StoryboardError.at(top, "", f"file too large: {info.st_size} bytes (limit {MAX_BYTES})")
            data = f.read(MAX_BYTES + 1)                 # bounded even if the file grows meanwhile
        except OSError as err:
            raise StoryboardError.at(top, "", f"cannot read the storyboard: {err.strerror or err}") from None
    if len(data) > MAX_BYTES:
        raise StoryboardError.at(top, "", f"file too large: more than {MAX_BYTES} bytes (limit {MAX_BYTES})")
    return loads(_decode(data, file), file)
