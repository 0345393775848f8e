"""The glTF values suture keeps in an asset's customData (``suture:gltfExtensions``,
``suture:gltfExtras``, ``suture:gltfCamera``, ``suture:gltfLight``) are read as the records they
must be: a hand-edited asset holding another JSON value there is malformed USD data naming the prim
and the key (exit 3, one line, nothing written), not an internal error in export or validate's
export (which crashed on a non-object, a camera type that is a number, a yfov that is text)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
from pxr import Gf, Usd, UsdGeom, UsdLux

CAM = {"name": "cam", "type": "perspective", "yfov": 0.8, "aspect_ratio": None, "xmag": 1.0,
       "ymag": 1.0, "znear": 0.01, "zfar": None}  # fmt: skip
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
LIGHT = {"name": "l", "type": "point", "color": [1, 1, 1], "intensity": 1.0, "range": None,
         "inner_cone_angle": 0.0, "outer_cone_angle": 0.78}  # fmt: skip

# (prim, customData key, value, what the error says)
CASES = [
    ("root", "suture:gltfExtensions", "[1, 2]", "/capsule customData suture:gltfExtensions is not a JSON object"),
    ("root", "suture:gltfExtensions", "5", "/capsule customData suture:gltfExtensions is not a JSON object"),
    ("material", "suture:gltfExtensions", '"s"', "customData suture:gltfExtensions is not a JSON object"),
    ("mesh", "suture:gltfExtras", "{bad", "customData suture:gltfExtras is not JSON"),
    ("camera", "suture:gltfCamera", json.dumps({**CAM, "yfov": "x"}), 'yfov must be a number, not "x"'),
    ("camera", "suture:gltfCamera", json.dumps({**CAM, "type": 5}), "type must be perspective or orthographic, not 5"),
    ("camera", "suture:gltfCamera", json.dumps({**CAM, "znear": None}), "znear must be a number, not null"),
    ("camera", "suture:gltfCamera", json.dumps({**CAM, "lens": 1}), "has an unknown field 'lens'"),
    ("light", "suture:gltfLight", json.dumps({**LIGHT, "color": [1, 2]}), "color must be 3 numbers, not [1, 2]"),
    ("light", "suture:gltfLight", json.dumps({**LIGHT, "type": "area"}), 'type must be point, spot or directional, not "area"'),
    ("light", "suture:gltfLight", "[1]", "customData suture:gltfLight is not a JSON object"),
]  # fmt: skip


@pytest.fixture(scope="module")
def capsule(tmp_path_factory):
    from suture.pipeline.ingest.stage import ingest_file

    out = tmp_path_factory.mktemp("capsule") / "capsule"
    ingest_file(FIXTURES / "capsule" / "capsule.gltf", out)
    return out


def _edited(capsule, tmp_path, where: str, key: str, value: str):
    asset = tmp_path / "asset"
    shutil.copytree(capsule, asset)
    stage = Usd.Stage.Open(str(asset / "asset.usda"))
    root = stage.GetDefaultPrim()
    prims = {p.GetTypeName(): p for p in stage.Traverse()}
    if where == "camera":
        cam = UsdGeom.Camera.Define(stage, root.GetPath().AppendChild("cam"))
        cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
        prim = cam.GetPrim()
    elif where == "light":
        prim = UsdLux.SphereLight.Define(stage, root.GetPath().AppendChild("light")).GetPrim()
    else:
        prim = {"root": root, "mesh": prims["Mesh"], "material": prims["Material"]}[where]
    prim.SetCustomDataByKey(key, value)
    stage.GetRootLayer().Save()
    return asset


@pytest.mark.parametrize("where, key, value, problem", CASES)
def test_export_refuses_a_custom_data_record_of_the_wrong_shape(
    capsule, tmp_path, run, where, key, value, problem
):
    asset = _edited(capsule, tmp_path, where, key, value)
    out = tmp_path / "out.glb"
    r = run("export", asset, "-o", out)
    assert r.code == 3, r.err
    assert r.err.count("\n") == 1 and "Traceback" not in r.err, r.err
    assert re.fullmatch(
        re.escape(f"suture: error: {asset / 'asset.usda'}: malformed USD data (ValueError: ")
        + ".*"
        + re.escape(problem + ")\n"),
        r.err,
    ), r.err
    assert not out.exists()


@pytest.mark.parametrize("where, key, value, problem", CASES[:1] + CASES[4:5])
def test_validate_reports_it_and_goes_on(capsule, tmp_path, run, where, key, value, problem):
    asset = _edited(capsule, tmp_path, where, key, value)
    report = tmp_path / "r.json"
    r = run("validate", asset, "--report-json", report, "-q")
    assert r.code in (1, 3) and "Traceback" not in r.err and "internal" not in r.err, r.err
    text = report.read_text()
    assert problem.replace('"', '\\"') in text


def test_the_records_suture_writes_read_back(capsule, tmp_path, run):
    asset = _edited(capsule, tmp_path, "camera", "suture:gltfCamera", json.dumps(CAM))
    assert run("export", asset, "-o", tmp_path / "a.glb").code == 0
    asset2 = _edited(capsule, tmp_path / "2", "light", "suture:gltfLight", json.dumps(LIGHT))
    assert run("export", asset2, "-o", tmp_path / "b.glb").code == 0
    doc = json.loads(run("inspect", tmp_path / "b.glb", "--json").out)  # the light made it through
    assert "light" in json.dumps(doc).lower()


def test_a_gltf_light_whose_color_is_not_three_numbers_is_refused(tmp_path, run):
    doc = {
        "asset": {"version": "2.0"},
        "nodes": [{"extensions": {"KHR_lights_punctual": {"light": 0}}}],
        "scenes": [{"nodes": [0]}],
        "extensions": {"KHR_lights_punctual": {"lights": [{"type": "point", "color": [1, 1]}]}},
    }
    src = tmp_path / "l.gltf"
    src.write_text(json.dumps(doc))
    r = run("inspect", src)
    assert (
        r.code == 3 and r.err == f"suture: error: {src}: light 0 color must be 3 numbers, not 2\n"
    )
