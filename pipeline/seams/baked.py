"""The bake layer (``seams bake`` without ``-o``): ``bake.usda`` rebinds materials to the baked
textures, each texture attribute recording the artist's file it was baked from
(``customData.suture.bakedFrom``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from pxr import Sdf
from suture.pipeline.core.layers import TEXTURES
from suture.pipeline.core.model import Asset, Texture

BAKE_LAYER = "bake.usda"


def unbaked(asset: Asset, root: Path) -> Asset:
    """The asset with the textures a previous bake.usda rebound read from the artist's files again."""
    layer = root.parent / BAKE_LAYER
    if not layer.is_file():
        return asset
    spec = Sdf.Layer.FindOrOpen(str(layer))
    back: dict[str, str] = {}

    def visit(path: Sdf.Path) -> None:
        if path.IsPropertyPath():
            attr = spec.GetAttributeAtPath(path)
            src = attr.customData.get("suture", {}).get("bakedFrom") if attr else None
            if src and attr.default is not None:
                back[Path(attr.default.path).name] = Path(src).name

    spec.Traverse(Sdf.Path.absoluteRootPath, visit)
    folder = root.parent / TEXTURES
    textures = [
        Texture(path=folder / back[t.name], name=back[t.name])
        if t.name in back and (folder / back[t.name]).is_file()
        else t
        for t in asset.textures
    ]
    return dataclasses.replace(asset, textures=textures)
