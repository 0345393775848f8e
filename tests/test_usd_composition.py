"""USD as assemblies compose it: transforms through prims without one (Scope, typeless), the
default prim's own transform, ``!resetXformStack!``, values held only by time samples (an
animation cache), instances of one prototype in several variants or bindings, a .usdz whose root
layer references the layers packed beside it, and subdivision surfaces read without normals. Each
is checked against pxr's own bounds or values."""

from __future__ import annotations

import json
import struct
import zipfile

import numpy as np
from pxr import Usd, UsdGeom, UsdUtils
from suture.pipeline import ingest

HEAD = '#usda 1.0\n(\n    defaultPrim = "W"\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'
QUAD = """
        def Mesh "{name}"
        {{
            uniform token subdivisionScheme = "{scheme}"
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        }}
"""


def quad(name: str = "Q", scheme: str = "none") -> str:
    return QUAD.format(name=name, scheme=scheme)


def _write(path, text: str):
    """The stage HEAD + ``text``, its braces put on lines of their own as the usda grammar wants."""
    opens = ("def ", "class ", "over ", "variantSet ", '"')
    body = "\n".join(
        ln.rstrip()[:-1].rstrip() + "\n{"
        if ln.rstrip().endswith("{") and ln.lstrip().startswith(opens)
        else ln
        for ln in text.splitlines()
    )
    path.write_text(HEAD + body.replace("}}", "}\n}").replace("}}", "}\n}") + "\n")
    return path


def _bounds(asset) -> tuple[np.ndarray, np.ndarray]:
    """World bounds of every placement of every mesh of the asset model."""
    pts = [
        (np.c_[m.points, np.ones(len(m.points))] @ mat)[:, :3]
        for i, m in enumerate(asset.meshes)
        for mat in asset.placements(i)
    ]
    p = np.vstack(pts)
    return p.min(0), p.max(0)


def _pxr_bounds(path) -> tuple[np.ndarray, np.ndarray]:
    st = Usd.Stage.Open(str(path))
    cache = UsdGeom.BBoxCache(Usd.TimeCode.EarliestTime(), [UsdGeom.Tokens.default_])
    r = cache.ComputeWorldBound(st.GetPseudoRoot()).ComputeAlignedRange()
    return np.array(r.GetMin()), np.array(r.GetMax())


def _same_bounds(path) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = _bounds(ingest.load(path))
    want_lo, want_hi = _pxr_bounds(path)
    np.testing.assert_allclose(lo, want_lo, atol=1e-6)
    np.testing.assert_allclose(hi, want_hi, atol=1e-6)
    return lo, hi


def test_a_scope_or_typeless_prim_passes_its_parents_transforms_through(tmp_path):
    """Houdini and Maya group meshes under Scopes; the Xforms above them used to be dropped."""
    src = _write(
        tmp_path / "s.usda",
        """
def Xform "W" {
    double3 xformOp:translate = (100, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    def Scope "Geom" {
        def "grp" {
            def Xform "A" {
                double3 xformOp:translate = (0, 10, 0)
                uniform token[] xformOpOrder = ["xformOp:translate"]
"""
        + quad()
        + "}}}}\n",
    )
    lo, hi = _same_bounds(src)
    assert lo.tolist() == [99, 9, 0] and hi.tolist() == [101, 11, 0]


def test_a_reset_xform_stack_ignores_the_parents(tmp_path):
    src = _write(
        tmp_path / "r.usda",
        """
def Xform "W" {
    def Xform "Parent" {
        double3 xformOp:translate = (0, 50, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        def Xform "Reset" {
            double3 xformOp:translate = (10, 0, 0)
            uniform token[] xformOpOrder = ["!resetXformStack!", "xformOp:translate"]
"""
        + quad()
        + "}}}\n",
    )
    lo, hi = _same_bounds(src)
    assert lo.tolist() == [9, -1, 0] and hi.tolist() == [11, 1, 0]


def test_values_held_only_by_time_samples_are_read_at_the_earliest(tmp_path, run):
    """An animation cache (Alembic converted, a Houdini ROP) authors points and transforms as
    samples only: such a mesh was "no meshes in the USD stage" and such a node the identity."""
    src = _write(
        tmp_path / "t.usda",
        """
def Xform "W" {
    def Xform "Moving" {
        double3 xformOp:translate.timeSamples = { 1: (30, 0, 0), 24: (40, 0, 0) }
        uniform token[] xformOpOrder = ["xformOp:translate"]
        def Mesh "Q" {
            uniform token subdivisionScheme = "none"
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 1, 2, 3]
            point3f[] points.timeSamples = {
                1: [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)],
                24: [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)],
            }
        }
    }
}
""",
    )
    lo, hi = _same_bounds(src)
    assert lo.tolist() == [29, -1, 0] and hi.tolist() == [31, 1, 0]
    assert run("export", src, "-o", tmp_path / "t.obj").code == 0
    v = [ln.split()[1:] for ln in (tmp_path / "t.obj").read_text().splitlines() if ln[:2] == "v "]
    assert sorted({float(x) for x, _, _ in v}) == [29.0, 31.0]


def test_the_default_prims_own_transform_applies(tmp_path):
    src = _write(
        tmp_path / "d.usda",
        """
def Xform "W" {
    double3 xformOp:translate = (100, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
"""
        + quad()
        + "}\n",
    )
    lo, hi = _same_bounds(src)
    assert lo.tolist() == [99, -1, 0]
    # an identity default prim is no node of its own: assets ingested from glTF read as before
    plain = _write(tmp_path / "p.usda", 'def Xform "W" {\n' + quad() + "}\n")
    assert ingest.load(plain).nodes == []


VARIANTS = """
def Xform "W" {
    class "_proto" (
        variants = { string size = "Small" }
        prepend variantSets = "size"
    ) {
        variantSet "size" = {
            "Small" {
                def Mesh "Body" {
                    uniform token subdivisionScheme = "none"
                    int[] faceVertexCounts = [4]
                    int[] faceVertexIndices = [0, 1, 2, 3]
                    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
                }
            }
            "Big" {
                def Mesh "Body" {
                    uniform token subdivisionScheme = "none"
                    int[] faceVertexCounts = [4]
                    int[] faceVertexIndices = [0, 1, 2, 3]
                    point3f[] points = [(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)]
                }
            }
        }
    }
    def Material "Red" {}
    def Material "Green" {}
"""


def _instance(name: str, material: str, x: float, variant: str | None = None) -> str:
    """An instanceable reference to /W/_proto at x, bound to ``material``, in ``variant``."""
    meta = "\n".join(
        [
            "        instanceable = true",
            "        prepend references = </W/_proto>",
            '        prepend apiSchemas = ["MaterialBindingAPI"]',
            *([f'        variants = {{ string size = "{variant}" }}'] if variant else []),
        ]
    )
    return f"""    def Xform "{name}" (
{meta}
    ) {{
        rel material:binding = </W/{material}>
        double3 xformOp:translate = ({x}, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
"""


VARIANTS += (
    _instance("I0", "Red", 0)
    + _instance("I1", "Green", 10, "Big")
    + _instance("I2", "Green", 20)
    + _instance("I3", "Green", 30)
    + "}\n"
)


def test_instances_share_a_mesh_only_of_one_prototype_and_material(tmp_path):
    """Instances in another variant are another USD prototype, and a binding on an instance
    reaches its meshes: I1 (Big, Green) and I0 (Small, Red) are meshes of their own; I2 and I3
    (Small, Green) share one."""
    src = _write(tmp_path / "i.usda", VARIANTS)
    a = ingest.load(src)
    _same_bounds(src)
    got = sorted(
        (a.materials[m.material].name, float(m.points.max()), len(a.placements(i)))
        for i, m in enumerate(a.meshes)
    )
    assert got == [("Green", 1.0, 2), ("Green", 3.0, 1), ("Red", 1.0, 1)]


def test_a_usdz_whose_root_references_packed_layers(tmp_path, run):
    """An assembly packed as .usdz (UsdUtils.CreateNewUsdzPackage keeps its references, now
    inside the package): its references were looked for on disk, beside the .usdz."""
    parts = tmp_path / "parts"
    parts.mkdir()
    _write(parts / "chair.usda", 'def Xform "W" {\n' + quad("Seat") + "}\n")
    _write(
        parts / "room.usda",
        """
def Xform "W" {
    def "A" (prepend references = @./chair.usda@) {}
    def Xform "B" (prepend references = @./chair.usda@) {
        double3 xformOp:translate = (5, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
""",
    )
    usdz = tmp_path / "room.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(parts / "room.usda"), str(usdz))
    assert len(zipfile.ZipFile(usdz).namelist()) == 2
    lo, hi = _same_bounds(usdz)
    assert lo.tolist() == [-1, -1, 0] and hi.tolist() == [6, 1, 0]
    assert run("export", usdz, "-o", tmp_path / "room.glb").code == 0
    data = (tmp_path / "room.glb").read_bytes()
    (n,) = struct.unpack("<I", data[12:16])
    assert len(json.loads(data[20 : 20 + n])["meshes"]) >= 1


def test_a_subdivision_surface_without_normals_reads_smooth(tmp_path):
    """USD's fallback scheme is catmullClark, drawn smooth: its cage gets area-weighted vertex
    normals (exported and rendered smooth, not faceted), with one warning; scheme none keeps no
    normals and authored normals stay as written."""
    cube = """
def Xform "W" {
    def Mesh "C" {
        int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 3, 2, 2, 3, 5, 4, 4, 5, 7, 6, 6, 7, 1, 0, 1, 7, 5, 3, 6, 0, 2, 4]
        point3f[] points = [(-1, -1, 1), (1, -1, 1), (-1, 1, 1), (1, 1, 1), (-1, 1, -1), (1, 1, -1), (-1, -1, -1), (1, -1, -1)]
        SCHEME
    }
}
"""
    a = ingest.load(_write(tmp_path / "cc.usda", cube.replace("SCHEME", "")))
    m = a.meshes[0]
    corners = m.normals.corners().reshape(-1, 3)
    p = m.points[m.triangles.reshape(-1)]
    np.testing.assert_allclose(corners, p / np.linalg.norm(p, axis=1, keepdims=True), atol=1e-6)
    assert any("1 mesh(es) are subdivision surfaces without normals" in w for w in a.warnings)
    left = cube.replace("SCHEME", 'uniform token orientation = "leftHanded"')
    lm = ingest.load(_write(tmp_path / "l.usda", left)).meshes[0]
    p = lm.points[lm.triangles.reshape(-1)]  # its triangles wound the other way: normals inward
    want = -p / np.linalg.norm(p, axis=1, keepdims=True)
    np.testing.assert_allclose(lm.normals.corners().reshape(-1, 3), want, atol=1e-6)
    flat = ingest.load(
        _write(
            tmp_path / "n.usda", cube.replace("SCHEME", 'uniform token subdivisionScheme = "none"')
        )
    )
    assert flat.meshes[0].normals is None
    assert not any("subdivision" in w for w in flat.warnings)


def test_skipped_proxies_count_only_the_visible_ones(tmp_path):
    """A proxy under an invisible prim would not be drawn with the proxy purpose either."""
    src = _write(
        tmp_path / "p.usda",
        'def Xform "W" {\n'
        + quad("Shown")
        + 'def Xform "Hidden" {\n    token visibility = "invisible"\n'
        + quad("Far")
        .replace('"Far"', '"Far" (\n    )')
        .replace("        {", '        {\n            uniform token purpose = "proxy"', 1)
        + "}\n"
        + quad("Near").replace(
            "        {", '        {\n            uniform token purpose = "proxy"', 1
        )
        + "}\n",
    )
    a = ingest.load(src)
    assert [m.name for m in a.meshes] == ["Shown"]
    assert "1 proxy-purpose prim(s) skipped (include them with the proxy purpose)" in a.warnings


def test_odd_faces_of_a_subdivision_surface(tmp_path, run):
    """A hole index the mesh does not have is ignored by the normals as by the faces; a negative
    face count is bad input, named."""
    hole = (
        'def Xform "W" {\n'
        + quad().replace('uniform token subdivisionScheme = "none"', "int[] holeIndices = [5, -1]")
        + "}\n"
    )
    assert len(ingest.load(_write(tmp_path / "h.usda", hole)).meshes[0].triangles) == 2
    neg = hole.replace("int[] faceVertexCounts = [4]", "int[] faceVertexCounts = [-1, 5]")
    neg = neg.replace("[0, 1, 2, 3]", "[0, 1, 2, 3]")
    r = run("inspect", _write(tmp_path / "n.usda", neg))
    assert r.code == 3 and "faceVertexIndices do not match faceVertexCounts/points" in r.err


def test_a_usdz_reference_missing_from_the_package(tmp_path, run):
    src = _write(
        tmp_path / "root.usda",
        'def Xform "W" {\n' + quad() + '}\ndef "R" (prepend references = @./sub.usda@) {}\n',
    )
    usdz = tmp_path / "pkg.usdz"
    with zipfile.ZipFile(usdz, "w", zipfile.ZIP_STORED) as z:
        z.write(src, "root.usda")
    r = run("convert", usdz, tmp_path / "o.glb")
    assert r.code == 3 and "missing layer file './sub.usda' (not in the package)" in r.err
    assert run("convert", "--allow-missing", usdz, tmp_path / "o.glb").code == 0


def test_a_point_instancers_prototype_may_be_an_instance(tmp_path, run):
    """Its prototype an instanceable reference to a component another prim also shows: the point
    instancer draws it at each of its rows (it drew nothing), the other prim once."""
    src = _write(
        tmp_path / "pi.usda",
        """
def Xform "W" {
    def PointInstancer "PI" {
        point3f[] positions = [(0, 0, 0), (5, 0, 0)]
        int[] protoIndices = [0, 0]
        rel prototypes = </W/PI/Protos/P0>
        double3 xformOp:translate = (0, 0, 100)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        def "Protos" {
            def Xform "P0" (
                instanceable = true
                prepend references = </W/Tree>
            ) {
            }
        }
    }
    def Xform "I1" (
        instanceable = true
        prepend references = </W/Tree>
    ) {
        double3 xformOp:translate = (-50, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    class "Tree" {
"""
        + quad("Leaf")
        + "}}\n",
    )
    a = ingest.load(src)
    starts = sorted(
        tuple((np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3].min(0).tolist())
        for i, m in enumerate(a.meshes)
        for w in a.placements(i)
    )
    assert starts == [(-51.0, -1.0, 0.0), (-1.0, -1.0, 100.0), (4.0, -1.0, 100.0)]
    assert run("export", src, "-o", tmp_path / "pi.glb").code == 0
    assert run("validate", tmp_path / "pi.glb").code == 0
