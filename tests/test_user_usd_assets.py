"""A folder whose ``asset.usda`` is the user's own USD (its meshes in the root layer, polygons, not
made by ``suture ingest``) takes the stages' layers: cluster wrote its layer over the root's
sublayers alone (the root's own prims missing) and ended in an internal error, and wrote one
cluster id per triangle where the quad mesh has one face per two (an invalid primvar); unwrap wrote
per-triangle-corner UVs the polygons' face-vertices cannot hold, and now says so."""

from __future__ import annotations

import shutil

from pxr import Usd, UsdGeom

from tests.test_usd_subsets import cube


def _folder(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    cube(folder / "asset.usda")
    return folder


def test_cluster_writes_over_the_root_layers_own_meshes_one_id_per_face(tmp_path, run):
    folder = _folder(tmp_path)
    before = (folder / "asset.usda").read_text()
    r = run("cluster", folder)
    assert r.code == 0, r.err
    st = Usd.Stage.Open(str(folder / "asset.usda"))
    pv = UsdGeom.PrimvarsAPI(st.GetPrimAtPath("/box/cube")).GetPrimvar("suture:clusterId")
    assert pv.GetInterpolation() == UsdGeom.Tokens.uniform
    assert len(pv.Get()) == 6  # one per quad, not per triangle (12)
    # the root keeps its own content and names the new layer
    after = (folder / "asset.usda").read_text()
    assert "@./clusters.usda@" in after and 'def Mesh "cube"' in after
    assert before.count('def Mesh "cube"') == after.count('def Mesh "cube"') == 1
    assert run("validate", folder).code == 0
    # rebuilt with --force: the stage sees the asset without its old layer, and says the same
    first = (folder / "clusters.usda").read_bytes()
    assert run("cluster", folder, "--force").code == 0
    assert (folder / "clusters.usda").read_bytes() == first


def test_cluster_ids_of_a_polygon_mesh_read_back_per_face(tmp_path, run):
    folder = _folder(tmp_path)
    assert run("cluster", folder, "--channels", "orientation", "--thresholds", "0.1").code == 0
    from suture.pipeline import ingest

    mesh = ingest.load(folder / "asset.usda").meshes[0]
    ids = mesh.attributes["clusterId"].corners().reshape(-1, 3)[:, 0]
    assert len(ids) == 12 and (ids[0::2] == ids[1::2]).all()  # a quad's two triangles agree
    assert len(set(ids.tolist())) == 6  # the cube's six sides are six orientation clusters


def test_unwrap_refuses_polygons_naming_the_mesh(tmp_path, run):
    folder = _folder(tmp_path)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    r = run("unwrap", folder)
    assert r.code == 3
    assert r.err.strip().splitlines() == [
        f"suture: error: {folder / 'asset.usda'}: mesh /box/cube has polygons: unwrap writes UVs "
        "on triangles (make the asset with suture ingest, which triangulates it)"
    ]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    # what it suggests works
    shutil.rmtree(tmp_path / "made", ignore_errors=True)
    assert run("ingest", folder / "asset.usda", "-o", tmp_path / "made").code == 0
    assert run("unwrap", tmp_path / "made").code == 0
    assert run("validate", tmp_path / "made").code == 0
