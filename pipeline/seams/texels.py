"""Texel utilities of an atlas: which texel centres charts cover, ordinary dilation padding, and the
points sampled along seams (both UV instances at the same edge parameter)."""

from __future__ import annotations

import numpy as np
from suture import _native
from suture.pipeline.core.arrays import ranges
from suture.pipeline.seams.pairs import SeamPairs


def coverage(uv_corners: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: texels whose centers lie in some UV triangle (row 0 at the top of the image)."""
    st = uv_corners.reshape(-1, 3, 2)
    xy = np.empty_like(st, dtype=np.float64)
    xy[..., 0] = st[..., 0] * width
    xy[..., 1] = (1.0 - st[..., 1]) * height
    tri = _native.rasterize_ids(np.ascontiguousarray(xy), width, height)
    return tri >= 0


def dilate(texture: np.ndarray, mask: np.ndarray, pixels: int = 2) -> np.ndarray:
    """Ordinary padding: each ring of empty texels takes the mean of its covered 8-neighbours
    (neighbours wrap at the image border, as repeat-wrapped texture filtering does). Float32; the
    rings are computed natively in float64, so the cost is one pass over the mask per ring plus the
    ring texels."""
    out = np.array(texture, np.float32, copy=True)
    dilate_into(out if out.ndim == 3 else out[..., None], mask, pixels)
    return out


def dilate_into(out: np.ndarray, mask: np.ndarray, pixels: int = 2, keep: bool = False):
    """``dilate`` in place on an (H, W, C) C-contiguous float32 array; with ``keep``, returns (the flat
    indices of the texels it changed, (N, C) their values before), to put them back."""
    return _native.dilate_rings(out, np.ascontiguousarray(mask).view(np.uint8), pixels, keep)


def sample_points(pairs: SeamPairs, width: int, height: int, per_texel: int = 4, edges=None):
    """(points on s, points on s', edge of each point); ``edges`` (a slice of the pairs): only
    theirs, the same points as in the whole set (``sample_counts`` sizes the slices)."""
    n = sample_counts(pairs, width, height, per_texel)
    first = 0
    if edges is not None:
        first = edges.start or 0
        n = n[edges]
    edge = np.repeat(np.arange(first, first + len(n)), n)
    k = ranges(0, n)
    t = ((k + 0.5) / n[edge - first])[:, None]
    p0 = pairs.a0[edge] + t * (pairs.b0[edge] - pairs.a0[edge])
    p1 = pairs.a1[edge] + t * (pairs.b1[edge] - pairs.a1[edge])
    return p0, p1, edge


def sample_counts(pairs: SeamPairs, width: int, height: int, per_texel: int = 4) -> np.ndarray:
    """(E,) int64: how many points ``sample_points`` takes on each seam edge."""
    scale = np.array([width, height], float)
    length = np.maximum(
        np.linalg.norm((pairs.b0 - pairs.a0) * scale, axis=1),
        np.linalg.norm((pairs.b1 - pairs.a1) * scale, axis=1),
    )
    return np.maximum(1, np.ceil(per_texel * length)).astype(np.int64)
