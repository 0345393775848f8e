"""The fix layer: what the fixers change, authored into a new root layer over a USD input
(``ASSET_DIR/fix.usda``, or ``NAME.fix.usda`` beside a USD file) whose subLayers is the input's root
layer; the input's layers are never edited. Rebuilt continuity maps go to a folder beside it."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from pxr import Sdf, Usd
from suture.pipeline import ingest
from suture.pipeline.core.errors import OutputExists
from suture.pipeline.core.layers import TEXTURES, export_atomic

# root-layer metadata that applies to the stage only from its root layer: copied onto the fix layer
STAGE_METADATA = ("defaultPrim", "metersPerUnit", "upAxis", "timeCodesPerSecond",
                  "framesPerSecond", "startTimeCode", "endTimeCode")  # fmt: skip


def fix_target(path: Path) -> Path:
    """Where the fix layer of an input goes."""
    p = Path(path)
    return p / "fix.usda" if p.is_dir() else p.with_name(f"{p.stem}.fix.usda")


class FixLayer:
    """The fix layer being authored: ``stage`` composes it (its edit target) over the input."""

    def __init__(self, subject, force: bool) -> None:
        self.subject = subject
        self.target = fix_target(subject.path)
        self.maps = self.target.with_name(
            f"{self.target.stem}_{TEXTURES}"
        )  # rebuilt continuity maps
        for p in (self.target, self.maps):
            if p.exists() and not force:
                raise OutputExists(p)
        self.root = Path(subject.file).resolve()
        source = Sdf.Layer.FindOrOpen(str(self.root))
        self.layer = Sdf.Layer.CreateAnonymous(".usda")
        for key in STAGE_METADATA:
            if source.pseudoRoot.HasInfo(key):
                self.set_metadata(key, source.pseudoRoot.GetInfo(key))
        self.layer.subLayerPaths.append(str(self.root))
        self.stage = Usd.Stage.Open(self.layer)
        self.stage.SetEditTarget(Usd.EditTarget(self.layer))

    def set_metadata(self, key: str, value) -> None:
        self.layer.pseudoRoot.SetInfo(key, value)

    def relative(self, path: Path) -> str:
        return "./" + os.path.relpath(Path(path).resolve(), self.target.parent.resolve())

    def rebuild_continuity_maps(self, options: dict) -> None:
        """``seams build`` over the input, in a staging asset folder beside the target; its sidecars
        move to ``self.maps`` and its layer's opinions into the fix layer, asset paths re-rooted."""
        with tempfile.TemporaryDirectory(prefix=".suture-fix-", dir=self.target.parent) as tmp:
            staging = Path(tmp)
            root = Sdf.Layer.CreateNew(str(staging / "asset.usda"))
            root.subLayerPaths.append(str(self.root))
            if self.layer.defaultPrim:
                root.defaultPrim = self.layer.defaultPrim
            root.Save()
            # the staging root names the input's root layer by absolute path: outside its folder,
            # so allowed here (the input's own layers and textures passed the path rules already)
            read = ingest.ReadOptions(allow_external=True, allow_missing=True)
            built = self.subject.tools.build_seams(staging, read=read, **options)
            if self.maps.exists():
                shutil.rmtree(self.maps)
            os.replace(staging / TEXTURES, self.maps)
            textures = {t.name: Path(t.path) for t in self.subject.asset.textures}
            self._copy(Sdf.Layer.FindOrOpen(str(built.layer)), textures)

    def _copy(self, src: Sdf.Layer, textures: dict[str, Path]) -> None:
        """The opinions of ``src`` (seams.usda of the staging folder) into the fix layer."""

        def moved(value: Sdf.AssetPath) -> Sdf.AssetPath:
            name = Path(value.path).name
            there = self.maps / name
            return Sdf.AssetPath(
                self.relative(there if there.exists() else textures.get(name, there))
            )

        def visit(path: Sdf.Path) -> None:
            if not path.IsPrimPath():
                return
            spec = src.GetPrimAtPath(path)
            dst = Sdf.CreatePrimInLayer(self.layer, path)
            if spec.HasInfo("apiSchemas") and not dst.HasInfo("apiSchemas"):
                dst.SetInfo("apiSchemas", spec.GetInfo("apiSchemas"))
            for prop in spec.properties:
                Sdf.CopySpec(src, prop.path, self.layer, prop.path)
                attr = self.layer.GetAttributeAtPath(prop.path)
                if attr is None or not attr.HasDefaultValue():
                    continue
                if attr.typeName == Sdf.ValueTypeNames.Asset:
                    attr.default = moved(attr.default)
                elif attr.typeName == Sdf.ValueTypeNames.AssetArray:
                    attr.default = Sdf.AssetPathArray([moved(v) for v in attr.default])

        src.Traverse(Sdf.Path.absoluteRootPath, visit)

    def save(self) -> Path:
        """Writes the fix layer (its subLayers relative to it)."""
        out = Sdf.Layer.CreateAnonymous(".usda")
        out.TransferContent(self.layer)
        out.subLayerPaths.clear()
        out.subLayerPaths.append(self.relative(self.root))
        export_atomic(out, self.target)
        return self.target
