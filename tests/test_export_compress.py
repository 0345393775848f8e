"""export --compress meshopt|draco: valid glTF (Khronos validator), smaller, and the same geometry
when decoded independently (three.js's MeshoptDecoder; Draco's reference decoder via DracoPy)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline import ingest
from suture.pipeline.export import WriteOptions
from suture.pipeline.export.stage import ExportOptions, export_file
from suture.pipeline.ingest import gltf_json

from tests.evaluate import diagonal, khronos, set_distance, three_available, three_points
from tests.test_export_skel import _generated

needs_three = pytest.mark.skipif(not three_available(), reason="three (npm) is not installed")


def _export(src: Path, out: Path, compress: str | None) -> dict:
    """Exports; 0 validator errors and no warning codes the source lacks."""
    export_file(src, out, ExportOptions(write=WriteOptions(force=True, compress=compress)))
    before, after = khronos(src), khronos(out)
    assert after["errors"] == 0, after
    assert after["codes"] <= before["codes"], after["codes"]
    return gltf_json.read_document(out)[0]


def _geometry_bytes(path: Path) -> int:
    """Stored bytes of the bufferViews that hold no image (a meshopt view's compressed data)."""
    doc = gltf_json.read_document(path)[0]
    images = {i["bufferView"] for i in doc.get("images", []) if "bufferView" in i}
    stored = [
        v.get("extensions", {}).get("EXT_meshopt_compression", v)["byteLength"]
        for i, v in enumerate(doc["bufferViews"])
        if i not in images
    ]
    return sum(stored)


def _world(asset) -> np.ndarray:
    return np.concatenate(
        [
            (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3]
            for i, m in enumerate(asset.meshes)
            for w in asset.placements(i)
        ]
    )


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_meshopt_is_lossless_and_smaller(fixtures, tmp_path, suffix):
    src = fixtures / "torus.glb"
    plain, packed = tmp_path / f"plain{suffix}", tmp_path / f"packed{suffix}"
    _export(src, plain, None)
    doc = _export(src, packed, "meshopt")
    assert doc["extensionsRequired"] == ["EXT_meshopt_compression"]
    assert doc["buffers"][1]["extensions"]["EXT_meshopt_compression"]["fallback"] is True
    modes = sorted(
        v["extensions"]["EXT_meshopt_compression"]["mode"]
        for v in doc["bufferViews"]
        if "extensions" in v
    )
    assert modes[0] == "ATTRIBUTES" and "TRIANGLES" in modes

    def size(p: Path) -> int:
        return p.stat().st_size + sum(f.stat().st_size for f in p.parent.glob(p.stem + ".bin"))

    assert size(packed) < 0.9 * size(plain), (size(packed), size(plain))
    if suffix == ".glb":  # lossless codecs on float data: 42984 -> 24900-odd bytes
        assert _geometry_bytes(packed) < 0.65 * _geometry_bytes(plain)
    a, b = ingest.load(plain), ingest.load(packed)
    assert np.array_equal(a.meshes[0].points, b.meshes[0].points)
    # the index codec may rotate a triangle's corners (same winding): compare rotated to the
    # smallest point first, with each corner's UV
    assert np.array_equal(_corners(a.meshes[0]), _corners(b.meshes[0]))
    if three_available():
        _, (p0,) = three_points(plain, -1, [0.0])
        _, (p1,) = three_points(packed, -1, [0.0])
        assert set_distance(p0, p1) == 0.0


def _corners(mesh) -> np.ndarray:
    """Per triangle, its (point, u, v) corners from the smallest point on, triangles sorted."""
    tri = mesh.triangles
    uv = mesh.uv_sets["st"].corners().reshape(-1, 3, 2)
    k = np.argmin(tri, axis=1)[:, None]
    order = (k + np.arange(3)) % 3
    rows = np.arange(len(tri))[:, None]
    c = np.concatenate([tri[rows, order][..., None], uv[rows, order]], axis=2).reshape(len(tri), 9)
    return c[np.lexsort(c.T[::-1])]


@needs_three
def test_meshopt_skinned_and_morphed_clip_evaluates_the_same(tmp_path):
    src = _generated(tmp_path / "gen.gltf")
    out = tmp_path / "packed.glb"
    doc = _export(src, out, "meshopt")
    assert "EXT_meshopt_compression" in doc["extensionsRequired"]
    times = [0.0, 0.4, 0.9]
    for clip in (0, 1):
        _, ref = three_points(src, clip, times)
        _, got = three_points(out, clip, times)
        for r, g in zip(ref, got, strict=True):
            assert set_distance(r, g) <= 1e-5 * diagonal(r)


def test_draco_geometry_within_its_quantization(fixtures, tmp_path):
    src = fixtures / "torus.glb"
    plain, packed = tmp_path / "plain.glb", tmp_path / "packed.glb"
    _export(src, plain, None)
    doc = _export(src, packed, "draco")
    assert doc["extensionsRequired"] == ["KHR_draco_mesh_compression"]
    (prim,) = doc["meshes"][0]["primitives"]
    ext = prim["extensions"]["KHR_draco_mesh_compression"]
    assert sorted(ext["attributes"]) == sorted(prim["attributes"])
    assert all("bufferView" not in doc["accessors"][i] for i in prim["attributes"].values())
    assert _geometry_bytes(packed) < 0.35 * _geometry_bytes(plain)  # 11970 against 42984
    a, b = ingest.load(plain), ingest.load(packed)
    ma, mb = a.meshes[0], b.meshes[0]
    assert len(ma.triangles) == len(mb.triangles)
    span = np.ptp(ma.points, axis=0).max()
    assert set_distance(_world(a), _world(b)) <= span * 2.0**-15
    # Draco reorders vertices: each corner's position with its UV, as a set, within quantization
    ca = np.c_[ma.points[ma.triangles.reshape(-1)] / span, ma.uv_sets["st"].corners()]
    cb = np.c_[mb.points[mb.triangles.reshape(-1)] / span, mb.uv_sets["st"].corners()]
    assert set_distance(ca, cb) <= 2.0**-13


def test_draco_keeps_morphed_primitives_plain(tmp_path):
    src = _generated(tmp_path / "gen.gltf")
    out = tmp_path / "packed.glb"
    doc = _export(src, out, "draco")
    prims = [p for m in doc["meshes"] for p in m["primitives"]]
    morphed = [p for p in prims if p.get("targets")]
    assert morphed and all("extensions" not in p for p in morphed)
    assert any("KHR_draco_mesh_compression" in p.get("extensions", {}) for p in prims)
    a, b = ingest.load(src), ingest.load(out)
    assert [len(s.joints) for s in a.skins] == [len(s.joints) for s in b.skins]
    assert set_distance(_world(a), _world(b)) <= diagonal(_world(a)) * 2.0**-15


def test_corpus_cesium_man_draco(corpus, tmp_path):
    src = corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    out = tmp_path / "man.glb"
    export_file(src, out, ExportOptions(write=WriteOptions(compress="draco")))
    before, after = khronos(src), khronos(out)
    assert after["errors"] == 0 and after["codes"] <= before["codes"] | {"UNSUPPORTED_EXTENSION"}
    a, b = ingest.load(src), ingest.load(out)
    (ma,), (mb,) = a.meshes, b.meshes
    span = np.ptp(ma.points, axis=0).max()
    assert set_distance(ma.points, mb.points) <= span * 2.0**-15
    # Draco reorders vertices: each point with its joints and weights, as a set (a joint that
    # differs puts a row 1 away)
    ra = np.c_[ma.points / span, ma.skin.indices, ma.skin.weights]
    rb = np.c_[mb.points / span, mb.skin.indices, mb.skin.weights]
    assert set_distance(ra, rb) <= 2.0**-14
    assert len(b.animations) == len(a.animations) == 1
    assert out.stat().st_size < src.stat().st_size


def test_compress_flag_errors(fixtures, tmp_path, run):
    r = run("export", fixtures / "torus.glb", "-o", tmp_path / "t.obj", "--compress", "draco")
    assert r.code == 2 and "--compress applies to glTF output, not .obj" in r.err
    r = run("export", fixtures / "torus.glb", "-o", tmp_path / "t.glb", "--compress", "zip")
    assert r.code == 2 and not (tmp_path / "t.glb").exists()
    r = run("export", fixtures / "torus.glb", "-o", tmp_path / "t.glb", "--compress", "meshopt")
    assert r.code == 0 and json.loads(
        json.dumps(gltf_json.read_document(tmp_path / "t.glb")[0]["extensionsUsed"])
    ) == ["EXT_meshopt_compression"]
