"""Mesh reuse: a glTF mesh used by many nodes is one USD prototype with instanceable prims, and
EXT_mesh_gpu_instancing a UsdGeomPointInstancer; both come back as mesh reuse, and the stages
work on the prototype once."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom
from suture.pipeline import ingest
from suture.pipeline.export.stage import export_file
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.inspect import inspect_file
from suture.pipeline.validate.stage import validate_asset

from tests.evaluate import (
    GltfBuilder,
    diagonal,
    khronos,
    set_distance,
    three_available,
    three_points,
    usd_points,
)

COPIES = 1000


def _scene(path: Path, gpu_rows: int = 10) -> Path:
    """A tetrahedron shown by 1000 nodes, and once more by a node with EXT_mesh_gpu_instancing."""
    g = GltfBuilder()
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    tri = np.array([0, 1, 2, 0, 2, 3, 0, 3, 1, 1, 3, 2])
    prim = {
        "attributes": {"POSITION": g.accessor(pos, minmax=True)},
        "indices": g.accessor(tri, 5123),
    }
    g.add("meshes", {"name": "tet", "primitives": [prim]})
    rng = np.random.default_rng(7)
    for i in range(COPIES):
        t = rng.uniform(-50, 50, 3)
        g.add("nodes", {"name": f"n{i}", "mesh": 0, "translation": t.tolist()})
    q = rng.normal(size=(gpu_rows, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ext = {
        "attributes": {
            "TRANSLATION": g.accessor(rng.uniform(-5, 5, (gpu_rows, 3))),
            "ROTATION": g.accessor(q),
            "SCALE": g.accessor(rng.uniform(0.5, 2, (gpu_rows, 3))),
        }
    }
    g.add("nodes", {"name": "gpu", "mesh": 0, "extensions": {"EXT_mesh_gpu_instancing": ext}})
    g.doc["extensionsUsed"] = ["EXT_mesh_gpu_instancing"]
    g.doc["scenes"][0]["nodes"] = list(range(COPIES + 1))
    return g.save_glb(path)


def _world(asset) -> np.ndarray:
    return np.concatenate(
        [
            (np.c_[m.points, np.ones(len(m.points))] @ w)[:, :3]
            for i, m in enumerate(asset.meshes)
            for w in asset.placements(i)
        ]
    )


def test_thousand_instances_and_a_point_instancer_round_trip(tmp_path):
    src = _scene(tmp_path / "scene.glb")
    assert khronos(src)["errors"] == 0
    a = ingest.load(src)
    assert len(a.meshes) == 2 and sorted(len(m.instances) for m in a.meshes) == [0, COPIES - 1]
    assert len(a.instancers) == 1 and len(a.instancers[0].translations) == 10
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    assert validate_asset(asset).ok
    stage = Usd.Stage.Open(str(asset / "asset.usda"))
    instances = [p for p in stage.Traverse() if p.IsInstance()]
    assert len(instances) == COPIES and len(stage.GetPrototypes()) == 1
    assert sum(p.IsA(UsdGeom.PointInstancer) for p in stage.Traverse()) == 1
    b = ingest.load(asset)
    assert sorted(len(m.instances) for m in b.meshes) == [0, COPIES - 1]
    scene = inspect_file(asset)
    assert (scene.scene.prototypes, scene.scene.instances) == (1, COPIES)
    assert (scene.scene.point_instancers, scene.scene.instancer_rows) == (1, 10)
    world = _world(a)
    assert scene.bounds.min == pytest.approx(world.min(0)) and scene.bounds.max == pytest.approx(
        world.max(0)
    )
    assert any(m.path.endswith("Prototypes/tet/tet") for m in b.meshes)
    out = tmp_path / "out.glb"
    export_file(asset, out)
    report = khronos(out)
    assert report["errors"] == 0 and report["warnings"] == 0, report
    assert out.stat().st_size <= 1.1 * src.stat().st_size, (out.stat().st_size, src.stat().st_size)
    c = ingest.load(out)
    assert sorted(len(m.instances) for m in c.meshes) == [0, COPIES - 1]
    assert len(c.instancers) == 1
    ref = _world(a)
    scale = diagonal(ref)
    assert len(_world(b)) == len(_world(c)) == len(ref) == 4 * (COPIES + 10)
    assert set_distance(ref, _world(b)) <= 1e-5 * scale
    assert set_distance(ref, _world(c)) <= 1e-5 * scale
    if three_available():  # three.js draws both files the same, and USD the same again
        _, (p_src,) = three_points(src, -1, [0.0])
        _, (p_out,) = three_points(out, -1, [0.0])
        (p_usd,) = usd_points(asset / "asset.usda", None, [0.0])
        assert len(p_src) == len(p_usd) == len(p_out) == len(ref)
        assert set_distance(p_src, p_usd) <= 1e-5 * scale
        assert set_distance(p_src, p_out) <= 1e-5 * scale


def test_stages_work_on_the_prototype_once(tmp_path, fixtures):
    from suture.pipeline.cluster.stage import ClusterOptions, cluster_asset
    from suture.pipeline.render.scene import RenderScene

    g = GltfBuilder()
    src_asset = ingest.load(fixtures / "torus.glb")
    m = src_asset.meshes[0]
    corners = m.points[m.triangles.reshape(-1)]
    prim = {
        "attributes": {"POSITION": g.accessor(corners, minmax=True)},
        "indices": g.accessor(np.arange(len(corners)), 5125),
    }
    g.add("meshes", {"name": "torus", "primitives": [prim]})
    for i in range(3):
        g.add("nodes", {"name": f"n{i}", "mesh": 0, "translation": [4.0 * i, 0, 0]})
    g.doc["scenes"][0]["nodes"] = [0, 1, 2]
    asset = tmp_path / "asset"
    ingest_file(g.save_glb(tmp_path / "three.glb"), asset)
    result = cluster_asset(asset, ClusterOptions(channels=("orientation",), thresholds=(0.05,)))
    assert [c.mesh for c in result.meshes] == ["/three/Prototypes/torus/torus"]
    read = ingest.load(asset)
    assert len(read.meshes) == 1 and len(read.meshes[0].instances) == 2
    ids = read.meshes[0].attributes["clusterId"]
    assert len(np.unique(ids.values)) == result.clusters > 1
    scene = RenderScene.from_asset(read)
    assert len(scene.tri) == 3 * len(m.triangles)  # every instance is drawn, sharing its ids
    assert validate_asset(asset).ok


def test_corpus_two_cubes(corpus, tmp_path):
    src = corpus / "gltf-transform/TwoCubes.glb"
    asset = tmp_path / "asset"
    ingest_file(src, asset)
    out = tmp_path / "out.glb"
    export_file(asset, out)
    a, b = ingest.load(src), ingest.load(out)
    assert len(a.meshes) == len(b.meshes)
    assert set_distance(_world(a), _world(b)) <= 1e-5 * diagonal(_world(a))
    assert khronos(out)["errors"] == 0
    assert out.stat().st_size <= 1.1 * src.stat().st_size


@pytest.mark.parametrize("purposes, meshes", [((), 1), (("proxy",), 2)])
def test_usd_purpose_and_visibility(tmp_path, purposes, meshes):
    usda = tmp_path / "p.usda"
    quad = """
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0,0,0), (1,0,0), (1,1,0), (0,1,0)]"""
    usda.write_text(
        f"""#usda 1.0
(
    defaultPrim = "Root"
    metersPerUnit = 1
)
def Xform "Root"
{{
    def Mesh "Render" {{ {quad}
        uniform token purpose = "render"
    }}
    def Mesh "Proxy" {{ {quad}
        uniform token purpose = "proxy"
    }}
    def Mesh "Hidden" {{ {quad}
        token visibility = "invisible"
    }}
}}
"""
    )
    a = ingest.load(usda, ingest.ReadOptions(include_purposes=purposes))
    assert len(a.meshes) == meshes
    if not purposes:
        assert a.warnings == [
            "1 proxy-purpose prim(s) skipped (include them with the proxy purpose)"
        ]
