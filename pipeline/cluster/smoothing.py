"""Boundary smoothing (5.2.3): each boundary between two clusters is replaced by the
shortest path (A*) through its boundary band, and triangles are reallocated to its sides."""

from __future__ import annotations

import heapq

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from suture.pipeline.cluster.divergence import Divergence
from suture.pipeline.cluster.scene import Scene
from suture.pipeline.core.raytrace import cached


def _astar(
    graph: dict[int, list[tuple[int, float]]], pts: np.ndarray, start: int, goal: int
) -> list[int] | None:
    """Shortest vertex path by edge length, with the Euclidean distance to the goal as heuristic."""
    best = {start: 0.0}
    came: dict[int, int] = {}
    heap = [(float(np.linalg.norm(pts[start] - pts[goal])), start)]
    done: set[int] = set()
    while heap:
        _, v = heapq.heappop(heap)
        if v == goal:
            path = [v]
            while v in came:
                v = came[v]
                path.append(v)
            return path[::-1]
        if v in done:
            continue
        done.add(v)
        for w, length in graph.get(v, ()):
            g = best[v] + length
            if g < best.get(w, np.inf):
                best[w] = g
                came[w] = v
                heapq.heappush(heap, (g + float(np.linalg.norm(pts[w] - pts[goal])), w))
    return None


def _global_edge_counts(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Sorted undirected edge keys of the whole scene and how many triangles use each."""

    def make():
        t = scene.triangles
        n = np.int64(scene.frames.shape[1])
        a, b = t, np.roll(t, -1, axis=1)
        return np.unique((np.minimum(a, b) * n + np.maximum(a, b)).ravel(), return_counts=True)

    return cached(scene, "edge_counts", make)


def smooth_boundaries(scene: Scene, tris: np.ndarray, labels: np.ndarray, seed_of: list[int], adj: csr_matrix,
                      div: Divergence, frame: int) -> np.ndarray:  # fmt: skip
    """Smoothed labels (a copy). Open boundaries (two end vertices) are smoothed; closed
    loops, branching boundaries and any cut that would not split the pair cleanly are kept."""
    labels = labels.copy()
    pts = scene.frames[frame]
    n = np.int64(pts.shape[0])
    tv = scene.triangles[tris]
    a, b = tv, np.roll(tv, -1, axis=1)
    hk = np.minimum(a, b) * n + np.maximum(a, b)  # (m, 3) edge keys of each local triangle
    gkeys, gcounts = _global_edge_counts(scene)
    coo = adj.tocoo()
    upper = coo.row < coo.col
    r, c = coo.row[upper], coo.col[upper]
    cross = labels[r] != labels[c]
    pairs = np.unique(np.sort(np.stack([labels[r[cross]], labels[c[cross]]], 1), axis=1), axis=0)
    seeds = np.asarray(seed_of)
    for ci, cj in pairs:
        in_i, in_j = labels == ci, labels == cj
        region = np.nonzero(in_i | in_j)[0]
        if len(region) < 4:
            continue
        keys_i, keys_j = np.unique(hk[in_i]), np.unique(hk[in_j])
        boundary = np.intersect1d(keys_i, keys_j)
        if not len(boundary):
            continue
        bu, bv = boundary // n, boundary % n
        verts, deg = np.unique(np.r_[bu, bv], return_counts=True)
        if (deg > 2).any() or (deg == 1).sum() != 2:
            continue  # loops and branching boundaries are kept
        start, goal = (int(x) for x in verts[deg == 1])
        # Band: boundary edges, plus edges of triangles more similar to the other seed whose
        # triangles all belong to the pair.
        own = np.where(in_i[region], seeds[ci], seeds[cj])
        other = np.where(in_i[region], seeds[cj], seeds[ci])
        closer = region[div.pairs(region, other) < div.pairs(region, own)]
        rk, rcount = np.unique(hk[region].ravel(), return_counts=True)
        inside = rk[rcount == gcounts[np.searchsorted(gkeys, rk)]]
        cand = np.unique(hk[closer].ravel())
        band = np.union1d(boundary, np.intersect1d(cand, inside))
        graph: dict[int, list[tuple[int, float]]] = {}
        for u, v in zip((band // n).tolist(), (band % n).tolist(), strict=True):
            length = float(np.linalg.norm(pts[u] - pts[v]))
            graph.setdefault(u, []).append((v, length))
            graph.setdefault(v, []).append((u, length))
        path = _astar(graph, pts, start, goal)
        if path is None:
            continue
        p = np.asarray(path, dtype=np.int64)
        cut = np.unique(np.minimum(p[:-1], p[1:]) * n + np.maximum(p[:-1], p[1:]))
        if np.array_equal(cut, boundary):
            continue
        # Reallocate: the pair's dual graph, cut along the new path, must fall in two pieces.
        flat = hk[region].ravel()
        owner = np.repeat(np.arange(len(region)), 3)
        order = np.argsort(flat, kind="stable")
        flat, owner = flat[order], owner[order]
        twin = (flat[1:] == flat[:-1]) & ~np.isin(flat[1:], cut)
        g = csr_matrix(
            (np.ones(int(twin.sum())), (owner[:-1][twin], owner[1:][twin])),
            shape=(len(region), len(region)),
        )
        count, comp = connected_components(g, directed=False)
        if count != 2:
            continue
        side_i = np.bincount(comp[in_i[region]], minlength=2)
        side_j = np.bincount(comp[in_j[region]], minlength=2)
        a_side = int(np.argmax(side_i))
        if a_side == int(np.argmax(side_j)):
            continue
        new = np.where(comp == a_side, ci, cj)
        local = np.searchsorted(region, [seeds[ci], seeds[cj]])
        if new[local[0]] != ci or new[local[1]] != cj:
            continue  # a seed would change sides
        labels[region] = new
    return labels
