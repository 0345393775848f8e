"""UsdGeomMesh attributes DCCs author that decide what is drawn: ``holeIndices`` (faces not drawn,
which were read as faces) and ``doubleSided`` (a card seen from behind, whose glTF material was
single-sided, so viewers culled its back)."""

from __future__ import annotations

import json
import struct

import numpy as np
from pxr import Usd, UsdGeom, UsdShade
from suture.pipeline import ingest

from tests.test_usd_subsets import cube_stage, preview_material


def _cube(path, holes=(), double_sided=False, material=True):
    st, m = cube_stage(path)
    if holes:
        m.CreateHoleIndicesAttr(list(holes))
    if double_sided:
        m.CreateDoubleSidedAttr(True)
    if material:
        mat = preview_material(st, "M", (1, 1, 1))
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(mat)
    st.Save()
    return path


def _glb_json(path):
    data = path.read_bytes()
    (n,) = struct.unpack("<I", data[12:16])
    return json.loads(data[20 : 20 + n])


def test_hole_faces_are_not_drawn(tmp_path, run):
    a = ingest.load(_cube(tmp_path / "c.usda", holes=(3, 5)))
    mesh = a.meshes[0]
    assert mesh.triangles.shape == (8, 3)
    assert mesh.source_faces.tolist() == [0, 0, 1, 1, 2, 2, 4, 4]
    assert run("export", tmp_path / "c.usda", "-o", tmp_path / "c.glb").code == 0
    doc = _glb_json(tmp_path / "c.glb")
    assert doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]["count"] == 24
    # per-face data a stage writes back goes to the USD faces, holes included
    folder = tmp_path / "f"
    folder.mkdir()
    _cube(folder / "asset.usda", holes=(3, 5))
    assert run("cluster", folder).code == 0
    st = Usd.Stage.Open(str(folder / "asset.usda"))
    pv = UsdGeom.PrimvarsAPI(st.GetPrimAtPath("/box/cube")).GetPrimvar("suture:clusterId")
    assert len(pv.Get()) == 6
    assert run("validate", folder).code == 0


def test_a_double_sided_mesh_exports_a_double_sided_material(tmp_path, run):
    """glTF says doubleSided of a material, USD of a mesh: a double-sided mesh's primitive gets a
    double-sided copy of its material (the single-sided meshes sharing it keep the material)."""
    src = _cube(tmp_path / "c.usda", double_sided=True)
    st = Usd.Stage.Open(str(src))
    other = UsdGeom.Mesh.Define(st, "/box/plain")
    other.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    other.CreateFaceVertexCountsAttr([3])
    other.CreateFaceVertexIndicesAttr([0, 1, 2])
    UsdShade.MaterialBindingAPI.Apply(other.GetPrim()).Bind(
        UsdShade.Material(st.GetPrimAtPath("/box/mtl/M"))
    )
    bare = UsdGeom.Mesh.Define(st, "/box/bare")  # no material: a double-sided default one
    bare.CreatePointsAttr([(0, 0, 1), (1, 0, 1), (0, 1, 1)])
    bare.CreateFaceVertexCountsAttr([3])
    bare.CreateFaceVertexIndicesAttr([0, 1, 2])
    bare.CreateDoubleSidedAttr(True)
    st.Save()
    assert run("export", src, "-o", tmp_path / "c.glb").code == 0
    doc = _glb_json(tmp_path / "c.glb")
    drawn = {m["name"]: doc["materials"][m["primitives"][0]["material"]] for m in doc["meshes"]}
    assert drawn["cube"]["name"] == "M (double-sided)" and drawn["cube"]["doubleSided"] is True
    assert drawn["plain"]["name"] == "M" and "doubleSided" not in drawn["plain"]
    assert drawn["bare"] == {"name": "default (double-sided)", "doubleSided": True}
    assert drawn["cube"]["pbrMetallicRoughness"] == drawn["plain"]["pbrMetallicRoughness"]
    assert run("export", _cube(tmp_path / "s.usda"), "-o", tmp_path / "s.glb").code == 0
    assert [m.get("doubleSided") for m in _glb_json(tmp_path / "s.glb")["materials"]] == [None]


def test_ingest_keeps_double_sided_per_mesh(tmp_path, run):
    src = _cube(tmp_path / "c.usda", double_sided=True)
    assert run("ingest", src, "-o", tmp_path / "a").code == 0
    st = Usd.Stage.Open(str(tmp_path / "a" / "asset.usda"))
    (mesh,) = [UsdGeom.Mesh(p) for p in st.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert mesh.GetDoubleSidedAttr().Get() is True
    back = ingest.load(tmp_path / "a" / "asset.usda")
    assert back.meshes[0].double_sided is True and back.materials[0].double_sided is False
    assert np.array_equal(back.meshes[0].triangles.shape, (12, 3))


def test_a_double_sided_gltf_material_makes_its_meshes_double_sided_in_usd(tmp_path, run, fixtures):
    """USD renderers read doubleSided on the mesh; the round trip exports the material as it was."""
    src = tmp_path / "t.gltf"
    assert run("convert", fixtures / "torus.glb", src).code == 0
    doc = json.loads(src.read_text())
    doc["materials"][0]["doubleSided"] = True
    src.write_text(json.dumps(doc))
    assert run("ingest", src, "-o", tmp_path / "a").code == 0
    st = Usd.Stage.Open(str(tmp_path / "a" / "asset.usda"))
    assert all(
        UsdGeom.Mesh(p).GetDoubleSidedAttr().Get() for p in st.Traverse() if p.IsA(UsdGeom.Mesh)
    )
    assert run("export", tmp_path / "a", "-o", tmp_path / "b.glb").code == 0
    out = _glb_json(tmp_path / "b.glb")
    assert [m.get("doubleSided") for m in out["materials"]] == [True]
