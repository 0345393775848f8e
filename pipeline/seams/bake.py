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
from suture.pipeline.seams.texels import dilate_into, sample_counts, sample_points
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
    reads: np.ndarray | None = None,
) -> np.ndarray:
    """A padded copy whose gutter texels are solved for, in least squares, so that plain bilinear
    filtering agrees across every seam (``per_texel`` points per texel of seam length, both UV
    instances); chart texels are never changed. Starts from (and is regularized toward) ``bake``;
    ``in_place``: a float32 ``texture`` becomes the result (no second full-size copy). ``reads``:
    the only texels (flat indices) the caller reads from the result, see ``bake_solved_edits``."""
    held, travelers = [travelers], None  # passed on, not kept: the solve frees it when it is done
    return bake_solved_edits(texture, pairs, held.pop(), wrap, per_texel, in_place, reads=reads)[0]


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
    reads: np.ndarray | None = None,
) -> tuple[np.ndarray, ChartEdits]:
    """``bake_solved``; with ``edit_charts`` the chart texels that the seams' bilinear stencils read are
    unknowns too, regularized toward their own values (CHART_WEIGHT), so charts packed with no gutter
    still close their seams with the least change. Returns the image and what changed in charts.
    ``reads`` (flat texel indices): the caller reads only these texels of the result (``seams
    measure`` samples it on the seams), so the gutter beyond the security border is dilated only
    where the solve or they read it; when none of them is there, not at all (the dilation is a pass
    over the whole texture, and the values read are the same either way)."""
    import qdldl  # deferred with scipy.sparse (0.6 s of start-up)
    import scipy.sparse as sp

    h, w = texture.shape[:2]
    blocks = _sample_blocks(pairs, w, h, per_texel)
    used, column = _used_texels(pairs, w, h, wrap, per_texel, blocks)
    rest = 2  # rings of ordinary dilation beyond the security border
    if reads is not None and _all_filled(travelers, used, reads):
        rest = 0
    start = bake(texture, travelers, wrap, dilate_rest=rest, in_place=in_place)
    inside = travelers.inside.reshape(-1)
    travelers = None  # the border map is done with: freed here when the caller handed it over
    chart = inside[used]  # the texels charts cover, held unless edit_charts
    fixed = chart
    if edit_charts:
        weight = np.where(fixed, CHART_WEIGHT, LAM)
        fixed = np.zeros_like(fixed)
    else:
        weight = np.full(len(used), LAM)
    free = np.flatnonzero(~fixed)  # positions in ``used``
    flat = start.reshape(-1, start.shape[2])
    in_chart = used[chart] if edit_charts else np.zeros(0, np.int64)
    before = flat[in_chart].copy()
    if not len(free):
        return start, ChartEdits(0, 0, 0.0, 0.0)
    values = flat[used].astype(np.float64)
    lo, hi = 0.0, 1.0
    # with chart edits, texels the solve pushes out of 0..1 are clamped and held there, then the rest
    # solved again (the gutter's few overshoots are just clipped)
    rounds = CLAMP_ROUNDS if edit_charts else 1
    for _ in range(rounds):
        reg = weight[free] ** 2
        A, rhs = _normal_equations(pairs, w, h, wrap, per_texel, blocks, column, free, values)
        if rounds == 1:
            column = None  # not alive beside the factorization
        # its upper triangle (all QDLDL reads), int64 indices as QDLDL takes them: no copies in it
        A = sp.triu(A + sp.diags(reg), format="csc")
        A.indices, A.indptr = A.indices.astype(np.int64), A.indptr.astype(np.int64)
        rhs += reg[:, None] * values[free]
        # A is symmetric positive definite: an LDL^T factorization (QDLDL) with an approximate
        # minimum-degree ordering, once for every channel. On the 4,740-chart 4096² atlas it takes
        # 0.45x the CPU time of SuperLU's minimum-degree LU and 0.86x its fill
        ldl = qdldl.Solver(A, upper=True)
        del A
        out = np.stack([ldl.solve(np.ascontiguousarray(rhs[:, c])) for c in range(rhs.shape[1])], 1)
        del ldl, rhs
        off = ((out < lo - 1e-6) | (out > hi + 1e-6)).any(axis=1)
        values[free] = np.clip(out, lo, hi)
        if not off.any():
            break
        free = free[~off]
    np.clip(start, 0.0, 1.0, out=start)
    flat[used] = values.astype(np.float32)
    return start, _chart_edits(before, flat[in_chart])


def _all_filled(travelers: TravelersMap, *texels: np.ndarray) -> bool:
    """Whether every one of these flat texel indices lies in a chart or in the security border:
    texels that ``bake``'s dilation of the rest of the gutter leaves as they are."""
    inside, seam = travelers.inside.reshape(-1), travelers.seam.reshape(-1)
    return all(bool((inside[t] | (seam[t] >= 0)).all()) for t in texels)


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


def _sample_blocks(pairs, w: int, h: int, per_texel: int, block: int = 1 << 19) -> list[slice]:
    """Consecutive runs of seam edges with about ``block`` sample points each (at least one edge)."""
    n = np.cumsum(sample_counts(pairs, w, h, per_texel))
    cuts = [0]
    while cuts[-1] < len(n):
        done = n[cuts[-1] - 1] if cuts[-1] else 0
        cuts.append(max(cuts[-1] + 1, int(np.searchsorted(n, done + block, side="right"))))
    return [slice(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def _rows(pairs, w: int, h: int, wrap, per_texel: int, column: np.ndarray, edges: slice):
    """(cols, data): (n, 8) int32 columns (``column`` of the texels) and weights of the samples of
    ``edges``, the bilinear stencil on s minus the one at the same edge parameter on s', each side
    written into its half (no stacked copies)."""
    p0, p1, _ = sample_points(pairs, w, h, per_texel, edges)
    cols, data = np.empty((len(p0), 8), np.int32), np.empty((len(p0), 8))
    texels, weights = bilinear_stencils(p0, w, h, wrap)
    cols[:, :4], data[:, :4] = column[texels], weights
    del p0, texels, weights
    texels, weights = bilinear_stencils(p1, w, h, wrap)
    cols[:, 4:] = column[texels]
    np.negative(weights, out=data[:, 4:])
    return cols, data


def _used_texels(pairs, w: int, h: int, wrap, per_texel: int, blocks: list[slice]):
    """(used, column): the texels (flat indices, ascending) any sample's stencil reads, and a
    texture-sized int32 map from each of them to its position in ``used`` (a gather, where a search
    of ``used`` for every stencil entry took longer than the rest of the normal equations)."""
    column = np.zeros(w * h, np.int32)
    for edges in blocks:
        p0, p1, _ = sample_points(pairs, w, h, per_texel, edges)
        column[bilinear_stencils(p0, w, h, wrap)[0]] = 1
        column[bilinear_stencils(p1, w, h, wrap)[0]] = 1
    used = np.flatnonzero(column)
    column[used] = np.arange(len(used), dtype=np.int32)
    return used, column


def _normal_equations(pairs, w, h, wrap, per_texel, blocks, column, free, values):
    """(A, b) of the least-squares system of the ``free`` texels (positions in ``used``, which
    ``column`` maps texels to), the others held at ``values``: A = Mf^T Mf and b = -Mf^T Mk vk (one column per channel), where row k of M is
    sample k's stencil difference over the columns ``used`` (duplicates summed) and Mf, Mk its free
    and held columns. Accumulated one block of samples at a time, so M is never whole in memory (M
    holds 8 entries per sample, A about 8 per unknown)."""
    import scipy.sparse as sp

    held = values.copy()
    held[free] = 0.0  # M @ held: Mk vk, the zeros of the free columns adding nothing
    A, b = None, np.zeros((len(free), values.shape[1]))
    for edges in blocks:
        cols, data = _rows(pairs, w, h, wrap, per_texel, column, edges)
        n = len(cols)
        M = sp.csr_matrix(
            (data.reshape(-1), cols.reshape(-1), np.arange(0, 8 * n + 1, 8)), shape=(n, len(values))
        )
        del cols, data
        M.sum_duplicates()
        seen = M @ held
        MfT = M[:, free].T.tocsr()
        del M
        b -= MfT @ seen
        part = MfT @ MfT.T
        A = part if A is None else A + part
        del MfT, part, seen
    return A, b
