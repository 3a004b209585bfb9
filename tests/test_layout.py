"""Layouts: one declaration gives a record's size, allocation, packing and views, a record inside
another at sizes written in the outer one's symbols among them."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from mintorque.fast.bounds import BOUND_WORK
from mintorque.fast.layout import Layout
from mintorque.fast.ptr import PTR_WORK
from mintorque.fast.qp import QP_WORK

INNER = Layout("Inner", ("a", "b"), u=("a",), v=("a", "b"), k=((), "int64"))
OUTER = Layout(
    "Outer",
    ("n", "m"),
    x=("2 * n",),
    flags=(("m",), "bool_"),
    inner=INNER.at("n + 1", "2 * m"),
    same=INNER.at("n", "m"),
    t=(),
)
_allocate, _views = OUTER.allocate, OUTER.views


@njit
def allocated(n: int, m: int):  # type: ignore[no-untyped-def]
    w = _allocate(n, m)
    return w.x.shape[0], w.flags.shape[0], w.inner.u.shape[0], w.inner.v.shape, w.same.v.shape


@njit
def viewed(buf: np.ndarray, n: int, m: int):  # type: ignore[no-untyped-def]
    w = _views(buf, n, m)
    return w.x.copy(), w.inner.v.copy(), w.inner.k, w.same.u.copy(), w.t


def test_a_record_inside_another_is_at_the_outer_sizes() -> None:
    n, m = 3, 2
    assert allocated(n, m) == (2 * n, m, n + 1, (n + 1, 2 * m), (n, m))
    inner = (n + 1) + (n + 1) * 2 * m + 1
    assert OUTER.size(n=n, m=m) == 2 * n + m + inner + (n + n * m + 1) + 1
    assert OUTER.offset("same", n=n, m=m) == 2 * n + m + inner


def test_packing_and_views_agree_field_by_field() -> None:
    n, m = 2, 3
    rng = np.random.default_rng(0)
    record = OUTER.make(
        x=rng.normal(size=2 * n),
        flags=[True, False, True],
        inner=INNER.make(u=rng.normal(size=n + 1), v=rng.normal(size=(n + 1, 2 * m)), k=7),
        same=INNER.make(u=rng.normal(size=n), v=rng.normal(size=(n, m)), k=-1),
        t=0.5,
    )
    buf = OUTER.pack(record)
    assert buf.shape == (OUTER.size(n=n, m=m),)
    x, v, k, u, t = viewed(buf, n, m)
    np.testing.assert_array_equal(x, record.x)
    np.testing.assert_array_equal(v, record.inner.v)
    np.testing.assert_array_equal(u, record.same.u)
    assert (k, t) == (7, 0.5)


def test_a_record_at_the_wrong_number_of_sizes_is_refused() -> None:
    with pytest.raises(TypeError, match="Inner takes 2 sizes, not 1"):
        INNER.at("n")


@pytest.mark.parametrize("n, m, N", [(3, 2, 1), (7, 6, 3)])
def test_the_workspaces_sizes_are_what_their_kernels_index(n: int, m: int, N: int) -> None:
    """The bounded step's decision has (N + 2) n entries (z and a slack per joint), its QP 3n
    two-sided rows; PTR's QP n variables, m equality rows and n bounds."""
    nx = (N + 2) * n
    qp_bounded = QP_WORK.size(nz=nx, me=(N + 1) * m, mi=3 * n)
    # L, Jt, R; eight nz-vectors; isactive (2 mi), cnorm and mu (mi each), lam (me), info (3)
    assert qp_bounded == 3 * nx * nx + 8 * nx + 4 * (3 * n) + (N + 1) * m + 3
    own = 3 * n + 3 * n * nx + 2 * 3 * n + n + nx * nx + 2 * nx
    assert BOUND_WORK.size(n=n, m=m, N=N) == own + qp_bounded
    assert PTR_WORK.size(n=n, m=m) - QP_WORK.size(nz=n, me=m, mi=n) == PTR_WORK.offset("qp", n=n, m=m)
