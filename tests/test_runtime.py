"""Taichi set-up (`tisim.runtime`): the direct build of single comparisons must give what
Taichi's own builder gives, for every operator, scalars and vectors, ints and floats, ties
and NaN (which fast math compares as it likes, but the same either way), in conditions and
as values."""

import inspect

import numpy as np
import pytest
import taichi as ti
from taichi.lang.ast import ast_transformer as at

from tisim.runtime import _build_single_comparisons_directly

N = 64


def _comparisons(a: ti.types.ndarray(), b: ti.types.ndarray(), k: ti.types.ndarray(), out: ti.types.ndarray()):
    for i in range(N):
        x, y = a[i], b[i]
        out[i, 0] = x < y
        out[i, 1] = x <= y
        out[i, 2] = x > y
        out[i, 3] = x >= y
        out[i, 4] = x == y
        out[i, 5] = x != y
        out[i, 6] = k[i] < 3
        out[i, 7] = 0 < k[i] <= 4  # a chain: Taichi's builder
        n = 0
        if x < y:
            n += 1
        if k[i] == 2 or x >= y:
            n += 10
        out[i, 8] = n
        v = ti.Vector([x, y]) <= ti.Vector([y, x])
        out[i, 9] = v[0] + 2 * v[1]


def _run(kernel, a, b, k):
    out = np.zeros((N, 10), np.int32)
    kernel(a, b, k, out)
    return out


def test_single_comparisons_built_directly_match_taichis_builder():
    rng = np.random.default_rng(3)
    a = rng.integers(-3, 4, N).astype(np.float64)
    b = rng.integers(-3, 4, N).astype(np.float64)  # many ties
    a[:4] = np.nan
    b[2:6] = np.nan
    k = rng.integers(0, 6, N).astype(np.int32)
    _build_single_comparisons_directly()  # init_taichi does this; idempotent
    direct = at.ASTTransformer.build_Compare
    assert direct.tisim_direct
    ours = _run(ti.kernel(_comparisons), a, b, k)
    at.ASTTransformer.build_Compare = staticmethod(direct.taichi_build)  # Taichi's own
    try:
        theirs = _run(ti.kernel(_comparisons), a, b, k)
    finally:
        at.ASTTransformer.build_Compare = staticmethod(direct)
    np.testing.assert_array_equal(ours, theirs)  # NaN included: whatever fast math makes of it, the same
    finite = np.isfinite(a) & np.isfinite(b)
    for col, expect in enumerate([a < b, a <= b, a > b, a >= b, a == b, a != b]):
        assert np.array_equal(ours[finite, col], expect[finite]), col
    assert np.array_equal(ours[:, 7], (0 < k) & (k <= 4))


def _broken(a: ti.types.ndarray()):
    for i in range(N):
        a[i] = no_such_name  # noqa: F821  (the compile error under test)


def test_compile_errors_still_name_file_line_and_function():
    """Without Taichi's source quotes (`runtime._short_source_positions`) a kernel's compile
    error still points at the line."""
    line = inspect.getsourcelines(_broken)[1] + 2
    with pytest.raises(ti.TaichiCompilationError) as err:
        ti.kernel(_broken)(np.zeros(N))
    assert f'test_runtime.py", line {line}, in _broken' in str(err.value)
    assert "no_such_name" in str(err.value)
