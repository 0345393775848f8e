"""Seam-aware padding for engines that only filter bilinearly: gutter texels filled through the
Traveler's Map from the twin chart (not by dilation), then solved in least squares so that plain
bilinear lookups agree across every seam. Chart texels are never changed by default, so where charts
are packed with no gutter between them the bake cannot close the seam (the continuity map sampler
can); ``edit_charts`` also solves the chart texels the seams' bilinear footprints read, for the
least change from the artist's values that closes the seams (what seam erasure does)."""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class ChartEdits:
    """What ``bake_solved_edits`` did to chart texels (differences on 0..255, after the solve)."""

    texels: int  # chart texels the solve was allowed to change
    changed: int  # of them, how many changed by more than half an 8-bit step
    max: float  # the largest change of any channel
    rms: float  # RMS change over the changed texels' channels (0 when none changed)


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
    return bake_solved_edits(texture, pairs, travelers, wrap, per_texel, in_place)[0]


CHART_WEIGHT = 1e-2  # regularization of a chart texel toward the artist's value (gutter: LAM)
LAM = 1e-2  # keeps texels the seams barely see close to their start values
CLAMP_ROUNDS = 8  # solves at most, each holding the texels the last pushed out of 0..1 at 0 or 1


def bake_solved_edits(
    texture: np.ndarray,
    pairs,
    travelers: TravelersMap,
    wrap=("repeat", "repeat"),
    per_texel: int = 8,
    in_place: bool = False,
    edit_charts: bool = False,
) -> tuple[np.ndarray, ChartEdits]:
    """``bake_solved``; with ``edit_charts`` the chart texels that the seams' bilinear stencils read are
    unknowns too, regularized toward their own values (CHART_WEIGHT), so charts packed with no gutter
    still close their seams with the least change. Returns the image and what changed in charts."""
    import qdldl  # deferred with scipy.sparse (0.6 s of start-up)
    import scipy.sparse as sp

    h, w = texture.shape[:2]
    start = bake(texture, travelers, wrap, in_place=in_place)
    M, used = _seam_matrix(pairs, w, h, wrap, per_texel)
    fixed = travelers.inside.reshape(-1)[used]
    if edit_charts:
        weight = np.where(fixed, CHART_WEIGHT, LAM)
        fixed = np.zeros_like(fixed)
    else:
        weight = np.full(len(used), LAM)
    free, known = np.flatnonzero(~fixed), np.flatnonzero(fixed)  # positions in ``used``
    flat = start.reshape(-1, start.shape[2])
    in_chart = used[travelers.inside.reshape(-1)[used]] if edit_charts else np.zeros(0, np.int64)
    before = flat[in_chart].copy()
    if not len(free):
        return start, ChartEdits(0, 0, 0.0, 0.0)
    values = flat[used].astype(np.float64)
    lo, hi = 0.0, 1.0
    # with chart edits, texels the solve pushes out of 0..1 are clamped and held there, then the rest
    # solved again (the gutter's few overshoots are just clipped)
    rounds = CLAMP_ROUNDS if edit_charts else 1
    for r in range(rounds):
        # the known texels' part of every sample's difference, M @ (values, 0 on free texels): the
        # same sums as M[:, known] @ values[known] (the zeros add nothing), without that copy of M
        held = values.copy()
        held[free] = 0.0
        seen = M @ held
        del held
        Mf = M[:, free]
        if r == rounds - 1:
            M = None  # the free columns are all the last round needs: not alive beside the factor
        reg = weight[free] ** 2
        MfT = Mf.T.tocsr()
        del Mf
        rhs = [MfT @ -seen[:, c] + reg * values[free, c] for c in range(flat.shape[1])]
        del seen
        A = (MfT @ MfT.T + sp.diags(reg)).tocsc()
        del MfT  # before the factorization, the largest allocation
        # A is symmetric positive definite: an LDL^T factorization (QDLDL) with an approximate
        # minimum-degree ordering, once for every channel. On the 4,740-chart 4096² atlas it takes
        # 0.45x the CPU time of SuperLU's minimum-degree LU and 0.86x its fill
        ldl = qdldl.Solver(A)
        del A
        out = np.stack([ldl.solve(b) for b in rhs], 1)
        del ldl, rhs
        off = ((out < lo - 1e-6) | (out > hi + 1e-6)).any(axis=1)
        values[free] = np.clip(out, lo, hi)
        if not off.any():
            break
        known = np.sort(np.concatenate([known, free[off]]))
        free = free[~off]
    del M
    np.clip(start, 0.0, 1.0, out=start)
    flat[used] = values.astype(np.float32)
    return start, _chart_edits(before, flat[in_chart])


def _chart_edits(before: np.ndarray, after: np.ndarray) -> ChartEdits:
    if not len(before):
        return ChartEdits(0, 0, 0.0, 0.0)
    d = np.abs(after.astype(np.float64) - before) * 255.0
    changed = (d > 0.5).any(axis=1)
    rms = float(np.sqrt((d[changed] ** 2).mean())) if changed.any() else 0.0
    return ChartEdits(
        texels=len(before), changed=int(changed.sum()), max=round(float(d.max()), 4),
        rms=round(rms, 4),
    )  # fmt: skip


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
