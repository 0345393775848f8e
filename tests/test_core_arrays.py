"""core.arrays: column_bounds gives numpy's axis-0 min and max exactly."""

from __future__ import annotations

import numpy as np
import pytest
from suture.pipeline.core.arrays import column_bounds


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int32, np.int64])
@pytest.mark.parametrize("width", [1, 2, 3, 4])
def test_column_bounds_equal_axis0_min_max(dtype, width):
    rng = np.random.default_rng(width)
    a = (rng.standard_normal((1001, width)) * 1000).astype(dtype)
    lo, hi = column_bounds(a)
    assert lo.dtype == a.dtype and hi.dtype == a.dtype
    assert lo.tobytes() == a.min(axis=0).tobytes()
    assert hi.tobytes() == a.max(axis=0).tobytes()
    # a strided view (every other row, the columns reversed) the same way
    v = a[::2, ::-1]
    assert column_bounds(v)[0].tobytes() == v.min(axis=0).tobytes()
    assert column_bounds(v)[1].tobytes() == v.max(axis=0).tobytes()


def test_column_bounds_nan_propagates_and_empty_raises():
    a = np.array([[0.0, 1.0, 2.0], [np.nan, -1.0, 5.0], [3.0, np.inf, -np.inf]])
    lo, hi = column_bounds(a)
    assert np.isnan(lo[0]) and np.isnan(hi[0])
    assert lo[1:].tolist() == [-1.0, -np.inf] and hi[1:].tolist() == [np.inf, 5.0]
    with pytest.raises(ValueError):
        column_bounds(np.zeros((0, 3)))
    with pytest.raises(ValueError):
        np.zeros((0, 3)).min(axis=0)
    assert column_bounds(np.zeros((4, 0)))[0].shape == (0,)


@pytest.mark.parametrize("dtype", [np.int32, np.int64])
@pytest.mark.parametrize("width", [1, 2, 4])
def test_unique_rows_inverse_equals_numpys(dtype, width):
    from suture.pipeline.core.arrays import unique_rows_inverse

    rng = np.random.default_rng(width)
    a = rng.integers(-3, 40, size=(5000, width)).astype(dtype)
    a[:, 0] *= 1000  # columns of different ranges, negative values
    want = np.unique(a, axis=0, return_inverse=True)[1].reshape(-1)
    got = unique_rows_inverse(a)
    assert np.array_equal(got, want)
    assert np.array_equal(
        unique_rows_inverse(a[:, ::-1]),
        np.unique(a[:, ::-1], axis=0, return_inverse=True)[1].reshape(-1),
    )


def test_unique_rows_inverse_falls_back_when_the_key_overflows():
    from suture.pipeline.core.arrays import unique_rows_inverse

    a = np.array(
        [[2**40, 0, -(2**40)], [0, 2**40, 5], [2**40, 0, -(2**40)], [-(2**40), 1, 1]], np.int64
    )
    assert unique_rows_inverse(a).tolist() == [2, 1, 2, 0]
    assert unique_rows_inverse(np.zeros((0, 2), np.int64)).tolist() == []


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.uint32])
def test_unique_sorted_equals_numpys(dtype):
    from suture.pipeline.core.arrays import unique_sorted

    rng = np.random.default_rng(7)
    for a in (rng.integers(0, 50, 1000), rng.integers(0, 2**31 - 1, 10_000), np.array([5, 5, 5])):
        got = unique_sorted(a.astype(dtype))
        assert got.dtype == dtype and got.tolist() == np.unique(a).tolist()
    grid = rng.integers(0, 9, (4, 5))  # flattened, as np.unique does
    assert unique_sorted(grid).tolist() == np.unique(grid).tolist()
    empty = unique_sorted(np.zeros(0, dtype))
    assert empty.shape == (0,) and empty.dtype == dtype
