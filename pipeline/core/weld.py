"""Welding rows of an array by exact value, through the native core."""

from __future__ import annotations

import numpy as np
from suture import _native


def weld(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Returns (first-occurrence index of each distinct row, per-row distinct index)."""
    a = np.ascontiguousarray(values)
    if a.ndim == 1:
        a = a.reshape(-1, 1)
    if a.dtype not in (np.float32, np.float64):
        a = a.astype(np.float64)
    first, inverse = _native.weld(a)
    return first.astype(np.int64, copy=False), inverse.astype(np.int32, copy=False)


def weld_wide(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``weld`` for rows of any width: three columns at a time, folded into the ids so far."""
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 1 or a.shape[1] <= 4:
        return weld(a)
    first, ids = weld(a[:, :4])
    for c in range(4, a.shape[1], 3):
        first, ids = weld(np.hstack([ids[:, None].astype(np.float64), a[:, c : c + 3]]))
    return first, ids


def weld_indices(columns: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``weld_wide`` of the rows of non-negative integer columns (index arrays of one length):
    the same (first, inverse). A column equal to an earlier one is dropped (it splits no rows);
    one column left is welded by a first-occurrence pass over its values (an index per value,
    not a hash per row: a fifth of the time on a 400k-triangle mesh)."""
    kept: list[np.ndarray] = []
    for c in columns:
        c = np.asarray(c).reshape(-1)
        if not any(np.array_equal(c, k) for k in kept):
            kept.append(c)
    n = len(kept[0]) if kept else 0
    if len(kept) == 1 and n and kept[0].dtype.kind in "iu":
        col = kept[0].astype(np.int64, copy=False)
        lo, hi = int(col.min()), int(col.max())
        if lo >= 0 and hi < 4 * n + 1024:
            first_at = np.full(hi + 1, n, dtype=np.int64)
            np.minimum.at(first_at, col, np.arange(n, dtype=np.int64))
            first = np.sort(first_at[first_at < n])
            rank = np.empty(hi + 1, dtype=np.int64)
            rank[col[first]] = np.arange(len(first))
            return first, rank[col].astype(np.int32)
    return weld_wide(np.stack(kept, axis=1).astype(np.float64))
