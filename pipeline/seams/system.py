"""The least-squares system of a seam-aware bake that holds chart texels: which texels the seams'
bilinear stencils read, and the factorization of the gutter texels' normal equations. It depends on
the layout (seams, texture size, wrap modes, the texels charts cover) and the chart texels' values,
which the bake holds, not on the gutter's start, so a caller can prepare it on another thread while
it bakes the start, reads the texture or measures other filters."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.background import Background
from suture.pipeline.core.heap import trim_heap
from suture.pipeline.core.sampling import bilinear_stencils
from suture.pipeline.seams.texels import sample_counts, sample_points

LAM = 1e-2  # keeps texels the seams barely see close to their start values


class SeamSystem:
    """``A x = b`` for the free (gutter) texels of ``used``, the texels any seam sample's stencil reads,
    the chart texels held at the texture's values (a bake never changes them): A = Mf^T Mf + LAM² I,
    factorized once (LDL^T, approximate minimum degree), and b = -Mf^T Mk vk, so that ``solve`` of
    the start values needs a back substitution per channel. Row k of M is sample k's stencil on s
    minus the one at the same edge parameter on s' (``per_texel`` samples per texel of seam
    length); Mf, Mk its free and held (chart) columns. ``texture``: the (H, W, C) texture, or a
    ``Background`` decoding it, waited for once the texels the seams read are known."""

    def __init__(
        self,
        pairs,
        width: int,
        height: int,
        wrap,
        inside: np.ndarray,
        texture,
        per_texel: int = 8,
    ) -> None:
        import qdldl  # deferred with scipy.sparse (0.6 s of start-up)

        blocks = sample_blocks(pairs, width, height, per_texel)
        self.used, column = used_texels(pairs, width, height, wrap, per_texel, blocks)
        chart = inside.reshape(-1)[self.used]
        self.free = np.flatnonzero(~chart)
        self._ldl = self._b = None
        if not len(self.free):
            return
        texture = texture.result() if isinstance(texture, Background) else texture
        flat = texture.reshape(width * height, -1)
        values = np.zeros((len(self.used), flat.shape[1]))
        held = np.flatnonzero(chart)
        # as the bake's float32 start holds them
        values[held] = flat[self.used[held]].astype(np.float32, copy=False)
        texture = flat = None
        lower, self._b = normal_equations(
            pairs, width, height, wrap, per_texel, blocks, column, self.free, values,
            held_only=True, lower=True,
        )  # fmt: skip
        del column, values  # not alive beside the factorization
        self._reg = np.full(len(self.free), LAM**2)
        A = upper_csc(lower, self._reg)
        del lower
        # the blocks freed since (here and by a caller baking the start beside this) stay resident
        # in the threads' heaps unless handed back before the largest allocation, the factorization
        trim_heap()
        # A is symmetric positive definite: on the 4,740-chart 4096² atlas LDL^T takes 0.45x the CPU
        # time of SuperLU's minimum-degree LU and 0.86x its fill
        self._ldl = qdldl.Solver(A, upper=True)
        del A

    def solve(self, values: np.ndarray) -> np.ndarray:
        """(len(free), C) float64: the free texels' least-squares values, regularized toward their
        start values (``values``: every used texel's, (len(used), C))."""
        if self._ldl is None:
            raise RuntimeError("a SeamSystem solves once (its factorization is let go)")
        # one solve per system: its factorization is let go here, not kept alive by its holders
        (rhs, self._b), (ldl, self._ldl) = (self._b, None), (self._ldl, None)
        rhs += self._reg[:, None] * values[self.free]
        return np.stack(
            [ldl.solve(np.ascontiguousarray(rhs[:, c])) for c in range(rhs.shape[1])], 1
        )


def upper_csc(lower, diagonal: np.ndarray):
    """The upper triangle of the symmetric matrix whose lower triangle is the CSR ``lower``, plus
    diag(``diagonal``), as CSC with int64 indices, what QDLDL reads: a lower triangle's CSR arrays
    are its transpose's CSC arrays (``sp.triu(A + sp.diags(diagonal), format="csc")`` of the whole
    matrix A, without A)."""
    import scipy.sparse as sp

    low = (lower + sp.diags(diagonal)).tocsr()
    low.sort_indices()
    upper = sp.csc_matrix((low.data, low.indices, low.indptr), shape=low.shape)
    upper.indices, upper.indptr = low.indices.astype(np.int64), low.indptr.astype(np.int64)
    return upper


def normal_equations(
    pairs, w, h, wrap, per_texel, blocks, column, free, values, held_only=False, lower=False
):
    """(A, b) of the least-squares system of the ``free`` texels (positions in ``used``, which
    ``column`` maps texels to), the others held at ``values``: A = Mf^T Mf and b = -Mf^T Mk vk (one
    column per channel), where row k of M is sample k's stencil difference over the columns
    ``used`` (duplicates summed) and Mf, Mk its free and held columns. Accumulated one block of
    samples at a time, so M is never whole in memory (M holds 8 entries per sample, A about 8 per
    unknown). ``held_only``: ``values``' free rows are zeros already (no copy of it is made);
    ``lower``: A's lower triangle only (CSR), half of it accumulated."""
    import scipy.sparse as sp

    held = values
    if not held_only:
        held = values.copy()
        held[free] = 0.0  # M @ held: Mk vk, the zeros of the free columns adding nothing
    A, b = None, np.zeros((len(free), values.shape[1]))
    for edges in blocks:
        cols, data = rows(pairs, w, h, wrap, per_texel, column, edges)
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
        if lower:
            part = sp.tril(part, format="csr")
        A = part if A is None else A + part
        del MfT, part, seen
    return A, b


def sample_blocks(pairs, w: int, h: int, per_texel: int, block: int = 1 << 19) -> list[slice]:
    """Consecutive runs of seam edges with about ``block`` sample points each (at least one edge)."""
    n = np.cumsum(sample_counts(pairs, w, h, per_texel))
    cuts = [0]
    while cuts[-1] < len(n):
        done = n[cuts[-1] - 1] if cuts[-1] else 0
        cuts.append(max(cuts[-1] + 1, int(np.searchsorted(n, done + block, side="right"))))
    return [slice(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


def rows(pairs, w: int, h: int, wrap, per_texel: int, column: np.ndarray, edges: slice):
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


def used_texels(pairs, w: int, h: int, wrap, per_texel: int, blocks: list[slice]):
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
