"""glTF primitive modes: triangle strips and fans become triangles (three.js draws the source and
suture's re-export alike); point and line primitives are named as not carried."""

from __future__ import annotations

import json

import pytest
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import diagonal, khronos, set_distance, three_available, three_points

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
def test_point_and_line_modes_are_named(case, corpus):
    src = corpus / FOLDER / f"Mesh_PrimitiveMode_{case}.gltf"
    with pytest.raises(InputError, match=r"no triangle meshes in file \(1 point/line primitive"):
        ingest.load(src)
