"""Cameras (UsdGeomCamera) and KHR_lights_punctual (UsdLux) through glTF -> USD -> glTF, USD's
own cameras and lights read into glTF, and inspect's listing of what a scene carries."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdLux
from suture.pipeline import ingest
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.inspect import inspect_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import GltfBuilder, khronos

CAMERAS = "assimp/test/models/glTF2/cameras/Cameras.gltf"


def _roundtrip(src: Path, tmp: Path) -> tuple[Path, dict]:
    asset = tmp / "asset"
    ingest_file(src, asset)
    assert validate_asset(asset).ok
    out = tmp / "out.gltf"
    export_file(asset, out)
    return asset, json.loads(out.read_text())


def _gltf_camera(c: dict) -> dict:
    return {k: pytest.approx(v, rel=1e-6) for k, v in c[c["type"]].items()}


def test_corpus_cameras(corpus, tmp_path):
    src = corpus / CAMERAS
    doc = json.loads(src.read_text())
    asset, out = _roundtrip(src, tmp_path)
    stage = Usd.Stage.Open(str(asset / "asset.usda"))
    cams = [UsdGeom.Camera(p) for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
    assert [c.GetProjectionAttr().Get() for c in cams] == ["perspective", "orthographic"]
    for c in cams:
        assert tuple(c.GetClippingRangeAttr().Get()) == pytest.approx((0.01, 100.0))
        node = UsdGeom.Xformable(c.GetPrim().GetParent())
        assert [op.GetOpName() for op in node.GetOrderedXformOps()] == ["xformOp:translate"]
        m = np.asarray(node.GetLocalTransformation(Usd.TimeCode.Default()))
        assert m[3, :3] == pytest.approx([0.5, 0.5, 3.0])
    persp = cams[0]
    fov = 2 * math.atan(
        persp.GetVerticalApertureAttr().Get() / (2 * persp.GetFocalLengthAttr().Get())
    )
    assert fov == pytest.approx(0.7, rel=1e-6)
    ortho = cams[1]  # apertures in tenths of a unit: 2 * xmag
    assert ortho.GetHorizontalApertureAttr().Get() == pytest.approx(20.0)
    assert [c["type"] for c in out["cameras"]] == [c["type"] for c in doc["cameras"]]
    for a, b in zip(out["cameras"], doc["cameras"], strict=True):
        assert _gltf_camera(a) == _gltf_camera(b)
    placed = [n for n in out["nodes"] if "camera" in n]
    assert [n["translation"] for n in placed] == [[0.5, 0.5, 3.0]] * 2
    before, after = khronos(src), khronos(tmp_path / "out.gltf")
    assert after["errors"] == 0 and after["codes"] <= before["codes"]


def _lit(path: Path) -> Path:
    g = GltfBuilder()
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    g.add("meshes", {"primitives": [{"attributes": {"POSITION": g.accessor(pos, minmax=True)}}]})
    lights = [
        {"name": "bulb", "type": "point", "color": [1.0, 0.5, 0.25], "intensity": 40.0},
        {
            "name": "lamp",
            "type": "spot",
            "intensity": 12.0,
            "range": 20.0,
            "spot": {"innerConeAngle": 0.3, "outerConeAngle": 0.6},
        },  # fmt: skip
        {"name": "sun", "type": "directional", "intensity": 3.0},
    ]
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": lights}}
    g.doc["extensionsUsed"] = ["KHR_lights_punctual"]
    g.add("nodes", {"name": "geo", "mesh": 0})
    for i in range(3):
        g.add(
            "nodes",
            {
                "name": f"l{i}",
                "translation": [float(i), 2.0, 0.0],
                "extensions": {"KHR_lights_punctual": {"light": i}},
            },
        )
    g.doc["scenes"][0]["nodes"] = [0, 1, 2, 3]
    return g.save(path)


def test_lights_round_trip(tmp_path):
    src = _lit(tmp_path / "lit.gltf")
    assert khronos(src)["errors"] == 0
    asset, out = _roundtrip(src, tmp_path)
    stage = Usd.Stage.Open(str(asset / "asset.usda"))
    by_name = {p.GetName(): p for p in stage.Traverse() if p.HasAPI(UsdLux.LightAPI)}
    assert sorted(by_name) == ["bulb", "lamp", "sun"]
    bulb = UsdLux.SphereLight(by_name["bulb"])
    assert bulb.GetRadiusAttr().Get() == 0 and bulb.GetTreatAsPointAttr().Get()
    assert tuple(bulb.GetColorAttr().Get()) == pytest.approx((1.0, 0.5, 0.25))
    shaping = UsdLux.ShapingAPI(by_name["lamp"])
    assert by_name["lamp"].HasAPI(UsdLux.ShapingAPI)
    assert shaping.GetShapingConeAngleAttr().Get() == pytest.approx(math.degrees(0.6), rel=1e-6)
    assert shaping.GetShapingConeSoftnessAttr().Get() == pytest.approx(0.5, rel=1e-6)
    assert by_name["sun"].IsA(UsdLux.DistantLight)
    src_lights = json.loads(src.read_text())["extensions"]["KHR_lights_punctual"]["lights"]
    got = out["extensions"]["KHR_lights_punctual"]["lights"]
    assert len(got) == len(src_lights) == 3
    for a, b in zip(got, src_lights, strict=True):
        assert a["type"] == b["type"] and a["name"] == b["name"]
        assert a["intensity"] == pytest.approx(b["intensity"])
        assert a.get("spot") == (pytest.approx(b["spot"]) if "spot" in b else None)
    lit = [n for n in out["nodes"] if "KHR_lights_punctual" in n.get("extensions", {})]
    assert [n["translation"] for n in lit] == [[0.0, 2.0, 0.0], [1.0, 2.0, 0.0], [2.0, 2.0, 0.0]]
    assert khronos(tmp_path / "out.gltf")["errors"] == 0


def test_usd_cameras_and_lights_without_gltf_data(tmp_path):
    """A USD file's own camera and lights (no suture customData) become glTF ones."""
    usda = tmp_path / "shot.usda"
    usda.write_text(
        """#usda 1.0
(
    defaultPrim = "Shot"
    metersPerUnit = 1
)
def Xform "Shot"
{
    def Mesh "Tri"
    {
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]
    }
    def Camera "Cam"
    {
        float focalLength = 35
        float horizontalAperture = 36
        float verticalAperture = 24
        float2 clippingRange = (0.1, 500)
        double3 xformOp:translate = (0, 1, 10)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def SphereLight "Key" (
        prepend apiSchemas = ["ShapingAPI"]
    )
    {
        float inputs:intensity = 5
        float inputs:shaping:cone:angle = 30
        float inputs:shaping:cone:softness = 0.5
    }
    def DistantLight "Sun"
    {
        float inputs:intensity = 2
    }
    def RectLight "Panel"
    {
    }
}
"""
    )
    a = ingest.load(usda)
    assert a.warnings == ["not carried: RectLight lights"]
    out = tmp_path / "shot.gltf"
    export_file(usda, out)
    doc = json.loads(out.read_text())
    (cam,) = doc["cameras"]
    assert cam["type"] == "perspective"
    assert cam["perspective"]["yfov"] == pytest.approx(2 * math.atan(24 / 70), rel=1e-6)
    assert cam["perspective"]["aspectRatio"] == pytest.approx(1.5)
    assert (cam["perspective"]["znear"], cam["perspective"]["zfar"]) == pytest.approx((0.1, 500))
    lights = doc["extensions"]["KHR_lights_punctual"]["lights"]
    assert [lt["type"] for lt in lights] == ["spot", "directional"]
    assert lights[0]["spot"]["outerConeAngle"] == pytest.approx(math.radians(30), rel=1e-6)
    assert lights[0]["spot"]["innerConeAngle"] == pytest.approx(math.radians(15), rel=1e-6)
    cam_node = next(n for n in doc["nodes"] if "camera" in n)
    assert cam_node["translation"] == [0.0, 1.0, 10.0]
    assert khronos(out)["errors"] == 0


def test_inspect_lists_the_scene(tmp_path, run):
    src = _lit(tmp_path / "lit.gltf")
    s = inspect_file(src).scene
    assert s.lights == ("bulb (point)", "lamp (spot)", "sun (directional)")
    assert s.cameras == () and s.skins == () and s.prototypes == 0
    r = run("inspect", src)
    assert r.code == 0 and "  lights: bulb (point), lamp (spot), sun (directional)" in r.out
    r = run("inspect", src, "--json")
    assert json.loads(r.out)["scene"]["lights"] == list(s.lights)
    spec = json.loads((resources.files("suture.schemas") / "inspect.schema.json").read_text())
    jsonschema.validate(json.loads(r.out), spec)


def test_inspect_lists_skins_and_clips(corpus, run):
    src = corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    r = run("inspect", src)
    assert "  skin Armature: 19 joints" in r.out
    assert "  animation animation_0: 0 .. 2 s, 57 channels, 2793 keys" in r.out
    rep = json.loads(run("inspect", src, "--json").out)
    spec = json.loads((resources.files("suture.schemas") / "inspect.schema.json").read_text())
    jsonschema.validate(rep, spec)
    assert rep["scene"]["skins"] == [{"name": "Armature", "joints": 19, "path": ""}]


def test_convert_purpose_flag(tmp_path, run):
    usda = tmp_path / "p.usda"
    tri = """
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]"""
    usda.write_text(
        f"""#usda 1.0
(
    defaultPrim = "R"
)
def Xform "R"
{{
    def Mesh "Shown" {{ {tri}
    }}
    def Mesh "Proxy" {{ {tri}
        uniform token purpose = "proxy"
    }}
    def Mesh "Guide" {{ {tri}
        uniform token purpose = "guide"
    }}
}}
"""
    )
    r = run("convert", usda, tmp_path / "a.gltf")
    assert r.code == 0 and "1 proxy-purpose prim(s) skipped" in r.err, r.err
    assert len(json.loads((tmp_path / "a.gltf").read_text())["meshes"]) == 1
    r = run("convert", usda, tmp_path / "b.gltf", "--purpose", "proxy", "--purpose", "guide")
    assert r.code == 0 and "skipped" not in r.err
    assert len(json.loads((tmp_path / "b.gltf").read_text())["meshes"]) == 3
