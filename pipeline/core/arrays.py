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
