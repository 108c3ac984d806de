"""Borrowed views (hazardmap.kernels.borrow): same data, no reference counting."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from hazardmap.kernels.borrow import borrowed


@njit(inline="always")
def _scale_into(src: Any, dst: Any, k: float) -> float:
    for j in range(src.shape[0]):
        dst[j] = src[j] * k
    return float(dst[0])


@njit
def _loop(src: Any, dst: Any, n: int) -> float:
    src, dst = borrowed(src), borrowed(dst)
    total = 0.0
    for i in range(n):
        total += _scale_into(src, dst, float(i))
        if total > 1e300:  # a branch and an exit in the loop body
            break
    return total


@njit
def _view_of(a: Any) -> Any:
    return borrowed(a)[1:, ::2]


def test_borrowed__writes_reach_the_owner_and_values_are_the_same() -> None:
    src = np.arange(1.0, 10.0)
    dst = np.zeros(9)
    total = _loop(src, dst, 5)
    assert total == sum(float(i) for i in range(5))
    np.testing.assert_array_equal(dst, src * 4.0)


def test_borrowed__keeps_shape_and_strides_of_a_strided_array() -> None:
    a = np.arange(30.0).reshape(5, 6)[:, 1:]
    np.testing.assert_array_equal(_view_of(a), a[1:, ::2])


def test_borrowed__loop_binds_arrays_without_reference_counting() -> None:
    src, dst = np.ones(9), np.zeros(9)
    _loop(src, dst, 1)
    llvm = next(iter(_loop.inspect_llvm().values()))
    bodies = [m.group(0) for m in re.finditer(r"define [^@]*@(\S+?)\(.*?\n}\n", llvm, re.S)]
    body = next(b for b in bodies if "_loop" in b.split("(")[0] and "cpython" not in b[:80])
    assert "NRT_incref" not in body


def test_borrowed__refuses_what_is_not_an_array() -> None:
    with pytest.raises(TypingError):
        _view_of(3.0)
