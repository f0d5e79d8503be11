import numpy as np
import pytest

from povballoon.scene.povtext import scalar, vector, vector_list


def test_vector_list_matches_printf_and_parses_back():
    rng = np.random.default_rng(1)
    a = rng.normal(scale=50, size=(500, 3))
    a[0] = [-0.0, -1e-9, 0.0000005]          # rounds to zero: no minus sign
    text = vector_list(a, 6)
    rows = text.split(",\n")
    assert len(rows) == 500
    back = np.array([[float(x) for x in r.strip("<>").split(",")] for r in rows])
    np.testing.assert_allclose(back, np.round(a, 6), atol=5e-7)
    width = max(len(f"{abs(x):.6f}") for x in a.ravel()) + 1
    assert rows[1] == "<" + ",".join(f"{x:{width}.6f}" for x in a[1]) + ">"
    assert "-" not in rows[0]


def test_vector_list_ints_and_determinism():
    faces = np.array([[0, 1, 2], [10, 200, 3]])
    assert vector_list(faces) == "<  0,  1,  2>,\n< 10,200,  3>"
    a = np.random.default_rng(2).random((100, 2))
    assert vector_list(a, 5) == vector_list(a.copy(), 5)


def test_scalars_refuse_nan_and_bools():
    assert [scalar(0.3), scalar(80), scalar(-9.0), scalar(-1e-9)] == ["0.3", "80", "-9", "0"]
    assert vector((0, 1.5, -2)) == "<0, 1.5, -2>"
    with pytest.raises(ValueError):
        scalar(float("nan"))
    with pytest.raises(TypeError):
        scalar(True)
    with pytest.raises(ValueError):
        vector_list(np.array([[np.inf, 0.0]]))


# --- the lookup-table fast path (issue 5: >= 200 MB/s) must print what printf prints ------

from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from povballoon.scene import povtext


def _printf(a: np.ndarray, decimals: int) -> str:
    """The reference, in Python integers: each value rounded as documented (half
    to even of the IEEE product |a| * 10**decimals), "-" only where the rounded
    value is not 0, cells right-aligned to one width: a sign column (when any
    value is negative) plus the widest unsigned number — printf's ``%W.Df``."""
    if a.dtype.kind == "f":
        q = np.rint(np.abs(a) * 10**decimals).astype(np.int64)
        neg = (a < 0) & (q != 0)
    else:
        q, neg, decimals = np.abs(a), a < 0, 0

    def text(v):
        v = int(v)
        return f"{v // 10**decimals}.{v % 10**decimals:0{decimals}d}" if decimals else str(v)

    bare = [[text(v) for v in row] for row in q.tolist()]
    width = int(neg.any()) + max(len(c) for row in bare for c in row)
    cells = [[("-" if n else "") + c for c, n in zip(row, nrow)] for row, nrow in zip(bare, neg.tolist())]
    return ",\n".join("<" + ",".join(c.rjust(width) for c in row) + ">" for row in cells)


@pytest.mark.parametrize("scale", [1e-4, 0.9, 9.99, 99.9, 999.0, 9999.0, 1e5, 1e7])
@pytest.mark.parametrize("decimals", [0, 1, 3, 4, 5, 6, 8, 9])
@pytest.mark.parametrize("signed", [False, True])
def test_fast_and_general_paths_match_printf(scale, decimals, signed):
    rng = np.random.default_rng(int(scale * 7) + decimals)
    a = rng.random((40, 3)) * scale
    if signed:
        a -= scale / 2
    assert vector_list(a, decimals) == _printf(a, decimals)
    ints = np.rint(a).astype(np.int64)
    assert vector_list(ints) == _printf(ints, 0)


def test_every_table_layout_is_exercised():
    # (n_int, has_sign) of the fast path: 1-4 digits signed or not, 5-7 unsigned
    for n_int in range(1, 8):
        for signed in (False, True):
            top = 10**n_int - 1
            a = np.array([[top, 0, 7], [10 ** (n_int - 1), 1, -3 if signed else 3]])
            assert povtext._fast_ok(n_int, signed, 0) == (n_int <= 4 or not signed)
            assert vector_list(a) == _printf(a, 0)


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=9),
                  elements=st.floats(-5e4, 5e4, allow_nan=False)),
       st.integers(0, 8))
def test_any_array_prints_like_printf(a, decimals):
    assert vector_list(a, decimals) == _printf(a, decimals)


def test_one_column_and_wide_rows():
    a = np.array([[1.5], [-2.25]])
    assert vector_list(a, 2) == "< 1.50>,\n<-2.25>"
    wide = np.arange(12.0).reshape(2, 6) - 3
    assert vector_list(wide, 1) == _printf(wide, 1)
