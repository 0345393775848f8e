"""Inputs that once ended in exit 4 (an unguarded conversion in a reader or writer): each is exit 3
with one line naming the file, for inspect and convert alike."""

from __future__ import annotations

import copy
import json

import pytest

from tests.conftest import FIXTURES

BASE = json.loads((FIXTURES / "malformed" / "valid_triangle.gltf").read_text())


def _material(**pbr) -> dict:
    doc = copy.deepcopy(BASE)
    doc["materials"] = [{"pbrMetallicRoughness": pbr}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    return doc


def _set(path: list, value) -> dict:
    doc = copy.deepcopy(BASE)
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return doc


def _nested(depth: int) -> str:
    """The document with extras nested ``depth`` arrays deep (as text: json.dumps would recurse)."""
    text = json.dumps({**BASE, "extras": {"deep": "X"}})
    return text.replace('"X"', "[" * depth + "]" * depth)


def _transform(offset) -> dict:
    doc = _material(baseColorTexture={"index": 0})
    doc["images"] = [{"uri": "data:image/png;base64,"}]
    doc["textures"] = [{"source": 0}]
    info = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
    info["extensions"] = {"KHR_texture_transform": {"offset": offset}}
    return doc


GLTF = {
    "baseColorFactor_short": (_material(baseColorFactor=[1, 1]), "baseColorFactor must be 4 finite numbers"),
    "baseColorFactor_text": (_material(baseColorFactor=["a", 1, 1, 1]), "baseColorFactor[0] must be a number, not a string"),
    "texture_transform_offset": (_transform([1]), "KHR_texture_transform offset must be 2 finite numbers"),
    "buffer_uri_nul": (_set(["buffers", 0, "uri"], "x%00.bin"), "contains a NUL byte"),
    "extras_990_deep": (_nested(990), "JSON nested deeper than the max_json_depth limit of 128"),
    "negative_byteOffset": (_set(["accessors", 0, "byteOffset"], -4), "byteOffset must be a non-negative integer"),
    "negative_byteStride": (_set(["bufferViews", 0, "byteStride"], -12), "byteStride must be 4..252"),
    "position_byte": (_set(["accessors", 0, "componentType"], 5120), "POSITION must be a VEC3 of FLOAT"),
    "position_uint": (_set(["accessors", 0, "componentType"], 5125), "POSITION must be a VEC3 of FLOAT"),
    "unknown_required": (_set(["extensionsRequired"], ["EXT_from_the_future"]),
                         "requires extension EXT_from_the_future, which suture cannot read"),
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(GLTF))
def test_gltf_field_errors_are_exit_3(tmp_path, run, name):
    doc, message = GLTF[name]
    src = tmp_path / f"{name}.gltf"
    src.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    for args in (("inspect", src), ("convert", src, tmp_path / "out.glb")):
        r = run(*args)
        assert r.code == 3, r.err
        assert r.err.count("\n") == 1 and "Traceback" not in r.err
        assert r.err.startswith(f"suture: error: {src}: ") and message in r.err
    assert not (tmp_path / "out.glb").exists()


OBJ = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n"
MTL = {
    "Kd abc": "line 2: Kd takes 1 or 3 finite numbers, not 'abc'",
    "Ns": "line 2: Ns takes 1 finite number, not ''",
    "d": "line 2: d takes 1 finite number, not ''",
    "Kd 1 nan 1": "line 2: Kd takes 1 or 3 finite numbers, not '1 nan 1'",
}


@pytest.mark.parametrize("line", sorted(MTL))
def test_mtl_value_errors_are_exit_3(tmp_path, run, line):
    (tmp_path / "m.mtl").write_text(f"newmtl a\n{line}\n")
    (tmp_path / "m.obj").write_text(OBJ)
    r = run("convert", tmp_path / "m.obj", tmp_path / "out.gltf")
    assert r.code == 3 and r.err == f"suture: error: {tmp_path / 'm.mtl'}: {MTL[line]}\n"


def test_mtl_single_kd_is_grey_and_converts(tmp_path, run):
    (tmp_path / "m.mtl").write_text("newmtl a\nKd 0.5\n")
    (tmp_path / "m.obj").write_text(OBJ)
    r = run("convert", tmp_path / "m.obj", tmp_path / "out.gltf")
    assert r.code == 0, r.err
    (mat,) = json.loads((tmp_path / "out.gltf").read_text())["materials"]
    assert mat["pbrMetallicRoughness"]["baseColorFactor"] == [0.5, 0.5, 0.5, 1.0]


def test_obj_index_past_int64_is_exit_3(tmp_path, run):
    (tmp_path / "big.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n")
    r = run("inspect", tmp_path / "big.obj")
    assert r.code == 3 and r.err.startswith(
        f"suture: error: {tmp_path / 'big.obj'}: line 4: face v"
    )
    assert "out of range" in r.err and r.err.count("\n") == 1


@pytest.mark.parametrize(
    "doc, problem",
    [
        ({"accessors": [{"componentType": [5126], "type": "VEC3", "count": 1}]}, "componentType"),
        (
            {"accessors": [{"componentType": 5126, "type": {"v": 3}, "count": 1}]},
            r"accessors\[0\].type must be a string, not an object",
        ),
    ],
)
def test_gltf_fields_of_the_wrong_json_kind_are_bad_input(tmp_path, doc, problem):
    import json as _json

    from suture.pipeline import ingest
    from suture.pipeline.core.errors import InputError

    p = tmp_path / "odd.gltf"
    p.write_text(_json.dumps({"asset": {"version": "2.0"}, **doc}))
    with pytest.raises(InputError, match=problem):
        ingest.load(p)
