"""Readers: any supported file (or suture asset folder) into the asset model (``load``); the ingest
stage writes one into an asset folder (``stage.ingest_file``)."""

from __future__ import annotations

from pathlib import Path

from suture.pipeline.core.diagnostics import captured
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import MESH_FORMATS, USD_FORMATS
from suture.pipeline.core.held import held_read
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.ingest.gltf import read_gltf
from suture.pipeline.ingest.gltf_json import read_document
from suture.pipeline.ingest.obj import read_obj
from suture.pipeline.ingest.ply import read_ply
from suture.pipeline.ingest.trimesh_formats import read_trimesh


def load(path: str | Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads ``path`` (a mesh file or an asset folder) into the model, within ``core.limits``."""
    asset = _read(Path(path), options)
    current().check_triangles(sum(int(m.triangles.shape[0]) for m in asset.meshes), asset.source)
    return asset


def _read(p: Path, options: ReadOptions) -> Asset:
    if p.is_dir():
        from suture.pipeline.core.layers import root_layer_path  # deferred: pxr, for USD only

        p = root_layer_path(p)
    if not p.exists():
        raise InputError("no such file", p)
    ext = p.suffix.lower()
    if ext in (".gltf", ".glb"):
        return read_gltf(p, options)
    if ext == ".obj":
        return read_obj(p, options)
    if ext == ".ply":
        return read_ply(p, options)
    if ext in (".stl", ".off"):
        return read_trimesh(p, options)
    if ext in USD_FORMATS:
        if p.stat().st_size == 0:
            raise InputError("file is empty", p)
        from suture.pipeline.core.layers import ROOT

        if p.name == ROOT and not options.allow_external:  # an asset folder, all of it inside
            # inside a build task, the model an earlier stage read of the same layers
            return held_read(p, (options, current()), lambda: _read_usd(p, options))
        return _read_usd(p, options)
    raise InputError(
        f"unsupported format '{ext or p.name}' (supported: {', '.join(MESH_FORMATS)})", p
    )


def _read_usd(p: Path, options: ReadOptions) -> Asset:
    """A USD file into the model, USD's warnings among the asset's."""
    # deferred: pxr and the USD reader, imported only for a USD input (a mesh file reads without them)
    from suture.pipeline.core.usd_read import open_stage, read_stage

    warnings: list[str] = []
    with captured() as diagnostics:  # USD's warnings become the asset's, not stderr lines
        stage = open_stage(p, None, options, warnings)
        asset = read_stage(stage, p, None, options)
    asset.warnings[:0] = warnings
    asset.warnings.extend(d.warning for d in diagnostics)
    return asset


__all__ = ["MESH_FORMATS", "USD_FORMATS", "ReadOptions", "load", "read_document"]
