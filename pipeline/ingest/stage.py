"""The ingest stage: a mesh file into a suture asset folder (``asset.usda`` over ``geom.usdc``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from suture.pipeline import __version__
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.results import Result
from suture.pipeline.ingest import load
from suture.pipeline.ingest.options import ReadOptions


@dataclass(frozen=True)
class IngestOptions:
    read: ReadOptions = ReadOptions()
    force: bool = False  # replace an existing asset folder


@dataclass(frozen=True)
class IngestResult(Result):
    asset: Path  # the root layer written
    meshes: int
    triangles: int
    textures: int
    warnings: tuple[str, ...]


def ingest_file(
    source: Path, out_dir: Path, options: IngestOptions = IngestOptions()
) -> IngestResult:
    """Reads ``source`` and writes it as the asset folder ``out_dir`` (staged, renamed into place)."""
    asset = load(source, options.read)
    root = write_asset_dir(asset, Path(out_dir), __version__, force=options.force)
    return IngestResult(
        asset=root,
        meshes=len(asset.meshes),
        triangles=sum(int(m.triangles.shape[0]) for m in asset.meshes),
        textures=len(asset.textures),
        warnings=tuple(asset.warnings),
    )
