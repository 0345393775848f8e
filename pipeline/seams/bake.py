"""Seam-aware padding for engines that only filter bilinearly: gutter texels filled through the
Traveler's Map from the twin chart (not by dilation), then solved in least squares so that plain
bilinear lookups agree across every seam. Chart texels are never changed, so where charts are packed
with no gutter between them the bake cannot close the seam (the continuity map sampler can)."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.sampling import bilinear, bilinear_stencils
from suture.pipeline.seams.texels import dilate, sample_points
from suture.pipeline.seams.travelers import TravelersMap


def bake(
    texture: np.ndarray, travelers: TravelersMap, wrap=("repeat", "repeat"), dilate_rest: int = 2
) -> np.ndarray:
    """A copy of ``texture``: every security-border texel takes the (bilinear) value of its center
    carried into the twin chart; other gutter texels are dilated; chart texels are untouched."""
    h, w = texture.shape[:2]
    out = texture.astype(np.float32).copy()
    j, i = np.nonzero(travelers.seam >= 0)
    centers = np.stack([(i + 0.5) / w, 1.0 - (j + 0.5) / h], 1)
    moved, _, _ = travelers.travel(centers)
    out[j, i] = bilinear(texture, moved, wrap)
    filled = travelers.inside | (travelers.seam >= 0)
    if dilate_rest:
        out = dilate(out, filled, dilate_rest)
    out[travelers.inside] = texture[travelers.inside]
    return out


def bake_solved(
    texture: np.ndarray,
    pairs,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    per_texel: int = 8,
) -> np.ndarray:
    """A padded copy whose gutter texels are solved for, in least squares, so that plain bilinear
    filtering agrees across every seam (``per_texel`` points per texel of seam length, both UV
    instances); chart texels are never changed. Starts from (and is regularized toward) ``bake``."""
    import scipy.sparse as sp  # deferred: scipy.sparse costs 0.6 s of start-up
    import scipy.sparse.linalg as spla

    h, w = texture.shape[:2]
    start = bake(texture, travelers, wrap)
    p0, p1, _ = sample_points(pairs, w, h, per_texel)
    i0, w0 = bilinear_stencils(p0, w, h, wrap)
    i1, w1 = bilinear_stencils(p1, w, h, wrap)
    rows = np.repeat(np.arange(len(p0)), 4)
    M = sp.csr_matrix(
        (np.concatenate([w0.ravel(), -w1.ravel()]), (np.concatenate([rows, rows]), np.concatenate([i0.ravel(), i1.ravel()]))),
        shape=(len(p0), w * h),
    )  # fmt: skip
    fixed = travelers.inside.reshape(-1)
    used = np.unique(np.concatenate([i0.ravel(), i1.ravel()]))
    free = used[~fixed[used]]
    if not len(free):
        return start
    Mf = M[:, free]
    known = np.setdiff1d(used, free)
    Mk = M[:, known]
    lam = 1e-2  # keeps texels the seams barely see close to their start values
    A = (Mf.T @ Mf + lam**2 * sp.identity(len(free))).tocsc()
    solve = spla.factorized(A)
    flat = start.reshape(-1, start.shape[2]).astype(np.float64)
    out = flat.copy()
    for c in range(flat.shape[1]):
        b = -(Mk @ flat[known, c])
        out[free, c] = solve(Mf.T @ b + lam**2 * flat[free, c])
    return np.clip(out, 0.0, 1.0).reshape(start.shape).astype(np.float32)
