"""The meshes that read one texture, as one mesh for building that texture's continuity map: their
triangles side by side (vertex and UV indices offset), so their charts, seams and texels make one
table that every one of the meshes samples."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.model import Indexed, Mesh


def union_mesh(meshes: list[Mesh], uv_set: str, name: str) -> Mesh:
    """One mesh of ``meshes`` (only points, triangles and ``uv_set``); the first mesh itself when
    there is one."""
    if len(meshes) == 1:
        return meshes[0]
    points, tris, values, indices = [], [], [], []
    n_points = n_values = 0
    for m in meshes:
        uv = m.uv_sets[uv_set]
        points.append(np.asarray(m.points, np.float64))
        tris.append(np.asarray(m.triangles, np.int64) + n_points)
        values.append(np.asarray(uv.values, np.float64))
        indices.append(np.asarray(uv.indices, np.int64) + n_values)
        n_points += len(m.points)
        n_values += len(uv.values)
    uv = Indexed(np.concatenate(values), np.concatenate(indices).astype(np.int32))
    return Mesh(
        name=name,
        points=np.concatenate(points),
        triangles=np.concatenate(tris).astype(np.int32),
        uv_sets={uv_set: uv},
    )
