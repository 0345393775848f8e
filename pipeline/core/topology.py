"""Edge topology of a welded triangle mesh: seams, charts, manifoldness."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from suture import _native
from suture.pipeline.core.model import Indexed, Mesh


@dataclass
class Edges:
    """Half-edges grouped into undirected 3D edges.

    ``half`` is (3T, 2) vertex pairs (corner k -> corner k+1 of each triangle);
    ``edge`` maps each half-edge to its undirected edge; ``counts`` is faces per edge.
    """

    half: np.ndarray
    edge: np.ndarray
    counts: np.ndarray
    unique: np.ndarray


def edges(triangles: np.ndarray) -> Edges:
    """Groups the half-edges of ``triangles`` by undirected vertex pair."""
    t = np.asarray(triangles, dtype=np.int64)
    half = np.stack([t, np.roll(t, -1, axis=1)], axis=2).reshape(-1, 2)
    unique, edge, counts = unique_pairs(half)
    return Edges(half=half, edge=edge, counts=counts, unique=unique)


def unique_pairs(pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.unique(np.sort(pairs, axis=1), axis=0, return_inverse=True, return_counts=True)`` of
    (N, 2) non-negative vertex pairs, by one int64 key per pair (a 1-D sort: 20x faster)."""
    key = np.sort(np.asarray(pairs, dtype=np.int64), axis=1)
    if not len(key):
        return key.reshape(0, 2), np.zeros(0, np.int64), np.zeros(0, np.int64)
    n = int(key[:, 1].max()) + 1
    codes, edge, counts = np.unique(
        key[:, 0] * n + key[:, 1], return_inverse=True, return_counts=True
    )
    return np.stack([codes // n, codes % n], axis=1), edge.reshape(-1), counts


def _corner_pairs(n_tri: int) -> tuple[np.ndarray, np.ndarray]:
    """Corner indices at the start and end of each half-edge."""
    c = np.arange(n_tri * 3, dtype=np.int64).reshape(-1, 3)
    return c.reshape(-1), np.roll(c, -1, axis=1).reshape(-1)


def _interior_pairs(e: Edges) -> tuple[np.ndarray, np.ndarray]:
    """For edges with exactly two faces: the two half-edge ids (h0, h1)."""
    return _two_sided(e.edge, e.counts)


def _two_sided(edge: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two members (h0 < h1) of every group of ``edge`` (group ids) with ``counts`` == 2."""
    order = np.argsort(edge, kind="stable")
    starts = np.searchsorted(edge[order], np.arange(len(counts)))
    two = np.nonzero(counts == 2)[0]
    return order[starts[two]], order[starts[two] + 1]


def seam_mask(
    mesh: Mesh, uv: Indexed, e: Edges | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior edges (two faces) and whether each is a UV seam.

    Returns (h0, h1, is_seam): the half-edge ids of each interior edge's two sides.
    """
    e = e or edges(mesh.triangles)
    h0, h1 = _interior_pairs(e)
    start, end = _corner_pairs(mesh.triangles.shape[0])
    uvc = uv.corners()
    # Match the two sides by vertex: h1 may run the same or the opposite way.
    same_dir = e.half[h0, 0] == e.half[h1, 0]
    a0, b0 = uvc[start[h0]], uvc[end[h0]]
    a1 = np.where(same_dir[:, None], uvc[start[h1]], uvc[end[h1]])
    b1 = np.where(same_dir[:, None], uvc[end[h1]], uvc[start[h1]])
    is_seam = np.any(a0 != a1, axis=1) | np.any(b0 != b1, axis=1)
    return h0, h1, is_seam


def seam_half_edges(mesh: Mesh, uv: Indexed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(h0, h1, same): for every UV seam edge (an interior edge whose two faces disagree in UV), the
    half-edge ids of its two sides as ``seam_mask`` gives them (in edge order, h0 < h1; half-edge
    3t + k runs from corner k of triangle t to the next) and whether h1 runs the way h0 does. Only
    the half-edges at a vertex whose corners use more than one UV index are grouped: elsewhere both
    faces of an edge read the same UV values, so a mesh without UV splits costs a few linear
    passes."""
    t = np.asarray(mesh.triangles, dtype=np.int64)
    none = np.zeros(0, np.int64)
    if not len(t):
        return none, none, np.zeros(0, bool)
    start = t.reshape(-1)  # the vertex each half-edge starts at, and ends at
    end = t[:, [1, 2, 0]].reshape(-1)
    uv_index = np.asarray(uv.indices, dtype=np.int64).reshape(-1)
    some = np.zeros(max(len(mesh.points), int(start.max()) + 1), np.int64)
    some[start] = uv_index  # one of each vertex's UV indices
    split = np.zeros(len(some), bool)
    split[start[some[start] != uv_index]] = True
    near = np.flatnonzero(split[start] | split[end])
    if not len(near):
        return none, none, np.zeros(0, bool)
    _, edge, counts = unique_pairs(np.stack([start[near], end[near]], axis=1))
    s0, s1 = _two_sided(edge, counts)
    h0, h1 = near[s0], near[s1]
    nxt = h0 - h0 % 3 + (h0 % 3 + 1) % 3, h1 - h1 % 3 + (h1 % 3 + 1) % 3  # the corners they end at
    same = start[h0] == start[h1]
    a0, b0 = uv.values[uv_index[h0]], uv.values[uv_index[nxt[0]]]
    a1 = uv.values[uv_index[np.where(same, h1, nxt[1])]]
    b1 = uv.values[uv_index[np.where(same, nxt[1], h1)]]
    seam = np.any(a0 != a1, axis=1) | np.any(b0 != b1, axis=1)
    return h0[seam], h1[seam], same[seam]


def seam_edge_count(mesh: Mesh, uv_set: str | None = None) -> int:
    """Number of 3D edges shared by two faces that disagree in UV."""
    uv = mesh.uv_sets.get(uv_set) if uv_set else next(iter(mesh.uv_sets.values()), None)
    if uv is None or mesh.triangles.shape[0] == 0:
        return 0
    return int(np.count_nonzero(seam_mask(mesh, uv)[2]))


def chart_ids(mesh: Mesh, uv: Indexed) -> tuple[int, np.ndarray]:
    """Connected components of faces joined by non-seam interior edges."""
    n = mesh.triangles.shape[0]
    if n == 0:
        return 0, np.zeros(0, dtype=np.int32)
    h0, h1, is_seam = seam_mask(mesh, uv)
    keep = ~is_seam
    # native union-find: counting charts needs no scipy.sparse (a tenth of a second of start-up)
    count, labels = _native.components(n, h0[keep] // 3, h1[keep] // 3)
    return int(count), labels.astype(np.int32)


def degenerate_count(points: np.ndarray, triangles: np.ndarray) -> int:
    """Triangles with repeated vertices or zero area."""
    if triangles.shape[0] == 0:
        return 0
    t = triangles
    repeated = (t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])
    p = np.asarray(points, dtype=np.float64)
    area2 = np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1)
    return int(np.count_nonzero(repeated | (area2 == 0.0)))


def edge_stats(triangles: np.ndarray) -> dict[str, int]:
    """Counts of boundary (1 face) and non-manifold (>2 faces) edges."""
    if triangles.shape[0] == 0:
        return {"edges": 0, "boundary_edges": 0, "nonmanifold_edges": 0}
    e = edges(triangles)
    real = e.unique[:, 0] != e.unique[:, 1]  # a repeated vertex makes no edge
    return {
        "edges": int(np.count_nonzero(real)),
        "boundary_edges": int(np.count_nonzero((e.counts == 1) & real)),
        "nonmanifold_edges": int(np.count_nonzero((e.counts > 2) & real)),
    }
