"""Every validate rule fires on a case made to break it and stays silent on the fixtures."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdShade, Vt
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.images import read_image, write_image
from suture.pipeline.ingest import ReadOptions
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.seams.stage import BuildOptions, build_asset
from suture.pipeline.validate import RULES, ValidateOptions
from suture.pipeline.validate.rules.usd import VALIDATORS, rule_id
from suture.pipeline.validate.stage import golden_key, validate_asset

from tests.validate_cases import (
    PACKAGE_CASES,
    QUAD,
    USD_CASES,
    add_mesh,
    bound_bar,
    over_layer,
    usd_case,
    usd_mesh,
)

FIXTURES = ("torus.glb", "capsule/capsule.gltf", "two_meshes.gltf", "no_uv.obj", "quad.ply",
            "strips.ply", "cube.stl", "cube.off", "demo/scene.glb")  # fmt: skip


def findings(path, rule: str, **options):
    r = validate_asset(path, ValidateOptions(select=(rule,), **options))
    assert r.readable, r.problem
    assert rule in r.rules, f"{rule} did not run"
    return [f for f in r.findings if f.rule == rule]


def codes(path, rule: str, **options) -> list[str]:
    return [f.code for f in findings(path, rule, **options)]


@pytest.fixture
def torus(fixtures, tmp_path):
    ingest_file(fixtures / "torus.glb", tmp_path / "torus")
    return tmp_path / "torus"


def test_silent_on_the_fixtures(fixtures, tmp_path):
    """Every fixture ingested (and given its continuity maps), under the strict profile: nothing
    but two infos of the Khronos validator on what suture exports."""
    expected_infos = {"gltf/export/UNUSED_OBJECT", "gltf/export/UNSUPPORTED_EXTENSION"}
    for name in FIXTURES:
        out = tmp_path / name.replace("/", "_")
        ingest_file(fixtures / name, out)
        try:
            build_asset(out)
        except Exception as e:  # noqa: BLE001 - fixtures without textures have no map to build
            assert "no mesh with a base-colour texture" in str(e)
        r = validate_asset(out, ValidateOptions(profile="strict"))
        assert r.readable and len(r.rules) > 40
        assert {f.key for f in r.findings} <= expected_infos, (name, r.findings)
        assert all(f.severity == "info" for f in r.findings)


def test_every_usd_validator_is_a_rule():
    from pxr import UsdValidation

    names = [
        v.GetMetadata().name for v in UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    ]
    assert sorted(rule_id(n) for n in names) == sorted(VALIDATORS)
    assert rule_id("usdGeomValidators:StageMetadataChecker") == "usd/geom/stage-metadata-checker"
    assert rule_id("usdValidation:CompositionErrorTest") == "usd/core/composition-error-test"
    assert all(RULES[r].kinds == ("usd",) for r in VALIDATORS)


def test_usd_stage_metadata(tmp_path):
    p = tmp_path / "bare.usda"
    usd_mesh(p, meters=None, up=None, default_prim=False)
    assert codes(p, "usd/core/stage-metadata-checker") == ["MissingDefaultPrim"]
    assert codes(p, "usd/geom/stage-metadata-checker") == [
        "MissingMetersPerUnitMetadata",
        "MissingUpAxisMetadata",
    ]
    assert codes(p, "geometry/up-axis") == [""]


def test_usd_composition_references_and_diagnostics(tmp_path):
    p = tmp_path / "broken.usda"
    stage = usd_mesh(p)
    stage.GetRootLayer().subLayerPaths.append("./missing_sub.usda")
    stage.GetPrimAtPath("/Root").GetReferences().AddReference("./nothere.usda")
    stage.GetRootLayer().Save()
    assert codes(p, "usd/core/composition-error-test") == ["CompositionError"] * 2
    assert codes(p, "usd/utils/missing-reference-validator") == ["UnresolvableDependency"] * 2
    diag = findings(p, "usd/diagnostics")
    assert any("missing_sub.usda" in f.message for f in diag)
    assert all(f.severity == "warning" and "0x" not in f.message for f in diag)


def test_usd_geom_shade_skel_validators(tmp_path):
    p = tmp_path / "structure.usda"
    stage = usd_mesh(p)
    add_mesh(stage, "/Root/M/Nested", *QUAD)  # a gprim below a gprim
    prim = stage.GetPrimAtPath("/Root/M")
    mat = UsdShade.Material.Define(stage, "/Root/Mat")
    prim.CreateRelationship("material:binding").SetTargets([mat.GetPath()])  # without the API
    prim.CreateAttribute("material:binding:bad", Sdf.ValueTypeNames.Token).Set("x")
    prim.CreateRelationship("skel:skeleton").SetTargets(["/Root/Skel"])  # without SkelBindingAPI
    UsdGeom.Subset.Define(stage, "/Scope/Subset")  # a subset whose parent is not imageable
    stage.GetRootLayer().Save()
    assert codes(p, "usd/geom/encapsulation-checker") == ["InvalidNestedGprims"]
    assert codes(p, "usd/shade/material-binding-api-applied-validator") == [
        "MissingMaterialBindingAPI"
    ]
    assert codes(p, "usd/shade/material-binding-relationships") == ["MaterialBindingPropNotARel"]
    assert codes(p, "usd/skel/skel-binding-api-applied-validator") == ["MissingSkelBindingAPI"]
    assert codes(p, "usd/geom/subset-parent-is-imageable") == ["NotImageableSubsetParent"]


def test_usd_attribute_type_mismatch(tmp_path):
    p = tmp_path / "types.usda"
    p.write_text(
        '#usda 1.0\n(\n defaultPrim = "Root"\n metersPerUnit = 1\n upAxis = "Y"\n)\n'
        'def Xform "Root" {\n def Mesh "M" {\n  point3f[] points = [(0,0,0),(1,0,0),(0,1,0)]\n'
        "  int[] faceVertexCounts = [3]\n  int[] faceVertexIndices = [0,1,2]\n"
        '  float3[] extent = [(0,0,0),(1,1,0)]\n  string purpose = "render"\n }\n}\n'
    )
    assert codes(p, "usd/core/attribute-type-mismatch") == ["AttributeTypeMismatch"]


def test_primvar_sizes(tmp_path):
    p = tmp_path / "short.usda"
    stage = usd_mesh(p)
    api = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Root/M"))
    api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, "faceVarying").Set([(0, 0)])
    stage.GetRootLayer().Save()
    assert [f.message for f in findings(p, "usd/primvar-sizes")] == [
        "1 values for 6 faceVarying elements"
    ]


def test_gltf_rules(fixtures, tmp_path):
    oob = fixtures / "malformed" / "index_out_of_range.gltf"
    assert "ACCESSOR_INDEX_OOB" in codes(oob, "gltf/khronos")
    assert findings(oob, "gltf/khronos")[0].location.startswith("/meshes/0/primitives/0")
    assert codes(fixtures / "malformed" / "missing_buffer.gltf", "gltf/import") == [""]
    assert "IO_ERROR" in codes(fixtures / "malformed" / "missing_buffer.gltf", "gltf/khronos")
    p = tmp_path / "nan_uv.usda"  # the GLB suture exports of it carries the NaN
    usd_mesh(p, uvs=[(0, 0), (1, 0), (np.nan, 1), (0, 1)])
    assert "ACCESSOR_INVALID_FLOAT" in codes(p, "gltf/export")


def _gltf(path, primitives, nodes=()):
    """A glTF of 4 points (POSITION only) drawn by ``primitives`` (mode, indices) of one mesh, or
    with no mesh at all when there are none."""
    import base64
    import json

    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    blob = pos.tobytes()
    views = [{"buffer": 0, "byteLength": 48, "target": 34962}]
    accessors = [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                  "min": [0, 0, 0], "max": [1, 1, 0]}]  # fmt: skip
    prims = []
    for mode, idx in primitives:
        view = {"buffer": 0, "byteOffset": len(blob), "byteLength": 2 * len(idx), "target": 34963}
        blob += np.array(idx, np.uint16).tobytes() + b"\0" * (2 * len(idx) % 4)
        views.append(view)
        accessors.append({"bufferView": len(views) - 1, "componentType": 5123, "count": len(idx),
                          "type": "SCALAR"})  # fmt: skip
        prims.append({"attributes": {"POSITION": 0}, "indices": len(accessors) - 1, "mode": mode})
    doc = {"asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "scene": 0,
           "nodes": [{"name": "N", **({"mesh": 0} if prims else {})}, *nodes]}  # fmt: skip
    if prims:
        uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        doc |= {"buffers": [{"byteLength": len(blob), "uri": uri}], "bufferViews": views,
                "accessors": accessors, "meshes": [{"primitives": prims}]}  # fmt: skip
    path.write_text(json.dumps(doc))
    return path


def test_gltf_without_meshes_and_with_points_and_lines(tmp_path):
    """Valid glTF that suture reads: one with no mesh at all is an info (not an import error), one
    of points and lines imports them (UsdGeomPoints and BasisCurves) and every rule is silent."""
    from suture.pipeline import ingest

    empty = _gltf(tmp_path / "empty.gltf", [])
    with pytest.raises(InputError, match="no meshes in file"):
        ingest.load(empty)  # ingest still refuses to make an asset of nothing
    r = validate_asset(empty)
    assert r.readable and r.errors == 0 and r.warnings == 0, r.findings
    assert [
        (f.rule, f.code, f.severity, f.location) for f in r.findings if f.rule == "gltf/import"
    ] == [("gltf/import", "no-meshes", "info", "/")]
    strokes = _gltf(
        tmp_path / "strokes.gltf", [(0, [0, 1, 2, 3]), (1, [0, 1, 1, 2]), (3, [0, 1, 2, 3])]
    )
    assert [(c.mode, len(c.points)) for c in ingest.load(strokes).curves] == [
        (0, 4),
        (1, 4),
        (3, 4),
    ]
    r = validate_asset(strokes)
    assert r.readable and "gltf/import" in r.rules and "gltf/khronos" in r.rules
    assert [(f.rule, f.code, f.message) for f in r.findings] == []


def test_geometry_rules(tmp_path):
    p = tmp_path / "topology.usda"
    stage = usd_mesh(p)
    UsdGeom.Mesh(stage.GetPrimAtPath("/Root/M")).GetFaceVertexIndicesAttr().Set([0, 1, 9, 0, 2, 3])
    stage.GetRootLayer().Save()
    assert "reach outside the 4 points" in findings(p, "geometry/topology")[0].message

    p = tmp_path / "degenerate.usda"
    usd_mesh(p, faces=[[0, 1, 2], [0, 0, 3], [0, 1, 1]])
    assert "2 of 3 faces are degenerate" in findings(p, "geometry/degenerate-faces")[0].message
    p = tmp_path / "flat.usda"
    usd_mesh(
        p, np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], float), [[0, 1, 2], [0, 1, 3]]
    )
    assert "1 of 2 faces are degenerate" in findings(p, "geometry/degenerate-faces")[0].message
    p = tmp_path / "polygons.usda"  # not all triangles: a repeated corner, a flat quad, a good one
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [3, 0, 0]], float)
    usd_mesh(p, pts, [[0, 1, 1, 2], [0, 1, 4, 5], [0, 1, 2, 3], [0, 2, 3]])
    [f] = findings(p, "geometry/degenerate-faces")
    assert f.message == "2 of 4 faces are degenerate (faces [0, 1])"

    p = tmp_path / "fin.usda"
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    usd_mesh(p, pts, [[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert (
        "1 of 7 edges are shared by more than two faces"
        in findings(p, "geometry/non-manifold-edges")[0].message
    )

    p = tmp_path / "normals.usda"
    usd_mesh(p, normals=[(0, 0, 1), (0, 0, 2), (np.nan, 0, 0), (0, 0, 1)])
    assert sorted(f.message.split(" normals")[0] for f in findings(p, "geometry/normals")) == [
        "1 of 4",
        "1 of 4",
    ]

    p = tmp_path / "uvs.usda"
    usd_mesh(p, uvs=[(0, 0), (1, 0), (np.inf, 1), (0, 1)])
    assert findings(p, "geometry/uvs")[0].message == "UV set st: 1 of 4 values are NaN or infinite"

    p = tmp_path / "extent.usda"
    stage = usd_mesh(p, extent=False)
    add_mesh(stage, "/Root/N", QUAD[0] + 5, QUAD[1])
    UsdGeom.Mesh(stage.GetPrimAtPath("/Root/N")).GetExtentAttr().Set([(0, 0, 0), (1, 1, 1)])
    stage.GetRootLayer().Save()
    assert sorted(codes(p, "geometry/extent")) == ["missing", "stale"]

    p = tmp_path / "chair.usda"  # a 2 km chair
    usd_mesh(p, QUAD[0] * 2000.0)
    assert "2000 m" in findings(p, "geometry/scale")[0].message
    p = tmp_path / "ant.usda"
    usd_mesh(p, QUAD[0] * 0.0001)
    assert "0.0001 m" in findings(p, "geometry/scale")[0].message


def _png(path, w, h):
    write_image(path, np.full((h, w, 3), 0.5, np.float32))


def test_texture_rules(tmp_path):
    uvs = [(0, 0), (1, 0), (1, 1), (0, 1)]
    p = tmp_path / "missing.usda"
    usd_mesh(p, uvs=uvs, texture="./nope.png", color_space=False)
    assert "does not resolve" in findings(p, "texture/missing")[0].message
    assert findings(p, "texture/color-space")[0].location == "/Root/M_mat/tex"

    (tmp_path / "garbage.png").write_bytes(b"not an image")
    p = tmp_path / "garbage.usda"
    usd_mesh(p, uvs=uvs, texture="./garbage.png")
    assert findings(p, "texture/unreadable")[0].location == "garbage.png"

    _png(tmp_path / "odd.png", 100, 60)
    p = tmp_path / "odd.usda"
    usd_mesh(p, uvs=uvs, texture="./odd.png")
    assert findings(p, "texture/non-power-of-two")[0].severity == "info"
    web = findings(p, "texture/non-power-of-two", profile="web")
    assert web[0].severity == "warning" and web[0].message == "100x60 is not a power of two"
    assert findings(p, "texture/resolution") == []
    big = findings(p, "texture/resolution", thresholds=(("max-texture-size", 64),))
    assert big[0].message == "100x60 exceeds 64 texels a side"

    _png(tmp_path / "t.png", 64, 64)
    p = tmp_path / "density.usda"
    stage = usd_mesh(p, uvs=uvs, texture="./t.png")
    add_mesh(stage, "/Root/N", QUAD[0] + 2, QUAD[1], uvs=uvs, texture="./t.png")
    add_mesh(stage, "/Root/O", QUAD[0] + 4, QUAD[1], uvs=np.array(uvs) * 0.1, texture="./t.png")
    stage.GetRootLayer().Save()
    dense = findings(p, "texture/texel-density")
    assert [f.location for f in dense] == ["/Root/O"] and "10x the asset's median 64" in dense[
        0
    ].message
    assert findings(p, "texture/texel-density", thresholds=(("texel-density-ratio", 11.0),)) == []


def test_continuity_map_rules(torus, tmp_path):
    assert codes(torus, "suture/continuity-map-present", profile="film") == [""]
    assert codes(torus, "suture/seam-error-bilinear") == [""]
    build_asset(torus)
    assert findings(torus, "suture/continuity-map-present", profile="film") == []
    assert findings(torus, "suture/continuity-map-current") == []
    assert findings(torus, "suture/seam-error-map") == []
    assert findings(torus, "suture/seam-error-bilinear") == []  # the map is what suture samples

    tex = torus / "textures" / "torus_field.png"
    img = read_image(tex)
    img[100:116, 100:116, :3] = 1.0 - img[100:116, 100:116, :3]
    write_image(tex, img)
    stale = findings(torus, "suture/continuity-map-current")
    assert [f.code for f in stale] == ["stale"] and "the texture changed" in stale[0].message

    # UVs moved in a stronger layer: the map's triangulation no longer matches the seams
    mesh = "/torus/Geom/torus/torus"

    def move_uvs(stage):
        pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(mesh)).GetPrimvar("st")
        st = np.asarray(pv.Get(), np.float64)
        pv.Set(Vt.Vec2fArray.FromNumpy((st + [0.013, 0.0]).astype(np.float32)))

    moved = over_layer(torus, "moved.usda", move_uvs)
    f = findings(moved, "suture/continuity-map-current")
    assert "UV set st changed" in f[0].message
    assert "through the continuity map" in findings(moved, "suture/seam-error-map")[0].message


def test_stored_map_without_sources_is_a_warning(torus):
    import json

    build_asset(torus, BuildOptions())
    table = next((torus / "textures").glob("*.table.json"))
    doc = json.loads(table.read_text())
    del doc["sources"]  # as suture wrote format 3 before it recorded them
    table.write_text(json.dumps(doc))
    f = findings(torus, "suture/continuity-map-current")
    assert [(x.code, x.severity) for x in f] == [("unknown", "warning")]
    doc["version"] = 2
    table.write_text(json.dumps(doc))
    assert codes(torus, "suture/continuity-map-current") == ["unreadable"]


def test_cluster_ids(tmp_path):
    p = tmp_path / "clusters.usda"
    stage = usd_mesh(p, faces=[[0, 1, 2], [0, 2, 3]])
    add_mesh(stage, "/Root/N", *QUAD)
    pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/Root/M")).CreatePrimvar(
        "suture:clusterId", Sdf.ValueTypeNames.IntArray, "uniform"
    )
    pv.Set([0, 2])
    stage.GetRootLayer().Save()
    messages = [f.message for f in findings(p, "suture/cluster-ids")]
    assert messages == [
        "no cluster ids, while other meshes have them",
        "not dense: 1 of the ids 0..2 are not used",
    ]
    pv.SetInterpolation("vertex")
    pv.Set([0, 1, 2, 3])
    stage.GetRootLayer().Save()
    assert "interpolation vertex, not uniform" in [
        f.message for f in findings(p, "suture/cluster-ids")
    ]


def test_cage_weights(tmp_path):
    a = bound_bar(tmp_path)
    assert findings(a, "suture/cage-weights") == []
    mesh = "/bar/Geom/bar"
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    prim = stage.GetPrimAtPath(mesh)
    indptr = np.asarray(prim.GetAttribute("suture:cage:vertexWeights:indptr").Get())
    values = np.asarray(prim.GetAttribute("suture:cage:vertexWeights:values").Get())
    pts = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get())

    def scaled(st):  # one point's weights no longer sum to 1
        v = values.copy()
        v[indptr[3] : indptr[4]] *= 1.1
        st.GetPrimAtPath(mesh).GetAttribute("suture:cage:vertexWeights:values").Set(
            Vt.DoubleArray(v.tolist())
        )

    assert codes(over_layer(a, "scaled.usda", scaled), "suture/cage-weights") == ["partition"]

    def jumped(st):  # weights of the points on and right of the border reversed: sums stay 1
        v = values.copy()
        for i in np.flatnonzero((pts[:, 0] > 1.0) & (pts[:, 0] < 1.3)):
            v[indptr[i] : indptr[i + 1]] = v[indptr[i] : indptr[i + 1]][::-1]
        st.GetPrimAtPath(mesh).GetAttribute("suture:cage:vertexWeights:values").Set(
            Vt.DoubleArray(v.tolist())
        )

    assert codes(over_layer(a, "jumped.usda", jumped), "suture/cage-weights") == ["discontinuous"]


def _golden_of(golden, source, copy):
    shutil.copy(golden / f"{golden_key(source)}.exr", golden / f"{golden_key(copy)}.exr")


def test_render_golden(torus, tmp_path):
    golden = tmp_path / "golden"
    opts = ValidateOptions(select=("render",), golden=golden)
    r = validate_asset(
        torus, ValidateOptions(select=("render",), golden=golden, update_golden=True)
    )
    assert r.golden["updated"] and (golden / f"{golden_key(torus)}.exr").is_file()
    same = tmp_path / "same"
    shutil.copytree(torus, same)
    _golden_of(golden, torus, same)
    ok = validate_asset(same, opts)
    assert ok.findings == () and ok.golden["mean_flip"] == 0.0 and ok.golden["tile_flip"] == 0.0

    moved = tmp_path / "moved"  # one vertex moved by 1% of the bounding box
    shutil.copytree(torus, moved)
    stage = Usd.Stage.Open(str(moved / "asset.usda"))
    m = UsdGeom.Mesh(stage.GetPrimAtPath("/torus/Geom/torus/torus"))
    pts = np.asarray(m.GetPointsAttr().Get(), np.float64)
    i = int(np.argmax(pts @ [1.0, 0.8, 1.2]))  # a vertex facing the iso camera
    pts[i] += 0.01 * np.linalg.norm(np.ptp(pts, axis=0)) * np.array([0.0, 1.0, 0.0])
    m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    stage.GetRootLayer().Save()
    _golden_of(golden, torus, moved)
    f = validate_asset(moved, opts).findings
    assert [x.code for x in f] == ["changed"], f

    block = tmp_path / "block"  # one 16x16 block of texels changed, on the side the camera sees
    shutil.copytree(torus, block)
    tex = block / "textures" / "torus_field.png"
    img = read_image(tex)
    img[64:80, 64:80, :3] = 1.0 - img[64:80, 64:80, :3]
    write_image(tex, img)
    _golden_of(golden, torus, block)
    f = validate_asset(block, opts).findings
    assert [x.code for x in f] == ["changed"], f
    missing = validate_asset(torus, ValidateOptions(select=("render",), golden=tmp_path / "none"))
    assert [x.code for x in missing.findings] == ["missing"]


@pytest.mark.parametrize("rule", sorted(USD_CASES) + sorted(PACKAGE_CASES))
def test_usd_validator_fires_on_its_case(tmp_path, rule):
    code = USD_CASES[rule][1] if rule in USD_CASES else PACKAGE_CASES[rule]
    read = ReadOptions(allow_external=True, allow_missing=True)  # the package case reaches out
    assert code in codes(usd_case(tmp_path / "case", rule), rule, read=read)


def test_usd_validator_cases_cover_every_validator():
    tested = {"usd/core/stage-metadata-checker", "usd/geom/stage-metadata-checker",
              "usd/core/composition-error-test", "usd/utils/missing-reference-validator",
              "usd/geom/encapsulation-checker", "usd/shade/material-binding-api-applied-validator",
              "usd/shade/material-binding-relationships", "usd/skel/skel-binding-api-applied-validator",
              "usd/geom/subset-parent-is-imageable", "usd/core/attribute-type-mismatch"}  # fmt: skip
    assert tested | set(USD_CASES) | set(PACKAGE_CASES) == set(VALIDATORS)


def test_asset_model(tmp_path, fixtures):
    p = tmp_path / "abs.usda"  # a texture by absolute path: refused by the path rules
    usd_mesh(
        p,
        uvs=[(0, 0), (1, 0), (1, 1), (0, 1)],
        texture=str(fixtures / "capsule" / "capsule_field.png"),
    )
    [f] = findings(p, "usd/asset-model")
    assert f.message.startswith("suture cannot read it:") and "absolute" in f.message
    assert (
        findings(tmp_path / "abs.usda", "usd/asset-model", read=ReadOptions(allow_external=True))
        == []
    )
