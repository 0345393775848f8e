"""Clustering (thesis 5.2): channels, Algorithm 3, the clusters layer and its exports."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import trimesh
from pxr import Sdf, Usd, UsdGeom
from suture.pipeline.cluster import (
    MaterialChannel,
    OrientationChannel,
    Scene,
    VisibilityChannel,
    cluster_scene,
)
from suture.pipeline.cluster.channels import ChannelData
from suture.pipeline.cluster.divergence import Divergence
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.model import Asset, Mesh

from tests.conftest import node_validator


def asset_of(*meshes: trimesh.Trimesh, name: str = "a") -> Asset:
    return Asset(
        name=name,
        meshes=[
            Mesh(f"m{i}", np.asarray(m.vertices, float), np.asarray(m.faces, np.int32))
            for i, m in enumerate(meshes)
        ],
    )


def grid(n: int = 16, size: float = 2.0) -> trimesh.Trimesh:
    u, v = np.meshgrid(
        np.linspace(-size / 2, size / 2, n + 1), np.linspace(-size / 2, size / 2, n + 1)
    )
    pts = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], 1)
    i = np.arange(n)
    a = (i[:, None] * (n + 1) + i[None, :]).ravel()
    faces = np.concatenate(
        [np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)]
    )
    return trimesh.Trimesh(pts, faces, process=False)


def partition(scene: Scene, ids: np.ndarray) -> set[frozenset]:
    """Clusters as sets of triangle centroids: comparable across triangle orders."""
    c = np.round(scene.frames[0][scene.triangles].mean(1), 6)
    return {frozenset(map(tuple, c[ids == k])) for k in np.unique(ids)}


def test_cube_gives_six_orientation_clusters():
    cube = trimesh.creation.box().subdivide().subdivide()
    s = Scene.from_asset(asset_of(cube))
    ids = cluster_scene(s, [OrientationChannel()], [0.05])
    assert sorted(np.bincount(ids)) == [32] * 6
    n = s.normals()
    for k in range(6):
        assert np.allclose(n[ids == k], n[ids == k][0])  # each cluster is one face of the cube


def test_threshold_extremes():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    s = Scene.from_asset(asset_of(sphere))
    assert len(np.unique(cluster_scene(s, [OrientationChannel()], [1.0]))) == 1
    assert len(np.unique(cluster_scene(s, [OrientationChannel()], [0.0]))) == len(sphere.faces)


def test_visibility_splits_a_partly_hidden_surface():
    plane = grid(16)
    alone = Scene.from_asset(asset_of(plane))
    vis = VisibilityChannel(42)
    assert len(np.unique(cluster_scene(alone, [vis], [0.1]))) == 1
    cover = trimesh.creation.box(extents=(1.2, 1.2, 0.1))
    cover.apply_translation([-0.5, 0, 0.15])  # hovers over the -x half
    s = Scene.from_asset(asset_of(plane, cover))
    ids = cluster_scene(s, [VisibilityChannel(42)], [0.1])[: len(plane.faces)]
    c = s.frames[0][s.triangles[: len(plane.faces)]].mean(1)
    under = ids[(np.abs(c[:, 0] + 0.5) < 0.2) & (np.abs(c[:, 1]) < 0.2)]
    free = ids[(c[:, 0] > 0.7) & (np.abs(c[:, 1]) < 0.2)]
    assert len(np.unique(ids)) >= 2
    assert not set(under) & set(free)


def test_deterministic_and_independent_of_triangle_order():
    mesh = trimesh.creation.torus(1.0, 0.35, major_sections=32, minor_sections=16)
    s1 = Scene.from_asset(asset_of(mesh))
    chans = [OrientationChannel()]
    ids1 = cluster_scene(s1, chans, [0.05])
    assert np.array_equal(ids1, cluster_scene(Scene.from_asset(asset_of(mesh)), chans, [0.05]))
    perm = np.random.default_rng(3).permutation(len(mesh.faces))
    shuffled = trimesh.Trimesh(mesh.vertices, np.roll(mesh.faces[perm], 1, axis=1), process=False)
    s2 = Scene.from_asset(asset_of(shuffled))
    ids2 = cluster_scene(s2, chans, [0.05])
    assert partition(s1, ids1) == partition(s2, ids2)
    assert set(np.unique(ids1)) == set(range(ids1.max() + 1))  # dense ids


def test_clusters_are_connected():
    mesh = trimesh.creation.capsule(height=1.0, radius=0.4, count=[16, 16])
    s = Scene.from_asset(asset_of(mesh))
    ids = cluster_scene(s, [VisibilityChannel(42), OrientationChannel()], [0.4, 0.1])
    from scipy.sparse.csgraph import connected_components

    for k in np.unique(ids):
        sel = np.nonzero(ids == k)[0]
        assert connected_components(s.adjacency[sel][:, sel], directed=False)[0] == 1


def test_keyframes_refine_one_clustering_for_all():
    flat = grid(8)
    folded = flat.vertices.copy()
    right = folded[:, 0] > 0
    folded[right, 2] = folded[right, 0]  # fold the +x half up by 45 degrees
    a0 = asset_of(flat)
    a1 = asset_of(trimesh.Trimesh(folded, flat.faces, process=False))
    static = cluster_scene(Scene.from_asset(a0), [OrientationChannel()], [0.05])
    assert len(np.unique(static)) == 1
    s = Scene.from_asset(a0, [a1])
    ids = cluster_scene(s, [OrientationChannel()], [0.05])
    assert len(np.unique(ids)) == 2
    c = s.frames[0][s.triangles].mean(1)
    assert len(np.unique(ids[c[:, 0] > 0])) == 1 and len(np.unique(ids[c[:, 0] < 0])) == 1


def test_material_channel_respects_uv_charts(fixtures):
    from suture.pipeline import ingest

    asset = ingest.load(fixtures / "torus.glb")
    s = Scene.from_asset(asset)
    ids = cluster_scene(s, [MaterialChannel()], [0.5])
    assert len(np.unique(ids)) == len(np.unique(s.chart))
    for k in np.unique(ids):
        assert len(np.unique(s.chart[ids == k])) == 1


def test_orientation_binning_error_is_small():
    """Binned JS against the exact O(M) definition on a smooth mesh's random triangle pairs."""
    mesh = trimesh.creation.icosphere(subdivisions=4)
    s = Scene.from_asset(asset_of(mesh))
    tris = np.arange(s.count)
    div = Divergence(OrientationChannel().init(s, tris, 0))
    n = s.normals()
    exact_rows = np.maximum(1.0 - n @ n.T, 0)
    exact_rows /= exact_rows.sum(1, keepdims=True)
    exact = Divergence(
        ChannelData(weights=np.full(s.count, 1 / s.count), rows=exact_rows.astype(np.float32))
    )
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, s.count, 500), rng.integers(0, s.count, 500)
    err = np.abs(div.pairs(a, b) - exact.pairs(a, b))
    assert err.max() < 0.01


def test_cluster_command_writes_layer(fixtures, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", fixtures / "demo" / "scene.glb", "-o", a).code == 0
    r = run(
        "cluster",
        a,
        "--channels",
        "visibility,orientation",
        "--thresholds",
        "0.4,0.2",
        "--json",
        "--preview",
        tmp_path / "c.png",
    )
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert rep["channels"] == ["visibility", "orientation"] and rep["clusters"] > 2
    from importlib import resources

    import jsonschema

    jsonschema.validate(
        rep, json.loads((resources.files("suture.schemas") / "cluster.schema.json").read_text())
    )
    assert list(Sdf.Layer.FindOrOpen(str(a / "asset.usda")).subLayerPaths) == [
        "./clusters.usda",
        "./geom.usdc",
    ]
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    seen = set()
    for path in ("/scene/Geom/torus/torus", "/scene/Geom/capsule/capsule"):
        prim = stage.GetPrimAtPath(path)
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("suture:clusterId")
        assert (
            pv.GetInterpolation() == "uniform" and pv.GetTypeName() == Sdf.ValueTypeNames.IntArray
        )
        vals = np.asarray(pv.Get())
        assert len(vals) == len(UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get())
        seen |= set(vals.tolist())
        assert "SutureClusterAPI" in prim.GetAppliedSchemas()
        assert prim.GetAttribute("suture:cluster:count").Get() == rep["clusters"]
        assert list(prim.GetAttribute("suture:cluster:channels").Get()) == [
            "visibility",
            "orientation",
        ]
    assert seen == set(range(rep["clusters"]))
    assert (tmp_path / "c.png").stat().st_size > 1000
    assert run("validate", a).code == 0
    assert run("cluster", a).code == 2  # clusters.usda exists
    before = (a / "clusters.usda").read_bytes()
    assert (
        run(
            "cluster",
            a,
            "--channels",
            "visibility,orientation",
            "--thresholds",
            "0.4,0.2",
            "--force",
        ).code
        == 0
    )
    assert (a / "clusters.usda").read_bytes() == before  # same input, same bytes
    r = run("cluster", a, "--preview", tmp_path / "again.png")
    assert r.code == 0 and (tmp_path / "again.png").is_file()


def test_cluster_ids_export_as_mesh_features(fixtures, tmp_path, run):
    a = tmp_path / "a"
    assert run("ingest", fixtures / "torus.glb", "-o", a).code == 0
    assert run("cluster", a, "--channels", "orientation", "--thresholds", "0.1").code == 0
    out = tmp_path / "t.gltf"
    assert run("export", a, "-o", out).code == 0
    doc = json.loads(out.read_text())
    prim = doc["meshes"][0]["primitives"][0]
    assert "_FEATURE_ID_0" in prim["attributes"] and "EXT_mesh_features" in doc["extensionsUsed"]
    count = prim["extensions"]["EXT_mesh_features"]["featureIds"][0]["featureCount"]
    from suture.pipeline import ingest

    back = ingest.load(out).meshes[0].attributes["clusterId"]
    assert len(np.unique(back.corners())) == count > 1
    assert (
        back.corners().reshape(-1, 3) == back.corners().reshape(-1, 3)[:, :1]
    ).all()  # one id per triangle
    cmd = node_validator()
    if cmd:
        r = subprocess.run(cmd + [str(out)], capture_output=True, text=True, timeout=120)
        assert json.loads(r.stdout)["errors"] == 0, r.stdout


@pytest.mark.parametrize("args, message", [
    (["--channels", "smell"], "unknown channel 'smell'"),
    (["--channels", "orientation", "--thresholds", "1.5"], "thresholds must lie in [0, 1]"),
    (["--channels", "orientation,stretch", "--thresholds", "0.1"], "--thresholds gives 1 values for 2 channels"),
    (["--thresholds", "a,b"], "comma-separated numbers"),
])  # fmt: skip
def test_cluster_usage_errors(fixtures, tmp_path, run, args, message):
    a = tmp_path / "a"
    write_asset_dir(asset_of(trimesh.creation.box()), a, "0.1.0")
    r = run("cluster", a, *args)
    assert r.code == 2 and message in r.err


def test_stretch_channel_skipped_without_uvs(tmp_path, run):
    a = tmp_path / "a"
    write_asset_dir(asset_of(trimesh.creation.box()), a, "0.1.0")
    r = run("cluster", a, "--channels", "orientation,stretch", "--thresholds", "0.1,0.1")
    assert r.code == 0 and "channel stretch skipped: no mesh has UVs" in r.err


def test_time_sampled_asset_is_clustered_for_every_keyframe(tmp_path, run):
    from pxr import Vt
    from suture.pipeline.core.layers import write_stage_layer

    flat = grid(8)
    a = tmp_path / "a"
    write_asset_dir(asset_of(flat, name="anim"), a, "0.1.0")
    folded = flat.vertices.copy()
    right = folded[:, 0] > 0
    folded[right, 2] = folded[right, 0]

    def author(stage):
        attr = UsdGeom.Mesh(stage.GetPrimAtPath("/anim/Geom/m0")).GetPointsAttr()
        attr.Set(Vt.Vec3fArray.FromNumpy(flat.vertices.astype(np.float32)), 1.0)
        attr.Set(Vt.Vec3fArray.FromNumpy(folded.astype(np.float32)), 24.0)

    write_stage_layer(a, "deform.usdc", author)
    r = run("cluster", a, "--channels", "orientation", "--thresholds", "0.05", "--json")
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    assert rep["keyframes"] == 2 and rep["clusters"] == 2
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    ids = np.asarray(
        UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/anim/Geom/m0"))
        .GetPrimvar("suture:clusterId")
        .Get()
    )
    c = flat.vertices[flat.faces].mean(1)
    assert (
        len(set(ids[c[:, 0] > 0])) == 1
        and len(set(ids[c[:, 0] < 0])) == 1
        and ids[c[:, 0] > 0][0] != ids[c[:, 0] < 0][0]
    )
