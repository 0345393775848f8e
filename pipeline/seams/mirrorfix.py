"""Restoring a bijective atlas (thesis 3.7, ``seams build --mirror-fix``): charts that share texture space
with another (mirrored halves) get their own copy of the texels they use.

The artist's UVs and texture are left as they are. The fix writes a new UV set and a texture twice as
wide: the original atlas in its left half and, packed in shelves in the right half, one copy of every
relocated chart's texels (an integer texel translation, so the copy is exact); when the shelves need
more rows than the atlas has, the new texture is that much taller (it never fails for want of room). In each group of charts
that overlap, the lowest chart id keeps its place."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.model import Indexed, Mesh
from suture.pipeline.core.topology import chart_ids
from suture.pipeline.seams.overlap import overlap_groups

PAD = 4  # texels around a relocated chart


@dataclass
class BijectiveAtlas:
    uv: Indexed  # the new UV set (st convention)
    texture: np.ndarray  # (H, 2W, C)
    moved: list[int]  # relocated chart ids


def bijective_atlas(mesh: Mesh, uv_set: str, texture: np.ndarray, overlaps: dict) -> BijectiveAtlas:
    """The re-laid-out atlas for the overlapping charts in ``overlaps`` ({(a, b): n})."""
    h, w = texture.shape[:2]
    _, labels = chart_ids(mesh, mesh.uv_sets[uv_set])
    root = overlap_groups(list(overlaps))
    moved = sorted(c for c, r in root.items() if c != r)
    st = mesh.uv_sets[uv_set].corners().reshape(-1, 3, 2)
    px = np.stack([st[..., 0] * w, (1.0 - st[..., 1]) * h], -1)  # pixels, y down
    shift = np.zeros((len(st), 2))
    x, y, shelf = w + PAD, PAD, 0
    places = []
    for c in moved:
        faces = labels == c
        lo = np.floor(px[faces].reshape(-1, 2).min(0)).astype(int) - PAD
        hi = np.ceil(px[faces].reshape(-1, 2).max(0)).astype(int) + PAD
        lo, hi = np.maximum(lo, 0), np.minimum(hi, [w, h])
        bw, bh = hi - lo
        if x + bw > 2 * w:
            x, y, shelf = w + PAD, y + shelf + PAD, 0
        places.append((faces, lo, bw, bh, x, y))
        x, shelf = x + bw + PAD, max(shelf, bh)
    # the new half grows downwards when its shelves need more rows than the atlas has
    need = max([0] + [py + bh for _, _, _, bh, _, py in places])
    h2 = h if need <= h else need + PAD
    out = np.zeros((h2, 2 * w) + texture.shape[2:], texture.dtype)
    out[:h, :w] = texture
    for faces, lo, bw, bh, x, y in places:
        out[y : y + bh, x : x + bw] = texture[lo[1] : lo[1] + bh, lo[0] : lo[0] + bw]
        shift[faces] = [x - lo[0], y - lo[1]]
    new_px = px + shift[:, None, :]
    corners = np.stack([new_px[..., 0] / (2 * w), 1.0 - new_px[..., 1] / h2], -1).reshape(-1, 2)
    return BijectiveAtlas(uv=Indexed.from_corners(corners), texture=out, moved=moved)
