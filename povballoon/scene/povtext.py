r"""Numbers to POV-Ray text: deterministic, and fast for big arrays.

Big arrays (vertices, normals, uv, faces) are formatted by building the ASCII
bytes directly with numpy — fixed decimals, right-aligned fixed-width cells
like printf's ``%W.Df`` — instead of a Python loop per number.  The same
numbers always give the same bytes on every machine: rounding is numpy's
round-half-even of the IEEE product, and ``-0`` prints as ``0``.

How the fast path works (:func:`_rows_fast`).  A row is
``<cell,cell,cell>,\n`` with every cell ``[spaces][-]digits[.fraction]`` of one
fixed width.  Its text is cut into *chunks* of at most 8 bytes (the separator
and the integer part; the point and up to four decimals; four more decimals),
and each chunk is one lookup in a small table of ready-made byte words
(``table[1234]`` holds ``b",1234"``), gathered with ``np.take`` for a whole
column at once.  The words are stored straight into the output buffer through
strided, unaligned ``uint32``/``uint64`` views — one store per chunk per row.
A table word is right-aligned: its meaningful bytes end where the chunk ends,
and the bytes before them are filler.  Chunks are stored right to left, so
every store's filler lands on bytes a later store overwrites; the filler of a
row's first chunk (at most 3 bytes) lands on the previous row's ``">,\n"``,
which the last store of all, the junction word ``">,\n<"``, writes.

Arrays outside the tables' reach (integer parts over 4 characters with a
minus sign, over 7 without, more than 8 decimals) take the general
digit-by-digit path; both give identical bytes (tests compare them to printf).
"""

from __future__ import annotations

import functools
import math

import numpy as np

_SPACE, _MINUS, _POINT, _ZERO = ord(" "), ord("-"), ord("."), ord("0")
#: |value| * 10**decimals must fit in int64 with room to spare
_LIMIT = 2.0**62
#: filler bytes before the first row of the output buffer (>= 3, see module doc)
_PAD = 8


def _words(texts: list[str]) -> np.ndarray:
    """Right-aligned byte words of equal-length texts: uint32 for texts of up
    to 4 characters, uint64 for 5 to 8 — so the filler before the text is at
    most 3 bytes (the module doc says why that matters)."""
    length = len(texts[0])
    assert all(len(t) == length for t in texts) and 1 <= length <= 8
    size = 4 if length <= 4 else 8
    raw = "".join(t.rjust(size) for t in texts).encode("ascii")
    return np.frombuffer(raw, dtype=np.uint32 if size == 4 else np.uint64).copy()


@functools.lru_cache(maxsize=None)
def _int_table(n_int: int, has_sign: bool) -> np.ndarray:
    """Separator + integer part, for integer parts below 10**n_int (n_int <= 4).

    Index ``whole + 10**n_int * negative``; the text is ``","`` then the number
    (with its minus sign) right-aligned in ``has_sign + n_int`` characters.
    """
    p_int = int(has_sign) + n_int
    top = 10**n_int
    texts = ["," + str(v).rjust(p_int) for v in range(top)]
    if has_sign:
        texts += ["," + ("-" + str(v)).rjust(p_int) for v in range(top)]
    return _words(texts)


@functools.lru_cache(maxsize=None)
def _low4_table() -> np.ndarray:
    """Last four digits of a number: index ``low`` (zero-padded, the number has
    more digits) or ``10000 + low`` (space-padded, the number is ``low``)."""
    return _words([f"{v:04d}" for v in range(10000)] + [f"{v:4d}" for v in range(10000)])


@functools.lru_cache(maxsize=None)
def _high_table(n_high: int) -> np.ndarray:
    """Separator + the digits above the last four (index ``whole // 10**4``),
    right-aligned in ``n_high`` characters, blank for 0."""
    return _words(["," + (str(v) if v else "").rjust(n_high) for v in range(10**n_high)])


@functools.lru_cache(maxsize=None)
def _fraction_table(digits: int, point: bool) -> np.ndarray:
    """``digits`` (1..4) zero-padded decimals, after a point if ``point``."""
    return _words([("." if point else "") + f"{v:0{digits}d}" for v in range(10**digits)])


def _junction() -> np.ndarray:
    return np.frombuffer(b">,\n<", dtype=np.uint32)[0]


def _quantise(a: np.ndarray, decimals: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Magnitudes in units of the last printed digit, and the minus signs.

    a: (...) float or int → q: (...) int32 or int64 = round(|a| * 10**decimals),
    negative: (...) bool, false where the printed number is 0 (``-0`` → ``0``);
    also returns the decimals actually used (0 for integer input).
    """
    if a.dtype.kind == "f":
        if not np.all(np.isfinite(a)):
            raise ValueError("cannot format NaN or infinity as POV-Ray numbers")
        scale = 10**decimals
        big = np.abs(a).max(initial=0.0) * scale
        if big >= _LIMIT:
            raise ValueError("number too large to format")
        t = np.multiply(a, scale, dtype=np.float64)
        np.rint(t, out=t)                 # round half to even; -0.4 → -0.0 → 0
        signed = t.astype(np.int32 if big < 2**31 - 1 else np.int64)
        return np.abs(signed), signed < 0, decimals
    signed = a.astype(np.int64)
    return np.abs(signed), signed < 0, 0


def _layout(q: np.ndarray, negative: np.ndarray, decimals: int) -> tuple[int, bool, int]:
    """(n_int, has_sign, width): the fixed cell layout shared by all values."""
    n_int = max(1, len(str(int(q.max(initial=0)) // 10**decimals)))
    has_sign = bool(negative.any())
    width = int(has_sign) + n_int + (1 + decimals if decimals else 0)
    return n_int, has_sign, width


def _fast_ok(n_int: int, has_sign: bool, decimals: int) -> bool:
    return decimals <= 8 and (n_int <= 4 or (not has_sign and n_int <= 7))


def _rows_fast(q: np.ndarray, negative: np.ndarray, decimals: int,
               n_int: int, has_sign: bool, width: int) -> np.ndarray:
    r"""The rows' bytes, chunk by chunk through the lookup tables (module doc).

    q, negative: (n, k) as from :func:`_quantise`; returns (n * row_len,) uint8
    holding ``<cell,...,cell>,\n`` for every row.
    """
    n, k = q.shape
    row_len = k * (width + 1) + 3
    buf = np.empty(_PAD + n * row_len + 1, dtype=np.uint8)

    def store(end: int, words: np.ndarray, rows: int = n) -> None:
        """Store one word per row so that its last byte is row byte ``end - 1``."""
        view = np.ndarray((rows,), dtype=words.dtype, buffer=buf,
                          offset=_PAD + end - words.dtype.itemsize, strides=(row_len,))
        view[...] = words

    q = np.ascontiguousarray(q.T)                     # (k, n): a column per row
    negative = np.ascontiguousarray(negative.T)
    dtype = q.dtype.type
    if decimals:
        whole = q // dtype(10**decimals)
        frac = q - whole * dtype(10**decimals)
    else:
        whole, frac = q, None

    # --- integer part and separator -------------------------------------
    if n_int <= 4:
        index = whole
        if has_sign:
            index = whole + negative * dtype(10**n_int)
        int_chunks = [np.take(_int_table(n_int, has_sign), index)]
        int_ends = [int(has_sign) + n_int + 1]
    else:                                             # unsigned, 5..7 digits
        high = whole // dtype(10000)
        low = whole - high * dtype(10000)
        low += (high == 0) * dtype(10000)             # no digits above: pad with spaces
        int_chunks = [np.take(_high_table(n_int - 4), high), np.take(_low4_table(), low)]
        int_ends = [n_int - 4 + 1, n_int + 1]

    # --- point and decimals (ends count from the separator's byte) ---------
    frac_chunks, frac_ends = [], []
    if decimals:
        if decimals <= 4:
            frac_chunks = [np.take(_fraction_table(decimals, True), frac)]
            frac_ends = [width + 1]
        else:
            f_high = frac // dtype(10000)
            f_low = frac - f_high * dtype(10000)
            frac_chunks = [np.take(_fraction_table(decimals - 4, True), f_high),
                           np.take(_fraction_table(4, False), f_low)]
            frac_ends = [width + 1 - 4, width + 1]

    # --- stores, right to left --------------------------------------------
    for c in range(k - 1, -1, -1):
        cell = c * (width + 1)                        # the separator's byte
        for chunk, end in zip(frac_chunks[::-1], frac_ends[::-1]):
            store(cell + end, chunk[c])
        for chunk, end in zip(int_chunks[::-1], int_ends[::-1]):
            store(cell + end, chunk[c])
    store(1, np.full(n + 1, _junction(), dtype=np.uint32), rows=n + 1)
    return buf[_PAD:_PAD + n * row_len]


def _cells_general(q: np.ndarray, negative: np.ndarray, decimals: int,
                   n_int: int, has_sign: bool) -> np.ndarray:
    """General path, one digit at a time: (..., W) uint8 cells for any width."""
    scale = 10**decimals
    whole = q // scale
    frac = q % scale
    width = int(has_sign) + n_int + (1 + decimals if decimals else 0)
    out = np.full(q.shape + (width,), _SPACE, dtype=np.uint8)

    # integer digits, most significant first; leading zeros become spaces
    powers = 10 ** np.arange(n_int - 1, -1, -1, dtype=np.int64)          # (n_int,)
    digits = (whole[..., None] // powers) % 10
    leading = (whole[..., None] < powers) & (powers > 1)
    int_cols = slice(int(has_sign), int(has_sign) + n_int)
    out[..., int_cols] = np.where(leading, _SPACE, _ZERO + digits)
    if has_sign:
        # the minus sign stands just before the first digit
        n_digits = n_int - leading.sum(axis=-1)
        sign_col = n_int - n_digits
        idx = np.nonzero(negative)
        out[idx + (sign_col[idx],)] = _MINUS
    if decimals:
        out[..., int(has_sign) + n_int] = _POINT
        fpowers = 10 ** np.arange(decimals - 1, -1, -1, dtype=np.int64)
        out[..., int(has_sign) + n_int + 1:] = _ZERO + (frac[..., None] // fpowers) % 10
    return out


def _rows_general(q, negative, decimals, n_int, has_sign, width) -> np.ndarray:
    n, k = q.shape
    cells = _cells_general(q, negative, decimals, n_int, has_sign)         # (n, k, W)
    row = np.empty((n, k * (width + 1) + 3), dtype=np.uint8)
    row[:, 0] = ord("<")
    for i in range(k):
        start = 1 + i * (width + 1)
        row[:, start:start + width] = cells[:, i]
        if i < k - 1:
            row[:, start + width] = ord(",")
    row[:, -3:] = np.frombuffer(b">,\n", dtype=np.uint8)
    return row.reshape(-1)


def _cells(values: np.ndarray, decimals: int) -> np.ndarray:
    """Right-aligned fixed-point text of every value (reference implementation).

    values: (n, k) float or int
    returns: (n, k, W) uint8 — ASCII, W the same for all cells
    """
    q, negative, decimals = _quantise(np.asarray(values), decimals)
    n_int, has_sign, _width = _layout(q, negative, decimals)
    return _cells_general(q, negative, decimals, n_int, has_sign)


def vector_list(values: np.ndarray, decimals: int = 6) -> str:
    """POV-Ray vectors ``<a,b,c>``, one per line, separated by commas.

    values: (n, k) float or int; ints ignore ``decimals``.  Every number is a
    right-aligned ``%W.Df`` cell (``%Wd`` for ints) of one width W for the
    whole array; ``-0`` prints as ``0``.
    """
    a = np.asarray(values)
    n, k = a.shape
    if n == 0:
        return ""
    q, negative, decimals = _quantise(a, decimals)
    layout = _layout(q, negative, decimals)
    rows = _rows_fast if _fast_ok(*layout[:2], decimals) else _rows_general
    return rows(q, negative, decimals, *layout)[:-2].tobytes().decode("ascii")


def scalar(x: float | int) -> str:
    """One number for a template: shortest fixed form with at most 6 decimals."""
    if isinstance(x, (bool, np.bool_)):
        raise TypeError("booleans are not POV-Ray numbers")
    x = float(x)
    if not math.isfinite(x):
        raise ValueError("cannot format NaN or infinity as a POV-Ray number")
    text = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def vector(v) -> str:
    """A short vector for a template: ``<a, b, c>``."""
    return "<" + ", ".join(scalar(c) for c in v) + ">"
