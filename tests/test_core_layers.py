"""The USD asset layout, schema plugin and validation."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade
from suture.pipeline.validate import primvar_size_errors, usd_validation_errors, validate_stage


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


def test_written_assets_pass_usd_validation(fixtures, tmp_path, run):
    for name in ("torus.glb", "two_meshes.gltf", "demo/scene.glb", "no_uv.obj"):
        out = tmp_path / name.replace("/", "_")
        assert run("ingest", fixtures / name, "-o", out).code == 0
        assert validate_stage(out) == {
            "file": str(out / "asset.usda"),
            "ok": True,
            "usd_validation": [],
            "primvar_sizes": [],
        }
    assert run("convert", fixtures / "torus.glb", tmp_path / "t.usdz").code == 0
    assert validate_stage(tmp_path / "t.usdz")["ok"]


def test_validators_catch_missing_metadata(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "bare.usda"))
    UsdGeom.Xform.Define(stage, "/A")
    errors = usd_validation_errors(stage)
    assert any(
        e.startswith("usdGeomValidators:StageMetadataChecker MissingMetersPerUnitMetadata")
        for e in errors
    )
    assert any("MissingDefaultPrim" in e for e in errors)
    assert errors == sorted(errors)


def test_primvar_size_check_catches_short_arrays(tmp_path):
    stage = Usd.Stage.CreateInMemory()
    m = UsdGeom.Mesh.Define(stage, "/M")
    m.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    m.CreateFaceVertexCountsAttr([3])
    m.CreateFaceVertexIndicesAttr([0, 1, 2])
    api = UsdGeom.PrimvarsAPI(m)
    api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying").Set([(0, 0), (1, 0)])
    api.CreatePrimvar("id", Sdf.ValueTypeNames.IntArray, "uniform").Set([1, 2])
    pv = api.CreatePrimvar("st1", Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying")
    pv.Set([(0, 0)])
    pv.SetIndices([0, 0, 3])
    assert primvar_size_errors(stage) == [
        "/M.primvars:id: 2 values for 1 uniform elements",
        "/M.primvars:st1: index out of range (1 values)",
        "/M.primvars:st: 2 values for 3 faceVarying elements",
    ]


def test_schema_plugin_declares_asset_api():
    d = Usd.SchemaRegistry().FindAppliedAPIPrimDefinition("SutureAssetAPI")
    assert d is not None
    assert sorted(d.GetPropertyNames()) == ["suture:sourceName", "suture:version"]


def test_unwrap_layer_composes_over_geom(fixtures, tmp_path, run):
    out = tmp_path / "a"
    assert run("ingest", fixtures / "no_uv.obj", "-o", out).code == 0
    r = run("unwrap", out, "--resolution", "256", "--bake-field", "--json")
    assert r.code == 0, r.err
    root = Sdf.Layer.FindOrOpen(str(out / "asset.usda"))
    assert list(root.subLayerPaths) == ["./uv.usdc", "./geom.usdc"]
    geom = Sdf.Layer.FindOrOpen(str(out / "geom.usdc"))
    mesh_path = "/no_uv/Geom/no_uv"
    assert (
        geom.GetPrimAtPath(mesh_path).properties.get("primvars:st") is None
    )  # ingest layer untouched
    stage = Usd.Stage.Open(str(out / "asset.usda"))
    st = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(mesh_path)).GetPrimvar("st")
    assert len(st.GetIndices()) == 3 * 320
    assert np.asarray(st.Get()).min() >= 0 and np.asarray(st.Get()).max() <= 1
    assert validate_stage(out)["ok"]
