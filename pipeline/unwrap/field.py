"""A smooth procedural 3D colour field, baked into a texture on an atlas (a test pattern whose every
seam should be invisible)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from suture import _native
from suture.pipeline.core.model import Indexed

BLOCK = 1 << 20  # texels baked at a time


def field_colors(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """A smooth procedural RGB field over 3D space, 0..1 (about 1.5 periods across the bounds)."""
    x = (points - lo) / np.maximum(hi - lo, 1e-12)
    dirs = np.array([[1.0, 0.35, 0.2], [0.2, 1.0, 0.45], [0.4, 0.15, 1.0]])
    phase = np.array([0.0, 2.1, 4.2])
    return 0.5 + 0.5 * np.sin(2 * np.pi * 1.5 * (x @ dirs.T) + phase)


def bake_field(
    points: np.ndarray,
    triangles: np.ndarray,
    uv: Indexed,
    size: int,
    lo: np.ndarray,
    hi: np.ndarray,
    progress: Callable[[int, int, str], None] | None = None,
) -> np.ndarray:
    """(size, size, 3) uint8 texture of ``field_colors`` on the atlas; gutters stay black.
    ``progress(i, n, label)`` is called before each of the ``n`` blocks of texels."""
    st = uv.corners().reshape(-1, 3, 2)
    xy = np.empty_like(st)
    xy[..., 0] = st[..., 0] * size
    xy[..., 1] = (1.0 - st[..., 1]) * size
    tri, bary = _native.rasterize(np.ascontiguousarray(xy), size, size)
    inside = np.flatnonzero(tri.reshape(-1) >= 0)
    flat_tri, flat_bary = tri.reshape(-1), bary.reshape(-1, 3)
    img = np.zeros((size * size, 3), dtype=np.uint8)
    blocks = max(1, -(-len(inside) // BLOCK))
    for b in range(blocks):  # in blocks: a 4096² atlas's corners alone would be 650 MB at once
        if progress:
            progress(b, blocks, f"texels {b * BLOCK:,} of {len(inside):,}")
        at = inside[b * BLOCK : (b + 1) * BLOCK]
        pos = np.einsum(
            "nk,nkd->nd", flat_bary[at].astype(np.float64), points[triangles[flat_tri[at]]]
        )
        img[at] = np.round(field_colors(pos, lo, hi) * 255).astype(np.uint8)
    return img.reshape(size, size, 3)
