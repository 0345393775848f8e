"""Jensen-Shannon divergences and mutual information over channel rows (bits)."""

from __future__ import annotations

import numpy as np
from suture import _native
from suture.pipeline.cluster.channels import ChannelData

ROUND = 9  # decimals kept when comparing divergences, so summation-order noise cannot flip a choice


class Divergence:
    """JS(Y|a, b) between rows of one channel's data, computed by the native kernel."""

    def __init__(self, data: ChannelData, threads: int = 2) -> None:
        self.rows = np.ascontiguousarray(data.rows, dtype=np.float32)
        self.weights = np.ascontiguousarray(data.weights, dtype=np.float64)
        self.entropy = _native.row_entropy(self.rows, threads)
        self.threads = threads

    def pairs(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a = np.ascontiguousarray(a, dtype=np.int64)
        b = np.ascontiguousarray(b, dtype=np.int64)
        if len(a) == 0:
            return np.zeros(0)
        return np.round(
            _native.js_pairs(self.rows, self.entropy, self.weights, a, b, self.threads), ROUND
        )

    def to_one(self, s: int) -> np.ndarray:
        """JS of every row against row ``s``."""
        n = len(self.rows)
        return self.pairs(np.arange(n), np.full(n, s))

    def mutual_information(self) -> np.ndarray:
        """I(x; Y) = sum_y p(y|x) log2(p(y|x) / p(y)) per row: low means representative."""
        p_y = self.weights @ self.rows.astype(np.float64)
        log_py = np.log2(np.where(p_y > 0, p_y, 1.0))
        cross = self.rows.astype(np.float64) @ log_py
        return np.round(-self.entropy - cross, ROUND)
