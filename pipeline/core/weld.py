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
