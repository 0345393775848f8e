"""Non-bijective atlases (thesis 3.7): charts that share texture space, as mirrored halves of a model
often do. Texel content there belongs to two places on the surface, so seams touching those charts
cannot be sewn; they are found here and left out of the continuity map with a warning."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.arrays import ranges


def _tri_overlap(a: np.ndarray, b: np.ndarray, eps: float) -> np.ndarray:
    """Separating-axis test of 2D triangle pairs (n, 3, 2): True where their interiors overlap by more
    than ``eps`` (touching edges and shared vertices do not count)."""
    ok = np.ones(len(a), bool)
    for t in (a, b):
        for k in range(3):
            e = t[:, (k + 1) % 3] - t[:, k]
            n = np.stack([-e[:, 1], e[:, 0]], 1)
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
            pa = np.einsum("nkd,nd->nk", a, n)
            pb = np.einsum("nkd,nd->nk", b, n)
            ok &= (pa.max(1) > pb.min(1) + eps) & (pb.max(1) > pa.min(1) + eps)
    return ok


def overlapping_charts(
    uv_corners: np.ndarray, labels: np.ndarray, texel: float
) -> dict[tuple[int, int], int]:
    """{(chart a, chart b): number of overlapping triangle pairs} for charts whose UV triangles
    overlap by more than a hundredth of a texel (``texel``: one texel in UV units)."""
    t = uv_corners.reshape(-1, 3, 2)
    lo, hi = t.min(1), t.max(1)
    size = max(float(np.median(hi - lo)) * 2, texel)
    c0 = np.floor(lo / size).astype(np.int64)
    c1 = np.floor(hi / size).astype(np.int64)
    nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
    n = nx * ny
    owner = np.repeat(np.arange(len(t)), n)
    k = ranges(0, n)
    cx, cy = c0[owner, 0] + k % nx[owner], c0[owner, 1] + k // nx[owner]
    key = (cx - cx.min()) * (cy.max() - cy.min() + 1) + (cy - cy.min())
    order = np.argsort(key, kind="stable")
    key, owner = key[order], owner[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], len(key)]
    pa, pb = [], []
    for s, e in zip(starts, ends, strict=True):
        if e - s < 2:
            continue
        ids = owner[s:e]
        i, j = np.triu_indices(len(ids), 1)
        a, b = ids[i], ids[j]
        diff = labels[a] != labels[b]
        pa.append(a[diff])
        pb.append(b[diff])
    if not pa:
        return {}
    a, b = np.concatenate(pa), np.concatenate(pb)
    pair = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], 1), axis=0)
    if not len(pair):
        return {}
    box = np.all(lo[pair[:, 0]] < hi[pair[:, 1]], axis=1) & np.all(
        lo[pair[:, 1]] < hi[pair[:, 0]], axis=1
    )
    pair = pair[box]
    hit = pair[_tri_overlap(t[pair[:, 0]], t[pair[:, 1]], 0.01 * texel)]
    out: dict[tuple[int, int], int] = {}
    for x, y in zip(labels[hit[:, 0]], labels[hit[:, 1]], strict=True):
        k2 = (int(min(x, y)), int(max(x, y)))
        out[k2] = out.get(k2, 0) + 1
    return dict(sorted(out.items()))
