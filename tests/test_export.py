"""Fidelity: glTF -> USD -> glTF, OBJ -> USD, and byte-identical outputs."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline import ingest
from suture.pipeline.core.topology import seam_edge_count
from suture.pipeline.ingest import gltf_json
from suture.pipeline.ingest.gltf import trs_matrix

from tests.conftest import node_validator


def gltf_arrays(path: Path) -> dict:
    """Per-primitive corner arrays straight from the file, through the native loader."""
    from suture import _native

    doc, binary = gltf_json.read_document(path)
    nat = _native.load_gltf(str(path), binary, False)
    out = {}
    for mesh in doc["meshes"]:
        for pj, prim in enumerate(mesh["primitives"]):
            idx = nat.accessor_indices(prim["indices"])
            a = prim["attributes"]
            out[(mesh.get("name"), pj)] = {
                "pos": nat.accessor_float(a["POSITION"])[idx],
                "uv": nat.accessor_float(a["TEXCOORD_0"])[idx] if "TEXCOORD_0" in a else None,
                "normal": nat.accessor_float(a["NORMAL"])[idx] if "NORMAL" in a else None,
            }
    return out, doc


def _roundtrip(src: Path, tmp_path: Path, run) -> Path:
    asset = tmp_path / "asset"
    assert run("ingest", src, "-o", asset).code == 0
    out = tmp_path / "back.gltf"
    r = run("export", asset, "-o", out)
    assert r.code == 0, r.err
    return out


def _sorted_corners(arrs: dict) -> np.ndarray:
    """Corners keyed by (position, uv) and sorted, so comparison ignores triangle order."""
    tri = (
        np.concatenate([arrs["pos"], arrs["uv"]], axis=1) if arrs["uv"] is not None else arrs["pos"]
    )
    t = tri.reshape(-1, 3, tri.shape[1])
    t = np.sort(t.view(np.dtype((np.void, t.dtype.itemsize * t.shape[2]))).reshape(-1, 3), axis=1)
    return np.sort(t.reshape(-1))


@pytest.mark.parametrize("name", ["torus.glb", "capsule/capsule.gltf", "two_meshes.gltf"])
def test_gltf_usd_gltf_keeps_geometry_bit_exact(fixtures, tmp_path, run, name):
    src = fixtures / name
    before, doc0 = gltf_arrays(src)
    after, doc1 = gltf_arrays(_roundtrip(src, tmp_path, run))
    assert sorted(before) == sorted(after)
    for key in before:
        a, b = before[key], after[key]
        assert a["pos"].shape == b["pos"].shape  # same triangle count
        np.testing.assert_array_equal(a["pos"], b["pos"])  # same triangles in the same order
        if a["uv"] is not None:
            assert a["uv"].tobytes() == b["uv"].tobytes()  # every corner's UV, bit for bit
        if a["normal"] is not None:
            np.testing.assert_allclose(a["normal"], b["normal"], atol=1e-6)


def test_roundtrip_keeps_materials_textures_and_transforms(fixtures, tmp_path, run):
    src = fixtures / "two_meshes.gltf"
    _, doc0 = gltf_arrays(src)
    _, doc1 = gltf_arrays(_roundtrip(src, tmp_path, run))
    for m0, m1 in zip(doc0["materials"], doc1["materials"], strict=True):
        defaults = {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 1.0, "roughnessFactor": 1.0}
        for k, d in defaults.items():
            want = m0["pbrMetallicRoughness"].get(k, d)
            assert m1["pbrMetallicRoughness"].get(k, d) == pytest.approx(want, abs=1e-7)
    assert doc1["materials"][1]["extensions"] == {"EXT_suture_unknown": {"note": "passed through"}}
    assert "EXT_suture_unknown" in doc1["extensionsUsed"]
    assert doc1["extras"] == doc0["extras"]
    n0 = {n["name"]: n for n in doc0["nodes"]}
    n1 = {n["name"]: n for n in doc1["nodes"]}
    for name in ("rig", "arm"):
        np.testing.assert_allclose(trs_matrix(n1[name]), trs_matrix(n0[name]), rtol=0, atol=1e-12)
        assert n1[name].get("extras") == n0[name].get("extras")


def test_roundtrip_keeps_base_color_texture(fixtures, tmp_path, run):
    src = fixtures / "capsule" / "capsule.gltf"
    out = _roundtrip(src, tmp_path, run)
    _, doc = gltf_arrays(out)
    img = doc["images"][
        doc["textures"][doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]["index"]][
            "source"
        ]
    ]
    assert (out.parent / img["uri"]).read_bytes() == (src.parent / "capsule_field.png").read_bytes()


def test_corpus_roundtrip_positions_and_uvs(corpus, tmp_path, run):
    src = corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    before, _ = gltf_arrays(src)
    after, _ = gltf_arrays(_roundtrip(src, tmp_path, run))
    (a,), (b,) = before.values(), after.values()
    scale = np.abs(a["pos"]).max()
    assert np.abs(a["pos"] - b["pos"]).max() <= 1e-6 * scale
    assert a["uv"].tobytes() == b["uv"].tobytes()


def test_obj_to_usd_keeps_seam_edges(corpus, tmp_path, run):
    src = corpus / "common-3d-test-models/data/spot_zip/spot/spot_triangulated.obj"
    r = run("convert", src, tmp_path / "spot.usdc")
    assert r.code == 0, r.err
    m0 = ingest.load(src).meshes[0]
    m1 = ingest.load(tmp_path / "spot.usdc").meshes[0]
    assert seam_edge_count(m0) == seam_edge_count(m1) == 288


def test_fixture_obj_to_usd_keeps_seams(fixtures, tmp_path, run):
    # The torus atlas written as OBJ, then to USD: seams survive both.
    assert run("convert", fixtures / "torus.glb", tmp_path / "t.obj").code == 0
    assert run("convert", tmp_path / "t.obj", tmp_path / "t.usda").code == 0
    counts = [
        seam_edge_count(ingest.load(p).meshes[0])
        for p in (fixtures / "torus.glb", tmp_path / "t.obj", tmp_path / "t.usda")
    ]
    assert counts[0] == counts[1] == counts[2] > 0


def _digest(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def test_outputs_are_byte_identical(fixtures, tmp_path, run):
    for k in ("a", "b"):
        d = tmp_path / k
        assert run("ingest", fixtures / "demo" / "scene.glb", "-o", d / "asset").code == 0
        assert run("unwrap", d / "asset", "--bake-field", "--resolution", "128").code == 0
        for ext in ("glb", "gltf", "usda", "usdc", "usdz", "obj"):
            assert run("export", d / "asset", "-o", d / "out" / ext / f"scene.{ext}").code == 0
    import zipfile

    for info in zipfile.ZipFile(tmp_path / "a" / "out" / "usdz" / "scene.usdz").infolist():
        assert info.date_time == (1980, 1, 1, 0, 0, 0)  # no wall-clock time in the package
    da, db = _digest(tmp_path / "a"), _digest(tmp_path / "b")
    assert sorted(da) == sorted(db)
    assert [k for k in da if da[k] != db[k]] == []


def test_exports_pass_khronos_validator(fixtures, tmp_path, run, corpus):
    cmd = node_validator()
    if cmd is None:
        if os.environ.get("CI"):
            pytest.fail("gltf-validator (npm) is missing in CI; ci/setup should have installed it")
        pytest.skip("gltf-validator (npm) is not installed; ci/setup installs it")
    files = []
    sources = [
        fixtures / "torus.glb",
        fixtures / "two_meshes.gltf",
        fixtures / "demo" / "scene.glb",
        corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb",
        corpus / "draco/testdata/KhronosSampleModels/SheenCloth/glTF_Binary/SheenCloth.glb",
    ]
    for i, src in enumerate(sources):
        for ext in ("glb", "gltf"):
            out = tmp_path / f"{i}" / f"out.{ext}"
            assert run("convert", src, out).code == 0
            files.append(out)
    r = subprocess.run(cmd + [str(f) for f in files], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    reports = [json.loads(line) for line in r.stdout.splitlines()]
    assert len(reports) == len(files)
    for rep in reports:
        assert rep["errors"] == 0, rep


def test_export_from_python_with_its_options(fixtures, tmp_path):
    from suture.pipeline.core.errors import OutputExists, UsageError
    from suture.pipeline.export import WriteOptions
    from suture.pipeline.export.stage import ExportOptions, export_file

    out = tmp_path / "t.glb"
    r = export_file(fixtures / "torus.glb", out)
    assert r.files == (out,) and out.stat().st_size > 1000
    with pytest.raises(OutputExists) as e:
        export_file(fixtures / "torus.glb", out)
    assert str(e.value) == f"{out}: already exists"  # the library names no command-line flag
    assert export_file(
        fixtures / "torus.glb", out, ExportOptions(write=WriteOptions(force=True))
    ).files == (out,)
    with pytest.raises(UsageError, match="unsupported output format '.fbx'"):
        export_file(tmp_path / "not_read_first.obj", tmp_path / "x.fbx")  # refused before reading


def test_unstaged_glb_is_the_staged_bytes(fixtures, tmp_path):
    """WriteOptions(staged=False) (validate's scratch GLB) writes the bytes of the staged write,
    leaves nothing else in the folder and still refuses an existing file without force."""
    from suture.pipeline import export
    from suture.pipeline.core.errors import OutputExists

    asset = ingest.load(fixtures / "torus.glb")
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    export.save(asset, tmp_path / "a" / "t.glb")
    export.save(asset, tmp_path / "b" / "t.glb", export.WriteOptions(staged=False))
    assert (tmp_path / "a" / "t.glb").read_bytes() == (tmp_path / "b" / "t.glb").read_bytes()
    assert os.listdir(tmp_path / "b") == ["t.glb"]
    with pytest.raises(OutputExists):
        export.save(asset, tmp_path / "b" / "t.glb", export.WriteOptions(staged=False))
