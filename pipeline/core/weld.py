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
