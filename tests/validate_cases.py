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


HEAD = '#usda 1.0\n(\n defaultPrim = "Root"\n metersPerUnit = 1\n upAxis = "Y"{sub}\n)\n'
QUAD_MESH = (
    " point3f[] points = [(0,0,0),(1,0,0),(1,1,0),(0,1,0)]\n int[] faceVertexCounts = [3, 3]\n"
    " int[] faceVertexIndices = [0,1,2, 0,2,3]\n float3[] extent = [(0,0,0),(1,1,0)]\n"
)
BOUND = '(prepend apiSchemas = ["MaterialBindingAPI"])'


def _mesh(name: str, body: str = "", api: str = "") -> str:
    return f'def Mesh "{name}" {api} {{\n{QUAD_MESH}{body}}}\n'


def _subset(family: str | None, bound: bool = True) -> str:
    name = f' uniform token familyName = "{family}"\n' if family else ""
    rel = " rel material:binding = </Root/Mat>\n" if bound else ""
    return f'def GeomSubset "a" {BOUND if bound else ""} {{\n uniform token elementType = "face"\n{name} int[] indices = [0]\n{rel}}}\n'


# rule -> (the body of /Root in a layer otherwise clean, the code it must report)
USD_CASES = {
    "usd/geom/subset-families": (_mesh("M", ' uniform token subsetFamily:fam:familyType = "partition"\n' + _subset("fam", False)), "InvalidSubsetFamily"),
    "usd/lux/encapsulation-rules-validator": ('def Shader "S" {\n def SphereLight "L" {\n }\n}\n', "LightUnderConnectable"),
    "usd/media/authorship-inputs-paired": ('def Xform "X" (prepend apiSchemas = ["AuthorshipAPI:step"]) {\n uniform string[] authorship:step:inputs = ["prompt"]\n}\n', "UnpairedAuthorshipInputs"),
    "usd/media/shadowed-or-duplicate-authorship": ('over "X" (apiSchemas = ["MaterialBindingAPI"]) {\n}\n', "ShadowedAuthorshipApplication"),
    "usd/physics/articulation-checker": ('def Xform "A" (prepend apiSchemas = ["PhysicsArticulationRootAPI"]) {\n def Xform "B" (prepend apiSchemas = ["PhysicsArticulationRootAPI"]) {\n }\n}\n', "NestedArticulation"),
    "usd/physics/collider-checker": ('def Sphere "C" (prepend apiSchemas = ["PhysicsCollisionAPI"]) {\n double3 xformOp:scale = (1, 2, 1)\n uniform token[] xformOpOrder = ["xformOp:scale"]\n}\n', "ColliderNonUniformScale"),
    "usd/physics/physics-joint-checker": ('def PhysicsJoint "J" {\n rel physics:body0 = </Root/Nothing>\n}\n', "JointInvalidPrimRel"),
    "usd/physics/rigid-body-checker": ('def Scope "B" (prepend apiSchemas = ["PhysicsRigidBodyAPI"]) {\n}\n', "RigidBodyNonXformable"),
    "usd/shade/encapsulation-material-validator": ('def Material "Mat" {\n' + _mesh("Inside") + "}\n", "InvalidImageableInMaterial"),
    "usd/shade/encapsulation-rules-validator": ('def Shader "S" {\n def Shader "T" {\n }\n}\n', "ConnectableInNonContainer"),
    "usd/shade/material-binding-collection-validator": ('def Material "Mat" {\n}\n' + _mesh("M", " rel material:binding:collection:c = [</Root/Mat>]\n", BOUND), "InvalidMaterialCollection"),
    "usd/shade/normal-map-texture-validator": (
        'def Material "Mat" {\n token outputs:surface.connect = </Root/Mat/S.outputs:surface>\n'
        ' def Shader "S" {\n  uniform token info:id = "UsdPreviewSurface"\n'
        "  normal3f inputs:normal.connect = </Root/Mat/T.outputs:rgb>\n  token outputs:surface\n }\n"
        ' def Shader "T" {\n  uniform token info:id = "UsdUVTexture"\n  asset inputs:file = @./n.png@\n'
        '  token inputs:sourceColorSpace = "raw"\n  float3 outputs:rgb\n }\n}\n',
        "NonCompliantBiasAndScale",
    ),
    "usd/shade/shader-sdr-compliance": ('def Shader "R" {\n uniform token info:id = "UsdPrimvarReader_float2"\n token inputs:varname = "st"\n}\n', "MismatchedPropertyType"),
    "usd/shade/subset-material-bind-family-name": ('def Material "Mat" {\n}\n' + _mesh("M", _subset(None), BOUND), "MissingFamilyNameOnGeomSubset"),
    "usd/shade/subsets-material-bind-family": ('def Material "Mat" {\n}\n' + _mesh("M", ' uniform token subsetFamily:materialBind:familyType = "unrestricted"\n' + _subset("materialBind"), BOUND), "InvalidFamilyType"),
    "usd/skel/skel-binding-api-validator": (_mesh("M", "", '(prepend apiSchemas = ["SkelBindingAPI"])'), "InvalidSkelBindingAPIApply"),
}  # fmt: skip


def usd_case(folder: Path, rule: str) -> Path:
    """The layer of USD_CASES[rule] (with what it needs beside it), or a usdz package case of the
    package validators."""
    from suture.pipeline.core.images import write_image

    folder.mkdir(parents=True, exist_ok=True)
    write_image(folder / "n.png", np.full((4, 4, 3), 0.5, np.float32))
    clean = HEAD.format(sub="") + 'def Xform "Root" {\n}\n'
    if rule in USD_CASES:
        sub = "\n subLayers = [@./weak.usda@]" if "shadowed" in rule else ""
        (folder / "weak.usda").write_text(
            '#usda 1.0\nover "Root" {\n def Xform "X" (prepend apiSchemas = ["AuthorshipAPI:a"]) {\n'
            '  uniform string[] authorship:a:creator = ["me"]\n }\n}\n'
        )
        p = folder / "case.usda"
        p.write_text(HEAD.format(sub=sub) + 'def Xform "Root" {\n' + USD_CASES[rule][0] + "}\n")
        return p
    (folder / "root.usda").write_text(clean)
    if rule == "usd/utils/file-extension-validator":  # a .txt in the package
        (folder / "notes.txt").write_text("notes\n")
        return _zip(folder / "ext.usdz", [folder / "root.usda", folder / "notes.txt"])
    if rule == "usd/utils/package-encapsulation-validator":  # a reference out of the package
        (folder / "outside.usda").write_text(clean)
        (folder / "enc.usda").write_text(
            HEAD.format(sub="")
            + f'def Xform "Root" (references = @{folder / "outside.usda"}@) {{\n}}\n'
        )
        return _zip(folder / "enc.usdz", [folder / "enc.usda"])
    import zipfile

    with zipfile.ZipFile(
        folder / "unaligned.usdz", "w", zipfile.ZIP_STORED
    ) as z:  # not 64-byte aligned
        z.write(folder / "root.usda", "root.usda")
    if rule == "usd/utils/root-package-validator":
        return folder / "unaligned.usdz"
    (folder / "uses.usda").write_text(
        HEAD.format(sub="") + 'def Xform "Root" (references = @./unaligned.usdz@) {\n}\n'
    )
    return folder / "uses.usda"


def _zip(path: Path, files: list[Path]) -> Path:
    w = Sdf.ZipFileWriter.CreateNew(str(path))
    for f in files:
        w.AddFile(str(f), f.name)
    w.Save()
    return path


PACKAGE_CASES = {
    "usd/utils/file-extension-validator": "UnsupportedFileExtensionInPackage",
    "usd/utils/package-encapsulation-validator": "LayerNotInPackage",
    "usd/utils/root-package-validator": "ByteMisalignment",
    "usd/utils/usdz-package-validator": "ByteMisalignment",
}
