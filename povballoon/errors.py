"""The one exception tree of povballoon.

Every error a user can cause is a :class:`PovballoonError`; the CLI catches it
once, prints its message (never a traceback) and exits with its
``exit_code``.  Nothing below the CLI prints or exits.  The tree::

    PovballoonError            exit 1   base; may carry a location (``loc``, ``path``)
    ├── StoryboardError        exit 2   bad input: located diagnostics, collected, raised once
    │   └── InvalidStoryboard  exit 2   the editor's draft does not load (not saved)
    ├── UsageError             exit 2   a bad command-line argument
    │   └── BurstError         exit 2   an intact skin asked of a burst balloon
    ├── RenderError            exit 1   POV-Ray missing, or failing on a frame
    │   ├── FarmError          exit 2   the Dask cluster cannot be used
    │   └── FolderBusy         exit 1   another run is writing to the output folder
    ├── SolveError             exit 2   the membrane cannot do what the storyboard asks (the cause diagnosed)
    │   └── NotDefinite        (internal: a warm start the solver gives up for its next one; never escapes)
    ├── EditError              exit 2   an edit the editor cannot apply to the text
    ├── SaveConflict           exit 1   the file changed on disk since the editor read it
    ├── FontNotFound           exit 1   no usable CJK font on this machine
    ├── SvgError               exit 2   an SVG file that gives no section
    └── Uncached               (internal: a stage result asked for while only peeking; never
                                reaches the user, memo.StageCache.peeking catches it)

Any of them may say where in a storyboard it arose: ``loc`` (FILE:LINE:COL)
and ``path`` (``balloons[0].keyframes[2]``), given when raised or added on the
way up by :meth:`PovballoonError.located`; a located error prints as a
diagnostic, ``FILE:LINE:COL: key.path: message``.  The classes are defined
here only (``tests/test_layout.py`` checks it); the modules that raise them
import them from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Loc:
    """Where a value came from: a file and a 1-based line and column; line 0 for the file
    itself, where it cannot be read at all (a missing file has no line 1 to point at)."""

    file: str
    line: int
    col: int

    def __str__(self) -> str:
        return self.file if self.line <= 0 else f"{self.file}:{self.line}:{self.col}"


@dataclass(frozen=True)
class Diagnostic:
    """One located problem: ``FILE:LINE:COL: key.path: message``."""

    loc: Loc
    path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.path}: " if self.path else ""
        return one_line(f"{self.loc}: {where}{self.message}")


#: characters a message must not print raw: controls (a newline would split a
#: diagnostic in two, an escape sequence would drive the terminal) and the
#: bidirectional overrides that make text read differently than it is
_UNPRINTABLE = {c: f"\\x{c:02x}" for c in (*range(0x20), 0x7F)}
_UNPRINTABLE.update({c: f"\\u{c:04x}" for c in (*range(0x80, 0xA0), *range(0x202A, 0x202F),
                                                  *range(0x2066, 0x206A))})
_UNPRINTABLE.update({0x0A: "\\n", 0x0D: "\\r", 0x09: "\\t"})


def one_line(text: str) -> str:
    """``text`` with control characters escaped, so it prints as one plain line
    (storyboard strings quoted in a message cannot break its format)."""
    return text.translate(_UNPRINTABLE)


class PovballoonError(Exception):
    """Base of every error the CLI reports without a traceback.

    ``message`` is what is wrong; ``loc`` and ``path``, when known, where in the
    storyboard (then ``str()`` is ``FILE:LINE:COL: key.path: message``).
    """

    exit_code = 1

    def __init__(self, message: str = "", *, loc: Loc | None = None, path: str = ""):
        self.message = str(message)
        self.loc = loc
        self.path = path
        super().__init__(self.message)

    def located(self, loc: Loc, path: str = "") -> "PovballoonError":
        """This error placed at ``loc``/``path`` unless it already has a place (the
        innermost raiser knows best); returns ``self``, for ``raise err.located(...)``."""
        if self.loc is None:
            self.loc, self.path = loc, path
        return self

    def diagnostic(self) -> Diagnostic | None:
        """The error as a located diagnostic (None while it has no location)."""
        return None if self.loc is None else Diagnostic(self.loc, self.path, self.message)

    def __str__(self) -> str:
        d = self.diagnostic()
        return self.message if d is None else str(d)


class StoryboardError(PovballoonError):
    """One or more problems with a storyboard; collected, then raised once."""

    exit_code = 2

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic):
        if isinstance(diagnostics, Diagnostic):
            diagnostics = [diagnostics]
        self.diagnostics = sorted(
            diagnostics, key=lambda d: (d.loc.file, d.loc.line, d.loc.col, d.path, d.message)
        )
        super().__init__("\n".join(str(d) for d in self.diagnostics))

    @classmethod
    def at(cls, loc: Loc, path: str, message: str) -> "StoryboardError":
        return cls([Diagnostic(loc, path, message)])

    def diagnostic(self) -> Diagnostic | None:
        return None                      # the message is the diagnostics already


class InvalidStoryboard(StoryboardError):
    """The editor's draft does not load: it is not saved."""


class UsageError(PovballoonError):
    """A bad command-line argument (exit 2, like argparse)."""

    exit_code = 2


class BurstError(UsageError):
    """An intact skin was asked of a balloon that has burst (e.g. ``export-mesh``
    at or after its burst frame): a user error, reported without a traceback."""


class RenderError(PovballoonError):
    """POV-Ray is missing, or failed on a frame."""

    exit_code = 1

    def __init__(self, message: str, *, frame: int | None = None,
                 pov_path: Path | None = None, povray_lines: tuple[str, ...] = ()):
        self.frame = frame
        self.pov_path = pov_path
        self.povray_lines = povray_lines
        parts = []
        if frame is not None:
            parts.append(f"frame {frame}")
        if pov_path is not None:
            parts.append(str(pov_path))
        head = ": ".join(parts + [message])
        body = "".join(f"\n  povray: {line}" for line in povray_lines)
        super().__init__(head + body)


class FarmError(RenderError):
    """The cluster cannot be used (Dask missing, no workers, mixed POV-Ray versions)."""

    exit_code = 2


class FolderBusy(RenderError):
    """Another povballoon process is writing to the output folder."""

    def __init__(self, folder: Path):
        self.folder = folder
        super().__init__(f"another povballoon run is writing to {folder} "
                         "(wait for it to finish, or choose another -o folder)")


class SolveError(PovballoonError):
    """The membrane cannot do what the storyboard asks (a Gent skin past its lock, a finger
    through the skin, no equilibrium found): placed at the track that asked, with the cause
    the solver diagnosed (``physics/diagnose.py``); a storyboard error, so exit 2."""

    exit_code = 2


class NotDefinite(SolveError):
    """Inside the membrane solver only: a probed warm start's Newton matrix is not positive
    definite, so the solver tries its next start instead (``physics/solver.py``)."""


class TwistError(PovballoonError):
    """A bubble or lock a modelling balloon cannot take (a twist off the balloon or too near
    another, a lock of joints it does not have then), located at the track's key."""

    exit_code = 2


class EditError(PovballoonError):
    """An edit that cannot be applied to this text (bad path, a merged key, ...)."""

    exit_code = 2


class SaveConflict(PovballoonError):
    """The file changed on disk since the editor read it: it is not overwritten."""


class FontNotFound(PovballoonError):
    """No usable CJK font on this system (the message says how to get one)."""


class SvgError(PovballoonError):
    """Why an SVG file gives no section; ``position`` (line, column) in the SVG where known."""

    exit_code = 2

    def __init__(self, message: str, position: tuple[int, int] = (1, 1)):
        super().__init__(message)
        self.position = position


class Uncached(PovballoonError):
    """A stage result that would have to be made, asked for inside
    :meth:`povballoon.memo.StageCache.peeking` (caught there: never shown)."""
