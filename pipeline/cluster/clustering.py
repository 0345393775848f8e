"""Clustering one channel (5.2.2: denoise, seeds, parallel and sequential growth, merging)
and Algorithm 3 (channels in sequence, keyframes in sequence)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from suture.pipeline.cluster.channels import Channel, ChannelData
from suture.pipeline.cluster.divergence import Divergence
from suture.pipeline.cluster.scene import Scene
from suture.pipeline.cluster.smoothing import smooth_boundaries
from suture.pipeline.core.arrays import ranges


@dataclass(frozen=True)
class Tuning:
    """Knobs beyond the per-channel thresholds (defaults documented in the README)."""

    max_seeds: int = 64  # the seed search of 5.2.2.2 stops here; growth covers the rest
    min_size: int = 4  # clusters smaller than this are merged (5.2.2.3) ...
    merge_factor: float = 2.0  # ... into the most similar neighbour if its seed JS <= factor * Th
    smooth: bool = True
    threads: int = 2


def _argbest(values: np.ndarray, rank: np.ndarray, largest: bool) -> int:
    """Index of the best value; ties go to the lowest geometric rank (order independence)."""
    v = -values if largest else values
    return int(np.lexsort((rank, v))[0])


def _denoise(data: ChannelData, adj: csr_matrix, th: float, threads: int) -> ChannelData:
    """p(Y|t) averaged over t and its similar neighbours, JS <= Th (5.2.2.1)."""
    div = Divergence(data, threads)
    a = np.repeat(np.arange(adj.shape[0]), np.diff(adj.indptr))
    b = adj.indices.astype(np.int64)
    keep = div.pairs(a, b) <= th
    n = adj.shape[0]
    rows_i = np.concatenate([np.arange(n), a[keep]])
    cols_i = np.concatenate([np.arange(n), b[keep]])
    avg = csr_matrix((np.ones(len(rows_i)), (rows_i, cols_i)), shape=(n, n))
    counts = np.asarray(avg.sum(axis=1)).ravel()
    rows = (avg @ data.rows.astype(np.float64)) / counts[:, None]
    return ChannelData(weights=data.weights, rows=rows.astype(np.float32))


def _seeds(div: Divergence, th: float, rank: np.ndarray, max_seeds: int) -> list[int]:
    """Most representative first (min I), then max-sum-JS candidates while JS > Th to every seed."""
    info = div.mutual_information()
    seeds = [_argbest(info, rank, largest=False)]
    total = np.zeros(len(info))
    nearest = np.full(len(info), np.inf)
    while len(seeds) < max_seeds:
        js = div.to_one(seeds[-1])
        total += js
        nearest = np.minimum(nearest, js)
        cand = nearest > th
        if not cand.any():
            break
        idx = np.nonzero(cand)[0]
        seeds.append(int(idx[_argbest(total[idx], rank[idx], largest=True)]))
    return seeds


def _grow(labels: np.ndarray, seed_of: list[int], active: list[int], adj: csr_matrix, div: Divergence,
          th: float, rank: np.ndarray) -> None:  # fmt: skip
    """Grows the ``active`` clusters ring by ring; a triangle joins the cluster whose seed is closest."""
    frontier = np.nonzero(np.isin(labels, active))[0]
    while len(frontier):
        starts, ends = adj.indptr[frontier], adj.indptr[frontier + 1]
        reps = ends - starts
        nb = adj.indices[ranges(starts, ends)]
        cl = np.repeat(labels[frontier], reps)
        free = labels[nb] < 0
        nb, cl = nb[free], cl[free]
        if not len(nb):
            break
        pair = np.unique(np.stack([nb, cl], axis=1), axis=0)
        seeds = np.asarray(seed_of)[pair[:, 1]]
        js = div.pairs(pair[:, 0], seeds)
        ok = js <= th
        pair, js, seeds = pair[ok], js[ok], seeds[ok]
        if not len(pair):
            break
        order = np.lexsort((rank[seeds], js, pair[:, 0]))
        pair = pair[order]
        first = np.r_[True, pair[1:, 0] != pair[:-1, 0]]
        chosen = pair[first]
        labels[chosen[:, 0]] = chosen[:, 1]
        frontier = chosen[:, 0]


def _components(labels: np.ndarray, adj: csr_matrix) -> np.ndarray:
    """Splits labels into connected pieces (a cluster must be connected)."""
    from scipy.sparse.csgraph import connected_components

    a = adj.tocoo()
    same = labels[a.row] == labels[a.col]
    g = csr_matrix((np.ones(int(same.sum())), (a.row[same], a.col[same])), shape=adj.shape)
    return connected_components(g, directed=False)[1]


def _merge_small(labels: np.ndarray, seed_of: list[int], adj: csr_matrix, div: Divergence, th: float,
                 opts: Tuning, rank: np.ndarray) -> None:  # fmt: skip
    """Merges clusters below ``min_size`` into the neighbour whose seed is most similar."""
    if opts.min_size <= 1:
        return
    limit = min(1.0, opts.merge_factor * th)
    a = adj.tocoo()
    changed = True
    while changed:
        changed = False
        sizes = np.bincount(labels, minlength=len(seed_of))
        small = [c for c in np.argsort(sizes, kind="stable") if 0 < sizes[c] < opts.min_size]
        for c in small:
            members = labels[a.row] == c
            nbrs = np.unique(labels[a.col[members]])
            nbrs = nbrs[(nbrs != c) & (sizes[nbrs] > 0)]
            if not len(nbrs):
                continue
            js = div.pairs(np.full(len(nbrs), seed_of[c]), np.asarray(seed_of)[nbrs])
            best = int(nbrs[np.lexsort((rank[np.asarray(seed_of)[nbrs]], js))[0]])
            if js[list(nbrs).index(best)] <= limit:
                labels[labels == c] = best
                sizes[best] += sizes[c]
                sizes[c] = 0
                changed = True
        if changed:
            continue


def cluster_channel(
    scene: Scene,
    tris: np.ndarray,
    channel: Channel,
    th: float,
    frame: int = 0,
    opts: Tuning | None = None,
) -> list[np.ndarray]:
    """Clusters the triangles ``tris`` (global ids) by one channel; returns the clusters as id arrays."""
    opts = opts or Tuning()
    tris = np.asarray(tris, dtype=np.int64)
    if len(tris) == 1 or th >= 1.0:
        return [tris] if th >= 1.0 else [tris]
    adj = scene.adjacency[tris][:, tris].tocsr()
    rank = np.argsort(np.argsort(scene.rank[tris], kind="stable"), kind="stable")
    data = _denoise(channel.init(scene, tris, frame), adj, th, opts.threads)
    div = Divergence(data, opts.threads)
    labels = np.full(len(tris), -1, dtype=np.int64)
    seed_of = _seeds(div, th, rank, opts.max_seeds)
    labels[seed_of] = np.arange(len(seed_of))
    _grow(labels, seed_of, list(range(len(seed_of))), adj, div, th, rank)
    info = None
    while (labels < 0).any():  # sequential clustering of what the parallel growth left
        if info is None:
            info = div.mutual_information()
        free = np.nonzero(labels < 0)[0]
        s = int(free[_argbest(info[free], rank[free], largest=False)])
        labels[s] = len(seed_of)
        seed_of.append(s)
        _grow(labels, seed_of, [len(seed_of) - 1], adj, div, th, rank)
    _merge_small(labels, seed_of, adj, div, th, opts, rank)
    if opts.smooth:
        labels = smooth_boundaries(scene, tris, labels, seed_of, adj, div, frame)
    labels = _components(labels, adj)
    return [tris[labels == c] for c in np.unique(labels)]


def cluster_scene(
    scene: Scene,
    channels: list[Channel],
    thresholds: list[float],
    opts: Tuning | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> np.ndarray:
    """Algorithm 3 over every keyframe in turn; returns dense cluster ids per triangle.

    IDs are numbered in the geometric order of each cluster's first triangle, so
    they do not depend on triangle order.
    """
    opts = opts or Tuning()
    clusters = [np.arange(scene.count)]
    steps = scene.frames.shape[0] * len(channels)
    step = 0
    for frame in range(scene.frames.shape[0]):
        for channel, th in zip(channels, thresholds, strict=True):
            if progress:
                progress(step, steps, f"{channel.name} (frame {frame})")
            step += 1
            out = []
            for cl in clusters:
                out.extend(cluster_channel(scene, cl, channel, th, frame, opts))
            clusters = out
    ids = np.empty(scene.count, dtype=np.int32)
    order = sorted(range(len(clusters)), key=lambda i: int(scene.rank[clusters[i]].min()))
    for new, i in enumerate(order):
        ids[clusters[i]] = new
    return ids
