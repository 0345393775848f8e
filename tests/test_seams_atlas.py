"""Continuity maps on generated production-like atlases (``tests/atlases.py``): a thousand charts, each
rotated and scaled into its own tile, every chart edge a seam."""

from __future__ import annotations

import numpy as np
import pytest
from suture.pipeline import export, seams
from suture.pipeline.core.images import read_image
from suture.pipeline.core.sampling import bilinear
from suture.pipeline.seams.texels import dilate, sample_points

from tests.atlases import AtlasSpec, atlas_asset


def _per_edge_max(cmap, texture) -> np.ndarray:
    """The largest difference of the map's values at the same edge parameter on both seam instances,
    per seam edge (4 samples per texel of edge length)."""
    p0, p1, edge = sample_points(cmap.pairs, cmap.width, cmap.height)
    d = np.abs(cmap.sample(p0, texture) - cmap.sample(p1, texture)).max(axis=1)
    out = np.zeros(len(cmap.pairs))
    np.maximum.at(out, edge, d)
    return out


@pytest.fixture(scope="module")
def atlas(tmp_path_factory):
    """A 1,024-chart atlas at 1024² ingested as an asset, its map built and its texture baked."""
    from click.testing import CliRunner
    from suture.cli.main import cli

    d = tmp_path_factory.mktemp("atlas")
    export.save(atlas_asset(AtlasSpec(charts=1024, size=1024)), d / "atlas.glb")
    run = CliRunner()
    for args in (
        ["ingest", d / "atlas.glb", "-o", d / "a"],
        ["seams", "build", d / "a", "--quiet"],
        ["seams", "bake", d / "a", "-o", d / "baked.png"],
    ):
        r = run.invoke(cli, [str(a) for a in args], catch_exceptions=False)
        assert r.exit_code == 0, r.output
    return d


def test_thousand_chart_atlas_is_continuous_on_every_seam(atlas):
    cmap = seams.ContinuityMap.load(atlas / "a")
    assert cmap.source is not None  # read from the sidecars seams build wrote
    assert len(np.unique(cmap.table.pair_charts)) >= 1000 and len(cmap.pairs) > 5000
    worst = _per_edge_max(cmap, cmap.texture)
    assert worst.max() <= 1e-5  # of the 0..1 range, on every seam edge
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
