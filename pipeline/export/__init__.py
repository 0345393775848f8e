"""Writers: the asset model out to glTF/GLB, OBJ and self-contained USD (``save``); the export stage
reads any input and writes it out (``stage.export_file``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from suture.pipeline.core.errors import OptionError, UsageError
from suture.pipeline.core.images import verify_texture
from suture.pipeline.core.model import Asset
from suture.pipeline.export.gltf import write_gltf
from suture.pipeline.export.obj import write_obj

OUTPUT_FORMATS = (".glb", ".gltf", ".usda", ".usdc", ".usdz", ".obj")
COMPRESSIONS = ("draco", "meshopt")


@dataclass(frozen=True)
class WriteOptions:
    """Writer settings shared by every format."""

    force: bool = False  # replace existing outputs
    compress: str | None = None  # glTF geometry: "draco" or "meshopt"
    # glTF: False writes in place, not as one staged set replacing the old atomically (a scratch
    # file no one reads while it is written: validate's exported GLB)
    staged: bool = True

    def __post_init__(self) -> None:
        if self.compress not in (None, *COMPRESSIONS):
            raise OptionError(
                "WriteOptions", "compress", f"must be draco or meshopt, not {self.compress!r}"
            )


def check_format(out: str | Path) -> None:
    """Refuses an output whose extension names no supported format."""
    ext = Path(out).suffix.lower()
    if ext not in OUTPUT_FORMATS:
        raise UsageError(
            f"unsupported output format '{ext or Path(out).name}' (supported: {', '.join(OUTPUT_FORMATS)})",
            out,
        )


def save(asset: Asset, out: str | Path, options: WriteOptions = WriteOptions()) -> list[Path]:
    """Writes ``asset`` to ``out`` (format from its extension); returns the files written."""
    out = Path(out)
    check_format(out)
    ext = out.suffix.lower()
    for tex in asset.textures:  # nothing is copied that does not decode
        verify_texture(tex, asset.source)
    if ext in (".glb", ".gltf"):
        return write_gltf(asset, out, options.force, options.compress, options.staged)
    if options.compress:
        raise UsageError(f"--compress applies to glTF output, not {ext}", out)
    if ext == ".obj":
        return write_obj(asset, out, options.force)
    from suture.pipeline.export.usd import write_usd  # deferred: pxr, for USD output only

    return write_usd(asset, out, options.force)


__all__ = ["OUTPUT_FORMATS", "WriteOptions", "check_format", "save"]
