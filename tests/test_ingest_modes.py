"""glTF primitive modes: triangle strips and fans become triangles, points UsdGeomPoints, lines,
line loops and line strips linear UsdGeomBasisCurves; three.js draws the source and suture's
re-export alike."""

from __future__ import annotations

import json

import pytest
from pxr import Usd, UsdGeom
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import (
    diagonal,
    khronos,
    segments,
    set_distance,
    three_available,
    three_points,
    three_strokes,
    usd_strokes,
)

FOLDER = "assimp/test/models/glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode"
MODES = {f"{i:02d}": m for i, m in enumerate([0, 1, 2, 3, 5, 6, 4, 0, 1, 2, 3, 5, 6, 4, 4, 4])}


@pytest.mark.parametrize("case", [c for c, m in MODES.items() if m >= 4])
def test_triangle_modes_round_trip(case, corpus, tmp_path):
    src = corpus / FOLDER / f"Mesh_PrimitiveMode_{case}.gltf"
    assert json.loads(src.read_text())["meshes"][0]["primitives"][0].get("mode", 4) == MODES[case]
    a = ingest.load(src)
    assert [len(m.triangles) for m in a.meshes] == [2]  # a quad as a list, strip or fan
    ingest_file(src, tmp_path / "asset")
    assert validate_asset(tmp_path / "asset").ok
    out = tmp_path / "out.gltf"
    export_file(tmp_path / "asset", out)
    assert khronos(out)["errors"] == 0
    doc = json.loads(out.read_text())
    assert doc["meshes"][0]["primitives"][0]["mode"] == 4
    if three_available():
        _, (ref,) = three_points(src, -1, [0.0])
        _, (got,) = three_points(out, -1, [0.0])
        assert set_distance(ref, got) <= 1e-6 * diagonal(ref)


@pytest.mark.parametrize("case", [c for c, m in MODES.items() if m < 4])
def test_point_and_line_modes_round_trip(case, corpus, tmp_path, run):
    """Points become UsdGeomPoints and lines, loops and strips linear UsdGeomBasisCurves; each
    comes back in its mode, drawing what three.js draws of the source (glTF -> USD -> glTF and
    USD -> glTF -> USD)."""
    src = corpus / FOLDER / f"Mesh_PrimitiveMode_{case}.gltf"
    mode = MODES[case]
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    assert validate_asset(asset).ok
    usd = usd_strokes(asset / "asset.usda")
    kind = {0: "Points", 1: "LineSegments", 2: "LineLoop", 3: "Line"}[mode]
    assert [k for k, _ in usd] == [kind]
    stage = Usd.Stage.Open(str(asset / "asset.usda"))
    prim = next(p for p in stage.Traverse() if p.IsA(UsdGeom.PointBased))
    assert prim.GetTypeName() == ("Points" if mode == 0 else "BasisCurves")
    out = tmp_path / "out.gltf"
    export_file(asset, out)
    doc = json.loads(out.read_text())
    assert [p["mode"] for m in doc["meshes"] for p in m["primitives"]] == [mode]
    after = khronos(out)
    assert after["errors"] == 0, after
    assert after["codes"] <= khronos(src)["codes"], after["codes"]
    again = tmp_path / "again"
    ingest_file(out, again)
    assert validate_asset(again).ok
    drawn = [usd, usd_strokes(again / "asset.usda")]
    if three_available():
        drawn += [three_strokes(src), three_strokes(out)]
    want = [(k, segments(k, p)) for k, p in drawn[-2 if three_available() else 0]]
    for got in drawn:
        assert [(k, segments(k, p)) for k, p in got] == want
    assert len(want[0][1]) == {0: 1024, 1: 4, 2: 4, 3: 4}[mode]  # points or segments drawn
    r = run("inspect", asset)
    name = {0: "points", 1: "lines", 2: "line loop", 3: "line strip"}[mode]
    assert f"points and lines: mesh_0 ({name}, " in r.out


def test_a_file_without_anything_drawn_is_refused(tmp_path):
    doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"name": "empty"}]}
    (tmp_path / "empty.gltf").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="no meshes in file"):
        ingest.load(tmp_path / "empty.gltf")


def test_usd_points_and_curves(tmp_path):
    """A USD file's own Points and linear curves go to glTF (two open curves as their segments);
    cubic curves are named as not carried."""
    src = tmp_path / "strokes.usda"
    src.write_text(
        """#usda 1.0
(
    defaultPrim = "R"
    metersPerUnit = 1
)
def Xform "R"
{
    def Xform "Moved"
    {
        double3 xformOp:translate = (10, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        def BasisCurves "Hair"
        {
            uniform token type = "linear"
            int[] curveVertexCounts = [3, 3]
            point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1)]
        }
    }
    def Points "Dust"
    {
        point3f[] points = [(0, 2, 0), (0, 3, 0)]
        color3f[] primvars:displayColor = [(1, 0, 0), (0, 0, 1)] (interpolation = "vertex")
    }
    def BasisCurves "Smooth"
    {
        uniform token type = "cubic"
        int[] curveVertexCounts = [4]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)]
    }
}
"""
    )
    a = ingest.load(src)
    assert [(c.name, c.mode, len(c.points)) for c in a.curves] == [("Hair", 1, 8), ("Dust", 0, 2)]
    assert "not carried: cubic BasisCurves" in a.warnings
    assert a.curves[1].colors.tolist() == [[1, 0, 0], [0, 0, 1]]
    out = tmp_path / "strokes.gltf"
    export_file(src, out)
    assert khronos(out)["errors"] == 0
    doc = json.loads(out.read_text())
    modes = sorted(
        (p["mode"], sorted(p["attributes"])) for m in doc["meshes"] for p in m["primitives"]
    )
    assert modes == [(0, ["COLOR_0", "POSITION"]), (1, ["POSITION"])]
    if three_available():
        drawn = {k: segments(k, p) for k, p in three_strokes(out)}
        assert drawn["LineSegments"] == {
            ((10.0, 0.0, 0.0), (11.0, 0.0, 0.0)),
            ((11.0, 0.0, 0.0), (11.0, 1.0, 0.0)),
            ((10.0, 0.0, 1.0), (11.0, 0.0, 1.0)),
            ((11.0, 0.0, 1.0), (11.0, 1.0, 1.0)),
        }
        assert drawn["Points"] == {(0.0, 2.0, 0.0), (0.0, 3.0, 0.0)}
