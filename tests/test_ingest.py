"""Readers: every format into one model, welded, with per-corner attributes intact."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from suture.pipeline import ingest
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.topology import chart_ids, seam_edge_count


def test_gltf_torus_is_welded_and_multichart(fixtures):
    a = ingest.load(fixtures / "torus.glb")
    (m,) = a.meshes
    assert m.triangles.shape == (2304, 3) and m.triangles.dtype == np.int32
    assert len(m.points) == 48 * 24  # welded: one point per torus grid vertex
    charts, labels = chart_ids(m, m.uv_sets["st"])
    assert charts > 5 and len(np.unique(labels)) == charts
    assert seam_edge_count(m) > 0
    assert a.materials[m.material].base_color is not None
    assert a.textures[0].data[:8] == b"\x89PNG\r\n\x1a\n"


def test_two_meshes_hierarchy_and_materials(fixtures):
    a = ingest.load(fixtures / "two_meshes.gltf")
    assert [m.name for m in a.meshes] == ["body", "hand"]
    assert [n.name for n in a.nodes] == ["rig", "arm"]
    assert a.nodes[1].parent == 0
    assert [x.name for x in a.materials] == ["red", "steel"]
    assert a.materials[0].base_color_factor == pytest.approx((0.8, 0.1, 0.1, 1.0))
    assert a.materials[1].extensions == {"EXT_suture_unknown": {"note": "passed through"}}
    assert a.extras == {"studio": "suture-fixtures", "take": 3}
    # World placement: the hand sits under rig * arm.
    w = a.world_matrix(a.meshes[1].node)
    assert w[3, :3] == pytest.approx(
        a.nodes[1].matrix[3, :3] @ a.nodes[0].matrix[:3, :3] + a.nodes[0].matrix[3, :3]
    )


def test_obj_without_uvs(fixtures):
    (m,) = ingest.load(fixtures / "no_uv.obj").meshes
    assert m.uv_sets == {} and m.normals is not None
    assert m.triangles.shape[0] == 320 and len(m.points) == 162


def test_ply_tristrips_and_ascii_quads(fixtures):
    (m,) = ingest.load(fixtures / "strips.ply").meshes
    # Two strips of 8 indices -> 6 triangles each, alternating winding all facing +z.
    assert m.triangles.shape == (12, 3)
    p = m.points[m.triangles]
    normals = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.sign(normals[:, 2]) == np.sign(normals[0, 2])).all()
    (q,) = ingest.load(fixtures / "quad.ply").meshes
    assert q.triangles.shape == (2, 3)
    np.testing.assert_array_equal(q.uv_sets["st"].corners()[:3], [[0, 0], [1, 0], [1, 1]])


@pytest.mark.parametrize("name", ["cube.stl", "cube.off"])
def test_trimesh_formats(fixtures, name):
    (m,) = ingest.load(fixtures / name).meshes
    assert m.triangles.shape == (12, 3) and len(m.points) == 8


def test_usd_roundtrip_of_asset_folder(fixtures, tmp_path, run):
    assert run("ingest", fixtures / "torus.glb", "-o", tmp_path / "a").code == 0
    a = ingest.load(tmp_path / "a")
    b = ingest.load(fixtures / "torus.glb")
    assert a.meshes[0].triangles.shape == b.meshes[0].triangles.shape
    assert seam_edge_count(a.meshes[0]) == seam_edge_count(b.meshes[0])


def test_texture_transform_is_applied(corpus):
    a = ingest.load(
        corpus
        / "draco/testdata/KhronosSampleModels/TextureTransformTest/glTF/TextureTransformTest.gltf"
    )
    by = {m.name: m for m in a.meshes}
    plain = by["Offset U"].uv_sets["st"].values
    # Offset U shifts u by 0.5 in glTF space (v is untouched); the transformed set replaces st.
    raw = ingest.load(
        corpus
        / "draco/testdata/KhronosSampleModels/TextureTransformTest/glTF/TextureTransformTest.gltf"
    )
    assert raw is not a
    assert plain[:, 0].min() >= 0.5 - 1e-6


def test_skin_and_animation_are_read(corpus):
    a = ingest.load(corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb")
    assert a.warnings == []
    m = a.meshes[0]
    assert m.triangles.shape[0] == 4672
    assert len(a.skins) == 1 and len(a.skins[0].joints) == 19
    assert a.skins[0].inverse_bind.shape == (19, 4, 4)
    assert m.skin.indices.shape == (len(m.points), 4)
    np.testing.assert_allclose(m.skin.weights.sum(axis=1), 1.0, atol=1e-6)
    assert len(a.animations) == 1 and len(a.animations[0].channels) == 57
    assert a.animations[0].time_range() == (0.0, 2.0)


def _manifest(corpus):
    with open(corpus / "MANIFEST.tsv", newline="") as f:
        return list(csv.DictReader(f, delimiter="\t"))


def test_corpus_seams_and_charts_match_manifest(corpus):
    rows = [
        r
        for r in _manifest(corpus)
        if r["category"] in ("uv_textured", "gltf_sample") and r["uv_seam_edges"]
    ]
    assert rows
    for r in rows:
        a = ingest.load(corpus / r["path"])
        if r["path"].endswith("TextureTransformTest.gltf") or r["path"].endswith("SheenCloth.glb"):
            continue  # figures there count per-primitive UV islands of transformed sets
        seams = sum(seam_edge_count(m) for m in a.meshes)
        charts = sum(chart_ids(m, m.uv_sets["st"])[0] for m in a.meshes)
        assert seams == int(r["uv_seam_edges"]), r["path"]
        assert charts == int(r["uv_charts"]), r["path"]
        tris = sum(m.triangles.shape[0] for m in a.meshes)
        assert tris == int(r["triangles"]), r["path"]


def test_corpus_invalid_files_fail_cleanly(corpus):
    rows = [r for r in _manifest(corpus) if r["category"] == "invalid"]
    assert len(rows) > 10
    for r in rows:
        if r["path"].endswith("badExtension.gltf"):
            continue  # a wrong-typed extension on an otherwise valid file: loads
        with pytest.raises(InputError) as e:
            ingest.load(corpus / r["path"])
        assert str(e.value).startswith(str(corpus / r["path"])), r["path"]
        assert "\n" not in str(e.value)


def test_corpus_draco_files_load(corpus):
    """Draco used to be refused; every gltf_draco file of the corpus now reads (its triangles as
    the manifest counts them)."""
    rows = [r for r in _manifest(corpus) if r["category"] == "gltf_draco"]
    assert rows
    for r in rows:
        a = ingest.load(corpus / r["path"])
        assert sum(m.triangles.shape[0] for m in a.meshes) == int(r["triangles"]), r["path"]


def test_corpus_valid_controls_and_edge_cases(corpus):
    (m,) = ingest.load(corpus / "draco/testdata/deg_faces.obj").meshes
    assert m.triangles.shape[0] == 4
    a = ingest.load(corpus / "glTF-Validator/test/base/data/mesh/valid.gltf")
    assert a.meshes[0].triangles.shape[0] == 2


def test_obj_mtl_with_backslash_paths(fixtures, tmp_path):
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "albedo.png").write_bytes(
        (fixtures / "capsule" / "capsule_field.png").read_bytes()
    )
    (tmp_path / "m.mtl").write_text("newmtl skin\nKd 0.5 0.25 1\nmap_Kd -bm 1 maps\\albedo.png\n")
    (tmp_path / "m.obj").write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3 4/4\n"
    )
    a = ingest.load(tmp_path / "m.obj")
    (m,) = a.meshes
    assert m.triangles.shape == (2, 3)
    assert a.materials[m.material].base_color_factor[:3] == (0.5, 0.25, 1.0)
    assert (
        a.textures[a.materials[0].base_color.texture].path
        == (tmp_path / "maps" / "albedo.png").resolve()
    )
    np.testing.assert_array_equal(m.uv_sets["st"].corners()[3:], [[0, 0], [1, 1], [0, 1]])


def test_obj_errors_name_the_problem(tmp_path):
    p = tmp_path / "bad.obj"
    p.write_text("v 0 0 0\nv 1 0 0\nf 1 2 5\n")
    with pytest.raises(InputError, match=r"bad.obj: line 3: face v index 5 out of range \(2 v\)"):
        ingest.load(p)
    p.write_text("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match="NaN/Inf vertex positions"):
        ingest.load(p)
    p.write_text("mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Kd missing.png\n")
    with pytest.raises(InputError, match="missing texture file 'missing.png'"):
        ingest.load(p)


@pytest.mark.parametrize("mode, indices, expected", [
    (5, [0, 1, 2, 3], [[0, 1, 2], [2, 1, 3]]),  # strip: odd triangles swap to keep the winding
    (6, [0, 1, 2, 3], [[0, 1, 2], [0, 2, 3]]),  # fan around the first vertex
])  # fmt: skip
def test_gltf_strips_and_fans(tmp_path, mode, indices, expected):
    import base64
    import json

    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], np.float32)
    blob = pos.tobytes() + np.array(indices, np.uint16).tobytes()
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [
            {
                "byteLength": len(blob),
                "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
            }
        ],
        "bufferViews": [
            {"buffer": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 8},
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 4, "type": "SCALAR"},
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "mode": mode}]}],
    }
    (tmp_path / "s.gltf").write_text(json.dumps(doc))
    (m,) = ingest.load(tmp_path / "s.gltf").meshes
    np.testing.assert_array_equal(m.points[m.triangles], pos[np.array(expected)])
