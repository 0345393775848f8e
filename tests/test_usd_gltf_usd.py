"""USD -> glTF -> USD on the corpus' scene, compression and primitive-mode cases: suture's USD of
each, written out as glTF and read back, holds the same meshes, triangles, world-space points,
instances, cameras and lights, and passes UsdValidation (the skin and morph cases are in
test_export_skel, points and lines in test_ingest_modes, KTX2 in test_ingest_ktx2)."""

from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
from suture.pipeline import ingest
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import diagonal, khronos, set_distance

MODES = (
    "assimp/test/models/glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode/Mesh_PrimitiveMode_{}.gltf"
)
CASES = {
    "Cameras": "assimp/test/models/glTF2/cameras/Cameras.gltf",
    "BoxMeshopt": "gltf-transform/BoxMeshopt.glb",
    "BoxDraco": "gltf-transform/BoxDraco.gltf",
    "Box_Draco": "draco/testdata/Box/glTF_Binary/Box_Draco.glb",
    "DracoSparseMesh": "gltf-transform/DracoSparseMesh.gltf",
    "TwoCubes": "gltf-transform/TwoCubes.glb",
    **{
        f"Mesh_PrimitiveMode_{c}": MODES.format(c)
        for c in ("04", "05", "06", "11", "12", "13", "14", "15")
    },
}


def _world(asset) -> np.ndarray:
    return np.concatenate(
        [
            (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3]
            for i, m in enumerate(asset.meshes)
            for w in asset.placements(i)
        ]
    )


def _summary(asset) -> dict:
    return {
        "triangles": sorted(len(m.triangles) for m in asset.meshes),
        "placements": sorted(1 + len(m.instances) for m in asset.meshes),
        "uv_sets": sorted(tuple(sorted(m.uv_sets)) for m in asset.meshes),
        "normals": sorted(m.normals is not None for m in asset.meshes),
        "tangents": sorted(m.tangents is not None for m in asset.meshes),
        "cameras": [
            (c.type, round(c.yfov, 6), c.xmag, c.ymag, c.znear, c.zfar) for c in asset.cameras
        ],
        "lights": [(lt.type, lt.intensity) for lt in asset.lights],
        "materials": len(asset.materials),
    }


@pytest.mark.parametrize("name", sorted(CASES))
def test_usd_gltf_usd(name, corpus, tmp_path):
    first = tmp_path / "first"
    ingest_file(corpus / CASES[name], first)
    out = tmp_path / "out.glb"
    export_file(first, out)
    rep = khronos(out)
    assert rep["errors"] == 0, rep
    again = tmp_path / "again"
    ingest_file(out, again)
    assert validate_asset(again).ok
    a, b = ingest.load(first / "asset.usda"), ingest.load(again / "asset.usda")
    assert _summary(a) == _summary(b)
    wa, wb = _world(a), _world(b)
    assert len(wa) == len(wb)
    assert set_distance(wa, wb) <= 1e-6 * diagonal(wa)
    # the cameras' placements too
    for ca, cb in zip(
        [n for n in a.nodes if n.camera >= 0], [n for n in b.nodes if n.camera >= 0], strict=True
    ):
        assert np.array_equal(ca.matrix, cb.matrix)


def test_gltf_names_survive_the_asset_folder(tmp_path, run):
    """USD prim names cannot hold '-', ' ' or '.': a glTF material or node so named is a prim of
    a valid name that records the original, and the export gives it back."""
    tri = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    doc = {
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "Rotation - Correct", "children": [1]}, {"name": "Cube.001", "mesh": 0}],
        "meshes": [{"name": "Mesh.001", "primitives": [{"attributes": {"POSITION": 0}, "material": 0}]}],
        "materials": [{"name": "Cesium_Man-effect"}],
        "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(tri.tobytes()).decode()}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]}],
    }  # fmt: skip
    src = tmp_path / "n.gltf"
    src.write_text(json.dumps(doc))
    assert run("ingest", src, "-o", tmp_path / "a").code == 0
    assert run("export", tmp_path / "a", "-o", tmp_path / "n.glb").code == 0
    data = (tmp_path / "n.glb").read_bytes()
    (n,) = struct.unpack("<I", data[12:16])
    out = json.loads(data[20 : 20 + n])
    assert [m["name"] for m in out["materials"]] == ["Cesium_Man-effect"]
    assert {"Rotation - Correct", "Cube.001"} <= {x.get("name") for x in out["nodes"]}
    assert [m["name"] for m in out["meshes"]] == ["Mesh.001"]
