"""The USD asset layout, schema plugin and validation."""

from __future__ import annotations

from pxr import Sdf, Usd, UsdGeom, UsdShade


def test_asset_layout(fixtures, tmp_path, run):
    out = tmp_path / "torus"
    assert run("ingest", fixtures / "torus.glb", "-o", out).code == 0
    assert sorted(p.name for p in out.iterdir()) == ["asset.usda", "geom.usdc", "textures"]
    root = Sdf.Layer.FindOrOpen(str(out / "asset.usda"))
    assert root.defaultPrim == "torus"
    assert list(root.subLayerPaths) == ["./geom.usdc"]
    assert (
        root.pseudoRoot.GetInfo("metersPerUnit") == 1.0 and root.pseudoRoot.GetInfo("upAxis") == "Y"
    )
    stage = Usd.Stage.Open(str(out / "asset.usda"))
    prim = stage.GetDefaultPrim()
    assert Usd.ModelAPI(prim).GetKind() == "component"
    assert "SutureAssetAPI" in prim.GetAppliedSchemas()
    assert prim.GetAttribute("suture:sourceName").Get() == "torus.glb"
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/torus/Geom/torus/torus"))
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none"
    assert set(mesh.GetFaceVertexCountsAttr().Get()) == {3}
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    assert st.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
    assert st.GetInterpolation() == "faceVarying" and st.IsIndexed()
    assert len(st.GetIndices()) == 3 * 2304
    assert mesh.GetExtentAttr().Get() is not None
    mat, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
    tex = stage.GetPrimAtPath(mat.GetPath().AppendChild("base_colorTexture"))
    assert tex.GetAttribute("inputs:file").Get().path == "./textures/torus_field.png"
    assert (out / "textures" / "torus_field.png").is_file()


def test_schema_plugin_declares_asset_api():
    d = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("SutureAssetAPI")
    assert d is not None
    assert sorted(d.GetPropertyNames()) == ["suture:sourceName", "suture:version"]
