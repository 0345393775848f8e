"""Non-bijective atlases (thesis 3.7): charts that share texture space, as mirrored halves of a model
often do. Texel content there belongs to two places on the surface. Where a chart is an exact copy of
another in UV (a mirror twin, or a duplicate) and every seam of the copies lies on a seam of the
originals leading to the same twin (the seams of mirrored halves do), the copies are sewn as the
original chart: its texels and seams serve both places (``shared_texels``). Other overlapping charts
cannot be sewn; they are found here and left out of the continuity map with a warning."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture.pipeline.core.arrays import ranges
from suture.pipeline.core.model import Mesh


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


PAIR_SLICE = 1 << 22  # triangle pairs tested at once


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
    # every pair (i < j) of the triangles listed in one grid cell, for all cells at once (a Python loop
    # over the cells was 0.3 s at 4,740 charts), in slices of about 4M pairs
    # (later: how many of its cell's triangles come after each)
    later = np.repeat(ends, ends - starts) - np.arange(len(key)) - 1
    cut = np.searchsorted(
        np.cumsum(later), np.arange(1, int(later.sum()) // PAIR_SLICE + 1) * PAIR_SLICE
    )
    pa, pb = [], []
    for x0, x1 in zip(np.r_[0, cut], np.r_[cut, len(key)], strict=True):
        first = np.repeat(np.arange(x0, x1), later[x0:x1])
        a, b = owner[first], owner[first + 1 + ranges(0, later[x0:x1])]
        diff = labels[a] != labels[b]
        pa.append(a[diff])
        pb.append(b[diff])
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


def overlap_groups(pairs) -> dict[int, int]:
    """Chart -> smallest chart id of its group of overlapping charts (union-find over ``pairs``)."""
    parent: dict[int, int] = {}

    def find(x: int) -> int:
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in pairs:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return {c: find(c) for c in parent}


def _shape(ids: np.ndarray) -> np.ndarray:
    """A chart's triangles as rows of their corners' place ids (``pairs.snap``; (n, 3)), each row
    sorted, then the rows sorted: the same for a copy in any order or orientation."""
    q = np.sort(ids, axis=1)
    return q[np.lexsort(q.T[::-1])]


@dataclass(frozen=True)
class SharedTexels:
    """How the charts that share texture space are sewn: ``labels`` per face, each copy's faces under
    its original chart's id; ``twins`` {copy: original}; ``left_out``: the charts of the groups that
    cannot be sewn (not exact copies, or a copy's seam lying on another's that leads elsewhere)."""

    labels: np.ndarray
    twins: dict
    left_out: frozenset


def shared_texels(
    mesh: Mesh, uv_set: str, labels: np.ndarray, overlaps: dict, texel: float
) -> SharedTexels:
    """``SharedTexels`` of the overlapping charts ``overlaps`` ({(a, b): n}, ``overlapping_charts``);
    ``texel``: one texel in UV units (copies agree within a thousandth of one)."""
    if not overlaps:
        return SharedTexels(labels, {}, frozenset())
    from suture.pipeline.seams.pairs import coincident, seam_pairs, snap  # pairs uses no overlap

    tol = 1e-3 * texel
    t = mesh.uv_sets[uv_set].corners().reshape(-1, 3, 2)
    root = overlap_groups(list(overlaps))
    groups: dict[int, list[int]] = {}
    for c, r in sorted(root.items()):
        groups.setdefault(r, []).append(c)
    faces = np.flatnonzero(np.isin(labels, list(root)))
    place = np.full((len(t), 3), -1, np.int64)
    place[faces] = snap(t[faces], tol).reshape(-1, 3)
    twins = {}
    for r, members in groups.items():
        base = _shape(place[labels == r])
        copies = [c for c in members if c != r]
        if all(np.array_equal(_shape(place[labels == c]), base) for c in copies):
            twins.update({c: r for c in copies})
    sewn = labels
    for _ in range(len(groups) + 1):  # drop the groups whose copies' seams clash, until none do
        lut = np.arange(int(labels.max()) + 1)
        for c, r in twins.items():
            lut[c] = r
        sewn = lut[labels]
        _, _, clash = coincident(seam_pairs(mesh, uv_set), sewn, tol)
        bad = {r for r in set(twins.values()) if r in clash}
        if not bad:
            break
        twins = {c: r for c, r in twins.items() if r not in bad}
    left_out = frozenset(c for c in root if c not in twins and c not in set(twins.values()))
    return SharedTexels(sewn.astype(labels.dtype), twins, left_out)
