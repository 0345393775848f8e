"""OBJ / PLY / STL details users rely on: partial vt, vertex colours, --base-color, one
missing-file policy across formats, backslashes in authored texture paths."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdShade
from suture.pipeline import ingest

TRI = "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"


def _png(fixtures, dst):
    shutil.copy(fixtures / "capsule" / "capsule_field.png", dst)


def test_obj_faces_with_and_without_vt_give_a_sibling_mesh(tmp_path):
    (tmp_path / "p.obj").write_text(TRI + "f 1/1 2/2 3/3\nf 2 4 3\nf 2/2 4 3/3\n")
    a = ingest.load(tmp_path / "p.obj")
    uv, no_uv = a.meshes
    assert (uv.name, no_uv.name) == ("p", "p_no_uv")
    assert uv.triangles.shape == (1, 3) and set(uv.uv_sets) == {"st"}
    assert no_uv.triangles.shape == (2, 3) and no_uv.uv_sets == {}
    assert any("1 faces give texture coordinates on only some corners" in w for w in a.warnings)


def test_obj_vertex_colours(tmp_path):
    (tmp_path / "c.obj").write_text(TRI + "f 1 2 3\nf 2 4 3\n")
    (m,) = ingest.load(tmp_path / "c.obj").meshes
    by_point = dict(
        zip(map(tuple, m.points[m.triangles].reshape(-1, 3)), m.colors.corners(), strict=True)
    )
    np.testing.assert_array_equal(by_point[(0.0, 0.0, 0.0)], [1, 0, 0, 1])
    np.testing.assert_array_equal(by_point[(0.0, 1.0, 0.0)], [0, 0, 1, 1])
    np.testing.assert_array_equal(by_point[(1.0, 1.0, 0.0)], [1, 1, 1, 1])  # no colour given


def test_ply_vertex_colours_binary(tmp_path):
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nproperty uchar red\nproperty uchar green\n"
        "property uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rows = [(0, 0, 0, 255, 0, 0), (1, 0, 0, 0, 255, 0), (0, 1, 0, 0, 0, 51)]
    body = b"".join(struct.pack("<3f3B", *r) for r in rows) + struct.pack("<B3i", 3, 0, 1, 2)
    (tmp_path / "c.ply").write_bytes(head.encode() + body)
    (m,) = ingest.load(tmp_path / "c.ply").meshes
    np.testing.assert_allclose(m.colors.corners(), [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 0.2, 1]])


@pytest.mark.parametrize("count", [-1, 2**31 - 1])
def test_ply_lying_list_count_is_exit_3(tmp_path, run, count):
    head = (
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
        "property float y\nproperty float z\nelement face 1\n"
        "property list int int vertex_indices\nend_header\n"
    )
    body = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<i3i", count, 0, 1, 2)
    (tmp_path / "c.ply").write_bytes(head.encode() + body)
    r = run("inspect", tmp_path / "c.ply")
    assert r.code == 3 and r.err == (
        f"suture: error: {tmp_path / 'c.ply'}: element 'face' has a list of {count} entries\n"
    )


def test_base_color_gives_untextured_meshes_a_preview_surface(tmp_path, fixtures, run):
    _png(fixtures, tmp_path / "albedo.png")
    _png(fixtures, tmp_path / "normal.png")
    (tmp_path / "p.obj").write_text(TRI + "f 1/1 2/2 3/3\nf 2 4 3\n")
    out = tmp_path / "a"
    args = ("--base-color", tmp_path / "albedo.png", "--normal-map", tmp_path / "normal.png")
    r = run("ingest", tmp_path / "p.obj", "-o", out, *args)
    assert r.code == 0, r.err
    assert "mesh p_no_uv has no UVs; --base-color not applied" in r.err
    stage = Usd.Stage.Open(str(out / "asset.usda"))
    files = sorted(
        str(UsdShade.Shader(p).GetInput("file").Get().path)
        for p in stage.Traverse()
        if UsdShade.Shader(p) and UsdShade.Shader(p).GetInput("file")
    )
    assert files == ["./textures/albedo.png", "./textures/normal.png"]
    assert (out / "textures" / "albedo.png").read_bytes() == (tmp_path / "albedo.png").read_bytes()
    a = ingest.load(out)
    (textured,) = [m for m in a.meshes if m.material >= 0]
    assert textured.name == "p" and a.materials[textured.material].normal is not None
    r = run("ingest", tmp_path / "p.obj", "-o", tmp_path / "b", "--normal-map", tmp_path / "x")
    assert r.code == 2 and "--normal-map needs base_color" in r.err


def _missing_obj_texture(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 1 0 0\nmap_Kd maps\\gone.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + TRI + "usemtl a\nf 1/1 2/2 3/3\n")
    return tmp_path / "m.obj", tmp_path / "m.mtl", "maps/gone.png"


def _missing_mtl(tmp_path):
    (tmp_path / "m.obj").write_text("mtllib gone.mtl\n" + TRI + "usemtl a\nf 1/1 2/2 3/3\n")
    return tmp_path / "m.obj", tmp_path / "m.obj", None


def _missing_ply_texture(tmp_path):
    text = "ply\nformat ascii 1.0\ncomment TextureFile gone.png\nelement vertex 3\n"
    text += "property float x\nproperty float y\nproperty float z\nproperty float s\n"
    text += "property float t\nelement face 1\nproperty list uchar int vertex_indices\n"
    text += "end_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n"
    (tmp_path / "m.ply").write_text(text)
    return tmp_path / "m.ply", tmp_path / "m.ply", "gone.png"


def _missing_gltf_image(tmp_path, fixtures):
    doc = json.loads((fixtures / "capsule" / "capsule.gltf").read_text())
    doc["images"][0]["uri"] = "gone.png"
    shutil.copy(fixtures / "capsule" / "capsule.bin", tmp_path)
    (tmp_path / "m.gltf").write_text(json.dumps(doc))
    return tmp_path / "m.gltf", tmp_path / "m.gltf", "gone.png"


def _missing_usd_texture(tmp_path, fixtures, run):
    assert run("ingest", fixtures / "capsule" / "capsule.gltf", "-o", tmp_path / "src").code == 0
    stage = Usd.Stage.Open(str(tmp_path / "src" / "geom.usdc"))
    for p in stage.Traverse():
        if UsdShade.Shader(p) and UsdShade.Shader(p).GetInput("file"):
            UsdShade.Shader(p).GetInput("file").Set("./textures/gone.png")
    stage.GetRootLayer().Export(str(tmp_path / "m.usda"))
    return tmp_path / "m.usda", tmp_path / "m.usda", "./textures/gone.png"


MISSING = ["obj_texture", "obj_mtl", "ply_texture", "gltf_image", "usd_texture"]


def _make_missing(kind, tmp_path, fixtures, run):
    if kind == "gltf_image":
        return _missing_gltf_image(tmp_path, fixtures)
    if kind == "usd_texture":
        return _missing_usd_texture(tmp_path, fixtures, run)
    return {"obj_texture": _missing_obj_texture, "obj_mtl": _missing_mtl}.get(
        kind, _missing_ply_texture
    )(tmp_path)


@pytest.mark.parametrize("kind", MISSING)
def test_missing_file_is_an_error_unless_allowed(tmp_path, fixtures, run, kind):
    src, named_by, authored = _make_missing(kind, tmp_path, fixtures, run)
    out = tmp_path / "out"
    r = run("ingest", src, "-o", out)
    assert r.code == 3 and r.err.count("\n") == 1 and "Traceback" not in r.err
    assert r.err.startswith(f"suture: error: {named_by}: missing ")
    assert "use --allow-missing" in r.err and not out.exists()
    r = run("ingest", src, "-o", out, "--allow-missing")
    assert r.code == 0, r.err
    assert "warning:" in r.err and ("not found" in r.err or "missing" in r.err)
    stage = Usd.Stage.Open(str(out / "asset.usda"))
    mats = [p for p in stage.Traverse() if p.IsA(UsdShade.Material)]
    assert mats, "the material is kept"
    files = [
        UsdShade.Shader(p).GetInput("file").Get().path
        for p in stage.Traverse()
        if UsdShade.Shader(p) and UsdShade.Shader(p).GetInput("file")
    ]
    assert files == ([Path(authored).as_posix()] if authored else [])
    assert not (out / "textures").exists() or not any((out / "textures").iterdir())


def test_backslash_texture_path_in_usd_is_read_with_a_warning(tmp_path, fixtures, run):
    assert run("ingest", fixtures / "capsule" / "capsule.gltf", "-o", tmp_path / "src").code == 0
    stage = Usd.Stage.Open(str(tmp_path / "src" / "geom.usdc"))
    for p in stage.Traverse():
        if UsdShade.Shader(p) and UsdShade.Shader(p).GetInput("file"):
            UsdShade.Shader(p).GetInput("file").Set(".\\textures\\capsule_field.png")
    stage.GetRootLayer().Export(str(tmp_path / "src" / "win.usda"))
    r = run("ingest", tmp_path / "src" / "win.usda", "-o", tmp_path / "out")
    assert r.code == 0, r.err
    assert "uses backslashes; read as './textures/capsule_field.png'" in r.err
    assert (tmp_path / "out" / "textures" / "capsule_field.png").read_bytes() == (
        fixtures / "capsule" / "capsule_field.png"
    ).read_bytes()


def test_backslash_texture_path_in_obj_is_read_with_a_warning(tmp_path, fixtures, run):
    (tmp_path / "maps").mkdir()
    _png(fixtures, tmp_path / "maps" / "a.png")
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Kd maps\\a.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\n" + TRI + "usemtl a\nf 1/1 2/2 3/3\n")
    r = run("ingest", tmp_path / "m.obj", "-o", tmp_path / "out")
    assert r.code == 0 and "texture path 'maps\\a.png' uses backslashes" in r.err
    assert (tmp_path / "out" / "textures" / "a.png").is_file()


def test_convert_keeps_a_missing_texture_path_where_the_format_can(tmp_path, run):
    src, _, authored = _missing_obj_texture(tmp_path)
    r = run("convert", src, tmp_path / "x.gltf", "--allow-missing")
    assert r.code == 0, r.err
    doc = json.loads((tmp_path / "x.gltf").read_text())
    assert doc["images"] == [{"name": "gone", "uri": authored}]
    r = run("convert", src, tmp_path / "x.obj", "--allow-missing")
    assert (
        r.code == 0
        and r.out == "wrote " + ", ".join(str(tmp_path / n) for n in ("x.obj", "x.mtl")) + "\n"
    )
    assert f"map_Kd {authored}" in (tmp_path / "x.mtl").read_text()
    r = run("convert", src, tmp_path / "x.usdz", "--allow-missing")
    assert r.code == 3 and "a .usdz must hold its textures" in r.err
    assert not (tmp_path / "x.usdz").exists()
