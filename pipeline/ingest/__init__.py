"""Readers: any supported file (or suture asset folder) into the asset model."""

from __future__ import annotations

from pathlib import Path

from suture.pipeline.core.errors import InputError
from suture.pipeline.core.model import Asset

MESH_FORMATS = (".gltf", ".glb", ".obj", ".ply", ".stl", ".off", ".usda", ".usdc", ".usd", ".usdz")


def load(path: str | Path, allow_external: bool = False) -> Asset:
    """Reads ``path`` (a mesh file or an asset folder) into the model."""
    p = Path(path)
    if p.is_dir():
        from suture.pipeline.core.layers import root_layer_path

        p = root_layer_path(p)
    if not p.exists():
        raise InputError("no such file", p)
    ext = p.suffix.lower()
    if ext in (".gltf", ".glb"):
        from suture.pipeline.ingest.gltf import read_gltf

        return read_gltf(p, allow_external)
    if ext == ".obj":
        from suture.pipeline.ingest.obj import read_obj

        return read_obj(p, allow_external)
    if ext == ".ply":
        from suture.pipeline.ingest.ply import read_ply

        return read_ply(p, allow_external)
    if ext in (".stl", ".off"):
        from suture.pipeline.ingest.trimesh_formats import read_trimesh

        return read_trimesh(p, allow_external)
    if ext in (".usda", ".usdc", ".usd", ".usdz"):
        from suture.pipeline.core.usd_read import open_stage, read_stage

        if p.stat().st_size == 0:
            raise InputError("file is empty", p)
        return read_stage(open_stage(p), p)
    raise InputError(
        f"unsupported format '{ext or p.name}' (supported: {', '.join(MESH_FORMATS)})", p
    )
