"""Vertex normals of polygon meshes, as USD lays them out (counts, indices, points)."""

from __future__ import annotations

import numpy as np


def vertex_normals(
    points: np.ndarray,
    counts: np.ndarray,
    indices: np.ndarray,
    left_handed: bool = False,
    skip_faces: np.ndarray | None = None,
) -> np.ndarray:
    """(P, 3) float64 unit normals per point: the sum of its faces' vector areas (Newell's, exact
    for planar polygons, so a face counts by its area), with the faces in ``skip_faces`` (hole
    faces) left out; a point on no face (or on faces of no area) gets +Y."""
    p = np.asarray(points, np.float64)
    counts = np.asarray(counts, np.int64)
    idx = np.asarray(indices, np.int64)
    starts = np.cumsum(counts) - counts
    face = np.repeat(np.arange(len(counts)), counts)
    pos = np.arange(len(idx)) - starts[face]
    nxt = starts[face] + (pos + 1) % counts[face]
    cross = np.cross(p[idx], p[idx[nxt]])
    fn = np.stack([np.bincount(face, cross[:, k], len(counts)) for k in range(3)], 1)
    if left_handed:
        fn = -fn
    if skip_faces is not None and len(skip_faces):
        fn[np.asarray(skip_faces, np.int64)] = 0.0
    vn = np.stack([np.bincount(idx, fn[face, k], len(p)) for k in range(3)], 1)
    length = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.where(length > 0, vn / np.where(length > 0, length, 1), [0.0, 1.0, 0.0])
