"""The triangles a clustering runs over: every mesh of an asset in world space, with adjacency."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from suture.pipeline.core.model import Asset
from suture.pipeline.core.topology import chart_ids


@dataclass
class Scene:
    """Concatenated triangles of all meshes.

    ``frames`` holds (F, V, 3) world-space points, one row per keyframe (F = 1 for a static asset);
    ``triangles`` index them; ``mesh_of`` / ``local`` say where each triangle came from.
    """

    frames: np.ndarray
    triangles: np.ndarray
    mesh_of: np.ndarray
    local: np.ndarray
    uv: np.ndarray | None  # (T, 3, 2) corner UVs, NaN where a mesh has none
    material: np.ndarray
    chart: np.ndarray
    adjacency: csr_matrix = field(init=False)
    rank: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.adjacency = triangle_adjacency(self.triangles, self.frames.shape[1])
        c = self.frames[0][self.triangles].mean(axis=1)
        # Geometric order of triangles: breaks ties so results do not depend on triangle order.
        order = np.lexsort((c[:, 2], c[:, 1], c[:, 0]))
        self.rank = np.empty(len(order), dtype=np.int64)
        self.rank[order] = np.arange(len(order))

    @property
    def count(self) -> int:
        return int(self.triangles.shape[0])

    def normals(self, frame: int = 0) -> np.ndarray:
        p = self.frames[frame][self.triangles]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, length, out=np.zeros_like(n), where=length > 0)

    def areas(self, frame: int = 0) -> np.ndarray:
        p = self.frames[frame][self.triangles]
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)

    @classmethod
    def from_asset(cls, asset: Asset, frames: list[Asset] | None = None) -> Scene:
        """World-space scene of ``asset``; ``frames`` are the same asset at other time codes."""
        poses = [asset] + list(frames or [])
        pts, tris, mesh_of, local, uvs, mats, charts = [], [], [], [], [], [], []
        base = 0
        for i, m in enumerate(asset.meshes):
            tris.append(m.triangles.astype(np.int64) + base)
            base += len(m.points)
            mesh_of.append(np.full(len(m.triangles), i, dtype=np.int32))
            local.append(np.arange(len(m.triangles), dtype=np.int32))
            mats.append(m.triangle_materials().astype(np.int32))
            uv = m.uv_sets.get("st") or next(iter(m.uv_sets.values()), None)
            if uv is not None:
                uvs.append(uv.corners().reshape(-1, 3, 2))
                charts.append(chart_ids(m, uv)[1])
            else:
                uvs.append(np.full((len(m.triangles), 3, 2), np.nan))
                charts.append(np.zeros(len(m.triangles), dtype=np.int32))
        for pose in poses:
            frame = []
            for m in pose.meshes:
                w = pose.world_matrix(m.node) if m.node >= 0 else np.eye(4)
                frame.append((np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3])
            pts.append(np.concatenate(frame))
        chart = np.concatenate(charts)
        # Charts are per mesh: make them global.
        offsets = np.cumsum([0] + [int(c.max()) + 1 if len(c) else 0 for c in charts[:-1]])
        chart = chart + np.repeat(offsets, [len(c) for c in charts])
        return cls(
            frames=np.stack(pts),
            triangles=np.concatenate(tris),
            mesh_of=np.concatenate(mesh_of),
            local=np.concatenate(local),
            uv=np.concatenate(uvs),
            material=np.concatenate(mats),
            chart=chart.astype(np.int64),
        )


def triangle_adjacency(triangles: np.ndarray, n_points: int) -> csr_matrix:
    """Triangles sharing an edge (symmetric, no self loops)."""
    t = np.asarray(triangles, dtype=np.int64)
    n = len(t)
    half = np.stack([t, np.roll(t, -1, axis=1)], axis=2).reshape(-1, 2)
    half.sort(axis=1)
    key = half[:, 0] * np.int64(n_points) + half[:, 1]
    face = np.repeat(np.arange(n), 3)
    order = np.argsort(key, kind="stable")
    key, face = key[order], face[order]
    starts = np.nonzero(np.r_[True, key[1:] != key[:-1]])[0]
    counts = np.diff(np.r_[starts, len(key)])
    rows, cols = [], []
    for c in np.unique(counts[counts > 1]):
        s = starts[counts == c]
        group = face[s[:, None] + np.arange(c)]
        for i in range(c):
            for j in range(c):
                if i != j:
                    rows.append(group[:, i])
                    cols.append(group[:, j])
    if rows:
        r, c = np.concatenate(rows), np.concatenate(cols)
        keep = r != c
        r, c = r[keep], c[keep]
    else:
        r = c = np.zeros(0, dtype=np.int64)
    a = csr_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n))
    a.sum_duplicates()
    a.data[:] = 1
    return a
