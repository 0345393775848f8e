"""Inspect: the figures a TD or CI job asks of an asset."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from suture.pipeline import ingest
from suture.pipeline.core.images import texture_size
from suture.pipeline.core.model import Asset
from suture.pipeline.core.results import Result
from suture.pipeline.core.topology import chart_ids, degenerate_count, edge_stats, seam_mask

TOTALS = (
    "triangles",
    "vertices",
    "uv_charts",
    "seam_edges",
    "degenerate_triangles",
    "boundary_edges",
    "nonmanifold_edges",
)


@dataclass(frozen=True)
class InspectOptions:
    read: ingest.ReadOptions = ingest.ReadOptions()


@dataclass(frozen=True)
class Bounds:
    min: tuple[float, float, float]
    max: tuple[float, float, float]

    @classmethod
    def of(cls, points: np.ndarray) -> Bounds:
        if len(points) == 0:
            return cls((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        return cls(tuple(float(x) for x in points.min(0)), tuple(float(x) for x in points.max(0)))


@dataclass(frozen=True)
class SubsetInfo:
    name: str
    triangles: int
    material: str | None


@dataclass(frozen=True)
class MeshInfo:
    name: str
    path: str
    triangles: int
    vertices: int
    uv_sets: tuple[str, ...]
    uv_charts: int  # of the st set (else the first)
    seam_edges: int
    uv: dict  # {uv set: {"charts": n, "seam_edges": n}}
    normals: bool
    colors: bool
    material: str | None
    degenerate_triangles: int
    boundary_edges: int
    nonmanifold_edges: int
    bounds: Bounds  # world space
    subsets: tuple[SubsetInfo, ...] = ()  # triangles drawn with other materials


@dataclass(frozen=True)
class TextureInfo:
    name: str
    width: int | None  # None when the header cannot be read
    height: int | None


@dataclass(frozen=True)
class LayerInfo:
    layer: str  # as the root layer lists it
    exists: bool


@dataclass(frozen=True)
class SkinInfo:
    name: str
    joints: int
    path: str  # the UsdSkel Skeleton, when read from USD


@dataclass(frozen=True)
class ClipInfo:
    name: str
    start: float  # seconds
    end: float
    channels: int
    keys: int


@dataclass(frozen=True)
class SceneInfo:
    """What an asset carries beyond static triangles."""

    skins: tuple[SkinInfo, ...]
    animations: tuple[ClipInfo, ...]
    blend_shapes: int  # morph targets over all meshes
    prototypes: int  # meshes shown by several nodes
    instances: int  # placements of those meshes, the first included
    point_instancers: int
    instancer_rows: int
    cameras: tuple[str, ...]  # "name (perspective)"
    lights: tuple[str, ...]  # "name (spot)"
    curves: tuple[str, ...]  # "name (line strip, 5 points)": glTF point and line primitives


CURVE_KINDS = {0: "points", 1: "lines", 2: "line loop", 3: "line strip"}


def scene_info(asset: Asset) -> SceneInfo:
    shared = [m for m in asset.meshes if m.instances]
    return SceneInfo(
        skins=tuple(SkinInfo(s.name, len(s.joints), s.path) for s in asset.skins),
        animations=tuple(
            ClipInfo(
                a.name,
                *a.time_range(),
                len(a.channels),
                sum(len(c.times) for c in a.channels),
            )
            for a in asset.animations
        ),
        blend_shapes=sum(len(m.morph_targets) for m in asset.meshes),
        prototypes=len(shared),
        instances=sum(1 + len(m.instances) for m in shared),
        point_instancers=len(asset.instancers),
        instancer_rows=sum(len(i.translations) for i in asset.instancers),
        cameras=tuple(f"{c.name} ({c.type})" for c in asset.cameras),
        lights=tuple(f"{lt.name} ({lt.type})" for lt in asset.lights),
        curves=tuple(
            f"{c.name} ({CURVE_KINDS[c.mode]}, {len(c.points)} points)" for c in asset.curves
        ),
    )


@dataclass(frozen=True)
class InspectResult(Result):
    source: str | None
    meshes_count: int
    triangles: int
    vertices: int
    uv_charts: int
    seam_edges: int
    degenerate_triangles: int
    boundary_edges: int
    nonmanifold_edges: int
    uv_sets: tuple[str, ...]
    materials: tuple[str, ...]
    textures: tuple[TextureInfo, ...]
    layers: tuple[LayerInfo, ...]  # the root layer's subLayers, strongest first
    meters_per_unit: float
    up_axis: str
    bounds: Bounds
    warnings: tuple[str, ...]
    meshes: tuple[MeshInfo, ...]
    scene: SceneInfo


def layers_of(root: Path) -> tuple[LayerInfo, ...]:
    """The root layer's subLayers (strongest first) and whether each file exists."""
    from pxr import Sdf  # deferred: a mesh file has no layers, and its inspection no pxr

    layer = Sdf.Layer.FindOrOpen(str(root))
    if layer is None:
        return ()
    return tuple(LayerInfo(p, (root.parent / p).is_file()) for p in layer.subLayerPaths)


def mesh_info(asset: Asset, index: int) -> tuple[MeshInfo, np.ndarray]:
    """One mesh's figures and its world-space points (of every placement: instances included)."""
    m = asset.meshes[index]
    e = edge_stats(m.triangles)
    uv_info = {}
    seams = charts = 0
    for name, uv in sorted(m.uv_sets.items()):
        c, _ = chart_ids(m, uv)
        s = int(np.count_nonzero(seam_mask(m, uv)[2]))
        uv_info[name] = {"charts": c, "seam_edges": s}
        if name == "st" or not seams:
            seams, charts = s, c
    local = np.c_[m.points, np.ones(len(m.points))]
    pts = np.concatenate([(local @ w)[:, :3] for w in asset.placements(index)])
    info = MeshInfo(
        name=m.name,
        path=m.path,
        triangles=int(m.triangles.shape[0]),
        vertices=int(len(m.points)),
        uv_sets=tuple(sorted(m.uv_sets)),
        uv_charts=charts,
        seam_edges=seams,
        uv=uv_info,
        normals=m.normals is not None,
        colors=m.colors is not None,
        material=asset.materials[m.material].name if m.material >= 0 else None,
        degenerate_triangles=degenerate_count(m.points, m.triangles),
        boundary_edges=e["boundary_edges"],
        nonmanifold_edges=e["nonmanifold_edges"],
        bounds=Bounds.of(pts),
        subsets=tuple(
            SubsetInfo(
                k.name,
                int(len(k.triangles)),
                asset.materials[k.material].name if k.material >= 0 else None,
            )
            for k in m.subsets
        ),
    )
    return info, pts


def inspect_asset(asset: Asset, root: Path | None = None) -> InspectResult:
    """Totals and per-mesh figures (world-space bounds) of a read asset; ``root``: its root layer,
    whose subLayers are listed."""
    meshes, world = (
        zip(*(mesh_info(asset, i) for i in range(len(asset.meshes))), strict=True)
        if asset.meshes
        else ((), ())
    )
    textures = []
    for t in asset.textures:
        size = texture_size(t)
        textures.append(TextureInfo(t.name, size[0] if size else None, size[1] if size else None))
    totals = {k: int(sum(getattr(m, k) for m in meshes)) for k in TOTALS}
    return InspectResult(
        source=str(asset.source) if asset.source else None,
        meshes_count=len(meshes),
        **totals,
        uv_sets=tuple(sorted({s for m in asset.meshes for s in m.uv_sets})),
        materials=tuple(m.name for m in asset.materials),
        textures=tuple(textures),
        layers=layers_of(root) if root is not None and root.suffix == ".usda" else (),
        meters_per_unit=asset.meters_per_unit,
        up_axis=asset.up_axis,
        bounds=Bounds.of(np.concatenate(world) if world else np.zeros((0, 3))),
        warnings=tuple(asset.warnings),
        meshes=tuple(meshes),
        scene=scene_info(asset),
    )


def inspect_file(path: Path, options: InspectOptions = InspectOptions()) -> InspectResult:
    """``inspect_asset`` of a mesh file or an asset folder."""
    p = Path(path)
    root = p
    if p.is_dir():
        from suture.pipeline.core.layers import root_layer_path  # deferred: pxr, for folders only

        root = root_layer_path(p)
    return inspect_asset(ingest.load(p, options.read), root)


__all__ = ["InspectOptions", "InspectResult", "inspect_asset", "inspect_file"]
