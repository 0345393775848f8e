"""A glTF property holding another JSON type than the schema's (an array where a string goes, a
number where an object goes) is bad input naming the property: ingest exits 3 with one line and
writes nothing, validate reports it as the file's gltf/import finding. These inputs used to end in
an internal error (exit 4): an unhashable animation path, ``.get`` on a list."""

from __future__ import annotations

import base64
import copy
import json
import struct
from pathlib import Path

import pytest
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError
from suture.pipeline.ingest.gltf_json import read_document
from suture.pipeline.ingest.gltf_shape import check_shape

_BUF = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<2f", 0, 1)
_BUF += struct.pack("<6f", 0, 0, 0, 1, 0, 0)
DOC = {
    "asset": {"version": "2.0"},
    "scene": 0,
    "scenes": [{"nodes": [0]}],
    "nodes": [{"mesh": 0}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
    "buffers": [
        {"byteLength": len(_BUF),
         "uri": "data:application/octet-stream;base64," + base64.b64encode(_BUF).decode()}
    ],
    "bufferViews": [
        {"buffer": 0, "byteOffset": 0, "byteLength": 36},
        {"buffer": 0, "byteOffset": 36, "byteLength": 8},
        {"buffer": 0, "byteOffset": 44, "byteLength": 24},
    ],
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
         "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
        {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC3"},
    ],
    "animations": [
        {"channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
         "samplers": [{"input": 1, "output": 2, "interpolation": "LINEAR"}]}
    ],
}  # fmt: skip


def _anim(d):
    return d["animations"][0]


# (what is changed, the property named, what the message says it must be, and is)
CASES = [
    (lambda d: _anim(d)["channels"][0]["target"].update(path=["translation"]),
     "animations[0].channels[0].target.path", "a string", "an array"),
    (lambda d: _anim(d)["channels"][0]["target"].update(path={"a": 1}),
     "animations[0].channels[0].target.path", "a string", "an object"),
    (lambda d: _anim(d)["channels"][0].update(target=[0]),
     "animations[0].channels[0].target", "an object", "an array"),
    (lambda d: _anim(d)["channels"][0]["target"].update(node=[0]),
     "animations[0].channels[0].target.node", "a non-negative integer", "an array"),
    (lambda d: _anim(d)["channels"][0]["target"].update(node=-1),
     "animations[0].channels[0].target.node", "a non-negative integer", "-1"),
    (lambda d: _anim(d)["channels"][0].update(sampler=True),
     "animations[0].channels[0].sampler", "a non-negative integer", "true"),
    (lambda d: _anim(d)["samplers"][0].update(interpolation=["LINEAR"]),
     "animations[0].samplers[0].interpolation", "a string", "an array"),
    (lambda d: _anim(d).update(samplers={"a": 1}), "animations[0].samplers", "an array", "an object"),
    (lambda d: _anim(d).update(channels=[3]), "animations[0].channels[0]", "an object", "3"),
    (lambda d: _anim(d).update(name=["x"]), "animations[0].name", "a string", "an array"),
    (lambda d: d.update(animations=[7]), "animations[0]", "an object", "7"),
    (lambda d: d["nodes"][0].update(name=[1]), "nodes[0].name", "a string", "an array"),
    (lambda d: d["nodes"][0].update(extensions=[1]), "nodes[0].extensions", "an object", "an array"),
    (lambda d: d["nodes"][0].update(extensions={"KHR_lights_punctual": "x"}),
     "nodes[0].extensions.KHR_lights_punctual", "an object", "a string"),
    (lambda d: d["nodes"][0].update(extensions={"EXT_mesh_gpu_instancing": [1]}),
     "nodes[0].extensions.EXT_mesh_gpu_instancing", "an object", "an array"),
    (lambda d: d["nodes"][0].update(children=[0.5]), "nodes[0].children[0]", "a non-negative integer", "0.5"),
    (lambda d: d["nodes"][0].update(translation=[0, "1", 0]), "nodes[0].translation[1]", "a number", "a string"),
    (lambda d: d["meshes"][0]["primitives"][0].update(targets=[5]),
     "meshes[0].primitives[0].targets[0]", "an object", "5"),
    (lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(NORMAL=None),
     "meshes[0].primitives[0].attributes.NORMAL", "a non-negative integer", "null"),
    (lambda d: d.update(scene="0"), "scene", "a non-negative integer", "a string"),
    (lambda d: d.update(extensionsUsed=[["a"]]), "extensionsUsed[0]", "a string", "an array"),
    (lambda d: d.update(asset={"version": 2}), "asset.version", "a string", "2"),
]  # fmt: skip


def _write(tmp_path: Path, change) -> Path:
    doc = copy.deepcopy(DOC)
    change(doc)
    p = tmp_path / "bad.gltf"
    p.write_text(json.dumps(doc))
    return p


def test_the_document_the_cases_change_reads(tmp_path):
    p = tmp_path / "ok.gltf"
    p.write_text(json.dumps(DOC))
    a = ingest.load(p)
    assert len(a.meshes) == 1 and len(a.animations[0].channels) == 1


@pytest.mark.parametrize("change, where, must, found", CASES)
def test_ingest_refuses_a_wrong_type_naming_the_property(tmp_path, run, change, where, must, found):
    src = _write(tmp_path, change)
    before = src.read_bytes()
    out = tmp_path / "out"
    r = run("ingest", src, "-o", out)
    assert r.code == 3, r.err
    assert r.err == f"suture: error: {src}: malformed glTF: {where} must be {must}, not {found}\n"
    assert not out.exists() and src.read_bytes() == before


@pytest.mark.parametrize("change, where, must, found", CASES[:3])
def test_validate_reports_it_as_the_files_import_finding(tmp_path, run, change, where, must, found):
    src = _write(tmp_path, change)
    report = tmp_path / "r.json"
    r = run("validate", src, "--select", "gltf/import", "--report-json", report, "-q")
    assert r.code == 1 and "Traceback" not in r.err and "internal" not in r.err, r.err
    (asset,) = json.loads(report.read_text())["assets"]
    messages = [f["message"] for f in asset["findings"] if f["rule"] == "gltf/import"]
    assert any(f"{where} must be {must}, not {found}" in m for m in messages), messages


def test_every_corpus_gltf_but_the_invalid_ones_has_the_schemas_types(corpus):
    category = {}
    for line in (corpus / "MANIFEST.tsv").read_text().splitlines()[1:]:
        cols = line.split("\t")
        category[cols[0]] = cols[1]
    checked = 0
    for p in sorted(corpus.rglob("*")):
        if p.suffix.lower() not in (".gltf", ".glb"):
            continue
        try:
            doc, _ = read_document(p)
        except InputError:
            continue  # not a readable container: refused before this check
        rel = str(p.relative_to(corpus))
        if category.get(rel) == "invalid":
            continue
        check_shape(doc, p)
        checked += 1
    assert checked >= 30


def test_attribute_counts_are_checked_before_any_accessor_is_decoded(tmp_path, run):
    """A zero-filled accessor (no bufferView) of 2^31 UVs beside 3 points: 16 GiB of zeros were
    made before the counts were compared (43 s, 16 GB at peak); now refused from the JSON."""
    doc = copy.deepcopy(DOC)
    doc["accessors"].append({"componentType": 5126, "count": 1 << 31, "type": "VEC2"})
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = 3
    doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": 2}]
    src = tmp_path / "bomb.gltf"
    src.write_text(json.dumps(doc))
    r = run("inspect", src)
    assert r.code == 3
    assert r.err == (
        f"suture: error: {src}: mesh 0 primitive 0: attribute TEXCOORD_0 has 2147483648 elements, "
        "POSITION has 3\n"
    )
    del doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
    src.write_text(json.dumps(doc))  # a morph target of 2 points for 3
    r = run("inspect", src)
    assert r.code == 3 and r.err.endswith(
        ": morph target 0 POSITION has 2 elements, POSITION has 3\n"
    )


def test_triangles_and_drawn_vertices_are_limited_before_indices_are_made(tmp_path, run):
    """Zero-filled index accessors (no bufferView) of 2^31 indices: 715M triangles of zeros, or
    2^31 line vertices, were made whole (the machine ran out of memory); now the triangles
    counted from the JSON meet max_triangles and the line vertices max_memory first."""
    doc = copy.deepcopy(DOC)
    doc["accessors"].append({"componentType": 5125, "count": 1 << 31, "type": "SCALAR"})
    doc["meshes"][0]["primitives"][0]["indices"] = 3
    src = tmp_path / "bomb.gltf"
    src.write_text(json.dumps(doc))
    r = run("inspect", src)
    assert r.code == 3 and r.err.startswith(
        f"suture: error: {src}: 715827882 triangles, over the max_triangles limit of 100000000"
    )
    doc["meshes"][0]["primitives"][0]["mode"] = 1  # lines
    src.write_text(json.dumps(doc))
    r = run("inspect", src)
    assert r.code == 3 and r.err.startswith(
        f"suture: error: {src}: mesh 0 primitive 0 (2147483648 vertices drawn) needs 64 GiB, "
        "over the max_memory limit"
    )


@pytest.mark.parametrize("version", ["1.0", "1.1", "0.8"])
def test_a_gltf_1_document_is_refused_as_such(tmp_path, run, version):
    """Its arrays are objects keyed by name: 'meshes must be an array, not an object' said less."""
    src = tmp_path / "v1.gltf"
    src.write_text(json.dumps({"asset": {"version": version}, "meshes": {"m": {"primitives": []}}}))
    r = run("inspect", src)
    assert r.code == 3
    assert (
        r.err == f"suture: error: {src}: glTF {version} is not supported: suture reads glTF 2.0\n"
    )
