"""Writers: the asset model out to glTF/GLB, OBJ and self-contained USD."""

from __future__ import annotations

from pathlib import Path

from suture.pipeline.core.errors import UsageError
from suture.pipeline.core.model import Asset

OUTPUT_FORMATS = (".glb", ".gltf", ".usda", ".usdc", ".usdz", ".obj")


def save(asset: Asset, out: str | Path, force: bool = False) -> list[Path]:
    """Writes ``asset`` to ``out`` (format from its extension); returns the files written."""
    out = Path(out)
    ext = out.suffix.lower()
    if ext in (".glb", ".gltf"):
        from suture.pipeline.export.gltf import write_gltf

        return write_gltf(asset, out, force)
    if ext == ".obj":
        from suture.pipeline.export.obj import write_obj

        return write_obj(asset, out, force)
    if ext in (".usda", ".usdc", ".usdz"):
        from suture.pipeline.export.usd import write_usd

        return write_usd(asset, out, force)
    raise UsageError(
        f"unsupported output format '{ext or out.name}' (supported: {', '.join(OUTPUT_FORMATS)})",
        out,
    )
