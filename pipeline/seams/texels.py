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
    (neighbours wrap at the image border, as repeat-wrapped texture filtering does). Float32; only
    the rings are computed (in float64), so the cost follows the charts' perimeter, not the texels."""
    out = np.array(texture, np.float32, copy=True)
    dilate_into(out if out.ndim == 3 else out[..., None], mask, pixels)
    return out


def dilate_into(out: np.ndarray, mask: np.ndarray, pixels: int = 2) -> None:
    """``dilate`` in place on an (H, W, C) float32 array."""
    h, w = mask.shape
    flat = out.reshape(h * w, -1)
    filled = mask.copy()
    done_idx, done_val = (
        np.zeros(0, np.int64),
        np.zeros((0, flat.shape[1])),
    )  # rings so far, float64
    for _ in range(pixels):
        j, i = np.nonzero(~filled & _any_neighbour(filled))
        if not len(j):
            break
        acc, count = np.zeros((len(j), flat.shape[1])), np.zeros(len(j))
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == dy == 0:
                    continue
                nj, ni = (j - dy) % h, (i - dx) % w
                f = filled[nj, ni]
                k = nj.astype(np.int64) * w + ni
                v = flat[k].astype(np.float64)
                at = np.minimum(np.searchsorted(done_idx, k), max(len(done_idx) - 1, 0))
                ring = (done_idx[at] == k) if len(done_idx) else np.zeros(len(k), bool)
                v[ring] = done_val[at[ring]]
                count += f
                acc += v * f[:, None]
        val = acc / count[:, None]
        k = j.astype(np.int64) * w + i
        flat[k] = val
        filled[j, i] = True
        idx = np.concatenate([done_idx, k])
        order = np.argsort(idx, kind="stable")
        done_idx, done_val = idx[order], np.concatenate([done_val, val])[order]


def _any_neighbour(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: texels with one of their 8 neighbours (wrapping at the border), or themselves,
    in ``mask``: the 3 x 3 maximum as six ORs of shifted views (scipy's maximum_filter took 5x as long)."""
    p = np.pad(mask, 1, mode="wrap")
    rows = p[:-2] | p[1:-1]
    rows |= p[2:]
    out = rows[:, :-2] | rows[:, 1:-1]
    out |= rows[:, 2:]
    return out


def sample_points(pairs: SeamPairs, width: int, height: int, per_texel: int = 4):
    """(points on s, points on s', edge of each point)."""
    scale = np.array([width, height], float)
    length = np.maximum(
        np.linalg.norm((pairs.b0 - pairs.a0) * scale, axis=1),
        np.linalg.norm((pairs.b1 - pairs.a1) * scale, axis=1),
    )
    n = np.maximum(1, np.ceil(per_texel * length)).astype(np.int64)
    edge = np.repeat(np.arange(len(pairs)), n)
    k = ranges(0, n)
    t = ((k + 0.5) / n[edge])[:, None]
    p0 = pairs.a0[edge] + t * (pairs.b0[edge] - pairs.a0[edge])
    p1 = pairs.a1[edge] + t * (pairs.b1[edge] - pairs.a1[edge])
    return p0, p1, edge
