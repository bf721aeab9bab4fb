"""Borrowed array views (tireforce.nrt): the caller's data, no reference counts left behind."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from tireforce.nrt import borrowed


@njit
def _row(a, o, k):
    for j in range(a.shape[0]):
        o[j] = a[j] * k


@njit
def _scale_rows(A, out, k):
    A, out = borrowed(A), borrowed(out)
    for i in range(A.shape[0]):
        _row(A[i], out[i], k)


@njit
def _borrow_scalar(x):
    return borrowed(x)


def test_borrowed_views_read_and_write_the_callers_arrays():
    A = np.arange(12.0).reshape(4, 3)
    out = np.zeros_like(A)
    _scale_rows(A, out, 2.5)
    np.testing.assert_array_equal(out, 2.5 * A)


def test_borrowed_views_keep_the_strides_of_a_non_contiguous_array():
    base = np.arange(40.0).reshape(5, 8)
    A = base[::2, 1::3]  # rows 0, 2, 4; columns 1, 4, 7
    out = np.zeros((3, 3))
    _scale_rows(A, out, -1.0)
    np.testing.assert_array_equal(out, -A)


def test_borrowed_views_leave_the_reference_count_unchanged():
    A = np.ones((50, 4))
    out = np.zeros_like(A)
    _scale_rows(A, out, 1.0)  # compiled
    before = sys.getrefcount(A), sys.getrefcount(out)
    for _ in range(200):
        _scale_rows(A, out, 1.0)
    assert (sys.getrefcount(A), sys.getrefcount(out)) == before


def test_borrowed_refuses_a_scalar():
    with pytest.raises(TypingError):
        _borrow_scalar(1.0)
