"""``suture seams build``: sidecar files, the seams.usda layer, loading the stored map, tangent maps."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline import ingest, seams
from suture.pipeline.seams.texels import sample_points


@pytest.fixture
def torus_asset(fixtures, tmp_path, run):
    a = tmp_path / "torus"
    assert run("ingest", fixtures / "torus.glb", "-o", a).code == 0
    return a


SIDECAR_KINDS = ("travelers", "cells", "entries", "triangles", "table")


def test_build_writes_sidecars_layer_and_loads_them(torus_asset, run):
    import jsonschema
    from pxr import Usd
    from suture.pipeline.core.schemas import load_json_schema

    r = run("seams", "build", torus_asset, "--json")
    assert r.code == 0, r.err
    rep = json.loads(r.out)
    jsonschema.validate(rep, load_json_schema("seams_build"))
    (m,) = rep["maps"]
    assert m["size"] == [256, 256] and m["seam_edges"] > 0 and m["triangles"] > 0
    assert m["nonshared_triangles"] > 100
    tex = torus_asset / "textures"
    for name in m["files"]:
        assert (tex / name).is_file()
    table = json.loads((tex / "torus_field.torus.table.json").read_text())
    jsonschema.validate(table, load_json_schema("continuity_map"))
    assert table["resolution"] == [256, 256] and table["mesh"] == m["mesh"]
    # the artist's texture is untouched
    assert (tex / "torus_field.png").read_bytes() == ingest.load(torus_asset).textures[
        0
    ].read_bytes()
    stage = Usd.Stage.Open(str(torus_asset / "asset.usda"))
    assert "./seams.usda" in stage.GetRootLayer().subLayerPaths
    prim = stage.GetPrimAtPath(m["mesh"])
    assert "SutureContinuityMapAPI" in prim.GetAppliedSchemas()
    path = prim.GetAttribute("suture:continuity:table").Get()
    assert path.path == "./textures/torus_field.torus.table.json" and path.resolvedPath
    cmap = seams.ContinuityMap.load(torus_asset / "asset.usda")
    assert cmap.source is not None and cmap.source.name == "torus_field.torus.table.json"
    built = seams.ContinuityMap(ingest.load(torus_asset).meshes[0], 256, 256)
    for k in (
        "tri_vertex",
        "tri_pair",
        "entries",
        "cell_count",
        "cell_start",
        "quadrants",
        "chart",
    ):
        assert np.array_equal(getattr(cmap.table, k), getattr(built.table, k)), k
    for k in ("a0", "b0", "a1", "b1", "f0", "f1", "vertices", "mirrored"):
        assert np.array_equal(getattr(cmap.pairs, k), getattr(built.pairs, k)), k  # bit-exact
    uv = np.random.default_rng(1).uniform(0, 1, (50_000, 2))
    p0, p1, _ = sample_points(cmap.pairs, 256, 256)
    uv = np.vstack([uv, p0, p1])
    assert np.array_equal(cmap.sample(uv), built.sample(uv, cmap.texture))
    assert np.abs(cmap.sample(p0) - cmap.sample(p1)).max() < 1e-6
    assert run("seams", "build", torus_asset).code == 2  # outputs exist: --force to replace
    textures = torus_asset / "textures"
    for f in textures.iterdir():  # any one of the six files is guarded, the vertex runs included
        if ".vertices." not in f.name and f.name.split(".")[-2] in SIDECAR_KINDS:
            f.unlink()
    r = run("seams", "build", torus_asset)
    assert r.code == 2 and "vertices.exr" in r.err and "already exists" in r.err
    assert run("seams", "build", torus_asset, "--force").code == 0


def test_build_is_byte_identical_and_builds_mips(torus_asset, tmp_path, run):
    twin = tmp_path / "again"
    shutil.copytree(torus_asset, twin)
    assert run("seams", "build", torus_asset, "--mips").code == 0
    assert run("seams", "build", twin, "--mips").code == 0
    names = sorted(p.name for p in (torus_asset / "textures").iterdir())
    assert names == sorted(p.name for p in (twin / "textures").iterdir())
    assert any(".mip5." in n for n in names)
    for n in names + ["../seams.usda", "../asset.usda"]:
        assert (torus_asset / "textures" / n).read_bytes() == (
            twin / "textures" / n
        ).read_bytes(), n
    from pxr import Usd

    stage = Usd.Stage.Open(str(torus_asset / "asset.usda"))
    prim = next(p for p in stage.Traverse() if "SutureContinuityMapAPI" in p.GetAppliedSchemas())
    tables = prim.GetAttribute("suture:continuity:mipTables").Get()
    assert [json.loads(open(t.resolvedPath).read())["resolution"][0] for t in tables] == [
        256,
        128,
        64,
        32,
        16,
        8,
    ]


def test_damaged_sidecars_are_refused(torus_asset, run):
    assert run("seams", "build", torus_asset).code == 0
    tex = torus_asset / "textures"
    (tex / "torus_field.torus.cells.exr").write_bytes(b"not an exr")
    r = run("seams", "measure", torus_asset)  # measure reads the stored map
    assert r.code == 3 and "cannot read sidecar" in r.err and "cells.exr" in r.err
    from suture.pipeline.core.errors import InputError

    with pytest.raises(InputError, match="cannot read sidecar"):
        seams.ContinuityMap.load(torus_asset / "asset.usda")
    assert run("seams", "build", torus_asset, "--force").code == 0
    cells = tex / "torus_field.torus.cells.exr"
    whole = cells.read_bytes()
    cells.write_bytes(whole[: len(whole) // 2])  # its header intact, half its pixels
    r = run("seams", "measure", torus_asset)
    assert r.code == 3 and "cells.exr: cannot decode sidecar: " in r.err
    assert len(r.err.strip().splitlines()) == 1  # the decoder's message, said once
    cells.write_bytes(whole)
    from suture.pipeline.seams.sidecar import _read_exr, _write_exr

    vert_file = tex / "torus_field.torus.vertices.exr"
    good = _read_exr(vert_file, ["texel"])
    px = good.copy()
    px[0, 0, 0] = 256 * 256 + 5  # a texel index past the texture
    _write_exr(vert_file, {"texel": px[..., 0]}, {})
    with pytest.raises(InputError, match="sidecar indices out of range"):
        seams.ContinuityMap.load(torus_asset / "asset.usda")
    _write_exr(vert_file, {"texel": good[..., 0]}, {})
    tri_file = tex / "torus_field.torus.triangles.exr"
    px = _read_exr(tri_file, ["v0", "v1", "v2"])
    px[0, 0, 1] = 10_000  # a corner past its pair's vertices
    _write_exr(tri_file, {k: px[..., n] for n, k in enumerate(["v0", "v1", "v2"])}, {})
    with pytest.raises(InputError, match="sidecar indices out of range"):
        seams.ContinuityMap.load(torus_asset / "asset.usda")
    _write_exr(tri_file, {"v0": px[..., 0], "v1": px[..., 1] * 0, "v2": px[..., 2]}, {})
    seams.ContinuityMap.load(torus_asset / "asset.usda")  # in range again: loads
    table = tex / "torus_field.torus.table.json"
    doc = json.loads(table.read_text())
    doc["version"] = 7
    table.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="not a continuity map table"):
        seams.ContinuityMap.load(torus_asset / "asset.usda")
    doc["version"] = 3
    good_doc = json.loads(json.dumps(doc))
    doc["pairs"]["f0"] = doc["pairs"]["f1"][:-8]  # a truncated array
    table.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="pairs.f0 does not decode"):
        seams.ContinuityMap.load(torus_asset / "asset.usda")
    from suture.pipeline.seams.sidecar import _pack, _unpack

    ns = good_doc["nonshared"]
    assert ns["triangles"] > 100  # the torus has its gaps at seam vertices
    tri = _unpack(ns["tri"], "<i4", ns["triangles"], 3).copy()
    tri[-1, 0] += ns["vertices"]  # the last triangle's corners past the vertices
    lengths = _unpack(ns["lengths"], "<u2", ns["vertices"], 0).copy()
    lengths[0] += 1  # one row more than the rows
    for key, value, message in (
        ("tri", ns["tri"][:-8], "nonshared.tri does not decode"),
        ("tri", _pack(tri, "<i4"), "non-shared triangulation out of range"),
        ("lengths", _pack(lengths, "<u2"), "non-shared triangulation out of range"),
    ):
        doc = json.loads(json.dumps(good_doc))
        doc["nonshared"][key] = value
        table.write_text(json.dumps(doc))
        with pytest.raises(InputError, match=message):
            seams.ContinuityMap.load(torus_asset / "asset.usda")
    table.write_text(json.dumps(good_doc))
    seams.ContinuityMap.load(torus_asset / "asset.usda")


def test_build_without_textures_is_bad_input(fixtures, tmp_path, run):
    a = tmp_path / "plain"
    assert run("ingest", fixtures / "no_uv.obj", "-o", a).code == 0
    r = run("seams", "build", a)
    assert r.code == 3 and "no mesh with a base-colour texture" in r.err


def test_tangent_space_vectors_are_rotated_across_seams(fixtures):
    """Each chart stores the vector (1, 0) in its own tangent frame. Sampled with ``tangent=True``,
    the value on one side of a seam, rotated into the twin chart's frame, is the twin's value:
    exactly, except near a vertex where three charts meet, whose value mixes a third chart's texel
    through that chart's own seam frame (the frames around such a vertex need not compose to the
    identity), where it is within 0.1."""
    from suture.pipeline.seams.sewing import tangent_frames

    mesh = ingest.load(fixtures / "torus.glb").meshes[0]
    cmap = seams.ContinuityMap(mesh, 256, 256)
    tex = np.zeros((256, 256, 3), np.float32)
    tex[..., 0], tex[..., 1], tex[..., 2] = 1.0, 0.5, 1.0  # (1, 0) encoded as (v + 1) / 2
    p0, p1, edge = sample_points(cmap.pairs, 256, 256)
    v0 = cmap.sample(p0, tex, tangent=True)[:, :2].astype(np.float64) * 2 - 1
    v1 = cmap.sample(p1, tex, tangent=True)[:, :2].astype(np.float64) * 2 - 1
    rot = tangent_frames(cmap.pairs)[edge, 0]  # side 0's frame into side 1's
    rotated = np.einsum("nij,nj->ni", rot, v0)
    turned = np.abs(v1 - [1.0, 0.0]).max(1) > 1e-3  # seams whose charts are turned
    assert turned.mean() > 0.3
    charts_at: dict[int, set] = {}
    for k, (va, vb) in enumerate(cmap.pairs.vertices):
        for v in (va, vb):
            charts_at.setdefault(int(v), set()).update(cmap.table.pair_charts[k].tolist())
    ends = np.concatenate([cmap.pairs.a0, cmap.pairs.b0]) * [256, -256]
    three = np.array([len(charts_at[int(v)]) >= 3 for v in cmap.pairs.vertices.T.reshape(-1)])
    near = np.linalg.norm((p0 * [256, -256])[:, None] - ends[three][None], axis=2).min(1) < 2.5
    assert 0 < near.sum() < 0.25 * len(near)
    np.testing.assert_allclose(rotated[~near], v1[~near], atol=2e-6)
    assert np.abs(rotated[near] - v1[near]).max() < 0.1
    plain = cmap.sample(p1, tex)[:, :2].astype(np.float64) * 2 - 1
    assert (
        np.abs(np.einsum("nij,nj->ni", rot, plain) - v1).max() > 0.1
    )  # without the flag they differ


def test_render_samples_through_the_stored_map(torus_asset, tmp_path, run):
    from suture.pipeline.render.scene import RenderScene
    from suture.pipeline.render.stage import load, stored_maps

    stats = tmp_path / "plain.json"
    args = ("--width", "64", "--height", "64", "--shadow-samples", "2", "--ao-samples", "2")
    assert run("render", torus_asset, "-o", tmp_path / "a.png", *args, "--stats", stats).code == 0
    assert json.loads(stats.read_text())["textures"] == "bilinear"
    assert run("seams", "build", torus_asset).code == 0
    stats = tmp_path / "sewn.json"
    assert run("render", torus_asset, "-o", tmp_path / "b.png", *args, "--stats", stats).code == 0
    assert json.loads(stats.read_text())["textures"] == "continuity map"
    asset, stage, _ = load(torus_asset, None)
    scene = RenderScene.from_asset(asset, stored_maps(stage, asset))
    (look,) = scene.looks
    cmap = seams.ContinuityMap.load(torus_asset / "asset.usda")
    p0, p1, _ = sample_points(cmap.pairs, cmap.width, cmap.height)
    np.testing.assert_array_equal(
        look.albedo(p0), (cmap.sample(p0, look.texture) * look.factor[:3]).astype(np.float32)
    )
    assert np.abs(look.albedo(p0) - look.albedo(p1)).max() < 1e-6  # seamless in the renderer too


def test_solved_bake_closes_seams_with_a_gutter(fixtures):
    """Where charts have a gutter, the least-squares bake makes plain bilinear agree across seams to
    well under one 8-bit step (after rounding to 8 bits), without touching a chart texel."""
    from suture.pipeline.core.sampling import bilinear
    from suture.pipeline.seams.bake import bake, bake_solved
    from suture.pipeline.seams.measure import discontinuity

    cmap = seams.ContinuityMap.load(fixtures / "capsule" / "capsule.gltf")
    tex, wrap = cmap.texture, cmap.wrap
    solved = np.round(bake_solved(tex, cmap.pairs, cmap.travelers(), wrap) * 255) / 255
    first = bake(tex, cmap.travelers(), wrap)
    assert np.abs(solved[cmap.inside] - tex[cmap.inside]).max() < 0.5 / 255 + 1e-6
    rms = discontinuity(lambda uv: bilinear(solved, uv, wrap), cmap.pairs, cmap.width, cmap.height)[
        "rms"
    ]
    before = discontinuity(
        lambda uv: bilinear(first, uv, wrap), cmap.pairs, cmap.width, cmap.height
    )["rms"]
    assert rms < 0.5 < 5 < before


def test_gray_scott_continues_across_seams(fixtures, tmp_path, run):
    """3.6: with the stencil reading through the Traveler's Map the pattern continues across seams:
    half a texel either side of them V differs much less than on a plainly padded atlas."""
    from suture.pipeline.seams.simulate import inward_seam_difference, simulate

    cmap = seams.ContinuityMap.load(fixtures / "capsule" / "capsule.gltf")
    mesh = ingest.load(fixtures / "capsule" / "capsule.gltf").meshes[0]
    tm = cmap.travelers()
    sewn = simulate(tm, steps=3000, through="map")
    plain = simulate(tm, steps=3000, through="plain")
    assert (
        sewn.max() > 0.2 and (sewn[~cmap.inside] == 0).all()
    )  # a pattern grew, only in the charts
    a = inward_seam_difference(sewn, mesh, cmap.pairs)
    b = inward_seam_difference(plain, mesh, cmap.pairs)
    assert a < 0.6 * b
    out = tmp_path / "gs.png"
    cmd = ("seams", "simulate", fixtures / "capsule" / "capsule.gltf", "-o", out, "--steps", "50")
    r = run(*cmd, "--json")
    assert r.code == 0, r.err
    assert json.loads(r.out)["steps"] == 50 and out.is_file()
    first = out.read_bytes()
    assert run(*cmd).code == 2
    assert run(*cmd, "--force").code == 0
    assert out.read_bytes() == first  # deterministic


def _torus_with_uvs(fixtures, tmp_path, run, edit):
    """The torus fixture ingested as an asset folder after ``edit(mesh, uv) -> Indexed`` rewrote its UVs."""
    from suture.pipeline import export

    asset = ingest.load(fixtures / "torus.glb")
    m = asset.meshes[0]
    m.uv_sets["st"] = edit(m, m.uv_sets["st"])
    export.save(asset, tmp_path / "edited.glb")
    a = tmp_path / "asset"
    assert run("ingest", tmp_path / "edited.glb", "-o", a).code == 0
    return a


def _chart_1_over_chart_0(mesh, uv):
    """Chart 1 moved on top of chart 0: a non-bijective atlas."""
    from suture.pipeline.core.model import Indexed
    from suture.pipeline.core.topology import chart_ids

    _, labels = chart_ids(mesh, uv)
    values = uv.values.copy()
    moved = np.unique(uv.indices.reshape(-1, 3)[labels == 1])
    target = np.unique(uv.indices.reshape(-1, 3)[labels == 0])
    values[moved] += values[target].mean(0) - values[moved].mean(0)
    return Indexed(values, uv.indices)


def test_charts_sharing_texture_space_are_reported_and_left_out(fixtures, tmp_path, run):
    """3.7: a non-bijective atlas (one chart copied over another, as mirrored halves are) is found;
    its seams get no sewing triangles and the report names the charts. suture's own atlases never
    overlap."""
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.seams.overlap import overlapping_charts

    for name in ("torus.glb", "capsule/capsule.gltf"):
        m = ingest.load(fixtures / name).meshes[0]
        assert (
            overlapping_charts(m.uv_sets["st"].corners(), chart_ids(m, m.uv_sets["st"])[1], 1 / 256)
            == {}
        )
    a = _torus_with_uvs(fixtures, tmp_path, run, _chart_1_over_chart_0)
    r = run("seams", "build", a, "--json")
    assert r.code == 0, r.err
    (rep,) = json.loads(r.out)["maps"]
    assert [0, 1] in [x[:2] for x in rep["overlapping_charts"]]
    assert any("charts 0 and 1 share texture space" in w for w in rep["warnings"])
    cmap = seams.ContinuityMap.load(a / "asset.usda")
    mesh = ingest.load(a).meshes[0]
    lab = chart_ids(mesh, mesh.uv_sets["st"])[1]
    bad = {c for x in rep["overlapping_charts"] for c in x[:2]}
    touching = np.isin(lab[cmap.pairs.f0], list(bad)) | np.isin(lab[cmap.pairs.f1], list(bad))
    assert touching.any() and not np.isin(cmap.table.tri_pair, np.nonzero(touching)[0]).any()


def test_mip_levels_are_seamless_and_read_from_the_stored_tables(torus_asset, run):
    """3.5: the map of every mip level (stored by --mips) filters the box-filtered texture of that
    level; sample_lod interpolates two levels and stays continuous across seams."""
    assert run("seams", "build", torus_asset, "--mips").code == 0
    cmap = seams.ContinuityMap.load(torus_asset / "asset.usda")
    built = seams.ContinuityMap(ingest.load(torus_asset).meshes[0], 128, 128)
    one = cmap.level(1)
    assert (one.width, one.height) == (128, 128)
    np.testing.assert_array_equal(one.table.entries, built.table.entries)  # from the mip1 sidecars
    p0, p1, _ = sample_points(cmap.pairs, 256, 256)
    np.testing.assert_array_equal(cmap.sample_lod(p0, 0.0), cmap.sample(p0))
    for lod in (0.5, 1.0, 2.75):
        assert np.abs(cmap.sample_lod(p0, lod) - cmap.sample_lod(p1, lod)).max() < 1e-6
    lods = np.linspace(0, 3, len(p0))
    assert np.abs(cmap.sample_lod(p0, lods) - cmap.sample_lod(p1, lods)).max() < 1e-6


def test_mirror_fix_gives_overlapping_charts_their_own_texels(fixtures, tmp_path, run):
    """3.7's pre-process: with --mirror-fix a chart that shared texture space is copied into a texture
    twice as wide under a new UV set, and the map of that atlas sews its seams too; the artist's
    texture and UVs are unchanged."""
    from suture.pipeline.core.images import read_image
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.seams.overlap import overlapping_charts

    a = _torus_with_uvs(fixtures, tmp_path, run, _chart_1_over_chart_0)
    before = (a / "textures" / "torus_field.png").read_bytes()
    st_before = ingest.load(a).meshes[0].uv_sets["st"].corners()
    r = run("seams", "build", a, "--mirror-fix", "--json")
    assert r.code == 0, r.err
    (rep,) = json.loads(r.out)["maps"]
    assert rep["mirror_fix"] == {
        "moved_charts": [1],
        "uv_set": "st_bijective",
        "texture": "torus_field_bijective.png",
    }
    assert rep["overlapping_charts"] == [] and rep["size"] == [512, 256]
    assert (a / "textures" / "torus_field.png").read_bytes() == before
    mesh = ingest.load(a).meshes[0]
    assert "st_bijective" in mesh.uv_sets
    np.testing.assert_array_equal(
        mesh.uv_sets["st"].corners(), st_before
    )  # the artist's UVs unchanged
    new_uv = mesh.uv_sets["st_bijective"]
    assert overlapping_charts(new_uv.corners(), chart_ids(mesh, new_uv)[1], 1 / 512) == {}
    cmap = seams.ContinuityMap.load(a / "asset.usda", uv_set="st_bijective")
    assert cmap.source is not None and cmap.texture.shape[:2] == (256, 512)
    np.testing.assert_array_equal(
        cmap.texture, read_image(a / "textures" / "torus_field_bijective.png")
    )
    p0, p1, _ = sample_points(cmap.pairs, 512, 256)
    assert np.abs(cmap.sample(p0) - cmap.sample(p1)).max() < 1e-6  # every seam, chart 1's included
    # the moved chart reads the same colours as before, at its new place
    faces = chart_ids(mesh, new_uv)[1] == 1
    old_c = st_before.reshape(-1, 3, 2)[faces].mean(1)
    new_c = new_uv.corners().reshape(-1, 3, 2)[faces].mean(1)
    from suture.pipeline.core.sampling import bilinear

    orig = read_image(a / "textures" / "torus_field.png")
    np.testing.assert_allclose(bilinear(cmap.texture, new_c), bilinear(orig, old_c), atol=1e-6)
    # validate measures the map on the UV set and texture it serves (it ended in an internal error)
    r = run("validate", a, "--json")
    assert r.code == 0, r.err
    found = json.loads(r.out)["assets"][0]["findings"]
    assert not [f for f in found if f["rule"].startswith("suture/")], found


def test_charts_tiled_by_wrapping_are_sewn_or_reported(fixtures, tmp_path, run):
    """The torus' atlas moved two periods (u in [2, 3]) is sewn where its repeat sampler reads it, with
    the same triangles as the unmoved atlas and continuous at the mesh's own UVs. Scaled ten times,
    its charts span several periods each: they are reported and left out, and an atlas with no
    sewing triangle at all still builds (empty lists) and loads, at every mip level."""
    from suture.pipeline.core.model import Indexed
    from suture.pipeline.core.sampling import bilinear

    plain = _torus_with_uvs(fixtures, tmp_path / "plain", run, lambda m, uv: uv)
    moved = _torus_with_uvs(
        fixtures, tmp_path / "moved", run, lambda m, uv: Indexed(uv.values + [2.0, 0.0], uv.indices)
    )
    built = []
    for a in (plain, moved):
        r = run("seams", "build", a, "--json")
        assert r.code == 0, r.err
        built.append(json.loads(r.out)["maps"][0])
    assert built[1]["triangles"] == built[0]["triangles"] > 0
    assert built[1]["nonshared_triangles"] == built[0]["nonshared_triangles"]
    assert any("as the repeat/repeat sampler reads them" in w for w in built[1]["warnings"])
    cmap = seams.ContinuityMap.load(moved / "asset.usda")
    p0, p1, _ = sample_points(seams.seam_pairs(ingest.load(moved).meshes[0]), 256, 256)
    assert p0[:, 0].min() > 1.5  # sampled at the mesh's own UVs
    assert np.abs(cmap.sample(p0) - cmap.sample(p1)).max() <= 1e-5

    a = _torus_with_uvs(
        fixtures, tmp_path / "tiled", run, lambda m, uv: Indexed(uv.values * 10.0, uv.indices)
    )
    r = run("seams", "build", a, "--mips", "--json")
    assert r.code == 0, r.err
    maps = json.loads(r.out)["maps"]
    assert all(x["triangles"] == 0 and x["nonshared_triangles"] == 0 for x in maps)
    assert any("cannot be wrapped into it" in w for w in maps[0]["warnings"])
    cmap = seams.ContinuityMap.load(a / "asset.usda")
    uvs = np.random.default_rng(0).uniform(0, 1, (100, 2))
    plain = cmap.filters(uvs) == 0  # the rest is near a left-out seam: its instances' mean
    assert plain.sum() > 50
    np.testing.assert_array_equal(
        cmap.sample(uvs)[plain], bilinear(cmap.texture, uvs[plain]).astype(np.float32)
    )
    assert cmap.sample_lod(uvs, 3.5).shape == (100, 3)


def test_build_on_corpus_assets(corpus, tmp_path, run):
    """CesiumMan is sewn seamlessly; BoxTextured tiles its charts by wrapping (u up to 6): mapped into
    the unit square they share its texels, so they are reported and left out, and the build still
    succeeds at every mip level."""
    a = tmp_path / "man"
    assert (
        run("ingest", corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb", "-o", a).code
        == 0
    )
    assert run("seams", "build", a, "--mips").code == 0
    cmap = seams.ContinuityMap.load(a / "asset.usda")
    p0, p1, _ = sample_points(cmap.pairs, cmap.width, cmap.height)
    assert cmap.source is not None and np.abs(cmap.sample(p0) - cmap.sample(p1)).max() < 1e-5
    b = tmp_path / "box"
    box = corpus / "assimp/test/models/glTF2/BoxTextured-glTF/BoxTextured.gltf"
    assert run("ingest", box, "-o", b).code == 0
    r = run("seams", "build", b, "--mips", "--json")
    assert r.code == 0, r.err
    warnings = json.loads(r.out)["maps"][0]["warnings"]
    # u in 0..1, 3..4, 4..5 and 5..6 map onto the same texels (mirror wrap): they overlap, and chart
    # 2 (u 1..3) spans two periods
    assert sum("lies outside the unit UV square" in w for w in warnings) == 1
    assert (
        "charts 0, 1, 3 outside the unit UV square mapped into it as the mirror/clamp"
        in " ".join(warnings)
    )
    assert sum("share texture space" in w for w in warnings) == 6


def _bake_errors(run, asset: Path, out: Path, *flags: str) -> tuple[dict, np.ndarray, object]:
    """(plain bilinear's cross-seam report on the baked texture, the baked texture, the map)."""
    from suture.pipeline.core.images import read_image
    from suture.pipeline.core.sampling import bilinear

    r = run("seams", "bake", asset, "-o", out, *flags)
    assert r.code == 0, r.err
    cmap = seams.ContinuityMap.load(asset)
    baked = read_image(out)
    report = seams.discontinuity(
        lambda uv: bilinear(baked, uv, cmap.wrap), cmap.pairs, cmap.width, cmap.height
    )
    return report, baked, cmap


def test_allow_chart_edits_closes_seams_of_touching_charts(corpus, tmp_path, run):
    """CesiumMan's charts touch with no gutter: the default bake changes no chart texel and cannot
    close its seams; --allow-chart-edits solves the chart texels the seams read and reaches 0.5/255,
    saying how many it changed and by how much."""
    a = tmp_path / "man"
    man = corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    assert run("ingest", man, "-o", a).code == 0
    plain, baked, cmap = _bake_errors(run, a, tmp_path / "plain.png")
    assert np.array_equal(baked[cmap.inside], cmap.texture[cmap.inside])  # 0 chart texels changed
    assert plain["rms"] > 10
    r = run("seams", "bake", a, "-o", tmp_path / "edit.png", "--allow-chart-edits")
    assert r.code == 0, r.err
    m = re.search(r"; (\d+) of (\d+) chart texels changed, by up to ([\d.]+)/255", r.out + r.err)
    assert m, r.out + r.err
    edited, baked, _ = _bake_errors(run, a, tmp_path / "edit.png", "--allow-chart-edits", "--force")
    assert edited["rms"] <= 0.5, edited
    changed = (np.abs(baked - cmap.texture).max(axis=2) > 0.5 / 255) & cmap.inside
    # counted before 8-bit rounding: a change of just over half a step may round back
    assert abs(int(changed.sum()) - int(m[1])) <= 0.02 * int(m[1]) and 0 < int(m[1]) <= int(m[2])
    assert np.abs(baked - cmap.texture)[cmap.inside].max() * 255 == pytest.approx(
        float(m[3]), abs=0.6
    )  # the reported change, before 8-bit rounding


def test_allow_chart_edits_on_the_gutterless_torus(fixtures, tmp_path, run):
    """The torus fixture's xatlas charts are packed with hardly a gutter: chart edits close its seams
    further than the gutter alone, and the default still keeps every chart texel."""
    plain, baked, cmap = _bake_errors(run, fixtures / "torus.glb", tmp_path / "plain.png")
    assert np.abs(baked[cmap.inside] - cmap.texture[cmap.inside]).max() < 1 / 255 + 1e-6
    edited, _, _ = _bake_errors(
        run, fixtures / "torus.glb", tmp_path / "edit.png", "--allow-chart-edits"
    )
    assert edited["rms"] <= 0.5 and edited["rms"] < plain["rms"], (edited, plain)


def test_spot_is_continuous_on_every_welded_seam(corpus, tmp_path, run):
    """Spot (a quad-remeshed, triangulated cow whose texture no MTL references, attached here): the
    stored map is continuous on every seam found by welding positions, where plain bilinear is not,
    and the default bake keeps every chart texel."""
    from suture.pipeline import export
    from suture.pipeline.core.images import read_image
    from suture.pipeline.core.model import Material, Sampler, Texture, TextureRef
    from suture.pipeline.core.sampling import bilinear

    from tests.atlases import welded_seams, worst_seam

    folder = corpus / "common-3d-test-models/data/spot_zip/spot"
    asset = ingest.load(folder / "spot_triangulated.obj")
    png = (folder / "spot_texture.png").read_bytes()
    asset.textures = [Texture(path=Path("spot_texture.png"), name="spot_texture.png",
                              mime_type="image/png", data=png)]  # fmt: skip
    asset.materials = [Material(name="spot", metallic_factor=0.0,
                                base_color=TextureRef(texture=0, sampler=Sampler()))]  # fmt: skip
    for m in asset.meshes:
        m.material = 0
    export.save(asset, tmp_path / "spot.glb")
    a = tmp_path / "spot"
    assert run("ingest", tmp_path / "spot.glb", "-o", a).code == 0
    assert run("seams", "build", a).code == 0
    assert run("seams", "bake", a, "-o", tmp_path / "baked.png").code == 0
    cmap = seams.ContinuityMap.load(a)
    mesh = ingest.load(a).meshes[0]
    welded = welded_seams(mesh)
    assert len(welded[0]) == len(cmap.pairs) == 288
    assert worst_seam(cmap.sample, welded, 1024, 1024).max() <= 1e-5
    plain = worst_seam(lambda uv: bilinear(cmap.texture, uv, cmap.wrap), welded, 1024, 1024)
    assert plain.max() > 0.02
    baked = read_image(tmp_path / "baked.png")
    assert np.array_equal(baked[cmap.inside], cmap.texture[cmap.inside])
