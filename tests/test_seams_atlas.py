"""Continuity maps on generated production-like atlases (``tests/atlases.py``): a thousand charts, each
rotated and scaled into its own tile, every chart edge a seam."""

from __future__ import annotations

import json

import numpy as np
import pytest
from suture.pipeline import export, seams
from suture.pipeline.core.images import read_image
from suture.pipeline.core.model import Indexed
from suture.pipeline.core.sampling import bilinear
from suture.pipeline.seams.texels import dilate, sample_points

from tests.atlases import AtlasSpec, atlas_asset, grid_atlas, welded_seams, worst_seam


def _per_edge_max(cmap, texture) -> np.ndarray:
    """The largest difference of the map's values at the same edge parameter on both seam instances,
    per seam edge (4 samples per texel of edge length)."""
    p0, p1, edge = sample_points(cmap.pairs, cmap.width, cmap.height)
    d = np.abs(cmap.sample(p0, texture) - cmap.sample(p1, texture)).max(axis=1)
    out = np.zeros(len(cmap.pairs))
    np.maximum.at(out, edge, d)
    return out


ATLAS = AtlasSpec(
    charts=1024, size=1024, mirrored=(7, 100, 555), subtexel=(40, 41, 300), wrapped=(9, 200, 800)
)


@pytest.fixture(scope="module")
def atlas(tmp_path_factory):
    """A 1,024-chart atlas at 1024² ingested as an asset, its map built and its texture baked; some
    charts mirrored (their seams join mirror twins), some smaller than a texel (two of them side by
    side), some moved a period out of the unit square (read through repeat wrapping)."""
    from click.testing import CliRunner
    from suture.cli.main import cli

    d = tmp_path_factory.mktemp("atlas")
    export.save(atlas_asset(ATLAS), d / "atlas.glb")
    run = CliRunner()
    for args in (
        ["ingest", d / "atlas.glb", "-o", d / "a"],
        ["seams", "build", d / "a", "--json"],
        ["seams", "bake", d / "a", "-o", d / "baked.png"],
    ):
        r = run.invoke(cli, [str(a) for a in args], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        if "--json" in args:
            (d / "build.json").write_text(r.stdout)
    return d


def test_thousand_chart_atlas_is_continuous_on_every_seam(atlas):
    cmap = seams.ContinuityMap.load(atlas / "a")
    assert cmap.source is not None  # read from the sidecars seams build wrote
    assert len(np.unique(cmap.table.pair_charts)) >= 1000 and len(cmap.pairs) > 5000
    worst = _per_edge_max(cmap, cmap.texture)
    assert worst.max() <= 1e-5  # of the 0..1 range, on every seam edge
    # and on every seam found independently (welded positions), at the mesh's own UVs
    from suture.pipeline import ingest

    mesh = ingest.load(atlas / "a").meshes[0]
    welded = welded_seams(mesh)
    assert len(welded[0]) == len(cmap.pairs)
    assert worst_seam(cmap.sample, welded, 1024, 1024).max() <= 1e-5
    warnings = json.loads((atlas / "build.json").read_text())["maps"][0]["warnings"]
    assert "chart 41 covers no texel centre at 1024x1024" in " ".join(warnings)  # 40, 300 cover one
    assert "charts 9, 200, 800 outside the unit UV square mapped into it" in " ".join(warnings)
    assert not any("left out" in w for w in warnings), warnings
    plain = seams.discontinuity(
        lambda uv: bilinear(cmap.texture, uv, cmap.wrap), cmap.pairs, 1024, 1024
    )
    assert plain["edges_above_1"] > 0.9  # where plain bilinear breaks at almost every seam


def test_bake_keeps_every_chart_texel(atlas):
    cmap = seams.ContinuityMap.load(atlas / "a")
    baked = read_image(atlas / "baked.png")
    assert np.array_equal(baked[cmap.inside], cmap.texture[cmap.inside])
    gutter = ~cmap.inside & (np.abs(baked - cmap.texture).max(axis=2) > 0)
    assert gutter.sum() > 10_000  # it did fill the gutters


def test_solved_bake_read_only_on_seams_is_the_whole_bake_there():
    """``reads`` (what seams measure passes: the texels its samples read) skips the dilation of the
    gutter beyond the security border only when no texel read lies there: the texels read keep the
    whole bake's bits, and a read texel in that gutter brings the whole bake back."""
    from suture.pipeline.core.sampling import bilinear_stencils
    from suture.pipeline.seams.bake import bake_solved

    mesh, img = grid_atlas(AtlasSpec(charts=64, size=256))
    tex = (img / np.float32(255)).astype(np.float32)
    cmap = seams.ContinuityMap(mesh, 256, 256, "st")
    tm = cmap.travelers()
    whole = bake_solved(tex, cmap.pairs, cmap.travelers()).reshape(256 * 256, -1)
    p0, p1, _ = sample_points(cmap.pairs, 256, 256)
    reads = np.unique([bilinear_stencils(p, 256, 256, ("repeat",) * 2)[0] for p in (p0, p1)])
    filled = (tm.inside | (tm.seam >= 0)).reshape(-1)
    assert filled[reads].all()  # the samples read charts and security borders only
    part = bake_solved(tex, cmap.pairs, cmap.travelers(), reads=reads).reshape(256 * 256, -1)
    np.testing.assert_array_equal(part[reads], whole[reads])
    assert (part != whole).any(axis=1).sum() > 1000  # the rest of the gutter left undilated
    # a texel read just beyond the border (its left neighbour is in it): dilated, the whole bake
    grid = filled.reshape(256, 256)
    far = np.flatnonzero(np.roll(grid, 1, axis=1) & ~grid)[:1]
    assert len(far) and (whole[far] != tex.reshape(256 * 256, -1)[far]).any()
    part = bake_solved(tex, cmap.pairs, cmap.travelers(), reads=np.r_[reads, far])
    np.testing.assert_array_equal(part.reshape(256 * 256, -1), whole)


def test_dilation_fills_rings_with_the_mean_of_covered_neighbours():
    tex = np.zeros((6, 7, 1), np.float32)
    mask = np.zeros((6, 7), bool)
    mask[2, 2], tex[2, 2] = True, 0.25
    mask[2, 3], tex[2, 3] = True, 0.75
    out = dilate(tex, mask, 2)
    assert out[1, 1, 0] == 0.25  # only (2, 2) is its neighbour
    assert out[1, 2, 0] == 0.5  # both
    assert out[0, 0, 0] == 0.25  # second ring: the mean of (1, 1) alone
    assert out[2, 5, 0] == np.float32((0.75 + 0.75 + 0.75) / 3)  # ring 2 reads ring 1's values
    assert out[5, 6, 0] == 0  # three texels away (the image wraps: rows 5 and 0 are neighbours)
    assert (out[mask] == tex[mask]).all()


def _two_meshes_on_one_texture(tmp_path, run):
    """Charts of one atlas dealt alternately to two meshes that read the same texture, ingested."""
    import dataclasses

    from suture.pipeline.core.topology import chart_ids

    asset = atlas_asset(AtlasSpec(charts=64, size=256, gutter=4.0))
    whole = asset.meshes[0]
    _, labels = chart_ids(whole, whole.uv_sets["st"])
    uv = whole.uv_sets["st"].corners().reshape(-1, 3, 2)
    asset.meshes = [
        dataclasses.replace(
            whole, name=f"part{k}", triangles=whole.triangles[labels % 2 == k],
            uv_sets={"st": Indexed.from_corners(uv[labels % 2 == k].reshape(-1, 2))},
        )
        for k in (0, 1)
    ]  # fmt: skip
    export.save(asset, tmp_path / "two.glb")
    a = tmp_path / "two"
    assert run("ingest", tmp_path / "two.glb", "-o", a).code == 0
    return a


def test_a_texture_two_meshes_share_has_one_map_for_both(tmp_path, run):
    """One map (one set of sidecars) for the texture both meshes read, named by both meshes'
    SutureContinuityMapAPI, loadable by mesh or by texture, continuous on both meshes' seams (found by
    welding positions, at each mesh's own UVs); measure and validate read it for each mesh."""
    from pxr import Usd
    from suture.pipeline import ingest

    a = _two_meshes_on_one_texture(tmp_path, run)
    r = run("seams", "build", a, "--json")
    assert r.code == 0, r.err
    maps = json.loads(r.out)["maps"]
    assert len(maps) == 1 and len(maps[0]["meshes"]) == 2, maps
    assert sorted(p.name for p in (a / "textures").glob("*.table.json")) == ["atlas.table.json"]
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    meshes = ingest.load(a).meshes
    tables = {
        stage.GetPrimAtPath(m.path).GetAttribute("suture:continuity:table").Get().path
        for m in meshes
    }
    assert tables == {"./textures/atlas.table.json"}
    by_texture = seams.ContinuityMap.load(a, texture="atlas.png")
    assert len(by_texture.pairs) == sum(len(seams.seam_pairs(m)) for m in meshes)
    for m in meshes:
        cmap = seams.ContinuityMap.load(a, mesh=m.path)
        assert cmap.source == by_texture.source
        welded = welded_seams(m)
        assert len(welded[0]) > 50
        assert worst_seam(cmap.sample, welded, 256, 256).max() <= 1e-5
        plain = worst_seam(lambda uv, t=cmap.texture: bilinear(t, uv), welded, 256, 256)
        assert (plain > 0.05).mean() > 0.9
    measured = json.loads(run("seams", "measure", a, "--json").out)["meshes"]
    assert len(measured) == 2 and all(x["continuity_map"]["max"] == 0 for x in measured)
    v = run("validate", a, "--json")  # suture/continuity-map-current: each mesh's own UV hash
    assert v.code == 0 and "stale" not in v.out, v.out


def test_a_texture_two_meshes_share_is_baked_once_for_both(tmp_path, run):
    """Charts of two meshes interleaved on one texture: one bake (no -o) fills the gutters so plain
    bilinear agrees across both meshes' seams, keeps both meshes' chart texels, and bake.usda rebinds
    the material to it."""
    from suture.pipeline import ingest

    a = _two_meshes_on_one_texture(tmp_path, run)
    r = run("seams", "bake", a)
    assert r.code == 0, r.err
    assert "2 meshes" in r.out + r.err and (a / "bake.usda").is_file()
    baked = read_image(a / "textures" / "atlas_baked.png")
    loaded = ingest.load(a)  # through bake.usda
    assert {t.name for t in loaded.textures} == {"atlas_baked.png"}
    original = read_image(a / "textures" / "atlas.png")
    meshes = [m for m in ingest.load(tmp_path / "two.glb").meshes]
    inside = np.zeros(original.shape[:2], bool)
    for m in meshes:
        inside |= seams.coverage(m.uv_sets["st"].corners(), 256, 256)
    assert np.array_equal(baked[inside], original[inside])
    for m in meshes:
        pairs = seams.seam_pairs(m)
        assert len(pairs) > 50
        before = seams.discontinuity(lambda uv: bilinear(original, uv), pairs, 256, 256)
        after = seams.discontinuity(lambda uv: bilinear(baked, uv), pairs, 256, 256)
        assert after["rms"] < 1.0 < 10 < before["rms"]
    assert run("seams", "bake", a).code == 2  # bake.usda exists, no --force
    assert run("seams", "bake", a, "--force").code == 0  # from the artist's texture again
    assert np.array_equal(read_image(a / "textures" / "atlas_baked.png"), baked)


def test_mirror_fix_grows_the_atlas_when_the_new_half_is_full():
    """Fourteen charts stacked on one chart's texels do not fit the new half's 64 rows: the bijective
    atlas grows taller instead of failing, and every moved chart reads its old colours."""
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.seams.mirrorfix import bijective_atlas

    mesh, img = grid_atlas(AtlasSpec(charts=16, size=64, gutter=1.0))
    uv = mesh.uv_sets["st"]
    _, labels = chart_ids(mesh, uv)
    st = uv.corners().reshape(-1, 3, 2).copy()
    centre = [st[labels == c].reshape(-1, 2).mean(0) for c in range(labels.max() + 1)]
    for c in range(1, labels.max() + 1):
        st[labels == c] += centre[0] - centre[c]  # onto chart 0's texels
    mesh.uv_sets["st"] = Indexed.from_corners(st.reshape(-1, 2))
    _, labels = chart_ids(mesh, mesh.uv_sets["st"])
    overlaps = seams.overlapping_charts(mesh.uv_sets["st"].corners(), labels, 1 / 64)
    n = labels.max() + 1
    assert n == 15 and len({c for pair in overlaps for c in pair}) == n
    atlas = bijective_atlas(mesh, "st", img.astype(np.float32) / 255, overlaps)
    assert atlas.moved == list(range(1, n))
    assert atlas.texture.shape[1] == 128 and atlas.texture.shape[0] > 64  # grown
    new = atlas.uv.corners()
    assert seams.overlapping_charts(new, labels, 1 / 128) == {}
    inner = st.reshape(-1, 3, 2).mean(1)  # triangle centroids, before and after
    moved = atlas.uv.corners().reshape(-1, 3, 2).mean(1)
    np.testing.assert_allclose(
        bilinear(atlas.texture, moved), bilinear(img.astype(np.float32) / 255, inner), atol=1e-6
    )


@pytest.mark.parametrize("wrap", ["repeat", "mirror"])
def test_charts_relying_on_wrapping_are_sewn_where_the_sampler_reads_them(wrap, tmp_path, run):
    """Charts moved out of the unit square (shifted a period for repeat, reflected into u 1..2 for
    mirror) are placed back by the sampler's wrap mode and sewn: every seam, found independently by
    welding positions and sampled at the mesh's own UVs, is continuous; plain bilinear is not."""
    from suture.pipeline import ingest

    spec = AtlasSpec(charts=64, size=256, wrapped=(3, 10, 20), wrap=wrap)
    export.save(atlas_asset(spec, wrap=wrap), tmp_path / "w.glb")
    a = tmp_path / "w"
    assert run("ingest", tmp_path / "w.glb", "-o", a).code == 0
    r = run("seams", "build", a, "--json")
    assert r.code == 0, r.err
    warnings = json.loads(r.out)["maps"][0]["warnings"]
    assert (
        f"charts 3, 10, 20 outside the unit UV square mapped into it as the {wrap}/{wrap} sampler "
        "reads them, and sewn there" in warnings
    )
    assert not any("left out" in w for w in warnings), warnings
    mesh = ingest.load(a).meshes[0]
    assert mesh.uv_sets["st"].values[:, 0].max() > 1.2  # the asset's UVs are as they were
    cmap = seams.ContinuityMap.load(a)
    welded = welded_seams(mesh)
    assert len(welded[0]) == len(cmap.pairs) > 300
    assert worst_seam(cmap.sample, welded, 256, 256).max() <= 1e-5
    plain = worst_seam(lambda uv: bilinear(cmap.texture, uv, cmap.wrap), welded, 256, 256)
    assert (plain > 0.05).mean() > 0.9
    m = json.loads(run("seams", "measure", a, "--json").out)["meshes"][0]
    assert m["continuity_map"]["max"] <= 255e-5 and m["plain_bilinear"]["rms"] > 10


@pytest.mark.parametrize(
    ("twins", "shift", "first"),
    [("mirror", 0, "charts 30 on 18, 31 on 19"), ("mirror", 1, "charts 30 on 24, 31 on 25"),
     ("copy", 1, "charts 30 on 0, 31 on 1")],
)  # fmt: skip
def test_charts_sharing_texels_as_mirror_twins_or_copies_are_sewn(
    twins, shift, first, tmp_path, run
):
    """3.7 without --mirror-fix: the second half's charts are mirror twins (or duplicates) of the
    first half's on the same texels, on the same UVs (where the halves meet, mirror twins fold into
    one chart) or a period over (read through repeat wrapping; then the seams where the halves meet
    join a chart to its mirror twin). Each copy is sewn as the chart it copies: every seam, found
    independently by welding positions and sampled at the mesh's own UVs, is continuous; none is left
    out; the bake keeps every chart texel."""
    from suture.pipeline import ingest

    spec = AtlasSpec(charts=64, size=256, gutter=4.0, twins=twins, twin_shift=shift)
    export.save(atlas_asset(spec), tmp_path / "t.glb")
    a = tmp_path / "t"
    assert run("ingest", tmp_path / "t.glb", "-o", a).code == 0
    r = run("seams", "build", a, "--json")
    assert r.code == 0, r.err
    (rep,) = json.loads(r.out)["maps"]
    assert len(rep["overlapping_charts"]) >= 18  # the charts do share texels
    copies = [w for w in rep["warnings"] if "share texture space as exact copies" in w]
    assert len(copies) == 1 and copies[0].startswith(first), rep["warnings"]
    assert not any("left out" in w or "no texel centre" in w for w in rep["warnings"])
    mesh = ingest.load(a).meshes[0]
    welded = welded_seams(mesh)
    cmap = seams.ContinuityMap.load(a)
    assert len(welded[0]) >= 300 and len(cmap.pairs) < len(welded[0])  # the copies' seams sewn once
    if shift:  # where the halves meet: seams between a chart and its twin, a period apart
        assert (np.abs(welded[0][:, 0] - welded[2][:, 0]) > 0.5).sum() >= 24
    assert worst_seam(cmap.sample, welded, 256, 256).max() <= 1e-5
    plain = worst_seam(lambda uv: bilinear(cmap.texture, uv, cmap.wrap), welded, 256, 256)
    assert (plain > 0.05).mean() >= 0.9  # the rest: mirror twins' seams read on one texel line
    m = json.loads(run("seams", "measure", a, "--json").out)["meshes"][0]
    assert m["continuity_map"]["max"] <= 255e-5 and m["plain_bilinear"]["rms"] > 10
    assert run("seams", "bake", a, "-o", tmp_path / "baked.png").code == 0
    baked = read_image(tmp_path / "baked.png")
    assert np.array_equal(baked[cmap.inside], cmap.texture[cmap.inside])


def test_charts_beyond_a_clamped_edge_are_sewn_as_they_lie(tmp_path, run):
    """Charts moved a period right (u 1..2) under a clamp-to-edge sampler read the texture's last
    column repeated: the map is built on the texture grown to hold them (the grown texels copies of
    the edge ones) and sews their seams as they lie. Every seam, found independently by welding
    positions and sampled at the mesh's own UVs, is continuous (plain bilinear is not); the stored
    table says how far it grew, and every mip level is seamless too."""
    from suture.pipeline import ingest

    spec = AtlasSpec(charts=64, size=256, wrapped=(3, 10, 20), wrap="clamp")
    export.save(atlas_asset(spec, wrap="clamp"), tmp_path / "c.glb")
    a = tmp_path / "c"
    assert run("ingest", tmp_path / "c.glb", "-o", a).code == 0
    r = run("seams", "build", a, "--mips", "--json")
    assert r.code == 0, r.err
    maps = json.loads(r.out)["maps"]
    warnings = maps[0]["warnings"]
    held = [w for w in warnings if "on a clamp-to-edge axis sewn as they lie" in w]
    assert len(held) == 1 and held[0].startswith("charts 3, 10, 20 outside the unit UV square")
    assert not any("left out" in w for w in warnings), warnings
    mesh = ingest.load(a).meshes[0]
    assert mesh.uv_sets["st"].values[:, 0].max() > 1.2  # the asset's UVs are as they were
    cmap = seams.ContinuityMap.load(a)
    assert cmap.padding.right > 4 and not (cmap.padding.left or cmap.padding.top)
    assert cmap.table.width == 256 + cmap.padding.right and (cmap.width, cmap.height) == (256, 256)
    table = json.loads((a / "textures" / "atlas.atlas.table.json").read_text())
    assert table["padding"] == [0, 0, cmap.padding.right, 0]
    welded = welded_seams(mesh)
    assert len(welded[0]) == len(cmap.pairs) > 300
    assert worst_seam(cmap.sample, welded, 256, 256).max() <= 1e-5
    plain = worst_seam(lambda uv: bilinear(cmap.texture, uv, cmap.wrap), welded, 256, 256)
    held_edges = (welded[0][:, 0] > 1) | (welded[2][:, 0] > 1)
    assert held_edges.sum() >= 30 and (plain[held_edges] > 0.05).mean() > 0.9
    # the texture's own texels read as plain bilinear away from the seams, as before
    assert cmap.inside.shape == (256, 256) and cmap.inside.sum() > 10_000
    for k in (1, 2):
        level = cmap.level(k)
        assert level.source is not None and level.padding.right > 0  # the stored mip table
        lw, lh = level.width, level.height
        p0, p1, _ = sample_points(level.pairs, lw, lh)
        tex = np.asarray(cmap.texture[: lh * (1 << k), : lw * (1 << k)], np.float32)
        for _ in range(k):
            tex = 0.25 * (tex[0::2, 0::2] + tex[1::2, 0::2] + tex[0::2, 1::2] + tex[1::2, 1::2])
        assert np.abs(level.sample(p0, tex) - level.sample(p1, tex)).max() <= 1e-5
    for measured in (a, tmp_path / "c.glb"):  # the stored map, and one built for the glb alone
        m = json.loads(run("seams", "measure", measured, "--json").out)["meshes"][0]
        assert m["continuity_map"]["max"] <= 255e-5 and m["plain_bilinear"]["rms"] > 10
