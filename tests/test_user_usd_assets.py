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
        f"suture: error: {folder / 'asset.usda'}: mesh /box/cube has polygons or hole faces: "
        "unwrap writes UVs on triangles (make the asset with suture ingest, which triangulates it)"
    ]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    # what it suggests works
    shutil.rmtree(tmp_path / "made", ignore_errors=True)
    assert run("ingest", folder / "asset.usda", "-o", tmp_path / "made").code == 0
    assert run("unwrap", tmp_path / "made").code == 0
    assert run("validate", tmp_path / "made").code == 0


def _triangle_cube(folder):
    """A user's asset.usda of triangles: cube() triangulated, its Blue binding in the root layer."""
    from tests.test_usd_subsets import FACES

    folder.mkdir()
    path = cube(folder / "asset.usda", top=(), side=())
    st = Usd.Stage.Open(str(path))
    m = UsdGeom.Mesh(st.GetPrimAtPath("/box/cube"))
    tris = [t for f in FACES for t in ((f[0], f[1], f[2]), (f[0], f[2], f[3]))]
    m.GetFaceVertexCountsAttr().Set([3] * len(tris))
    m.GetFaceVertexIndicesAttr().Set([i for t in tris for i in t])
    for child in list(st.GetPrimAtPath("/box/cube").GetChildren()):  # the empty subsets
        st.RemovePrim(child.GetPath())
    st.Save()
    return folder


def test_a_stage_whose_opinion_the_root_would_hide_refuses(tmp_path, run):
    """A sublayer is weaker than the root layer's own opinions: unwrap --bake-field's material
    binding would not show (it said it wrote it, and the asset kept Blue). Refused, nothing written."""
    folder = _triangle_cube(tmp_path / "mine")
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    r = run("unwrap", folder, "--bake-field")
    assert r.code == 3
    assert (
        "the root layer's own opinion on /box/cube.material:binding is stronger than the uv.usdc"
        in r.err
    )
    assert {p.name: p.read_bytes() for p in folder.rglob("*") if p.is_file()} == before
    assert run("unwrap", folder).code == 0  # UVs alone override nothing the root authors
    assert run("cluster", folder).code == 0


def test_cage_bind_sees_the_root_layers_own_meshes(tmp_path, run):
    import numpy as np
    from suture.pipeline import export
    from suture.pipeline.core.model import Asset, Mesh

    from tests.test_cages_rig import hexa

    folder = _triangle_cube(tmp_path / "mine")
    va, fa = hexa((-2, -2, -2), (0, 2, 2))
    vb, fb = hexa((0, -2, -2), (2, 2, 2))
    rig = tmp_path / "rig.usda"
    export.save(
        Asset(
            name="rig",
            meshes=[Mesh("A", va, fa.astype(np.int32)), Mesh("B", vb, fb.astype(np.int32))],
        ),
        rig,
    )
    r = run("cage", "bind", folder, "--cages", rig)
    assert r.code == 0, r.err
    assert "/box/cube: 8 points" in r.out  # it bound nothing and said it wrote cage.usdc


def test_seams_bake_refused_by_the_root_leaves_no_texture(tmp_path, run):
    folder = _textured_quad_folder(tmp_path / "mine")
    before = sorted(p.name for p in folder.rglob("*"))
    r = run("seams", "bake", folder)
    assert r.code == 3 and "own opinion on /a/mtl/M/tex.inputs:file" in r.err, r.err
    assert sorted(p.name for p in folder.rglob("*")) == before  # no textures/ nor its baked PNG


def _textured_quad_folder(folder, explicit_schemas=False):
    """A user's asset.usda: test_usd_shading's textured quad in the root layer."""
    from pxr import Sdf

    from tests import test_usd_shading as shading

    folder.mkdir()
    st = shading._stage(shading._folder(folder))
    shading._textured_quad(st)
    if explicit_schemas:  # an explicit list: weaker layers cannot add to it
        spec = st.GetRootLayer().GetPrimAtPath("/a/q")
        spec.SetInfo("apiSchemas", Sdf.TokenListOp.CreateExplicit(["MaterialBindingAPI"]))
    st.Save()
    (folder / "a.usda").rename(folder / "asset.usda")
    return folder


def test_an_explicit_schema_list_in_the_root_refuses_the_map(tmp_path, run):
    """seams build applies SutureContinuityMapAPI with a prepend, which a root-layer explicit
    apiSchemas list hides: it said it wrote the map and validate measured plain bilinear."""
    folder = _textured_quad_folder(tmp_path / "mine", explicit_schemas=True)
    before = sorted(p.name for p in folder.rglob("*"))
    r = run("seams", "build", folder)
    assert r.code == 3 and "own opinion on /a/q.apiSchemas" in r.err, r.err
    assert sorted(p.name for p in folder.rglob("*")) == before
    plain = _textured_quad_folder(tmp_path / "plain")
    assert run("seams", "build", plain).code == 0  # prepended schemas compose


def test_a_refused_forced_bake_keeps_the_earlier_bakes_textures(tmp_path, run, fixtures):
    from pxr import Sdf

    asset = tmp_path / "t"
    assert run("ingest", fixtures / "torus.glb", "-o", asset).code == 0
    assert run("seams", "build", asset).code == 0
    assert run("seams", "bake", asset).code == 0
    baked = sorted((asset / "textures").glob("*_baked.png"))
    assert baked
    root = asset / "asset.usda"
    st = Usd.Stage.Open(str(root))
    shader = next(p for p in st.Traverse() if p.GetName().endswith("Texture"))
    st.SetEditTarget(st.GetRootLayer())  # the root itself names the artist's texture
    shader.GetAttribute("inputs:file").Set(Sdf.AssetPath("./textures/torus_field.png"))
    st.GetRootLayer().Save()
    r = run("seams", "bake", asset, "--force")
    assert r.code == 3 and "own opinion on" in r.err, r.err
    assert (
        sorted((asset / "textures").glob("*_baked.png")) == baked
    )  # the bake.usda still reads them
    assert run("validate", asset).code in (0, 1)
    assert "UnresolvableDependency" not in run("validate", asset).out


def test_seams_of_an_exported_usd_name_its_texture_where_it_is(tmp_path, run, fixtures):
    """An exported .usda keeps its textures in <stem>_textures/: the map's texture attribute named
    textures/<name> (unresolvable), and validate failed."""
    folder = tmp_path / "u"
    assert run("export", fixtures / "torus.glb", "-o", folder / "asset.usda").code == 0
    assert run("seams", "build", folder).code == 0
    st = Usd.Stage.Open(str(folder / "asset.usda"))
    mesh = next(p for p in st.Traverse() if p.IsA(UsdGeom.Mesh))
    ap = mesh.GetAttribute("suture:continuity:texture").Get()
    assert ap.path.startswith("./asset_textures/") and ap.resolvedPath
    r = run("validate", folder)
    assert "UnresolvableDependency" not in r.out, r.out


def test_a_stage_layer_the_root_spells_without_dot_slash_is_the_same_layer(tmp_path, run, fixtures):
    """``@clusters.usda@`` and ``@./clusters.usda@`` name one file: a rerun replaced it only with
    --force and left one entry (it composed the old layer under the new one and named it twice)."""
    asset = tmp_path / "t"
    assert run("ingest", fixtures / "torus.glb", "-o", asset).code == 0
    assert run("cluster", asset).code == 0
    root = asset / "asset.usda"
    root.write_text(root.read_text().replace("@./clusters.usda@", "@clusters.usda@"))
    assert run("cluster", asset).code == 2  # exists: --force replaces it
    assert run("cluster", asset, "--force").code == 0
    text = root.read_text()
    assert text.count("clusters.usda@") == 1 and "@./clusters.usda@" in text
