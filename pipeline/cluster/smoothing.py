"""Boundary smoothing (5.2.3): each boundary between two clusters is replaced by the
shortest path (A*) through its boundary band, and triangles are reallocated to its sides."""

from __future__ import annotations

import heapq

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from suture.pipeline.cluster.divergence import Divergence
from suture.pipeline.cluster.scene import Scene


def _astar(
    adj: dict[int, list[tuple[int, float]]], pts: np.ndarray, start: int, goal: int
) -> list[int] | None:
    """Shortest vertex path by edge length with the Euclidean heuristic."""
    h = lambda v: float(np.linalg.norm(pts[v] - pts[goal]))  # noqa: E731
    best = {start: 0.0}
    came: dict[int, int] = {}
    heap = [(h(start), start)]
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
        for w, length in adj.get(v, ()):
            g = best[v] + length
            if g < best.get(w, np.inf):
                best[w] = g
                came[w] = v
                heapq.heappush(heap, (g + h(w), w))
    return None


def smooth_boundaries(scene: Scene, tris: np.ndarray, labels: np.ndarray, seed_of: list[int], adj: csr_matrix,
                      div: Divergence, frame: int) -> np.ndarray:  # fmt: skip
    """Smoothed labels (a copy); a boundary is left as it was whenever smoothing it would not cut cleanly."""
    labels = labels.copy()
    pts = scene.frames[frame]
    tv = scene.triangles[tris]  # (m, 3) global vertex ids
    a = adj.tocoo()
    upper = a.row < a.col
    r, c = a.row[upper], a.col[upper]
    cross = labels[r] != labels[c]
    pairs = sorted(
        {(min(x, y), max(x, y)) for x, y in zip(labels[r[cross]], labels[c[cross]], strict=True)}
    )
    seeds = np.asarray(seed_of)
    for ci, cj in pairs:
        region = np.nonzero((labels == ci) | (labels == cj))[0]
        if len(region) < 4:
            continue
        in_region = np.zeros(len(labels), dtype=bool)
        in_region[region] = True
        # Boundary edges: the vertex pairs shared by a ci triangle and a cj triangle.
        sel = cross & (
            ((labels[r] == ci) & (labels[c] == cj)) | ((labels[r] == cj) & (labels[c] == ci))
        )
        bedges = set()
        for x, y in zip(r[sel], c[sel], strict=True):
            shared = sorted(set(tv[x]) & set(tv[y]))
            if len(shared) == 2:
                bedges.add((shared[0], shared[1]))
        degree: dict[int, int] = {}
        for e in bedges:
            for v in e:
                degree[v] = degree.get(v, 0) + 1
        ends = sorted(v for v, d in degree.items() if d == 1)
        if len(ends) != 2 or any(d > 2 for d in degree.values()):
            continue  # loops and branching boundaries are kept
        # Band: boundary edges plus edges of triangles closer to the other cluster's seed,
        # where every triangle on the edge is in ci or cj.
        own = np.where(labels[region] == ci, seeds[ci], seeds[cj])
        other = np.where(labels[region] == ci, seeds[cj], seeds[ci])
        closer = region[div.pairs(region, other) < div.pairs(region, own)]
        edge_tris: dict[tuple[int, int], list[int]] = {}
        for t in np.nonzero(in_region)[0]:
            for k in range(3):
                e = tuple(sorted((int(tv[t, k]), int(tv[t, (k + 1) % 3]))))
                edge_tris.setdefault(e, []).append(int(t))
        band = set(bedges)
        for t in closer:
            for k in range(3):
                e = tuple(sorted((int(tv[t, k]), int(tv[t, (k + 1) % 3]))))
                nb = scene.adjacency[tris[t]].indices
                if all(
                    in_region[np.searchsorted(tris, x)] if x in set(tris[region]) else False
                    for x in nb
                    if set(scene.triangles[x]) >= set(e)
                ):
                    band.add(e)
        graph: dict[int, list[tuple[int, float]]] = {}
        for u, v in band:
            length = float(np.linalg.norm(pts[u] - pts[v]))
            graph.setdefault(u, []).append((v, length))
            graph.setdefault(v, []).append((u, length))
        path = _astar(graph, pts, ends[0], ends[1])
        if path is None:
            continue
        cut = {tuple(sorted(e)) for e in zip(path[:-1], path[1:], strict=True)}
        if cut == bedges:
            continue
        # Reallocate: the region's dual graph, cut along the new path.
        keep_r, keep_c = [], []
        for e, ts in edge_tris.items():
            if e in cut or len(ts) != 2:
                continue
            keep_r.append(ts[0])
            keep_c.append(ts[1])
        local = {int(t): i for i, t in enumerate(region)}
        g = csr_matrix(
            (np.ones(len(keep_r)), ([local[x] for x in keep_r], [local[x] for x in keep_c])),
            shape=(len(region), len(region)),
        )
        n, comp = connected_components(g, directed=False)
        if n != 2:
            continue
        side_i = np.bincount(comp[labels[region] == ci], minlength=2)
        side_j = np.bincount(comp[labels[region] == cj], minlength=2)
        a_side = int(np.argmax(side_i))
        if a_side == int(np.argmax(side_j)):
            continue
        new = np.where(comp == a_side, ci, cj)
        if not (new == ci).any() or not (new == cj).any():
            continue
        if (
            labels[seeds[ci]] == ci and new[local[int(seeds[ci])]] != ci
            if int(seeds[ci]) in local
            else False
        ):
            continue
        if int(seeds[cj]) in local and new[local[int(seeds[cj])]] != cj:
            continue
        labels[region] = new
    return labels
