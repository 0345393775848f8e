"""Small array idioms shared by the stages."""

from __future__ import annotations

import numpy as np


def ranges(lo, hi: np.ndarray) -> np.ndarray:
    """The concatenation of arange(lo[i], hi[i]) over i (``lo`` may be a scalar, e.g. 0 for each
    element's index within groups of sizes ``hi``)."""
    n = hi - lo
    return np.arange(n.sum()) - np.repeat(np.cumsum(n) - n - lo, n)


def column_bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) of each column of a 2-D array: ``a.min(axis=0), a.max(axis=0)``, the same values
    (NaN propagates; an empty array raises the same ValueError), column by column: numpy reduces
    axis 0 of an (N, 3) array three elements at a time, 30-50x slower than a pass over a column
    (13 ms against 0.3 ms on 200k points)."""
    a = np.asarray(a)
    if a.ndim != 2 or a.shape[1] > 16:
        return a.min(axis=0), a.max(axis=0)
    cols = [a[:, k] for k in range(a.shape[1])]
    return (
        np.array([c.min() for c in cols], dtype=a.dtype),
        np.array([c.max() for c in cols], dtype=a.dtype),
    )


def unique_rows_inverse(a: np.ndarray) -> np.ndarray:
    """``np.unique(a, axis=0, return_inverse=True)[1]`` (1-D) of an (N, K) integer array: each row's
    index among the distinct rows in lexicographic order, by one int64 key per row (a 1-D sort) when
    the columns' ranges fit one, else by numpy's row sort (a structured sort: 0.11 s of a 100K-triangle
    render's 0.23 s scene load)."""
    a = np.asarray(a)
    if a.ndim != 2 or not len(a) or a.shape[1] == 0 or a.dtype.kind not in "iu":
        return np.unique(a, axis=0, return_inverse=True)[1].reshape(-1)
    lo, hi = column_bounds(a)
    spans = [int(b) - int(a0) + 1 for a0, b in zip(lo, hi, strict=True)]
    if int(np.prod([float(s) for s in spans])) >= 2**62:  # the key would overflow: the row sort
        return np.unique(a, axis=0, return_inverse=True)[1].reshape(-1)
    key = np.zeros(len(a), np.int64)  # mixed radix, the first column most significant: row order
    for k, s in enumerate(spans):
        key *= s
        key += a[:, k].astype(np.int64) - int(lo[k])
    return np.unique(key, return_inverse=True)[1].reshape(-1)


def unique_sorted(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` of a 1-D integer array (its distinct values, ascending) by a sort and a
    comparison of neighbours: NumPy 2.4's ``np.unique`` hashes the values before it sorts the
    distinct ones, 0.72 s of CPU against 8 ms here on 1.25M int64 values."""
    s = np.sort(np.asarray(a).reshape(-1))
    return s[np.r_[True, s[1:] != s[:-1]]] if len(s) else s
