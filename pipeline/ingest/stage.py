"""The ingest stage: a mesh file into a suture asset folder (``asset.usda`` over ``geom.usdc``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from suture.pipeline import __version__
from suture.pipeline.core.errors import OptionError
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.results import Result
from suture.pipeline.ingest import load
from suture.pipeline.ingest.base_color import apply_base_color


@dataclass(frozen=True)
class IngestOptions:
    read: ReadOptions = ReadOptions()
    force: bool = False  # replace an existing asset folder
    base_color: Path | None = None  # texture for meshes without a base-colour texture
    normal_map: Path | None = None  # normal map that goes with base_color

    def __post_init__(self) -> None:
        if self.normal_map is not None and self.base_color is None:
            raise OptionError("IngestOptions", "normal_map", "needs base_color as well")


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
    if options.base_color is not None:
        apply_base_color(asset, options.base_color, options.normal_map)
    root = write_asset_dir(asset, Path(out_dir), __version__, force=options.force)
    return IngestResult(
        asset=root,
        meshes=len(asset.meshes),
        triangles=sum(int(m.triangles.shape[0]) for m in asset.meshes),
        textures=len(asset.textures),
        warnings=tuple(asset.warnings),
    )
