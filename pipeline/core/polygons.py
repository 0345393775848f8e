"""Triangulating polygon faces: a fan where the polygon is convex, a constrained Delaunay
triangulation (Shewchuk's Triangle) of the polygon in its plane where it is not, so a concave
n-gon (an L-shaped floor, a CAD outline) keeps its area and winding instead of overlapping."""

from __future__ import annotations

import numpy as np
import triangle
from suture.pipeline.core.arrays import ranges

# a fan triangle faces against its face's normal by more than this (relative to their sizes)
_CONCAVE = -1e-9
_CHUNK = 1 << 20  # fan triangles checked at a time (bounds the temporary arrays)


def triangulate(
    points: np.ndarray,
    corner_point: np.ndarray,
    counts: np.ndarray,
    starts: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) corner ids of the triangles of the faces, and the face (0..F-1, as given) of each.
    A face is ``counts[f]`` corners from ``starts[f]`` (default: laid end to end) into
    ``corner_point``, the point of each corner. Convex faces are fanned; each concave one gets the
    triangles of its constrained Delaunay triangulation (as many, n - 2, wound as the face). A
    face Triangle cannot do without new points (it crosses itself, repeats a corner) keeps its
    fan; faces of fewer than 3 corners give none."""
    points = np.asarray(points, np.float64)
    counts = np.asarray(counts, np.int64)
    starts = np.cumsum(counts) - counts if starts is None else np.asarray(starts, np.int64)
    ntri = np.maximum(counts - 2, 0)
    first_tri = np.cumsum(ntri) - ntri
    face = np.repeat(np.arange(len(counts)), ntri)
    k = ranges(1, ntri + 1)
    c0 = starts[face]
    tri = np.stack([c0, c0 + k, c0 + k + 1], axis=1)
    del c0, k
    bad = bad_fans(points, corner_point, tri, face, counts > 3)
    quads = bad[counts[bad] == 4]  # a concave quad's other diagonal is inside it: 1-3, not 0-2
    if len(quads):
        c = starts[quads][:, None] + np.arange(4)
        rows = first_tri[quads]
        tri[rows] = c[:, [1, 2, 3]]
        tri[rows + 1] = c[:, [1, 3, 0]]
    for f in bad[counts[bad] > 4].tolist():
        n, s = int(counts[f]), int(starts[f])
        local = _polygon_triangles(points[corner_point[s : s + n]])
        if local is not None:
            tri[first_tri[f] : first_tri[f] + n - 2] = s + local
    return tri, face


def bad_fans(
    points: np.ndarray,
    corner_point: np.ndarray,
    tri: np.ndarray,
    face: np.ndarray,
    many: np.ndarray,
) -> np.ndarray:
    """The faces (of 4 or more corners: ``many``) whose fan triangles ``tri`` (corner ids;
    ``face``: each one's face, ascending) do not all face along the face's normal. Their vector
    areas sum to the face's (Newell's normal), so a fan none of whose triangles turns over covers
    the face once: a face is only triangulated again where its fan overlaps itself (a concave
    face whose first corner does not see all the others)."""
    if not many.any():
        return np.zeros(0, np.int64)
    rows = None if many.all() else np.flatnonzero(many[face])
    of_row = face if rows is None else face[rows]
    cols = [np.ascontiguousarray(points[:, k]) for k in range(3)]
    out = []
    at = 0
    while at < len(of_row):  # chunks of about _CHUNK triangles, cut between faces
        end = min(at + _CHUNK, len(of_row))
        if end < len(of_row):
            end = int(np.searchsorted(of_row, of_row[end - 1], side="right"))
        f = of_row[at:end]
        t = tri[at:end] if rows is None else tri[rows[at:end]]
        at = end
        v = corner_point[t]
        v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
        a = [c[v1] - c[v0] for c in cols]
        b = [c[v2] - c[v0] for c in cols]
        cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
        local = f - f[0]
        n = [np.bincount(local, c, int(local[-1]) + 1)[local] for c in (cx, cy, cz)]
        along = cx * n[0] + cy * n[1] + cz * n[2]
        size = (cx * cx + cy * cy + cz * cz) * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        out.append(f[(along < 0) & (along * along > _CONCAVE * _CONCAVE * size)])
    return np.unique(np.concatenate(out))


def _polygon_triangles(p: np.ndarray) -> np.ndarray | None:
    """(n - 2, 3) corner ids of a planar polygon's constrained Delaunay triangulation, wound as
    the polygon about its Newell normal; None when that is not n - 2 triangles of its corners."""
    n = len(p)
    normal = np.cross(p, np.roll(p, -1, axis=0)).sum(0)
    length = np.linalg.norm(normal)
    if not np.isfinite(length) or length == 0:
        return None
    normal /= length
    u = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)  # (u, v, normal) right-handed: counter-clockwise in 2-D = the winding
    flat = np.stack([(p - p[0]) @ u, (p - p[0]) @ v], axis=1)
    if len(np.unique(flat, axis=0)) != n:
        return None
    segments = np.stack([np.arange(n), (np.arange(n) + 1) % n], axis=1)
    try:
        out = triangle.triangulate({"vertices": flat, "segments": segments}, "pQ")
    except (RuntimeError, ValueError):
        return None
    t = out.get("triangles")
    if t is None or len(out["vertices"]) != n or len(t) != n - 2:
        return None
    t = np.asarray(t, np.int64)
    a, b, c = flat[t[:, 0]], flat[t[:, 1]], flat[t[:, 2]]
    ccw = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    return np.where((ccw < 0)[:, None], t[:, ::-1], t)
