"""OBJ, MTL, PLY and OFF as tools write them: byte-order marks (Windows tools), '#' in names (3ds
Max's "Material #25", Blender's "Paint_#1"), Blender's emission above 1 and the PBR extension's
Pr/Pm, ZBrush's 0..255 vertex colours, concave polygons (CAD outlines, n-gons), MeshLab's
per-corner texture coordinates, and OFF files shorter than their headers say."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from suture.pipeline import ingest

# area 3, counter-clockwise about +z; a fan from its first corner turns one triangle over
L_SHAPE = [(2, 1), (1, 1), (1, 2), (0, 2), (0, 0), (2, 0)]


def _signed_areas(mesh) -> np.ndarray:
    p = mesh.points[mesh.triangles]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] / 2


def test_byte_order_marks_are_skipped(tmp_path):
    (tmp_path / "m.mtl").write_bytes(b"\xef\xbb\xbfnewmtl first\nKd 1 0 0\n")
    (tmp_path / "a.obj").write_bytes(
        b"\xef\xbb\xbfmtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl first\nf 1 2 3\n"
    )
    a = ingest.load(tmp_path / "a.obj")
    assert len(a.meshes[0].points) == 3
    assert [m.name for m in a.materials] == ["first"]
    assert a.materials[0].base_color_factor[:3] == (1.0, 0.0, 0.0)
    assert a.meshes[0].material == 0


def test_hash_signs_in_names_are_not_comments(tmp_path):
    (tmp_path / "m.mtl").write_text(
        "# 3ds Max\nnewmtl Material #25\nKd 1 0 0 # red\nnewmtl Material #26\nKd 0 0 1\n"
    )
    (tmp_path / "a.obj").write_text(
        "mtllib m.mtl\nv 0 0 0 # first\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
        "usemtl Material #25\nf 1 2 3 # one\nusemtl Material #26\nf 2 4 3\n"
    )
    a = ingest.load(tmp_path / "a.obj")
    assert [m.name for m in a.materials] == ["Material #25", "Material #26"]
    assert sorted(a.materials[m.material].base_color_factor[:3] for m in a.meshes) == [
        (0.0, 0.0, 1.0),
        (1.0, 0.0, 0.0),
    ]


def test_an_undefined_material_is_warned_about_once(tmp_path):
    faces = "".join("usemtl gone\nf 1 2 3\nusemtl other\nf 1 2 3\n" for _ in range(50))
    (tmp_path / "a.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n" + faces)
    a = ingest.load(tmp_path / "a.obj")
    assert [w for w in a.warnings if "is not defined" in w] == [
        "material 'gone' is not defined; faces use no material",
        "material 'other' is not defined; faces use no material",
    ]


def test_vertex_colours_of_0_to_255_are_scaled(tmp_path):
    (tmp_path / "a.obj").write_text("v 0 0 0 255 0 0\nv 1 0 0 0 255 0\nv 0 1 0 0 0 51\nf 1 2 3\n")
    a = ingest.load(tmp_path / "a.obj")
    rgb = a.meshes[0].colors.corners()[:, :3]
    np.testing.assert_allclose(rgb, [[1, 0, 0], [0, 1, 0], [0, 0, 0.2]], atol=1e-6)
    assert "vertex colours above 1 read as 0..255 values" in a.warnings


def test_mtl_emission_above_one_and_pbr_statements(tmp_path, run):
    (tmp_path / "e.png").write_bytes(b"")
    (tmp_path / "m.mtl").write_text(
        "newmtl glow\nKe 5 2.5 0\nnewmtl pbr\nPr 0.2\nNs 900\nPm 0.75\nnewmtl tex\nmap_Ke e.png\n"
    )
    (tmp_path / "a.obj").write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl glow\nf 1 2 3\nusemtl pbr\nf 1 2 3\n"
        "usemtl tex\nf 1 2 3\n"
    )
    glow, pbr, tex = ingest.load(tmp_path / "a.obj").materials
    assert glow.emissive_factor == (1.0, 0.5, 0.0)
    assert glow.extensions == {"KHR_materials_emissive_strength": {"emissiveStrength": 5.0}}
    assert (pbr.roughness_factor, pbr.metallic_factor) == (0.2, 0.75)  # Ns after Pr: Pr stays
    assert tex.emissive_factor == (1.0, 1.0, 1.0)  # map_Ke without Ke: the texture as it is


def _l_obj(path):
    path.write_text("".join(f"v {x} {y} 0\n" for x, y in L_SHAPE) + "f 1 2 3 4 5 6\n")
    return path


def _l_ply(path):
    head = "ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\n"
    head += "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
    path.write_text(head + "".join(f"{x} {y} 0\n" for x, y in L_SHAPE) + "6 0 1 2 3 4 5\n")
    return path


def _l_off(path):
    path.write_text(
        "OFF\n6 1 0\n" + "".join(f"{x} {y} 0\n" for x, y in L_SHAPE) + "6 0 1 2 3 4 5\n"
    )
    return path


def _l_usd(path):
    st = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(st, 1)
    m = UsdGeom.Mesh.Define(st, "/L")
    m.CreateSubdivisionSchemeAttr("none")
    m.CreatePointsAttr([(x, y, 0) for x, y in L_SHAPE])
    m.CreateFaceVertexCountsAttr([6])
    m.CreateFaceVertexIndicesAttr(list(range(6)))
    st.Save()
    return path


@pytest.mark.parametrize(
    "write,ext", [(_l_obj, "obj"), (_l_ply, "ply"), (_l_off, "off"), (_l_usd, "usda")]
)
def test_a_concave_polygon_keeps_its_area_and_winding(tmp_path, write, ext):
    """A fan from the first corner of the L covers 4 units with one triangle turned over."""
    areas = _signed_areas(ingest.load(write(tmp_path / f"l.{ext}")).meshes[0])
    assert len(areas) == 4
    assert (areas > 0).all()
    assert areas.sum() == pytest.approx(3.0)


def test_a_convex_polygon_is_still_a_fan(tmp_path):
    (tmp_path / "p.obj").write_text("v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\nf 1 2 3 4 5\n")
    m = ingest.load(tmp_path / "p.obj").meshes[0]
    assert m.triangles.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4]]


PLY_HEAD = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
QUAD_ROWS = "-1 -1 0\n1 -1 0\n1 1 0\n-1 1 0\n"


def test_meshlab_per_corner_texture_coordinates(tmp_path):
    (tmp_path / "q.ply").write_text(
        PLY_HEAD + "element face 2\nproperty list uchar int vertex_indices\n"
        "property list uchar float texcoord\nend_header\n" + QUAD_ROWS
        + "3 0 1 2 6 0 0 1 0 1 1\n3 0 2 3 6 0.5 0.5 1 1 0 1\n"
    )  # fmt: skip
    m = ingest.load(tmp_path / "q.ply").meshes[0]
    uv = m.uv_sets["st"].corners()
    np.testing.assert_allclose(uv, [[0, 0], [1, 0], [1, 1], [0.5, 0.5], [1, 1], [0, 1]])


def test_ply_texture_s_t_and_no_faces(tmp_path, run):
    head = PLY_HEAD + "property float texture_s\nproperty float texture_t\n"
    rows = "-1 -1 0 0 0\n1 -1 0 1 0\n1 1 0 1 1\n-1 1 0 0 1\n"
    (tmp_path / "s.ply").write_text(
        head + "element face 1\nproperty list uchar int vertex_indices\nend_header\n" + rows
        + "4 0 1 2 3\n"
    )  # fmt: skip
    uv = ingest.load(tmp_path / "s.ply").meshes[0].uv_sets["st"].corners()
    np.testing.assert_allclose(uv, [[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]])
    (tmp_path / "n.ply").write_text(
        PLY_HEAD
        + "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
        + QUAD_ROWS
    )
    r = run("inspect", tmp_path / "n.ply")
    assert r.code == 3 and "no triangles" in r.err


def test_off_shorter_than_its_header_is_refused(tmp_path, run):
    (tmp_path / "f.off").write_text("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    r = run("inspect", tmp_path / "f.off")
    assert r.code == 3
    assert (
        "truncated OFF: its header claims 3 vertices and 2 faces, the file holds 3 and 1" in r.err
    )
    (tmp_path / "x.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 1\n")
    assert (
        "1 lines after the 1 faces the header claims: not read"
        in ingest.load(tmp_path / "x.off").warnings
    )


def test_off_variants_carry_their_data(tmp_path):
    (tmp_path / "c.off").write_text(
        "# made by hand\nSTCNOFF\n3 1 0\n"
        "0 0 0  0 0 1  255 0 0 255  0 0\n1 0 0  0 0 1  0 255 0 255  1 0\n"
        "0 1 0  0 0 1  0 0 255 255  0 1\n3 0 1 2\n"
    )
    m = ingest.load(tmp_path / "c.off").meshes[0]
    np.testing.assert_allclose(m.normals.corners(), [[0, 0, 1]] * 3)
    np.testing.assert_allclose(m.colors.corners()[:, :3], np.eye(3))
    np.testing.assert_allclose(m.uv_sets["st"].corners(), [[0, 0], [1, 0], [0, 1]])


def test_validate_reports_an_obj_whose_material_library_is_missing(tmp_path, run):
    (tmp_path / "a.obj").write_text("mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    r = run("validate", tmp_path / "a.obj")
    assert r.code == 1
    assert "texture/missing gone.mtl: material library 'gone.mtl' does not resolve" in r.out


def test_colours_scale_only_whole_numbers_and_only_the_channels_given(tmp_path):
    """Uncoloured vertices stay white, alpha stays 1; float noise above 1 is not read as 0..255."""
    (tmp_path / "a.obj").write_text("v 0 0 0 255 128 0\nv 1 0 0\nv 0 1 0 0 0 255\nf 1 2 3\n")
    rgba = ingest.load(tmp_path / "a.obj").meshes[0].colors.corners()
    np.testing.assert_allclose(rgba, [[1, 128 / 255, 0, 1], [1, 1, 1, 1], [0, 0, 1, 1]], atol=1e-6)
    (tmp_path / "b.obj").write_text(
        "v 0 0 0 0.5 1.0000001 0\nv 1 0 0 1 1 1\nv 0 1 0 0 0 0\nf 1 2 3\n"
    )
    b = ingest.load(tmp_path / "b.obj")
    np.testing.assert_allclose(b.meshes[0].colors.corners()[0], [0.5, 1, 0, 1])
    assert not any("0..255" in w for w in b.warnings)


def test_a_comment_after_a_name_is_not_part_of_it(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red # the red one\nKd 1 0 0\n")
    (tmp_path / "a.obj").write_text(
        "mtllib m.mtl # materials\ng body # comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\n"
        "usemtl red # comment\nf 1 2 3\n"
    )
    a = ingest.load(tmp_path / "a.obj")
    assert [m.name for m in a.materials] == ["red"]
    assert [(m.name, m.material) for m in a.meshes] == [("body", 0)]
    assert a.warnings == []


def test_concave_quads_take_their_other_diagonal(tmp_path):
    """A dart's fan from its first corner turns over: its triangles are those of the diagonal
    that lies inside it (many darts at once, without a triangulation each)."""
    rows, faces = [], []
    for i in range(500):
        rows += [f"v {3 * i} 0 0", f"v {3 * i + 2} 1 0", f"v {3 * i} 2 0", f"v {3 * i + 0.5} 1 0"]
        faces.append(f"f {4 * i + 1} {4 * i + 2} {4 * i + 3} {4 * i + 4}")
    (tmp_path / "d.obj").write_text("\n".join(rows + faces) + "\n")
    areas = _signed_areas(ingest.load(tmp_path / "d.obj").meshes[0])
    assert len(areas) == 1000
    assert (areas > 0).all() and areas.sum() == pytest.approx(500 * 1.5)


def test_obj_export_writes_roughness_metallic_and_emission_back(tmp_path, run):
    (tmp_path / "m.mtl").write_text("newmtl glow\nKd 1 1 1\nKe 5 2.5 0\nPr 0.25\nPm 0.5\n")
    (tmp_path / "a.obj").write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl glow\nf 1 2 3\n"
    )
    out = tmp_path / "o" / "a.obj"
    out.parent.mkdir()
    assert run("export", tmp_path / "a.obj", "-o", out).code == 0
    (m,) = ingest.load(out).materials
    assert (m.roughness_factor, m.metallic_factor) == (0.25, 0.5)
    assert m.emissive_factor == (1.0, 0.5, 0.0)
    assert m.extensions == {"KHR_materials_emissive_strength": {"emissiveStrength": 5.0}}


def test_obj_export_gives_materials_of_one_name_names_of_their_own(tmp_path, run):
    (tmp_path / "m.mtl").write_text("newmtl mat\nKd 1 0 0\n")
    (tmp_path / "n.mtl").write_text("newmtl mat\nKd 0 0 1\n")
    (tmp_path / "a.obj").write_text(
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl mat\nf 1 2 3\nmtllib n.mtl\nusemtl mat\nf 1 3 2\n"
    )
    a = ingest.load(tmp_path / "a.obj")
    assert [m.name for m in a.materials] == ["mat", "mat"]
    out = tmp_path / "o" / "a.obj"
    out.parent.mkdir()
    assert run("export", tmp_path / "a.obj", "-o", out).code == 0
    back = ingest.load(out)
    assert sorted(m.name for m in back.materials) == ["mat", "mat_1"]
    colours = sorted(back.materials[m.material].base_color_factor[:3] for m in back.meshes)
    assert colours == [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)]
