"""xatlas multi-chart atlases, charts un-mirrored where they can be (thesis 3.7), and their stretch."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from suture.pipeline import seams
from suture.pipeline.core.model import Indexed, Mesh
from suture.pipeline.core.topology import chart_ids
from suture.pipeline.unwrap import xatlas_run


@dataclass
class AtlasStats:
    """What ``unwrap_mesh`` produced for one mesh."""

    charts: int
    utilization: float
    l2_stretch: float
    max_stretch: float
    atlas_width: int
    atlas_height: int


def unwrap_mesh(
    mesh: Mesh,
    resolution: int = 1024,
    padding: int = 4,
    beat: Callable[[float], None] | None = None,
) -> tuple[Indexed, AtlasStats]:
    """A multi-chart atlas for ``mesh`` (st convention, 0..1) and its statistics. With ``beat``, a
    mesh of ``xatlas_run.APART`` triangles or more is unwrapped in a child process while
    ``beat(seconds)`` is called every half second (xatlas itself reports nothing)."""
    if beat is not None and len(mesh.triangles) >= xatlas_run.APART:
        got = xatlas_run.generate_apart(mesh.points, mesh.triangles, resolution, padding, beat)
    else:
        got = xatlas_run.generate(mesh.points, mesh.triangles, resolution, padding)
    vmapping, indices, uvs = got["vmapping"], got["indices"], got["uvs"]
    if not np.array_equal(vmapping[indices], mesh.triangles):
        # the corner mapping relies on face order: a bug, not bad input
        raise RuntimeError("xatlas reordered faces")
    uv = unmirror(mesh, Indexed(uvs.astype(np.float64), indices.reshape(-1).astype(np.int32)))
    l2, mx = stretch(mesh, uv)
    stats = AtlasStats(got["charts"], got["utilization"], l2, mx, got["width"], got["height"])
    return uv, stats


def unmirror(mesh: Mesh, uv: Indexed) -> Indexed:
    """Mirrors, inside its own bounding box, every chart whose UV winding is opposite to the mesh's
    (xatlas packs some charts mirrored), so seams pair by rotation and scale alone (thesis 3.7).
    A chart whose mirrored footprint would overlap another chart (flipping u, then v) stays mirrored:
    overlapping charts would share texels, and seams to a mirrored twin are handled by reflection."""
    _, labels = chart_ids(mesh, uv)
    t = uv.corners().reshape(-1, 3, 2)
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    chart_area = np.bincount(labels, weights=area)
    values = uv.values.copy()
    idx = uv.indices.reshape(-1, 3)
    texel = 1e-4
    for c in np.nonzero(chart_area < 0)[0]:
        v = np.unique(idx[labels == c])
        for axis in (0, 1):
            trial = values.copy()
            lo, hi = trial[v, axis].min(), trial[v, axis].max()
            trial[v, axis] = lo + hi - trial[v, axis]
            corners = trial[uv.indices]
            if not any(c in pair for pair in seams.overlapping_charts(corners, labels, texel)):
                values = trial
                break
    return Indexed(values, uv.indices)


def stretch(mesh: Mesh, uv: Indexed) -> tuple[float, float]:
    """Sander et al.'s L2 texture stretch over the mesh (1 is isometric) and the worst triangle's."""
    p = mesh.points[mesh.triangles].astype(np.float64)
    s = uv.corners().reshape(-1, 3, 2)
    q1, q2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = s[:, 1] - s[:, 0], s[:, 2] - s[:, 0]
    a2 = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    a3 = 0.5 * np.linalg.norm(np.cross(q1, q2), axis=1)
    ok = (np.abs(a2) > 0) & (a3 > 0)
    a2, a3, q1, q2, d1, d2 = a2[ok], a3[ok], q1[ok], q2[ok], d1[ok], d2[ok]
    if not len(a2):
        return float("nan"), float("nan")
    ss = (q1 * d2[:, 1:2] - q2 * d1[:, 1:2]) / a2[:, None]
    st = (-q1 * d2[:, 0:1] + q2 * d1[:, 0:1]) / a2[:, None]
    per = np.sqrt(0.5 * ((ss * ss).sum(1) + (st * st).sum(1)))
    norm = np.sqrt(np.abs(a2).sum() / 2 / a3.sum())
    l2 = np.sqrt((a3 * per * per).sum() / a3.sum()) * norm
    return float(l2), float(per.max() * norm)
