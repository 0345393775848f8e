"""The cluster stage on an asset folder: reads the composed asset (every time sample), clusters it and
writes ``clusters.usda``; optionally a picture of the clusters."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, Vt
from suture.pipeline.cluster.channels import CHANNELS, Channel, VisibilityChannel
from suture.pipeline.cluster.clustering import Tuning, cluster_scene
from suture.pipeline.cluster.preview import render_clusters
from suture.pipeline.cluster.scene import Scene
from suture.pipeline.core.errors import InputError, OptionError, OutputExists
from suture.pipeline.core.images import write_image
from suture.pipeline.core.layers import root_layer_path, write_stage_layer
from suture.pipeline.core.model import Asset
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.results import INTERNAL, Result
from suture.pipeline.core.staging import check_writable
from suture.pipeline.core.usd_instances import mesh_prims
from suture.pipeline.core.usd_read import open_stage, read_stage

LAYER = "clusters.usda"


@dataclass(frozen=True)
class ClusterOptions:
    channels: tuple[str, ...] = ("visibility", "orientation", "stretch")  # applied in sequence
    thresholds: tuple[float, ...] = (0.5, 0.3, 0.1)  # one Jensen-Shannon threshold per channel
    viewpoints: int = 42  # of the visibility channel
    tuning: Tuning = Tuning()
    preview: Path | None = None  # also write a PNG picture of the clusters
    force: bool = False
    read: ReadOptions = ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        unknown = [n for n in self.channels if n not in CHANNELS]
        if unknown:
            raise OptionError(
                "ClusterOptions",
                "channels",
                f"has unknown channel '{unknown[0]}' (choose from {', '.join(CHANNELS)})",
            )
        if len(self.channels) != len(self.thresholds):
            raise OptionError(
                "ClusterOptions",
                "thresholds",
                f"gives {len(self.thresholds)} values for {len(self.channels)} channels",
            )
        if any(not 0.0 <= t <= 1.0 for t in self.thresholds):
            raise OptionError("ClusterOptions", "thresholds", "must lie in [0, 1]")
        if not 4 <= self.viewpoints <= 1024:
            raise OptionError(
                "ClusterOptions", "viewpoints", f"must be 4..1024, not {self.viewpoints}"
            )


@dataclass(frozen=True)
class MeshClusters:
    mesh: str
    clusters: int


@dataclass(frozen=True)
class ClusterResult(Result):
    layer: Path
    clusters: int  # ids are 0..clusters-1
    channels: tuple[str, ...]  # applied, in order (skipped ones are in warnings)
    thresholds: tuple[float, ...]
    keyframes: int
    triangles: int
    seconds: float
    meshes: tuple[MeshClusters, ...]
    warnings: tuple[str, ...]
    preview: Path | None
    ids: np.ndarray = field(metadata=INTERNAL, compare=False)  # per triangle of ``scene``
    scene: Scene = field(metadata=INTERNAL, compare=False)


def make_channels(names: tuple[str, ...], viewpoints: int, threads: int = 2) -> list[Channel]:
    return [CHANNELS[n](viewpoints, threads) if n == "visibility" else CHANNELS[n]() for n in names]


def load_scene(
    asset_dir: Path, read: ReadOptions = ReadOptions()
) -> tuple[Scene, Asset, list[float]]:
    """The asset's scene with one frame per authored time sample of any mesh's points."""
    root = root_layer_path(asset_dir)
    warnings: list[str] = []
    stage = open_stage(root, None, read, warnings)
    times: set[float] = set()
    for prim, _ in mesh_prims(stage):
        times.update(UsdGeom.Mesh(prim).GetPointsAttr().GetTimeSamples())
    codes = sorted(times)
    poses = [read_stage(stage, root, Usd.TimeCode(t), read) for t in codes] or [
        read_stage(stage, root, None, read)
    ]
    poses[0].warnings[:0] = warnings
    if not poses[0].meshes:  # points and lines only: nothing to cluster
        raise InputError("no triangle meshes to cluster (points and lines are not)", root)
    return Scene.from_asset(poses[0], poses[1:]), poses[0], codes


def cluster_asset(
    asset_dir: Path,
    options: ClusterOptions = ClusterOptions(),
    progress: Callable[[int, int, str], None] | None = None,
) -> ClusterResult:
    """Clusters the asset and writes ``clusters.usda`` (and the preview picture)."""
    root = root_layer_path(asset_dir)
    if (root.parent / LAYER).exists() and not options.force:
        raise OutputExists(root.parent / LAYER)
    if options.preview is not None:
        check_writable(options.preview, options.force)
    scene, asset, codes = load_scene(root.parent, options.read)
    warnings, used, ths = list(asset.warnings), [], []
    for ch, th in zip(
        make_channels(options.channels, options.viewpoints), options.thresholds, strict=True
    ):
        why = ch.available(scene)
        if why:
            warnings.append(f"channel {ch.name} skipped: {why}")
            continue
        used.append(ch)
        ths.append(th)
    t0 = time.perf_counter()
    ids = cluster_scene(scene, used, ths, options.tuning, progress)
    seconds = time.perf_counter() - t0
    count = int(ids.max()) + 1 if len(ids) else 0
    layer = write_stage_layer(
        root.parent,
        LAYER,
        lambda st: _author(st, asset, scene, ids, used, ths, count),
        force=options.force,
    )
    if options.preview is not None:
        write_preview(scene, ids, options.preview)
    return ClusterResult(
        layer=layer, clusters=count, channels=tuple(c.name for c in used), thresholds=tuple(ths),
        keyframes=len(codes) or 1, triangles=scene.count, seconds=round(seconds, 3),
        meshes=tuple(
            MeshClusters(m.path, int(len(np.unique(ids[scene.mesh_of == i])))) for i, m in enumerate(asset.meshes)
        ),
        warnings=tuple(warnings), preview=options.preview, ids=ids, scene=scene,
    )  # fmt: skip


def _author(
    stage, asset: Asset, scene: Scene, ids: np.ndarray, used: list, ths: list, count: int
) -> None:
    vis = next((c for c in used if isinstance(c, VisibilityChannel)), None)
    for i, mesh in enumerate(asset.meshes):
        prim = stage.GetPrimAtPath(mesh.path)
        mine = ids[scene.mesh_of == i]
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
            "suture:clusterId", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform
        )
        faces = len(UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get() or [])
        per_face = _per_face(mesh, mine, faces)
        pv.Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(per_face, dtype=np.int32)))
        prim.ApplyAPI("SutureClusterAPI")
        prim.GetAttribute("suture:cluster:channels").Set([c.name for c in used])
        prim.GetAttribute("suture:cluster:thresholds").Set(Vt.FloatArray([float(t) for t in ths]))
        prim.GetAttribute("suture:cluster:count").Set(count)
        prim.GetAttribute("suture:cluster:viewpoints").Set(vis.viewpoints if vis else 0)


def _per_face(mesh, tri_ids: np.ndarray, faces: int) -> np.ndarray:
    """Cluster id per USD face (``faces`` of them): the id of the face's first triangle (a face
    of fewer than three corners, which has none, gets 0). Faces are the triangles in suture's own
    assets; a USD input's polygons are told by ``Mesh.source_faces``."""
    source = getattr(mesh, "source_faces", None)
    if source is None:
        return tri_ids
    out = np.zeros(faces, dtype=np.int64)
    face, first = np.unique(source, return_index=True)
    out[face] = tri_ids[first]
    return out


def write_preview(scene: Scene, ids: np.ndarray, out: Path) -> None:
    """The clusters' picture as a PNG."""
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    write_image(out, render_clusters(scene, ids))


def existing_ids(
    asset_dir: Path, read: ReadOptions = ReadOptions()
) -> tuple[Scene, np.ndarray] | None:
    """The scene and per-triangle ids of an already clustered asset, or None."""
    scene, asset, _ = load_scene(asset_dir, read)
    parts = []
    for m in asset.meshes:
        a = m.attributes.get("clusterId")
        if a is None:
            return None
        parts.append(a.corners().reshape(-1, 3)[:, 0].astype(np.int64))
    return scene, np.concatenate(parts)


def preview_clusters(
    asset_dir: Path, out: Path, force: bool = False, read: ReadOptions = ReadOptions()
) -> bool:
    """Draws an already clustered asset's clusters to ``out``; False when the asset has no ids."""
    check_writable(out, force)
    found = existing_ids(asset_dir, read)
    if found is None:
        return False
    write_preview(*found, out)
    return True
