"""Small array idioms shared by the stages."""

from __future__ import annotations

import numpy as np


def ranges(lo, hi: np.ndarray) -> np.ndarray:
    """The concatenation of arange(lo[i], hi[i]) over i (``lo`` may be a scalar, e.g. 0 for each
    element's index within groups of sizes ``hi``)."""
    n = hi - lo
    return np.arange(n.sum()) - np.repeat(np.cumsum(n) - n - lo, n)
