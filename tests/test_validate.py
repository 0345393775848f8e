"""The validate stage: UsdValidation and primvar sizes, exit codes."""

from __future__ import annotations

import json

from pxr import Sdf, Usd, UsdGeom
from suture.pipeline.validate import primvar_size_errors, usd_validation_errors, validate_asset


def test_validate_exit_codes(fixtures, tmp_path, run):
    assert run("ingest", fixtures / "torus.glb", "-o", tmp_path / "a").code == 0
    r = run("validate", tmp_path / "a", "--json")
    assert r.code == 0 and json.loads(r.out)["ok"] is True
    bad = tmp_path / "bad.usda"
    bad.write_text(
        '#usda 1.0\ndef Mesh "M" {\n point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n int[] faceVertexCounts = [3]\n int[] faceVertexIndices = [0,1,2]\n texCoord2f[] primvars:st = [(0,0)] (interpolation = "faceVarying")\n}\n'
    )
    r = run("validate", bad)
    assert r.code == 1
    assert "/M.primvars:st: 1 values for 3 faceVarying elements" in r.out
    assert "MissingDefaultPrim" in r.out


def test_written_assets_pass_usd_validation(fixtures, tmp_path, run):
    for name in ("torus.glb", "two_meshes.gltf", "demo/scene.glb", "no_uv.obj"):
        out = tmp_path / name.replace("/", "_")
        assert run("ingest", fixtures / name, "-o", out).code == 0
        assert validate_asset(out).report() == {
            "file": str(out / "asset.usda"),
            "ok": True,
            "usd_validation": [],
            "primvar_sizes": [],
        }
    assert run("convert", fixtures / "torus.glb", tmp_path / "t.usdz").code == 0
    assert validate_asset(tmp_path / "t.usdz").ok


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
