"""A USD mesh whose faces are drawn with several materials through GeomSubsets of the materialBind
family (how Blender, Maya and Houdini write a multi-material mesh) keeps every material: read into
``Mesh.subsets``, exported as one glTF primitive (or OBJ ``usemtl`` run) per material, written back
by ingest as bound GeomSubsets, shaded per triangle by the renderer and split by material in
clustering. Before, each such mesh was read, exported and rendered with the mesh's own material
alone."""

from __future__ import annotations

import json
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt
from suture.pipeline import ingest
from suture.pipeline.core.model import FaceSubset, Indexed, Mesh

from tests.conftest import node_validator

# a cube of quads: -z, +z, -y, +y, +x, -x
FACES = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
POINTS = [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1),
          (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]  # fmt: skip
COLORS = {"Blue": (0, 0, 1), "Red": (1, 0, 0), "Green": (0, 1, 0)}


def cube_stage(path: Path) -> tuple[Usd.Stage, UsdGeom.Mesh]:
    """A new Y-up metre stage holding the quad cube /box/cube (no material)."""
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(st, "Y")
    UsdGeom.SetStageMetersPerUnit(st, 1)
    st.SetDefaultPrim(UsdGeom.Xform.Define(st, "/box").GetPrim())
    m = UsdGeom.Mesh.Define(st, "/box/cube")
    m.CreateSubdivisionSchemeAttr("none")  # a polygon mesh, as DCCs write one
    m.CreatePointsAttr([Gf.Vec3f(*p) for p in POINTS])
    m.CreateFaceVertexCountsAttr([4] * 6)
    m.CreateFaceVertexIndicesAttr([i for f in FACES for i in f])
    return st, m


def preview_material(st: Usd.Stage, name: str, rgb) -> UsdShade.Material:
    """/box/mtl/NAME: a UsdPreviewSurface of diffuse colour ``rgb``."""
    mat = UsdShade.Material.Define(st, f"/box/mtl/{name}")
    sh = UsdShade.Shader.Define(st, f"/box/mtl/{name}/pbr")
    sh.CreateIdAttr("UsdPreviewSurface")
    sh.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*rgb))
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    return mat


def cube(path: Path, top=(3,), side=(4,)) -> Path:
    """The cube bound to Blue, its +y face (``top``) to Red and its +x face (``side``) to Green."""
    st, m = cube_stage(path)
    m.CreateExtentAttr([(-1, -1, -1), (1, 1, 1)])
    mats = {name: preview_material(st, name, rgb) for name, rgb in COLORS.items()}
    api = UsdShade.MaterialBindingAPI.Apply(m.GetPrim())
    api.Bind(mats["Blue"])
    for name, faces, mat in (("top", top, "Red"), ("side", side, "Green")):
        subset = api.CreateMaterialBindSubset(name, Vt.IntArray(list(faces)))
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(mats[mat])
    st.Save()
    return path


def _subsets(asset) -> list[tuple[str, list[int], str]]:
    return [(s.name, s.triangles.tolist(), asset.materials[s.material].name)
            for s in asset.meshes[0].subsets]  # fmt: skip


def _glb_json(path: Path) -> dict:
    data = path.read_bytes()
    (n,) = struct.unpack("<I", data[12:16])
    return json.loads(data[20 : 20 + n])


def test_reads_each_subset_as_the_triangles_of_its_faces(tmp_path):
    a = ingest.load(cube(tmp_path / "box.usda"))
    assert len(a.meshes) == 1 and a.meshes[0].triangles.shape == (12, 3)
    assert [m.name for m in a.materials] == ["Blue", "Red", "Green"]
    assert a.meshes[0].material == 0
    # face k is fan-triangulated into triangles 2k and 2k + 1
    assert _subsets(a) == [("top", [6, 7], "Red"), ("side", [8, 9], "Green")]
    assert a.warnings == []
    assert a.meshes[0].triangle_materials().tolist() == [0] * 6 + [1, 1, 2, 2] + [0, 0]


def test_faces_out_of_range_or_claimed_twice_are_warned_about(tmp_path):
    a = ingest.load(cube(tmp_path / "box.usda", top=(3, 9), side=(4, 3)))
    assert _subsets(a) == [("top", [6, 7], "Red"), ("side", [8, 9], "Green")]
    assert a.warnings == [
        "mesh /box/cube: GeomSubset top names 1 faces the mesh does not have (of 6); they are left out",
        "mesh /box/cube: GeomSubset side names 1 faces an earlier materialBind subset has; they keep its material",
    ]  # fmt: skip


def test_a_subset_without_a_binding_keeps_the_mesh_material(tmp_path):
    path = cube(tmp_path / "box.usda")
    st = Usd.Stage.Open(str(path))
    UsdShade.MaterialBindingAPI(st.GetPrimAtPath("/box/cube/side")).UnbindAllBindings()
    st.Save()
    assert _subsets(ingest.load(path)) == [("top", [6, 7], "Red")]


def test_by_material_splits_corners_and_keeps_points():
    uv = Indexed(np.arange(24, dtype=np.float64).reshape(12, 2), np.arange(12) % 12)
    mesh = Mesh("m", np.zeros((6, 3)), np.arange(12, dtype=np.int32).reshape(4, 3) % 6,
                uv_sets={"st": uv}, material=0,
                subsets=[FaceSubset("a", np.array([1, 3], np.int32), 2)])  # fmt: skip
    parts = mesh.by_material()
    assert [p.material for p in parts] == [0, 2]
    assert [p.triangles.tolist() for p in parts] == [mesh.triangles[[0, 2]].tolist(),
                                                     mesh.triangles[[1, 3]].tolist()]  # fmt: skip
    corners = mesh.uv_sets["st"].corners().reshape(4, 3, 2)
    assert np.array_equal(parts[1].uv_sets["st"].corners().reshape(2, 3, 2), corners[[1, 3]])
    assert all(p.points is mesh.points and p.subsets == [] for p in parts)
    assert Mesh("n", mesh.points, mesh.triangles).by_material()[0].material == -1
    same = Mesh("s", mesh.points, mesh.triangles, material=1,
                subsets=[FaceSubset("all", np.arange(4, dtype=np.int32), 3)])  # fmt: skip
    assert [(p.material, len(p.triangles)) for p in same.by_material()] == [(3, 4)]


def test_glb_export_writes_one_primitive_per_material(tmp_path, run):
    src = cube(tmp_path / "box.usda")
    out = tmp_path / "box.glb"
    assert run("export", src, "-o", out).code == 0
    doc = _glb_json(out)
    names = [m["name"] for m in doc["materials"]]
    (mesh,) = doc["meshes"]
    prims = [(names[p["material"]], doc["accessors"][p["indices"]]["count"] // 3)
             for p in mesh["primitives"]]  # fmt: skip
    assert prims == [("Blue", 8), ("Red", 2), ("Green", 2)]
    colors = {m["name"]: m["pbrMetallicRoughness"]["baseColorFactor"][:3] for m in doc["materials"]}
    assert colors == {k: list(map(float, v)) for k, v in COLORS.items()}
    cmd = node_validator()
    if cmd is not None:
        r = subprocess.run(cmd + [str(out)], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and json.loads(r.stdout)["errors"] == 0, r.stdout
    # read back: three meshes, one per primitive, 12 triangles in all
    back = ingest.load(out)
    assert [(b.triangles.shape[0], back.materials[b.material].name) for b in back.meshes] == [
        (8, "Blue"), (2, "Red"), (2, "Green")]  # fmt: skip


def test_obj_export_writes_a_usemtl_run_per_material(tmp_path, run):
    src = cube(tmp_path / "box.usda")
    out = tmp_path / "box.obj"
    assert run("export", src, "-o", out).code == 0
    lines = [ln for ln in out.read_text().splitlines() if ln.startswith(("usemtl", "f "))]
    runs = []
    for ln in lines:
        if ln.startswith("usemtl"):
            runs.append([ln.split()[1], 0])
        else:
            runs[-1][1] += 1
    assert runs == [["Blue", 8], ["Red", 2], ["Green", 2]]
    back = ingest.load(out)
    assert sorted((back.materials[m.material].name, len(m.triangles)) for m in back.meshes) == [
        ("Blue", 8), ("Green", 2), ("Red", 2)]  # fmt: skip


def test_ingest_writes_the_subsets_back_bound(tmp_path, run):
    src = cube(tmp_path / "box.usda")
    before = src.read_bytes()
    assert run("ingest", src, "-o", tmp_path / "asset").code == 0
    assert src.read_bytes() == before
    st = Usd.Stage.Open(str(tmp_path / "asset" / "asset.usda"))
    (mesh,) = [p for p in st.Traverse() if p.IsA(UsdGeom.Mesh)]
    api = UsdShade.MaterialBindingAPI(mesh)
    subsets = api.GetMaterialBindSubsets()
    assert [s.GetPrim().GetName() for s in subsets] == ["top", "side"]
    assert [list(s.GetIndicesAttr().Get()) for s in subsets] == [[6, 7], [8, 9]]
    bound = [UsdShade.MaterialBindingAPI(s.GetPrim()).ComputeBoundMaterial()[0] for s in subsets]
    assert [b.GetPrim().GetName() for b in bound] == ["Red", "Green"]
    assert api.GetMaterialBindSubsetsFamilyType() == UsdGeom.Tokens.nonOverlapping
    again = ingest.load(tmp_path / "asset" / "asset.usda")
    assert _subsets(again) == [("top", [6, 7], "Red"), ("side", [8, 9], "Green")]
    assert run("validate", tmp_path / "asset").code == 0


def test_render_shades_each_subset_with_its_material(tmp_path, run):
    assert run("ingest", cube(tmp_path / "box.usda"), "-o", tmp_path / "asset").code == 0
    from suture.pipeline.render.stage import RenderOptions
    from suture.pipeline.render.stage import run as render

    img = render(tmp_path / "asset", RenderOptions(width=48, height=48, view="iso",
                                                   shadow_samples=0, ao_samples=0)).image  # fmt: skip
    rgb = img[..., :3].reshape(-1, 3)
    lit = rgb[rgb.max(axis=1) > 0.1]
    dominant = np.bincount(np.argmax(lit, axis=1), minlength=3)
    # the iso view sees +x (Green), +y (Red) and +z (Blue): each a large share of the pixels
    assert (dominant > 0.15 * len(lit)).all(), dominant


def test_clustering_splits_clusters_where_the_material_changes(tmp_path, run):
    from suture.pipeline.cluster.scene import Scene

    a = ingest.load(cube(tmp_path / "box.usda"))
    assert Scene.from_asset(a).material.tolist() == [0] * 6 + [1, 1, 2, 2] + [0, 0]


def test_inspect_lists_the_subsets(tmp_path, run):
    src = cube(tmp_path / "box.usda")
    r = run("inspect", src, "--json")
    assert r.code == 0
    assert json.loads(r.out)["meshes"][0]["subsets"] == [
        {"name": "top", "triangles": 2, "material": "Red"},
        {"name": "side", "triangles": 2, "material": "Green"},
    ]
    text = run("inspect", src).out
    assert "    subset top: 2 triangles, material Red" in text


@pytest.mark.parametrize("fmt", ["glb", "gltf"])
def test_a_mesh_without_subsets_exports_as_before(tmp_path, run, fixtures, fmt):
    """One primitive for a one-material mesh (the split changes nothing else)."""
    out = tmp_path / f"t.{fmt}"
    assert run("convert", fixtures / "torus.glb", out).code == 0
    doc = _glb_json(out) if fmt == "glb" else json.loads(out.read_text())
    assert [len(m["primitives"]) for m in doc["meshes"]] == [1]


def test_seams_see_a_mesh_with_subsets_whole_with_its_own_texture():
    """The seams stage sews a prim's UV layout for its own material's texture, the whole mesh (a
    part would not match the prim's corners, which the stage writes UV sets onto)."""
    from suture.pipeline.core.model import Asset, Material, Texture, TextureRef

    uv = Indexed(np.zeros((1, 2)), np.zeros(12, dtype=np.int64))
    mesh = Mesh("m", np.zeros((6, 3)), np.arange(12, dtype=np.int32).reshape(4, 3) % 6,
                uv_sets={"st": uv}, material=0,
                subsets=[FaceSubset("a", np.array([1, 3], np.int32), 1)])  # fmt: skip
    mats = [Material("own", base_color=TextureRef(0)), Material("other", base_color=TextureRef(1))]
    asset = Asset(name="a", meshes=[mesh], materials=mats,
                  textures=[Texture(Path("a.png"), "a.png"), Texture(Path("b.png"), "b.png")])  # fmt: skip
    ((whole, ref),) = asset.base_color_meshes("st")
    assert whole is mesh and ref.texture == 0


def test_seams_and_render_of_a_textured_mesh_with_a_subset(tmp_path, run):
    """seams build, measure, mirror fix, render and view of a textured mesh with a subset."""
    import shutil

    src = cube(tmp_path / "box.usda")
    st = Usd.Stage.Open(str(src))
    mesh = UsdGeom.Mesh(st.GetPrimAtPath("/box/cube"))
    uv = []
    for k in range(6):  # each face its own chart
        u0, v0 = (k % 3) / 3, (k // 3) / 2
        uv += [
            (u0 + 0.02, v0 + 0.02),
            (u0 + 0.31, v0 + 0.02),
            (u0 + 0.31, v0 + 0.48),
            (u0 + 0.02, v0 + 0.48),
        ]
    pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    pv.Set(uv)
    pbr = UsdShade.Shader(st.GetPrimAtPath("/box/mtl/Blue/pbr"))
    tex = UsdShade.Shader.Define(st, "/box/mtl/Blue/tex")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("tex.png")
    pbr.GetInput("diffuseColor").ConnectToSource(tex.ConnectableAPI(), "rgb")
    st.Save()
    fixtures = Path(__file__).resolve().parents[1] / "fixtures"
    shutil.copy(fixtures / "capsule" / "capsule_field.png", tmp_path / "tex.png")
    assert run("ingest", src, "-o", tmp_path / "asset").code == 0
    r = run("seams", "build", tmp_path / "asset")
    assert r.code == 0, r.err
    assert run("seams", "measure", tmp_path / "asset").code == 0
    assert run("seams", "build", tmp_path / "asset", "--mirror-fix", "--force").code == 0
    assert run("view", tmp_path / "asset", "-o", tmp_path / "v.html").code == 0
    assert (
        run(
            "render",
            tmp_path / "asset",
            "-o",
            tmp_path / "r.png",
            "--width",
            "33",
            "--height",
            "33",
        ).code
        == 0
    )
    assert run("validate", tmp_path / "asset").code == 0


def test_by_material_gives_the_same_parts_until_the_mesh_changes():
    uv = Indexed(np.zeros((1, 2)), np.zeros(12, dtype=np.int64))
    mesh = Mesh("m", np.zeros((6, 3)), np.arange(12, dtype=np.int32).reshape(4, 3) % 6,
                uv_sets={"st": uv}, material=0,
                subsets=[FaceSubset("a", np.array([1, 3], np.int32), 1)])  # fmt: skip
    first = mesh.by_material()
    assert all(a is b for a, b in zip(first, mesh.by_material(), strict=True))
    mesh.uv_sets["st"] = Indexed(np.ones((1, 2)), uv.indices)  # a stage replaces a UV set
    again = mesh.by_material()
    assert again[0] is not first[0] and np.array_equal(again[0].uv_sets["st"].values, [[1, 1]])
    mesh.subsets[0].material = 2
    assert [p.material for p in mesh.by_material()] == [0, 2]


def test_obj_faces_without_a_material_do_not_take_the_one_before(tmp_path):
    """OBJ's usemtl carries on to the faces after it: faces of no material come first in their
    mesh, and after another mesh's material they name a plain one (both read back Red before)."""
    from suture.pipeline.core.model import Asset, Material
    from suture.pipeline.export.obj import NO_MATERIAL, write_obj

    tri = np.arange(12, dtype=np.int32).reshape(4, 3) % 6
    part = Mesh("a", np.random.default_rng(1).random((6, 3)), tri,
                subsets=[FaceSubset("r", np.array([0], np.int32), 0)])  # fmt: skip
    red = Mesh("b", part.points, tri, material=0)
    none = Mesh("c", part.points, tri)
    asset = Asset(name="x", meshes=[part, red, none], materials=[Material("Red")])
    write_obj(asset, tmp_path / "x.obj")
    back = ingest.load(tmp_path / "x.obj")
    drawn = sorted(
        (len(m.triangles), back.materials[m.material].name if m.material >= 0 else None)
        for m in back.meshes
    )
    assert drawn == [(1, "Red"), (3, None), (4, "Red"), (4, NO_MATERIAL)], drawn
