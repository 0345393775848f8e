"""The path rules, per reader: nothing outside the input's folder is opened without
--allow-external (symlinks resolved first), and only regular files are read."""

from __future__ import annotations

import json
import os
import shutil
import time

import pytest
from pxr import Sdf, Usd, UsdShade

SECRET = b"SECRET-OUTSIDE-BYTES"
OBJ = "mtllib {mtl}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl a\nf 1/1 2/2 3/3\n"


def _outside(tmp_path, fixtures, name: str) -> os.PathLike:
    """A file outside the input folder: a real PNG (with a marker appended) or a small text."""
    out = tmp_path / "outside"
    out.mkdir(exist_ok=True)
    p = out / name
    if name.endswith(".png"):
        p.write_bytes((fixtures / "capsule" / "capsule_field.png").read_bytes() + SECRET)
    return p


def _ref(kind: str, inner, target) -> str:
    """How the input names ``target``: absolutely, by ../, or through a symlink in its folder."""
    if kind == "absolute":
        return str(target)
    if kind == "dotdot":
        return f"../outside/{target.name}"
    link = inner / f"link_{target.name}"
    link.symlink_to(target)
    return link.name


def _obj_texture(tmp_path, fixtures, inner, kind):
    ref = _ref(kind, inner, _outside(tmp_path, fixtures, "secret.png"))
    (inner / "m.mtl").write_text(f"newmtl a\nmap_Kd {ref}\n")
    (inner / "m.obj").write_text(OBJ.format(mtl="m.mtl"))
    return inner / "m.obj", inner / "m.mtl"


def _obj_mtllib(tmp_path, fixtures, inner, kind):
    lib = _outside(tmp_path, fixtures, "lib.mtl")
    lib.write_text("newmtl a\nKd 1 0 0\n" + SECRET.decode() + "\n")
    (inner / "m.obj").write_text(OBJ.format(mtl=_ref(kind, inner, lib)))
    return inner / "m.obj", inner / "m.obj"


def _ply_texture(tmp_path, fixtures, inner, kind):
    ref = _ref(kind, inner, _outside(tmp_path, fixtures, "secret.png"))
    text = (
        (fixtures / "quad.ply").read_text().replace("ply\n", f"ply\ncomment TextureFile {ref}\n", 1)
    )
    (inner / "q.ply").write_text(text)
    return inner / "q.ply", inner / "q.ply"


def _gltf(fixtures, inner, **uris):
    doc = json.loads((fixtures / "capsule" / "capsule.gltf").read_text())
    doc["buffers"][0]["uri"] = uris.get("buffer", "capsule.bin")
    doc["images"][0]["uri"] = uris.get("image", "capsule_field.png")
    for name in ("capsule.bin", "capsule_field.png"):
        shutil.copy(fixtures / "capsule" / name, inner / name)
    (inner / "c.gltf").write_text(json.dumps(doc))
    return inner / "c.gltf", inner / "c.gltf"


def _gltf_image(tmp_path, fixtures, inner, kind):
    return _gltf(
        fixtures, inner, image=_ref(kind, inner, _outside(tmp_path, fixtures, "secret.png"))
    )


def _gltf_buffer(tmp_path, fixtures, inner, kind):
    target = _outside(tmp_path, fixtures, "secret.bin")
    target.write_bytes((fixtures / "capsule" / "capsule.bin").read_bytes() + SECRET)
    return _gltf(fixtures, inner, buffer=_ref(kind, inner, target))


def _usd_asset(fixtures, tmp_path, run):
    """An ingested capsule: a USD whose texture can be repointed."""
    folder = tmp_path / "ingested"
    if not folder.exists():
        assert run("ingest", fixtures / "capsule" / "capsule.gltf", "-o", folder).code == 0
    return folder


def _usd_texture(tmp_path, fixtures, inner, kind, run):
    folder = _usd_asset(fixtures, tmp_path, run)
    ref = _ref(kind, inner, _outside(tmp_path, fixtures, "secret.png"))
    stage = Usd.Stage.Open(str(folder / "geom.usdc"))
    for prim in stage.Traverse():
        sh = UsdShade.Shader(prim)
        if sh and sh.GetInput("file"):
            sh.GetInput("file").Set(Sdf.AssetPath(ref))
    stage.GetRootLayer().Export(str(inner / "a.usda"))
    return inner / "a.usda", inner / "a.usda"


def _usd_composed(arc: str):
    def make(tmp_path, fixtures, inner, kind, run):
        folder = _usd_asset(fixtures, tmp_path, run)
        target = _outside(tmp_path, fixtures, "geom.usda")
        layer = Sdf.Layer.FindOrOpen(str(folder / "geom.usdc"))
        layer.Export(str(target))
        ref = _ref(kind, inner, target)
        prim = {"subLayers": "", "references": f"(\n    references = @{ref}@\n)", "payload": ""}
        prim["payload"] = f"(\n    payload = @{ref}@\n)"
        head = f"(\n    subLayers = [@{ref}@]\n)\n" if arc == "subLayers" else ""
        body = "" if arc == "subLayers" else f'def Xform "W" {prim[arc]}\n{{\n}}\n'
        (inner / "a.usda").write_text(f"#usda 1.0\n{head}{body}")
        return inner / "a.usda", inner / "a.usda"

    return make


READERS = {
    "obj_mtllib": _obj_mtllib,
    "obj_mtl_texture": _obj_texture,
    "ply_texture": _ply_texture,
    "gltf_buffer": _gltf_buffer,
    "gltf_image": _gltf_image,
    "usd_texture": _usd_texture,
    "usd_sublayer": _usd_composed("subLayers"),
    "usd_reference": _usd_composed("references"),
    "usd_payload": _usd_composed("payload"),
}


def _make(reader, tmp_path, fixtures, kind, run):
    inner = tmp_path / "in"
    inner.mkdir()
    make = READERS[reader]
    if reader.startswith("usd"):
        return make(tmp_path, fixtures, inner, kind, run)
    return make(tmp_path, fixtures, inner, kind)


def _no_secret_under(folder) -> None:
    for p in folder.rglob("*") if folder.exists() else ():
        if p.is_file() and not p.is_symlink():
            assert SECRET not in p.read_bytes(), p


@pytest.mark.parametrize("kind", ["absolute", "dotdot", "symlink"])
@pytest.mark.parametrize("reader", sorted(READERS))
def test_outside_path_refused_without_allow_external(tmp_path, fixtures, run, reader, kind):
    src, named_by = _make(reader, tmp_path, fixtures, kind, run)
    out = tmp_path / "out"
    for args in (("convert", src, out / "x.gltf"), ("ingest", src, "-o", out / "asset")):
        r = run(*args)
        assert r.code == 3, r.err
        assert r.err.count("\n") == 1 and "Traceback" not in r.err
        assert r.err.startswith(f"suture: error: {named_by}: ")
        problem = "is absolute" if kind == "absolute" else "escapes the input's folder"
        assert problem in r.err and "use --allow-external" in r.err
        assert not out.exists()
    _no_secret_under(tmp_path / "in")


@pytest.mark.parametrize("reader", ["obj_mtl_texture", "ply_texture", "gltf_image", "usd_texture"])
def test_outside_texture_read_with_allow_external(tmp_path, fixtures, run, reader):
    src, _ = _make(reader, tmp_path, fixtures, "dotdot", run)
    r = run("ingest", src, "-o", tmp_path / "asset", "--allow-external")
    assert r.code == 0, r.err
    (tex,) = (tmp_path / "asset" / "textures").iterdir()
    assert tex.read_bytes().endswith(SECRET)


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/urandom", "fifo"])
def test_mtl_must_be_a_regular_file(tmp_path, run, special):
    if special == "fifo":
        os.mkfifo(tmp_path / "fifo.mtl")
        special = "fifo.mtl"
    (tmp_path / "m.obj").write_text(OBJ.format(mtl=special))
    t = time.monotonic()
    r = run("inspect", tmp_path / "m.obj", "--allow-external")
    assert time.monotonic() - t < 10  # at once, never reading a device or waiting on a FIFO
    assert r.code == 3 and "is not a regular file" in r.err
    assert r.err.startswith(f"suture: error: {tmp_path / 'm.obj'}: material library")


@pytest.mark.parametrize("ext", [".glb", ".gltf", ".obj", ".stl", ".ply", ".off"])
def test_device_as_input_is_refused(tmp_path, run, ext):
    link = tmp_path / f"zero{ext}"
    link.symlink_to("/dev/zero")
    r = run("inspect", link)
    assert r.code == 3 and "is not a regular file (a character device)" in r.err


def test_texture_name_too_long_is_a_bad_input(tmp_path, run):
    (tmp_path / "m.mtl").write_text(f"newmtl a\nmap_Kd {'x' * 300}.png\n")
    (tmp_path / "m.obj").write_text(OBJ.format(mtl="m.mtl"))
    r = run("inspect", tmp_path / "m.obj")
    assert r.code == 3 and "(File name too long)" in r.err
    assert r.err.startswith(f"suture: error: {tmp_path / 'm.mtl'}: cannot read texture")


def test_usd_attribute_of_unknown_or_wrong_type_is_a_bad_input(tmp_path, run):
    mesh = '#usda 1.0\ndef Mesh "m"\n{{\n int[] faceVertexCounts = [3]\n'
    mesh += " int[] faceVertexIndices = [0, 1, 2]\n {decl} points = {value}\n}}\n"
    for i, (decl, value, message) in enumerate(
        [
            ("point1f[]", "[(0, 0, 0), (1, 0, 0), (0, 1, 0)]", "unknown value type 'point1f[]'"),
            (
                "float2[]",
                "[(0, 0), (1, 0), (0, 1)]",
                "declared float2[], its schema says point3f[]",
            ),
            ("float", "1", "declared float, its schema says point3f[]"),
        ]
    ):
        p = tmp_path / f"m{i}.usda"  # a name of its own: the runner's exc_info keeps a layer open
        p.write_text(mesh.format(decl=decl, value=value))
        r = run("inspect", p)
        assert r.code == 3 and r.err.strip() == f"suture: error: {p}: /m.points: {message}"
    p = tmp_path / "wider.usda"
    p.write_text(mesh.format(decl="double3[]", value="[(0, 0, 0), (1, 0, 0), (0, 1, 0)]"))
    assert run("inspect", p).code == 0  # another width of the same shape reads as the schema's
