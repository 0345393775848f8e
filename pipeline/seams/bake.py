"""Seam-aware padding for engines that only filter bilinearly: gutter texels filled through the
Traveler's Map from the twin chart (not by dilation), then solved in least squares so that plain
bilinear lookups agree across every seam. Chart texels are never changed, so where charts are packed
with no gutter between them the bake cannot close the seam (the continuity map sampler can)."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.sampling import bilinear, bilinear_stencils
from suture.pipeline.seams.texels import dilate_into, sample_points
from suture.pipeline.seams.travelers import TravelersMap


def bake(
    texture: np.ndarray,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    dilate_rest: int = 2,
    in_place: bool = False,
) -> np.ndarray:
    """A copy of ``texture`` (``in_place``: the float32 texture itself): every security-border texel
    takes the (bilinear) value of its center carried into the twin chart; other gutter texels are
    dilated; chart texels are untouched."""
    h, w = texture.shape[:2]
    same = in_place and texture.dtype == np.float32 and texture.flags.c_contiguous
    out = texture if same else np.array(texture, np.float32, copy=True)
    j, i = np.nonzero(travelers.seam >= 0)
    centers = np.stack([(i + 0.5) / w, 1.0 - (j + 0.5) / h], 1)
    moved, _, _ = travelers.travel(centers)
    out[j, i] = bilinear(texture, moved, wrap)
    filled = travelers.inside | (travelers.seam >= 0)
    if dilate_rest:
        dilate_into(out, filled, dilate_rest)  # chart texels stay as they are
    return out


def bake_solved(
    texture: np.ndarray,
    pairs,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    per_texel: int = 8,
    in_place: bool = False,
) -> np.ndarray:
    """A padded copy whose gutter texels are solved for, in least squares, so that plain bilinear
    filtering agrees across every seam (``per_texel`` points per texel of seam length, both UV
    instances); chart texels are never changed. Starts from (and is regularized toward) ``bake``;
    ``in_place``: a float32 ``texture`` becomes the result (no second full-size copy)."""
    import scipy.sparse as sp  # deferred: scipy.sparse costs 0.6 s of start-up
    import scipy.sparse.linalg as spla

    h, w = texture.shape[:2]
    start = bake(texture, travelers, wrap, in_place=in_place)
    M, used = _seam_matrix(pairs, w, h, wrap, per_texel)
    fixed = travelers.inside.reshape(-1)[used]
    free, known = np.flatnonzero(~fixed), np.flatnonzero(fixed)  # positions in ``used``
    if not len(free):
        return start
    Mf, Mk = M[:, free], M[:, known]
    del M
    lam = 1e-2  # keeps texels the seams barely see close to their start values
    A = (Mf.T @ Mf + lam**2 * sp.identity(len(free))).tocsc()
    flat = start.reshape(-1, start.shape[2])
    values = flat[used].astype(np.float64)
    rhs = [Mf.T @ -(Mk @ values[known, c]) + lam**2 * values[free, c] for c in range(flat.shape[1])]
    del Mf, Mk, values  # before the factorization, the largest allocation
    solve = spla.factorized(A)
    out = np.stack([solve(b) for b in rhs], 1)
    np.clip(start, 0.0, 1.0, out=start)
    flat[used[free]] = np.clip(out, 0.0, 1.0)
    return start


def _seam_matrix(pairs, w: int, h: int, wrap, per_texel: int, chunk: int = 1 << 18):
    """(M, used): M's row k is the bilinear stencil at sample k on s minus the one at the same edge
    parameter on s' (CSR, duplicates summed), over the columns ``used``, the texels (flat indices,
    ascending) any stencil reads. Filled ``chunk`` samples at a time into preallocated arrays."""
    import scipy.sparse as sp  # deferred: scipy.sparse costs 0.6 s of start-up

    p0, p1, _ = sample_points(pairs, w, h, per_texel)
    n = len(p0)
    data, cols = np.empty((n, 8)), np.empty((n, 8), np.int32 if w * h < 2**31 else np.int64)
    mark = np.zeros(w * h, bool)
    for a in range(0, n, chunk):
        b = min(a + chunk, n)
        i0, w0 = bilinear_stencils(p0[a:b], w, h, wrap)
        i1, w1 = bilinear_stencils(p1[a:b], w, h, wrap)
        data[a:b, :4], data[a:b, 4:], cols[a:b, :4], cols[a:b, 4:] = w0, -w1, i0, i1
        mark[i0] = True
        mark[i1] = True
    del p0, p1
    used = np.flatnonzero(mark)
    del mark
    for a in range(0, n, chunk):
        cols[a : a + chunk] = np.searchsorted(used, cols[a : a + chunk])
    indptr = np.arange(0, 8 * n + 1, 8, dtype=np.int64 if 8 * n >= 2**31 else np.int32)
    M = sp.csr_matrix((data.reshape(-1), cols.reshape(-1), indptr), shape=(n, len(used)))
    M.sum_duplicates()  # each column at most twice per row: the same sums as from COO
    return M, used
