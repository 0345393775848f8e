"""Inspect: the figures a TD or CI job asks of an asset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.images import texture_size
from suture.pipeline.core.model import Asset
from suture.pipeline.core.topology import chart_ids, degenerate_count, edge_stats, seam_mask


def _bounds(points: np.ndarray) -> dict:
    if len(points) == 0:
        return {"min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}
    return {"min": [float(x) for x in points.min(0)], "max": [float(x) for x in points.max(0)]}


def layers_of(path: Path) -> list[dict]:
    """The root layer's subLayers (strongest first) and whether each file exists."""
    from pxr import Sdf

    layer = Sdf.Layer.FindOrOpen(str(path))
    if layer is None:
        return []
    return [{"layer": p, "exists": (path.parent / p).is_file()} for p in layer.subLayerPaths]


def inspect_asset(asset: Asset, root: Path | None = None) -> dict:
    """Totals and per-mesh figures (world-space bounds)."""
    meshes = []
    world_pts = []
    for m in asset.meshes:
        e = edge_stats(m.triangles)
        uv_info = {}
        seams = charts = 0
        for name, uv in sorted(m.uv_sets.items()):
            c, _ = chart_ids(m, uv)
            s = int(np.count_nonzero(seam_mask(m, uv)[2]))
            uv_info[name] = {"charts": c, "seam_edges": s}
            if name == "st" or not seams:
                seams, charts = s, c
        w = asset.world_matrix(m.node) if m.node >= 0 else np.eye(4)
        pts = (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3]
        world_pts.append(pts)
        meshes.append(
            {
                "name": m.name,
                "path": m.path,
                "triangles": int(m.triangles.shape[0]),
                "vertices": int(len(m.points)),
                "uv_sets": sorted(m.uv_sets),
                "uv_charts": charts,
                "seam_edges": seams,
                "uv": uv_info,
                "normals": m.normals is not None,
                "colors": m.colors is not None,
                "material": asset.materials[m.material].name if m.material >= 0 else None,
                "degenerate_triangles": degenerate_count(m.points, m.triangles),
                "boundary_edges": e["boundary_edges"],
                "nonmanifold_edges": e["nonmanifold_edges"],
                "bounds": _bounds(pts),
            }
        )
    textures = []
    for t in asset.textures:
        size = texture_size(t)
        textures.append(
            {
                "name": t.name,
                "width": size[0] if size else None,
                "height": size[1] if size else None,
            }
        )
    total = {
        k: int(sum(m[k] for m in meshes))
        for k in (
            "triangles",
            "vertices",
            "uv_charts",
            "seam_edges",
            "degenerate_triangles",
            "boundary_edges",
            "nonmanifold_edges",
        )
    }
    return {
        "source": str(asset.source) if asset.source else None,
        "meshes_count": len(meshes),
        **total,
        "uv_sets": sorted({s for m in asset.meshes for s in m.uv_sets}),
        "materials": [m.name for m in asset.materials],
        "textures": textures,
        "layers": layers_of(root) if root is not None and root.suffix == ".usda" else [],
        "meters_per_unit": asset.meters_per_unit,
        "up_axis": asset.up_axis,
        "bounds": _bounds(np.concatenate(world_pts)) if world_pts else _bounds(np.zeros((0, 3))),
        "warnings": list(asset.warnings),
        "meshes": meshes,
    }
