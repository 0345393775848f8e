"""The asset folder: ``asset.usda`` (root) over one layer per stage.

::

    ASSET_DIR/asset.usda   defaultPrim, kind = component, metersPerUnit, upAxis,
                           subLayers = [<later stages first> ..., ./geom.usdc]
    ASSET_DIR/geom.usdc    meshes and materials written by ingest
    ASSET_DIR/textures/    texture files, referenced relative to the layers
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from pxr import Sdf, Tf, Usd
from suture.pipeline.core.errors import InputError, OutputExists
from suture.pipeline.core.model import Asset
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.staging import mkstemp_beside, output_lock, publish, staged_dir
from suture.pipeline.core.usd_paths import checked_layers
from suture.pipeline.core.usd_write import (
    define_root,
    ktx2_name,
    set_stage_metadata,
    write_asset_prims,
)
from suture.pipeline.core.walk import ROOT

GEOM = "geom.usdc"
TEXTURES = "textures"


def root_name(asset: Asset) -> str:
    return Tf.MakeValidIdentifier(asset.name or "Asset")


def write_textures(asset: Asset, folder: Path, prefix: str) -> list[str]:
    """Copies every texture into ``folder`` and returns their layer-relative paths (a texture
    that was missing on ingest keeps the path its file authored)."""
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for tex in asset.textures:
        if tex.missing:
            out.append(tex.path.as_posix())
            continue
        (folder / tex.name).write_bytes(tex.read_bytes())
        if tex.ktx2 is not None:  # the KHR_texture_basisu original, beside its PNG
            (folder / ktx2_name(tex.name)).write_bytes(tex.ktx2)
        out.append(f"{prefix}{tex.name}")
    return out


def write_asset_dir(asset: Asset, out_dir: Path, version: str, force: bool = False) -> Path:
    """Writes the asset folder (staged, renamed into place); returns the root layer path."""
    out_dir = Path(out_dir)
    name = root_name(asset)
    with staged_dir(out_dir, force) as tmp:
        paths = write_textures(asset, tmp / TEXTURES, f"./{TEXTURES}/")
        geom = Usd.Stage.CreateNew(str(tmp / GEOM))
        define_root(geom, name, asset, version)
        write_asset_prims(geom, Sdf.Path(f"/{name}"), asset, paths)
        geom.SetDefaultPrim(geom.GetPrimAtPath(f"/{name}"))
        geom.GetRootLayer().Save()
        root = Usd.Stage.CreateNew(str(tmp / ROOT))
        define_root(root, name, asset, version)
        set_stage_metadata(root, asset, name)
        root.GetRootLayer().subLayerPaths.append(f"./{GEOM}")
        root.GetRootLayer().Save()
    return out_dir / ROOT


def root_layer_path(asset_dir: Path) -> Path:
    """The root layer of an asset folder (or the file itself), checked to exist."""
    p = Path(asset_dir)
    root = p / ROOT if p.is_dir() else p
    if not root.is_file():
        raise InputError(f"not a suture asset (no {ROOT})" if p.is_dir() else "no such file", p)
    return root


def write_stage_layer(
    asset_dir: Path, layer_name: str, author: Callable[[Usd.Stage], None], force: bool = False
) -> Path:
    """Writes a stage's layer of overs beside the root and adds it to the root's subLayers.

    ``author`` receives a stage composed of [new layer, the asset] whose edit
    target is the new layer. The layer is staged and renamed, then the root layer is rewritten
    the same way, both under the asset's ``output_lock``: the root names the old layers or the
    new set at every instant, and concurrent stages on one asset do not lose each other's layer.
    """
    root = root_layer_path(asset_dir)
    target = root.parent / layer_name
    root_layer = Sdf.Layer.FindOrOpen(str(root))
    rel = f"./{layer_name}"
    # the layer is renamed into place before the root names it: one the root does not name is
    # what a killed run left, not part of the asset, and is replaced without ``force``
    named = _names(root_layer, rel)  # "./seams.usda", "seams.usda": the root's spellings of it
    if target.exists() and not force and named:
        raise OutputExists(target)
    # The asset (its root layer's own prims too: a user's asset.usda may hold its meshes) under
    # the new layer, composed without the old version of this layer so the stage sees what is
    # under it.
    new = Sdf.Layer.CreateAnonymous(Path(layer_name).suffix)
    session = Sdf.Layer.CreateAnonymous(".usda")
    session.subLayerPaths = [new.identifier]
    stage = Usd.Stage.Open(root_layer, session)
    if named:
        stage.MuteLayer(root_layer.ComputeAbsolutePath(rel))
    stage.SetEditTarget(Usd.EditTarget(new))
    author(stage)
    hidden = _hidden_by_root(new, root_layer)
    if hidden:
        raise InputError(
            f"the root layer's own opinion on {hidden} is stronger than the {layer_name} this stage "
            "writes, which would not show (keep the asset's prims in a sublayer, as suture ingest "
            "makes it)",
            root,
        )
    with output_lock(root):  # one asset's root layer is rewritten by one run at a time
        export_atomic(new, target)
        add_sublayer(root, rel)
    return target


def _opinion(layer: Sdf.Layer, path: Sdf.Path) -> bool:
    """Whether ``layer`` gives the property at ``path`` a value, samples, connections or targets."""
    spec = layer.GetPropertyAtPath(path)
    if spec is None:
        return False
    if isinstance(spec, Sdf.RelationshipSpec):
        return bool(spec.targetPathList.GetAddedOrExplicitItems())
    return (
        spec.HasDefaultValue()
        or layer.GetNumTimeSamplesForPath(path) > 0
        or bool(spec.connectionPathList.GetAddedOrExplicitItems())
    )


def _schemas_hidden(new: Sdf.Layer, root_layer: Sdf.Layer, path: Sdf.Path) -> bool:
    """Whether the new layer adds API schemas to a prim whose root-layer spec lists its schemas
    explicitly without them (an explicit list op is not added to by weaker layers)."""
    spec, mine = new.GetPrimAtPath(path), root_layer.GetPrimAtPath(path)
    if spec is None or mine is None or not mine.HasInfo("apiSchemas"):
        return False
    ops, theirs = spec.GetInfo("apiSchemas"), mine.GetInfo("apiSchemas")
    added = {*ops.prependedItems, *ops.appendedItems, *ops.addedItems, *ops.explicitItems}
    return theirs.isExplicit and not added <= set(theirs.explicitItems)


def _hidden_by_root(new: Sdf.Layer, root_layer: Sdf.Layer) -> str | None:
    """The first property the new layer sets that the root layer itself sets too (a sublayer's
    opinion is weaker than the root's own), or None."""
    found: list[Sdf.Path] = []

    def visit(path: Sdf.Path) -> None:
        if path.IsPropertyPath():
            if _opinion(new, path) and _opinion(root_layer, path):
                found.append(path)
        elif path.IsPrimPath() and _schemas_hidden(new, root_layer, path):
            found.append(path.AppendProperty("apiSchemas"))

    new.Traverse(Sdf.Path.absoluteRootPath, visit)
    return str(min(found)) if found else None


def open_without(
    asset_dir: Path, excluded: list[str], read: ReadOptions = ReadOptions()
) -> Usd.Stage:
    """The asset composed without some of its stage layers (e.g. the rest pose, without
    deform.usdc); its layers checked by the path rules first, as ``usd_read.open_stage`` does."""
    root = root_layer_path(asset_dir)
    layers = checked_layers(root, read.allow_external, read.allow_missing, None)  # noqa: F841 (kept open)
    root_layer = Sdf.Layer.FindOrOpen(str(root))
    # the root's own prims too (a user's asset.usda may hold them)
    stage = Usd.Stage.Open(root_layer)
    for name in excluded:
        if _names(root_layer, f"./{name}"):
            stage.MuteLayer(root_layer.ComputeAbsolutePath(f"./{name}"))
    return stage


def _names(root_layer: Sdf.Layer, rel: str) -> list[str]:
    """The root's subLayers entries that name the file ``rel`` does, however spelled."""
    want = os.path.normpath(root_layer.ComputeAbsolutePath(rel))
    return [
        p for p in root_layer.subLayerPaths
        if os.path.normpath(root_layer.ComputeAbsolutePath(p)) == want
    ]  # fmt: skip


def export_atomic(layer: Sdf.Layer, target: Path) -> None:
    """Exports ``layer`` to a temporary file beside ``target``, then renames it into place."""
    fd, tmp = mkstemp_beside(target, target.suffix)
    os.close(fd)
    try:
        layer.Export(tmp)
        publish(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def add_sublayer(root: Path, rel: str) -> None:
    """Puts ``rel`` first (strongest) in the root layer's subLayers, rewriting it atomically."""
    layer = Sdf.Layer.FindOrOpen(str(root))
    layer.Reload(force=True)  # as another run may have left it (the cache holds an older read)
    same = set(_names(layer, rel))  # every spelling of it goes: it is named once, first
    subs = [p for p in layer.subLayerPaths if p not in same]
    layer.subLayerPaths.clear()
    for p in [rel, *subs]:
        layer.subLayerPaths.append(p)
    export_atomic(layer, root)
    layer.Reload(force=True)
