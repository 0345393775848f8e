"""Compressed glTF in: KHR_draco_mesh_compression and EXT_meshopt_compression (+ KHR_mesh_quantization)
decode to the same geometry as the uncompressed Khronos Box, travel through USD and export plain."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest import gltf_json
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import diagonal, khronos, set_distance

BOX = "draco/testdata/Box/glTF_Binary/Box.glb"
COMPRESSED = [
    "draco/testdata/Box/glTF_Binary/Box_Draco.glb",
    "gltf-transform/BoxDraco.gltf",
    "gltf-transform/BoxMeshopt.gltf",
    "gltf-transform/BoxMeshopt.glb",
]


def _world(asset) -> np.ndarray:
    return np.concatenate(
        [
            (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3]
            for i, m in enumerate(asset.meshes)
            for w in asset.placements(i)
        ]
    )


def _normals(asset) -> np.ndarray:
    return np.concatenate([m.normals.corners() for m in asset.meshes])


@pytest.mark.parametrize("name", COMPRESSED)
def test_compressed_box_matches_the_plain_box(name, corpus, tmp_path):
    ref = ingest.load(corpus / BOX)
    src = corpus / name
    a = ingest.load(src)
    assert a.warnings == []
    assert [len(m.triangles) for m in a.meshes] == [len(m.triangles) for m in ref.meshes] == [12]
    scale = diagonal(_world(ref))
    assert set_distance(_world(ref), _world(a)) <= 1e-6 * scale
    # per-corner normals agree too (octahedral-filtered meshopt normals within 8-bit precision)
    assert set_distance(_normals(ref), _normals(a)) <= 2e-2
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    assert validate_asset(asset).ok
    out = tmp_path / "out.glb"
    export_file(asset, out)
    report = khronos(out)
    assert report["errors"] == 0 and report["warnings"] == 0, report
    doc, _ = gltf_json.read_document(out)
    assert "extensionsRequired" not in doc and "compression" not in json.dumps(doc)
    assert set_distance(_world(ref), _world(ingest.load(out))) <= 1e-6 * scale


def test_draco_sparse_mesh(corpus, tmp_path):
    """Draco attributes beside a plain (zero, no bufferView) JOINTS_0 accessor."""
    src = corpus / "gltf-transform/DracoSparseMesh.gltf"
    a = ingest.load(src)
    (m,) = a.meshes
    assert len(m.triangles) == 102 and m.tangents is not None and "st" in m.uv_sets
    assert a.warnings == ["mesh 0 primitive 0: JOINTS/WEIGHTS on a node without a skin not carried"]
    doc = json.loads(src.read_text())
    lo, hi = np.array(doc["accessors"][1]["min"]), np.array(doc["accessors"][1]["max"])
    assert m.points.min(0) == pytest.approx(lo, abs=1e-7)
    assert m.points.max(0) == pytest.approx(hi, abs=1e-7)
    out = tmp_path / "out.glb"
    export_file(src, out)
    before, after = khronos(src), khronos(out)
    assert after["errors"] == 0
    assert after["codes"] <= before["codes"] - {"UNSUPPORTED_EXTENSION"} | {"UNUSED_OBJECT"}


def _copy(corpus: Path, tmp: Path, name: str) -> Path:
    src = corpus / "gltf-transform" / name
    shutil.copy(src, tmp / name)
    doc = json.loads(src.read_text())
    for b in doc["buffers"]:
        if "uri" in b:
            shutil.copy(src.parent / b["uri"], tmp / b["uri"])
    return tmp / name


def test_corrupt_draco_data_is_one_line_error(corpus, tmp_path, run):
    path = _copy(corpus, tmp_path, "BoxDraco.gltf")
    (tmp_path / "0.bin").write_bytes(b"\x07" * 118)
    with pytest.raises(InputError, match="mesh 0 primitive 0: Draco data does not decode"):
        ingest.load(path)
    r = run("ingest", path, "-o", tmp_path / "a")
    assert r.code == 3 and len(r.err.strip().splitlines()) == 1
    assert "BoxDraco.gltf" in r.err and not (tmp_path / "a").exists()


def test_meshopt_count_mismatch_is_refused(corpus, tmp_path):
    path = _copy(corpus, tmp_path, "BoxMeshopt.gltf")
    doc = json.loads(path.read_text())
    doc["bufferViews"][2]["extensions"]["EXT_meshopt_compression"]["count"] = 1 << 20
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="bufferView 2: meshopt data"):
        ingest.load(path)
    doc["bufferViews"][2]["extensions"]["EXT_meshopt_compression"]["count"] = 24
    doc["bufferViews"][2]["extensions"]["EXT_meshopt_compression"]["byteLength"] = 4096
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="runs past the end of buffer 0"):
        ingest.load(path)


@pytest.mark.parametrize("name", ["BoxDraco.gltf", "BoxMeshopt.gltf"])
def test_decompressed_size_is_checked_before_decoding(corpus, tmp_path, run, name):
    """A count claiming 2^31 elements is refused from the document, in under 100 MB, before the
    decoder allocates (Draco: the accessors the data must fill; meshopt: count x byteStride)."""
    path = _copy(corpus, tmp_path, name)
    doc = json.loads(path.read_text())
    if "Draco" in name:
        doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"] = (
            2**31
        )
    else:
        doc["bufferViews"][2]["extensions"]["EXT_meshopt_compression"]["count"] = 2**31
    path.write_text(json.dumps(doc))
    r = run("inspect", path, "--max-memory", "1G")
    assert r.code == 3 and r.err.count("\n") == 1 and r.err.startswith(f"suture: error: {path}: ")
    assert "over the max_memory limit of 1 GiB" in r.err, r.err
