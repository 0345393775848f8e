"""The cluster stage on an asset folder: reads the composed asset (every time sample),
clusters it and writes ``clusters.usda``."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from suture.pipeline.cluster.channels import CHANNELS, VisibilityChannel
from suture.pipeline.cluster.clustering import ClusterOptions, cluster_scene
from suture.pipeline.cluster.scene import Scene
from suture.pipeline.core.errors import UsageError

LAYER = "clusters.usda"


def make_channels(names: list[str], viewpoints: int, threads: int = 2):
    out = []
    for n in names:
        if n not in CHANNELS:
            raise UsageError(f"unknown channel '{n}' (choose from {', '.join(CHANNELS)})")
        out.append(CHANNELS[n](viewpoints, threads) if n == "visibility" else CHANNELS[n]())
    return out


def load_scene(asset_dir: Path) -> tuple[Scene, object, list[float]]:
    """The asset's scene with one frame per authored time sample of any mesh's points."""
    from pxr import Usd, UsdGeom
    from suture.pipeline.core.layers import root_layer_path
    from suture.pipeline.core.usd_read import open_stage, read_stage

    root = root_layer_path(asset_dir)
    stage = open_stage(root)
    times: set[float] = set()
    for prim in stage.Traverse():
        if prim.IsA(UsdGeom.Mesh):
            times.update(UsdGeom.Mesh(prim).GetPointsAttr().GetTimeSamples())
    codes = sorted(times)
    if codes:
        poses = [read_stage(stage, root, Usd.TimeCode(t)) for t in codes]
        return Scene.from_asset(poses[0], poses[1:]), poses[0], codes
    asset = read_stage(stage, root)
    return Scene.from_asset(asset), asset, []


def cluster_asset(
    asset_dir: Path,
    channels: list[str],
    thresholds: list[float],
    viewpoints: int = 42,
    options: ClusterOptions | None = None,
    force: bool = False,
    progress=None,
) -> dict:
    """Clusters the asset and writes ``clusters.usda``; returns the summary (and the ids)."""
    from pxr import Sdf, UsdGeom, Vt
    from suture.pipeline.core.layers import root_layer_path, write_stage_layer

    chans = make_channels(channels, viewpoints)
    if len(channels) != len(thresholds):
        raise UsageError(f"{len(channels)} channels but {len(thresholds)} thresholds")
    if any(not 0.0 <= t <= 1.0 for t in thresholds):
        raise UsageError("thresholds must lie in [0, 1]")
    root = root_layer_path(asset_dir)
    if (root.parent / LAYER).exists() and not force:
        raise UsageError("already exists (use --force to replace it)", root.parent / LAYER)
    scene, asset, codes = load_scene(root.parent)
    warnings = []
    used, ths = [], []
    for ch, th in zip(chans, thresholds, strict=True):
        why = ch.available(scene)
        if why:
            warnings.append(f"channel {ch.name} skipped: {why}")
            continue
        used.append(ch)
        ths.append(th)
    t0 = time.perf_counter()
    ids = cluster_scene(scene, used, ths, options, progress)
    seconds = time.perf_counter() - t0
    count = int(ids.max()) + 1 if len(ids) else 0

    def author(stage) -> None:
        for i, mesh in enumerate(asset.meshes):
            prim = stage.GetPrimAtPath(mesh.path)
            mine = ids[scene.mesh_of == i]
            pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar(
                "suture:clusterId", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform
            )
            pv.Set(
                Vt.IntArray.FromNumpy(np.ascontiguousarray(_per_face(mesh, mine), dtype=np.int32))
            )
            prim.ApplyAPI("SutureClusterAPI")
            prim.GetAttribute("suture:cluster:channels").Set([c.name for c in used])
            prim.GetAttribute("suture:cluster:thresholds").Set(
                Vt.FloatArray([float(t) for t in ths])
            )
            prim.GetAttribute("suture:cluster:count").Set(count)
            vis = next((c for c in used if isinstance(c, VisibilityChannel)), None)
            prim.GetAttribute("suture:cluster:viewpoints").Set(vis.viewpoints if vis else 0)

    layer = write_stage_layer(root.parent, LAYER, author, force=force)
    return {
        "layer": str(layer),
        "clusters": count,
        "channels": [c.name for c in used],
        "thresholds": ths,
        "keyframes": len(codes) or 1,
        "triangles": scene.count,
        "seconds": round(seconds, 3),
        "meshes": [
            {"mesh": m.path, "clusters": int(len(np.unique(ids[scene.mesh_of == i])))}
            for i, m in enumerate(asset.meshes)
        ],
        "warnings": warnings,
        "_ids": ids,
        "_scene": scene,
    }


def _per_face(mesh, tri_ids: np.ndarray) -> np.ndarray:
    """Cluster id per USD face: the id of the face's first triangle (faces are triangles in suture assets)."""
    faces = getattr(mesh, "source_faces", None)
    if faces is None:
        return tri_ids
    first = np.unique(faces, return_index=True)[1]
    return tri_ids[first]


def existing_ids(asset_dir: Path) -> tuple[Scene, np.ndarray] | None:
    """The scene and per-triangle ids of an already clustered asset, or None."""
    scene, asset, _ = load_scene(asset_dir)
    parts = []
    for m in asset.meshes:
        a = m.attributes.get("clusterId")
        if a is None:
            return None
        parts.append(a.corners().reshape(-1, 3)[:, 0].astype(np.int64))
    return scene, np.concatenate(parts)
