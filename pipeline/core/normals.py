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
    face = np.repeat(np.arange(len(counts)), counts)
    ends, some = np.cumsum(counts), counts > 0
    nxt = np.arange(1, len(idx) + 1)  # each corner's next around its face: the next corner, or
    nxt[ends[some] - 1] = (ends - counts)[some]  # the face's first after its last
    x, y, z = (np.ascontiguousarray(p[:, k])[idx] for k in range(3))
    xn, yn, zn = x[nxt], y[nxt], z[nxt]
    sign = -1.0 if left_handed else 1.0
    face_n = [np.bincount(face, c, len(counts)) * sign
              for c in (y * zn - z * yn, z * xn - x * zn, x * yn - y * xn)]  # fmt: skip
    if skip_faces is not None and len(skip_faces):
        for c in face_n:
            c[np.asarray(skip_faces, np.int64)] = 0.0
    vn = np.stack([np.bincount(idx, c[face], len(p)) for c in face_n], 1)
    length = np.sqrt(np.einsum("ij,ij->i", vn, vn))[:, None]
    return np.where(length > 0, vn / np.where(length > 0, length, 1), [0.0, 1.0, 0.0])
