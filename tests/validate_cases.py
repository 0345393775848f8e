"""Small USD files made to break (or pass) one validate rule each."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt

QUAD = (np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), [[0, 1, 2], [0, 2, 3]])


def usd_mesh(
    path: Path,
    points=QUAD[0],
    faces=QUAD[1],
    *,
    normals=None,
    uvs=None,
    extent: bool = True,
    meters: float | None = 1.0,
    up: str | None = "Y",
    default_prim: bool = True,
    texture: str | None = None,
    color_space: bool = True,
    name: str = "M",
) -> Usd.Stage:
    """A stage /Root/<name> holding one mesh (and a textured material when ``texture`` names a
    file), saved to ``path``; the stage is returned for further edits (save again after them)."""
    stage = Usd.Stage.CreateNew(str(path))
    root = UsdGeom.Xform.Define(stage, "/Root")
    if default_prim:
        stage.SetDefaultPrim(root.GetPrim())
    if meters is not None:
        UsdGeom.SetStageMetersPerUnit(stage, meters)
    if up is not None:
        UsdGeom.SetStageUpAxis(stage, up)
    add_mesh(stage, f"/Root/{name}", points, faces, normals=normals, uvs=uvs, extent=extent,
             texture=texture, color_space=color_space)  # fmt: skip
    stage.GetRootLayer().Save()
    return stage


def add_mesh(stage, path, points, faces, *, normals=None, uvs=None, extent=True, texture=None,
             color_space=True) -> UsdGeom.Mesh:  # fmt: skip
    faces = [list(f) for f in faces]
    m = UsdGeom.Mesh.Define(stage, path)
    m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, np.float32)))
    m.CreateFaceVertexCountsAttr([len(f) for f in faces])
    m.CreateFaceVertexIndicesAttr([i for f in faces for i in f])
    m.CreateSubdivisionSchemeAttr("none")
    if extent:
        p = np.asarray(points, float)
        m.CreateExtentAttr([Gf.Vec3f(*p.min(0)), Gf.Vec3f(*p.max(0))])
    api = UsdGeom.PrimvarsAPI(m)
    if normals is not None:
        api.CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, "vertex").Set(
            Vt.Vec3fArray.FromNumpy(np.asarray(normals, np.float32))
        )
    if uvs is not None:
        api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "vertex").Set(
            Vt.Vec2fArray.FromNumpy(np.asarray(uvs, np.float32))
        )
    if texture is not None:
        mat = UsdShade.Material.Define(stage, f"{path}_mat")
        surf = UsdShade.Shader.Define(stage, f"{path}_mat/surface")
        surf.CreateIdAttr("UsdPreviewSurface")
        tex = UsdShade.Shader.Define(stage, f"{path}_mat/tex")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(texture)
        if color_space:
            tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        reader = UsdShade.Shader.Define(stage, f"{path}_mat/st")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result"
        )
        surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
            tex.ConnectableAPI(), "rgb"
        )
        mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)
    return m


def over_layer(asset_dir: Path, name: str, author) -> Path:
    """A new root ``name`` in the asset folder over its asset.usda (the asset's layers untouched),
    with ``author(stage)`` writing into it."""
    root = Sdf.Layer.FindOrOpen(str(asset_dir / "asset.usda"))
    layer = Sdf.Layer.CreateNew(str(asset_dir / name))
    layer.subLayerPaths.append("./asset.usda")
    for key in ("defaultPrim", "metersPerUnit", "upAxis"):
        if root.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, root.pseudoRoot.GetInfo(key))
    stage = Usd.Stage.Open(layer)
    author(stage)
    layer.Save()
    return asset_dir / name


def bound_bar(tmp_path: Path) -> Path:
    """An asset folder holding a finely subdivided bar bound to a rig of two cubes side by side
    (cages A on x in [0, 1], B on [1, 2])."""
    import trimesh
    from suture.pipeline import export
    from suture.pipeline.cages.stage import bind_asset
    from suture.pipeline.core.layers import write_asset_dir
    from suture.pipeline.core.model import Asset, Mesh

    from tests.test_cages_rig import hexa

    bar = trimesh.creation.box(extents=(1.8, 0.8, 0.8)).subdivide().subdivide().subdivide()
    bar.apply_translation([1.0, 0.5, 0.5])
    a = tmp_path / "bar"
    mesh = Mesh("bar", np.asarray(bar.vertices, float), np.asarray(bar.faces, np.int32))
    write_asset_dir(Asset(name="bar", meshes=[mesh]), a, "0.1.0")
    cages = [Mesh(n, *(lambda v, f: (v, f.astype(np.int32)))(*hexa(lo, hi)))
             for n, lo, hi in (("A", (0, 0, 0), (1, 1, 1)), ("B", (1, 0, 0), (2, 1, 1)))]  # fmt: skip
    export.save(Asset(name="rig", meshes=cages), tmp_path / "rig.usda")
    bind_asset(a, tmp_path / "rig.usda")
    return a
