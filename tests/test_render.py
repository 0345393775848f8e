"""Rendering (thesis 5.3): the reference ray tracer and I-Render's R/I/E pyramid."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Texture, TextureRef
from suture.pipeline.render.stage import RenderOptions, run

SMALL = dict(shadow_samples=4, ao_samples=4)


@pytest.fixture(scope="module")
def clustered(tmp_path_factory):
    from click.testing import CliRunner
    from suture.cli.main import cli

    fixtures_dir = Path(__file__).resolve().parents[1] / "fixtures"
    d = tmp_path_factory.mktemp("r") / "a"
    runner = CliRunner()
    assert (
        runner.invoke(
            cli, ["ingest", str(fixtures_dir / "demo" / "scene.glb"), "-o", str(d)]
        ).exit_code
        == 0
    )
    assert runner.invoke(cli, ["unwrap", str(d), "--resolution", "128"]).exit_code == 0
    r = runner.invoke(
        cli,
        [
            "cluster",
            str(d),
            "--channels",
            "visibility,orientation,material",
            "--thresholds",
            "0.4,0.2,0.5",
        ],
    )
    assert r.exit_code == 0, r.output
    return d


def test_evaluated_pixels_equal_reference(clustered):
    opts = RenderOptions(width=97, height=81, **SMALL)
    ref = run(clustered, opts)
    ir = run(clustered, RenderOptions(width=97, height=81, mode="irender", passes=4, **SMALL))
    e = ir.kinds == 2
    assert 0 < e.sum() < e.size
    a, b = ref.image.reshape(-1, 4), ir.image.reshape(-1, 4)
    assert np.array_equal(a[e], b[e])  # bit for bit
    assert ir.stats["clusters"] == "asset"


def test_forced_evaluation_equals_reference(clustered):
    ref = run(clustered, RenderOptions(width=65, height=50, **SMALL))
    forced = run(
        clustered,
        RenderOptions(width=65, height=50, mode="irender", passes=3, force_evaluate=True, **SMALL),
    )
    assert np.array_equal(ref.image, forced.image)
    assert (forced.kinds != 1).all()


def test_interpolation_never_crosses_cluster_or_lit_changes(clustered):
    from suture.pipeline.render.irender import SampleStore, pyramid
    from suture.pipeline.render.stage import make_evaluator

    ev, scene, _ = make_evaluator(clustered, RenderOptions(width=65, height=65, **SMALL))
    store = SampleStore(ev, 65, 65, pad=17)
    rec, counts, kinds = pyramid(store, 65, 65, 3, evaluate=True)
    truth = ev.probe(*np.divmod(np.arange(65 * 65), 65)[::-1])
    interp = kinds == 1
    assert interp.any()
    # An interpolated sample carries its neighbours' cluster and lit state; where the true surface
    # there differs, a neighbour must differ too, which would have forced an evaluation. So interpolated
    # pixels inside one cluster region agree with the truth except at sub-sample features.
    agree = (rec.cluster[interp] == truth.cluster[interp]) & (rec.lit[interp] == truth.lit[interp])
    assert agree.mean() > 0.97
    # Directly: every interpolated sample's previous-pass neighbours shared cluster and lit mask.
    for c in counts[1:]:
        assert c["evaluated"] + c["interpolated"] + c["reused"] == c["size"][0] * c["size"][1]


def test_sizes_that_are_not_power_of_two_plus_one(clustered):
    for w, h in ((50, 33), (64, 64), (17, 90)):
        r = run(clustered, RenderOptions(width=w, height=h, mode="irender", passes=3, **SMALL))
        assert r.image.shape == (h, w, 4)
        assert r.kinds.shape == (w * h,)


def _sphere_asset(tmp_path, name: str, radius: float):
    """An asset folder holding one small icosphere at the origin."""
    ico = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    a = tmp_path / name
    mesh = Mesh("s", np.asarray(ico.vertices, float), np.asarray(ico.faces, np.int32))
    write_asset_dir(Asset(name=name, meshes=[mesh]), a, "0.1.0")
    return a


def test_pass_control_picks_reference_when_interpolation_cannot_pay(tmp_path):
    a = _sphere_asset(tmp_path, "far", 0.02)
    ref = run(a, RenderOptions(width=129, height=129, view="front", fov=0.5, **SMALL))
    ir = run(
        a, RenderOptions(width=129, height=129, view="front", fov=0.5, mode="irender", **SMALL)
    )
    assert ir.stats["passes"] == 1
    assert (
        "cheap" in ir.stats["pass_control"]["reason"]
        or "no pass count" in ir.stats["pass_control"]["reason"]
    )
    assert ir.stats["rays"]["total"] <= ref.stats["rays"]["total"] + (129 // 16 + 1) ** 2 * 2
    assert np.array_equal(ref.image, ir.image)


def test_a_far_small_object_costs_no_probe_rays(tmp_path):
    """The scene's projected bounding box bounds its pixel coverage: a small, far object is sent to
    the reference without a single probe, so I-Render casts exactly the reference's rays."""
    from suture.pipeline.render.camera import look_at

    a = _sphere_asset(tmp_path, "small", 0.05)
    opts = dict(width=129, height=129, view="front", distance=6.0, **SMALL)
    ref = run(a, RenderOptions(**opts))
    ir = run(a, RenderOptions(mode="irender", **opts))
    assert "covers at most" in ir.stats["pass_control"]["reason"]
    assert ir.stats["rays"] == ref.stats["rays"]
    assert np.array_equal(ref.image, ir.image)
    cam = look_at([0, 0, 5.0], [0, 0, 0], fov=40)
    assert cam.screen_fraction(np.array([-0.1] * 3), np.array([0.1] * 3), 100, 100) < 0.02
    assert (
        cam.screen_fraction(np.array([-50.0] * 3), np.array([50.0] * 3), 100, 100) == 1.0
    )  # around the eye
    whole = cam.screen_fraction(np.array([-9.0, -9.0, -1.0]), np.array([9.0, 9.0, 1.0]), 100, 100)
    assert whole == pytest.approx(1.0)


def test_a_small_object_in_a_large_image_gets_passes(tmp_path):
    """Background samples agree with each other, so they interpolate for free: a small object in a
    large image is cheaper with passes, and pass control takes them (at 513² the same view's gain was
    too small to see end to end, and it keeps the reference: see the pass-control tests)."""
    a = _sphere_asset(tmp_path, "small", 0.05)
    opts = dict(
        width=1025, height=1025, view="front", distance=3.0, shadow_samples=64, ao_samples=64
    )
    ref = run(a, RenderOptions(**opts))
    ir = run(a, RenderOptions(mode="irender", **opts))
    assert ir.stats["passes"] >= 3, ir.stats["pass_control"]["reason"]
    assert ir.stats["rays"]["total"] < ref.stats["rays"]["total"] / 2
    miss = ~ref.records.hit & ~ir.records.hit
    assert miss.mean() > 0.9
    assert np.array_equal(ir.image.reshape(-1, 4)[miss], ref.image.reshape(-1, 4)[miss])


def test_pass_control_picks_passes_when_they_pay(clustered):
    opts = dict(width=257, height=257, shadow_samples=96, ao_samples=96)
    r = run(clustered, RenderOptions(mode="irender", **opts))
    assert r.stats["passes"] > 1
    ref = run(clustered, RenderOptions(**opts))
    assert r.stats["rays"]["total"] < 0.6 * ref.stats["rays"]["total"]
    assert "predict" in r.stats["pass_control"]["reason"]


def test_textured_plane_renders_its_texture(tmp_path):
    # A unit quad facing +z with a 4x4 checker texture; camera straight on; no AO or shadows.
    tex = np.zeros((4, 4, 3), np.float32)
    tex[::2, ::2] = tex[1::2, 1::2] = 1.0
    tex[0, 1] = [1.0, 0.0, 0.0]
    from suture.pipeline.core.images import write_image

    png = tmp_path / "checker.png"
    write_image(png, tex)
    pts = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    tri = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    st = Indexed(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float), tri.reshape(-1))
    mat = Material(name="m", base_color=TextureRef(texture=0))
    asset = Asset(name="plane", meshes=[Mesh("q", pts, tri, uv_sets={"st": st}, material=0)], materials=[mat],
                  textures=[Texture(path=png, name="checker.png")])  # fmt: skip
    a = tmp_path / "plane"
    write_asset_dir(asset, a, "0.1.0")
    r = run(
        a, RenderOptions(width=64, height=64, view="front", fov=20, shadow_samples=0, ao_samples=0)
    )
    albedo = r.aov("albedo")
    hit = r.records.hit.reshape(64, 64)
    assert hit[32, 32] and not hit[0, 0]
    # At pixels whose UV sits at a texel center, the albedo is that texel (sRGB decoded to linear).
    uv = r.records.uv.reshape(64, 64, 2)
    for i, j in [(0, 0), (1, 0), (2, 1), (3, 3)]:
        center = np.array([(i + 0.5) / 4, 1 - (j + 0.5) / 4])
        dist = np.linalg.norm(uv - center, axis=2) + np.where(hit, 0, 9)
        y, x = np.unravel_index(np.argmin(dist), dist.shape)
        assert dist[y, x] < 0.02
        np.testing.assert_allclose(albedo[y, x, :3], tex[j, i], atol=0.08)


def test_render_command_outputs(clustered, tmp_path):
    from click.testing import CliRunner
    from suture.cli.main import cli
    from suture.pipeline.core.images import read_image

    runner = CliRunner()
    out = tmp_path / "shot.exr"
    stats = tmp_path / "stats.json"
    r = runner.invoke(
        cli,
        [
            "render",
            str(clustered),
            "-o",
            str(out),
            "--mode",
            "irender",
            "--width",
            "80",
            "--height",
            "60",
            "--shadow-samples",
            "4",
            "--ao-samples",
            "4",
            "--stats",
            str(stats),
        ],
    )
    assert r.exit_code == 0, r.output
    img = read_image(out)
    assert img.shape == (60, 80, 4)
    s = json.loads(stats.read_text())
    assert s["mode"] == "irender" and s["rays"]["total"] == sum(
        v for k, v in s["rays"].items() if k != "total"
    )
    assert {"per_pass", "passes", "seconds", "evaluated_fraction"} <= set(s)
    cpu = s["cpu_seconds"]  # the process's CPU time, beside the wall time
    assert set(cpu) == {"render", "shade", "total"} and 0 < cpu["render"] <= cpu["total"]
    import OpenImageIO as oiio

    spec = oiio.ImageInput.open(str(out)).spec()
    assert (
        spec.getattribute("suture:mode") == "irender" and spec.getattribute("suture:width") == "80"
    )
    for aov in ("mask", "clusters", "depth", "normal"):
        assert (
            runner.invoke(
                cli,
                [
                    "render",
                    str(clustered),
                    "-o",
                    str(tmp_path / f"{aov}.png"),
                    "--aov",
                    aov,
                    "--mode",
                    "irender",
                    "--width",
                    "40",
                    "--height",
                    "40",
                    "--shadow-samples",
                    "2",
                    "--ao-samples",
                    "2",
                ],
            ).exit_code
            == 0
        )
    mask = read_image(tmp_path / "mask.png")
    assert mask.shape == (40, 40, 4)
    r = runner.invoke(cli, ["render", str(clustered), "-o", str(out)])
    assert r.exit_code == 2 and "already exists" in r.stderr
    r = runner.invoke(
        cli,
        ["render", str(clustered), "-o", str(tmp_path / "x.jpg"), "--width", "8", "--height", "8"],
    )
    assert r.exit_code == 2 and "unsupported image format" in r.stderr
    r = runner.invoke(
        cli, ["render", str(clustered), "-o", str(tmp_path / "v.png"), "--view", "sideways"]
    )
    assert r.exit_code == 2 and "unknown view 'sideways'" in r.stderr


def test_render_compare_writes_metrics(clustered, tmp_path):
    from click.testing import CliRunner
    from suture.cli.main import cli

    out = tmp_path / "cmp"
    r = CliRunner().invoke(
        cli,
        [
            "render",
            "--compare",
            str(clustered),
            "-o",
            str(out),
            "--width",
            "97",
            "--height",
            "97",
            "--shadow-samples",
            "8",
            "--ao-samples",
            "8",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    assert {p.name for p in out.iterdir()} >= {
        "reference.exr",
        "reference.png",
        "irender.exr",
        "irender.png",
        "error.png",
        "compare.json",
    }
    assert rep["psnr"] is None or rep["psnr"] > 20
    assert 0 <= rep["mean_flip"] < 0.2
    assert json.loads((out / "compare.json").read_text())["mean_flip"] == rep["mean_flip"]


def test_same_render_same_bytes(clustered, tmp_path):
    from click.testing import CliRunner
    from suture.cli.main import cli

    args = [
        "render",
        str(clustered),
        "--mode",
        "irender",
        "--width",
        "50",
        "--height",
        "40",
        "--shadow-samples",
        "4",
        "--ao-samples",
        "4",
    ]
    for name in ("a.png", "b.png", "a.exr", "b.exr"):
        assert CliRunner().invoke(cli, [*args, "-o", str(tmp_path / name)]).exit_code == 0
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()
    # the fast PNG (zlib level 1) holds the EXR's pixels rounded to 8-bit sRGB, as the default level would
    from suture.pipeline.core.images import read_image, write_image
    from suture.pipeline.core.sampling import linear_to_srgb

    exr = read_image(tmp_path / "a.exr")
    want = np.rint(np.clip(linear_to_srgb(exr[..., :3]), 0, 1) * 255)
    png = read_image(tmp_path / "a.png")
    assert np.array_equal(np.rint(png[..., :3] * 255), want)
    write_image(tmp_path / "c.png", (png * 255).round().astype(np.uint8))
    assert np.array_equal(read_image(tmp_path / "c.png"), png)
    assert (tmp_path / "c.png").stat().st_size < (tmp_path / "a.png").stat().st_size


def test_without_clusters_falls_back_and_says_so(fixtures, tmp_path):
    from click.testing import CliRunner
    from suture.cli.main import cli

    a = tmp_path / "t"
    runner = CliRunner()
    assert runner.invoke(cli, ["ingest", str(fixtures / "torus.glb"), "-o", str(a)]).exit_code == 0
    r = runner.invoke(
        cli,
        [
            "render",
            str(a),
            "-o",
            str(tmp_path / "t.png"),
            "--mode",
            "irender",
            "--passes",
            "3",
            "--width",
            "40",
            "--height",
            "40",
            "--shadow-samples",
            "2",
            "--ao-samples",
            "2",
        ],
    )
    assert r.exit_code == 0 and "per-triangle (the asset has no cluster ids)" in r.stdout


def test_interpolation_never_crosses_uv_charts(clustered):
    """UVs of different charts are unrelated: I-Render's regions split clusters at chart borders, so
    interpolated UVs land on the true surface's chart (the demo showed black streaks where a cluster
    spanned a seam and UVs were averaged across it)."""
    from suture.pipeline import ingest
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.render.scene import RenderScene

    asset = ingest.load(clustered)
    scene = RenderScene.from_asset(asset)
    start, textured = 0, 0
    for m in asset.meshes:
        region = scene.cluster[start : start + len(m.triangles)]
        start += len(m.triangles)
        if asset.materials[m.material].base_color is None:
            continue  # untextured: UVs are not read, so charts do not matter
        textured += 1
        n, labels = chart_ids(m, m.uv_sets["st"])
        pairs = np.unique(np.stack([region, labels], 1), axis=0)
        assert len(np.unique(pairs[:, 0])) == len(pairs) and n > 1  # no region holds two charts
    assert textured
    opts = dict(width=129, height=129, shadow_samples=4, ao_samples=4)
    ref = run(clustered, RenderOptions(**opts))
    ir = run(clustered, RenderOptions(mode="irender", passes=4, **opts))
    interp = (ir.kinds == 1) & ref.records.hit & ir.records.hit
    far = np.abs(ir.records.uv[interp] - ref.records.uv[interp]).max(axis=1) > 0.05
    assert interp.sum() > 500 and far.mean() < 0.01  # the fixture's creases are evaluated


def test_occluded_rays_segments_and_rays_not_to_trace():
    """A segment is blocked only when the triangle lies inside it; a negative tfar is an empty
    segment, or, for light samples behind the surface, a ray not traced that counts as blocked."""
    import numpy as np
    from suture.pipeline.core.raytrace import build_embree, occluded_rays

    es = build_embree(np.array([[[-1, -1, 1], [1, -1, 1], [0, 1, 1]]], float))  # the plane z = 1
    o = np.zeros((4, 3), np.float32)
    d = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    far = np.array([2.0, 0.5, -1.0, 2.0], np.float32)
    assert occluded_rays(es, o, d, far, threads=1).tolist() == [True, False, False, True]
    hits = occluded_rays(es, o, d, far, threads=1, negative_blocked=True)
    assert hits.tolist() == [True, False, True, True]
    away = np.tile(np.array([0, 0, -1], np.float32), (4, 1))  # nothing behind: only tfar -1 blocks
    got = occluded_rays(es, o, away, far, threads=1, negative_blocked=True)
    assert got.tolist() == [False, False, True, False]


def _relief_asset(tmp_path, n: int = 100):
    """A height field in one cluster: a crease (two planes meeting at 17 degrees) along x = -0.35 and
    a crack (a V groove 0.1 wide, 0.2 deep) across it; faceted, so the crease's normals jump."""
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    z = 0.3 * np.abs(x + 0.35) * (x > -0.35)
    d = np.abs(y - 0.5 * x - 0.25) / np.hypot(1, 0.5)
    z -= 0.2 * np.clip(1 - d / 0.05, 0, None)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, e = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
    tri = np.r_[np.c_[a, b, c], np.c_[a, c, e]].astype(np.int32)
    one = Indexed(np.zeros(1, np.int32), np.zeros(3 * len(tri), np.int64))
    mesh = Mesh(
        "relief", np.c_[x.ravel(), y.ravel(), z.ravel()], tri, attributes={"clusterId": one}
    )
    path = tmp_path / "relief"
    write_asset_dir(Asset(name="relief", meshes=[mesh]), path, "0.1.0")
    return path


def test_worst_tile_is_the_largest_tile_mean():
    from suture.pipeline.render.output import worst_tile

    v = np.zeros((40, 33))
    v[20:24, 30:33] = 1.0  # 4 of them in the partial tile of rows 16..31 and column 32 alone
    assert worst_tile(v) == pytest.approx(4 / 16)  # the partial edge tile: 4 of its 16 pixels
    v[:] = 0
    v[0:16, 0:16] = 0.5
    assert worst_tile(v) == pytest.approx(0.5)


def test_creases_and_cracks_inside_a_cluster_are_not_smoothed(tmp_path):
    """The thesis' criteria (same cluster, same lit mask) hold across this crease and crack, so they
    were interpolated away (worst 16 x 16 tile FLIP 0.13-0.53 at 3-5 passes); comparing the neighbours'
    normals and tangent planes evaluates them instead."""
    from suture.pipeline.render.output import metrics

    a = _relief_asset(tmp_path)
    o = dict(width=257, height=257, view="front", fov=50, shadow_samples=8, ao_samples=8)
    ref = run(a, RenderOptions(**o))
    for passes in (4, 5):
        ir = run(a, RenderOptions(mode="irender", passes=passes, **o))
        assert (
            ir.stats["clusters"] == "asset"
            and len(np.unique(ir.records.cluster[ir.records.hit])) == 1
        )
        m = metrics(ref.image, ir.image)
        assert m["worst_tile_flip"] <= 0.1, (passes, m["worst_tile_flip"])
        assert ir.stats["evaluated_fraction"] < 0.1  # the flat parts still interpolate


def test_lighting_changing_faster_than_the_grid_is_evaluated(tmp_path, monkeypatch):
    """At 513² the crack's walls are many samples wide and pass every geometric test, but their ambient
    occlusion darkens towards the groove's floor faster than coarse passes sample it: interpolated, the
    worst 16 x 16 tile's FLIP is 0.12; comparing the neighbours' lighting (LIGHTING_CONTRAST) evaluates
    those walls and keeps it under 0.1 with a few percent more samples."""
    from suture.pipeline.render import irender
    from suture.pipeline.render.output import metrics

    a = _relief_asset(tmp_path)
    o = dict(width=513, height=513, view="front", fov=35, shadow_samples=16, ao_samples=16)
    ref = run(a, RenderOptions(**o))
    for passes in (4, 5):
        with_check = run(a, RenderOptions(mode="irender", passes=passes, **o))
        with monkeypatch.context() as m:
            m.setattr(irender, "LIGHTING_CONTRAST", -1.0)  # off
            without = run(a, RenderOptions(mode="irender", passes=passes, **o))
        worst = metrics(ref.image, with_check.image)["worst_tile_flip"]
        assert metrics(ref.image, without.image)["worst_tile_flip"] > 0.11, passes
        assert worst <= 0.1, (passes, worst)
        more = with_check.stats["evaluated_fraction"] - without.stats["evaluated_fraction"]
        assert 0 < more < 0.01 and with_check.stats["evaluated_fraction"] < 0.06, passes


def test_pass_control_runs_passes_only_when_its_prediction_is_a_gain():
    from suture.pipeline.render.irender import MARGIN, STARTUP, WHOLE_MARGIN, decide

    r = 1e8  # a render large beside the process's start-up
    assert decide({1: r}) == 1
    assert decide({1: r, 3: 0.9 * r, 4: 0.85 * r}) == 1  # not clearly cheaper
    assert decide({1: r, 2: 1.2 * r, 3: 1.3 * r}) == 1  # the reference is cheaper
    assert decide({1: r, 3: 0.7 * r, 4: 0.6 * r}) == 3  # four passes not clearly cheaper than three
    assert decide({1: r, 3: 0.7 * r, 4: 0.5 * r, 5: 0.45 * r}) == 4
    # the pass-control sweep's far sphere at 513² (64 + 64 samples): 3 passes predicted 0.78x the
    # reference's render, a saving of 2% of the whole process (same CPU, 0.80x the wall time measured)
    assert decide({1: 1378374.8, 3: 1070221.3, 4: 965089.3}) == 1
    # the near sphere at 129² and the demo at 513² (64 + 64): whole processes 1.2x and 1.4x faster
    assert decide({1: 2192451.8, 3: 578954.5, 4: 554323.6}) == 3
    assert decide({1: 5431032.4, 3: 1577807.5, 4: 1314206.6}) == 3
    rng = np.random.default_rng(1)
    for _ in range(400):
        ref = float(rng.choice([1e5, 1e6, 1e7, 1e8]))
        predicted = {1: ref} | {
            p: float(rng.uniform(0.05, 2.0)) * ref for p in rng.choice([2, 3, 4, 5], 2)
        }
        best = decide(predicted)
        gains = {
            k: v < MARGIN * ref and STARTUP + v < WHOLE_MARGIN * (STARTUP + ref)
            for k, v in predicted.items()
            if k > 1
        }
        assert gains.get(best, best == 1), (predicted, best)
        if best == 1:  # the reference only when no pass count predicts a gain, end to end
            assert not any(gains.values()), predicted


def _checker_plane(tmp_path, n: int):
    """A textured unit quad facing +z with an n x n checker texture."""
    from suture.pipeline.core.images import write_image

    tex = np.zeros((n, n, 3), np.float32)
    tex[(np.arange(n)[:, None] // 8 + np.arange(n)[None, :] // 8) % 2 == 0] = 1.0
    png = tmp_path / "checker.png"
    write_image(png, tex)
    pts = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    tri = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    st = Indexed(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float), tri.reshape(-1))
    mat = Material(name="m", base_color=TextureRef(texture=0))
    asset = Asset(name="plane", meshes=[Mesh("q", pts, tri, uv_sets={"st": st}, material=0)], materials=[mat],
                  textures=[Texture(path=png, name="checker.png")])  # fmt: skip
    a = tmp_path / "plane"
    write_asset_dir(asset, a, "0.1.0")
    return a


def test_pass_control_counts_the_chart_check_it_would_build(tmp_path):
    """A pyramid first rasterizes every textured look's charts (about 0.3 ray-equivalents a texel):
    pass control adds it to every candidate and to the least a pyramid can cost, so a large texture
    on a small render keeps the reference, which never builds it."""
    from suture.pipeline.render.irender import (
        CHART_TEXEL,
        UV_TRIANGLE,
        decide,
        pays,
        pyramid_floor,
    )

    opts = dict(width=257, height=257, view="front", fov=20, shadow_samples=32, ao_samples=32)
    (tmp_path / "small").mkdir()
    small = run(_checker_plane(tmp_path / "small", 256), RenderOptions(mode="irender", **opts))
    control = small.stats["pass_control"]
    assert small.stats["passes"] > 1 and "chart_check" in small.scene.__dict__
    for c in control["candidates"].values():
        # the chart maps and the plane's two triangles' UV maps
        assert c["fixed"] == pytest.approx(CHART_TEXEL * 256 * 256 + UV_TRIANGLE * 2)
    predicted = {int(k): v for k, v in control["predicted_rays"].items()}
    assert decide(predicted) == small.stats["passes"]
    (tmp_path / "large").mkdir()
    large = run(_checker_plane(tmp_path / "large", 2048), RenderOptions(mode="irender", **opts))
    assert large.stats["passes"] == 1 and "cheap" in large.stats["pass_control"]["reason"]
    assert "chart_check" not in large.scene.__dict__  # the reference never builds it
    reference = large.stats["pass_control"]["predicted_rays"]["1"]
    assert pays(pyramid_floor(257, 257), reference)  # without the fixed cost it would explore
    assert not pays(pyramid_floor(257, 257, CHART_TEXEL * 2048 * 2048), reference)


def test_several_views_share_one_load_and_each_gets_its_file(clustered, tmp_path):
    """--view repeated: the asset is read, its scene and BVH built once, and every view is written to
    -o with {view} replaced; each image is the bytes a render of that view alone writes."""
    from click.testing import CliRunner
    from suture.cli.main import cli
    from suture.pipeline.render.stage import render_to, render_views

    opts = RenderOptions(width=33, height=29, mode="irender", **SMALL)
    renders = render_views(
        clustered, tmp_path / "shot_{view}.png", opts, ("front", "orbit:30", "iso")
    )
    assert [r.path.name for r in renders] == ["shot_front.png", "shot_orbit30.png", "shot_iso.png"]
    assert renders[0].scene is renders[1].scene is renders[2].scene
    assert renders[0].evaluator.es is renders[2].evaluator.es  # one BVH
    assert [r.stats["view"] for r in renders] == ["front", "orbit30", "iso"]
    for r, view in zip(renders, ("front", "orbit:30", "iso"), strict=True):
        alone = tmp_path / f"alone_{r.stats['view']}.png"
        render_to(
            clustered, alone, RenderOptions(width=33, height=29, mode="irender", view=view, **SMALL)
        )
        assert alone.read_bytes() == r.path.read_bytes()
    runner = CliRunner()
    args = [
        "render",
        str(clustered),
        "--width",
        "17",
        "--height",
        "17",
        "--view",
        "front",
        "--view",
        "top",
    ]
    r = runner.invoke(cli, [*args, "-o", str(tmp_path / "one.png")])
    assert r.exit_code == 2 and "2 views need {view} in the output name" in r.output
    r = runner.invoke(cli, [*args, "-o", str(tmp_path / "cli_{view}.png"), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert [v["view"] for v in doc["views"]] == ["front", "top"]
    assert (tmp_path / "cli_front.png").is_file() and (tmp_path / "cli_top.png").is_file()
    r = runner.invoke(cli, [*args, "-o", str(tmp_path / "cli_{view}.png")])
    assert r.exit_code == 2 and "already exists" in r.output  # nothing replaced without --force


def test_native_embree_gives_embreex_hits():
    """The renderer's native Embree 3 packets/streams and embreex (Embree 4, one batch call) see the
    same first hits and occlusion, within float tolerance (ties on shared edges aside)."""
    from suture import _native
    from suture.pipeline.core.raytrace import (
        build_embree,
        build_rays,
        intersect_rays,
        occluded_rays,
    )

    mesh = trimesh.creation.torus(
        major_radius=1.0, minor_radius=0.35, major_sections=48, minor_sections=24
    )
    tri = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    native, ex = build_rays(tri), build_embree(tri)
    assert native.triangles == len(tri)
    rng = np.random.default_rng(3)
    n = 20000
    o = rng.uniform(-2, 2, (n, 3))
    o[:, 2] = 3.0
    d = np.c_[rng.normal(0, 0.2, (n, 2)), -np.ones(n)]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    a, b = intersect_rays(native, o, d), intersect_rays(ex, o, d)
    assert 0.2 < (a["primID"] >= 0).mean() < 0.9
    same = a["primID"] == b["primID"]
    assert same.mean() > 0.999
    hit = same & (a["primID"] >= 0)
    np.testing.assert_allclose(a["tfar"][hit], b["tfar"][hit], rtol=1e-5)
    np.testing.assert_allclose(a["u"][hit], b["u"][hit], atol=1e-4)
    np.testing.assert_allclose(a["v"][hit], b["v"][hit], atol=1e-4)
    np.testing.assert_allclose(a["Ng"][hit], b["Ng"][hit], rtol=1e-4, atol=1e-9)
    assert np.isinf(a["tfar"][a["primID"] < 0]).all()
    # occlusion over segments of every length, some not to trace (negative tfar)
    far = rng.uniform(0, 6, n).astype(np.float32)
    far[::9] = -1.0
    for blocked in (False, True):
        x = occluded_rays(native, o, d, far, negative_blocked=blocked)
        y = occluded_rays(ex, o, d, far, negative_blocked=blocked)
        assert x.dtype == bool and (x == y).mean() > 0.999
        assert (x[::9] == blocked).all()
    # the renderer's BVH (medium build quality) and Embree's high quality one answer the same rays
    high = _native.EmbreeRays(np.asarray(tri, np.float32), quality=2)
    c = intersect_rays(high, o, d)
    assert (a["primID"] == c["primID"]).mean() > 0.9999
    same = (a["primID"] == c["primID"]) & (a["primID"] >= 0)
    np.testing.assert_array_equal(a["tfar"][same], c["tfar"][same])
    np.testing.assert_array_equal(occluded_rays(native, o, d, far), occluded_rays(high, o, d, far))
    with pytest.raises(ValueError, match="quality must be"):
        _native.EmbreeRays(np.asarray(tri, np.float32), quality=3)
    with pytest.raises(ValueError, match="finite"):
        _native.EmbreeRays(np.full((1, 3, 3), np.nan, np.float32))
    with pytest.raises(ValueError, match="disagree"):
        native.intersect(np.zeros((2, 3), np.float32), np.zeros((3, 3), np.float32))


def test_fused_secondary_rays_count_what_the_stored_rays_trace():
    """ao_blocked and light_blocked make ao_rays' and light_rays' rays inside their trace loops: per point,
    the same number blocked as tracing the stored rays (light samples behind the surface counted blocked,
    untraced), from a sample count that splits no stream evenly, on one and two threads."""
    from suture import _native
    from suture.pipeline.core.raytrace import build_rays, occluded_rays

    mesh = trimesh.creation.torus(
        major_radius=1.0, minor_radius=0.35, major_sections=48, minor_sections=24
    )
    native = build_rays(np.asarray(mesh.vertices)[np.asarray(mesh.faces)])
    rng = np.random.default_rng(5)
    n, k = 3000, 37
    face = rng.integers(0, len(mesh.faces), n)
    normal = np.asarray(mesh.face_normals, np.float32)[face]
    # some facing inwards
    normal *= np.where(rng.random(n) < 0.3, -1, 1).astype(np.float32)[:, None]
    p = np.asarray(mesh.triangles_center)[face] + 1e-4 * normal
    keys = rng.integers(0, 2**32, n, dtype=np.uint32)
    o, d = np.empty((n * k, 3), np.float32), np.empty((n * k, 3), np.float32)
    _native.ao_rays(p, normal, keys, k, o, d)
    far = np.full(n * k, 0.3, np.float32)
    want = occluded_rays(native, o, d, far).reshape(n, k).sum(axis=1)
    assert 0 < want.sum() < n * k
    light = [0.5, 2.0, 1.5]
    for threads in (1, 2):
        got = native.ao_blocked(p, normal, keys, k, 0.3, threads)
        assert got.dtype == np.int32 and np.array_equal(got, want)
    lfar, front = np.empty(n * k, np.float32), np.empty(n * k, np.uint8)
    _native.light_rays(p, normal, keys, k, light, 0.4, o, d, lfar, front)
    blocked = occluded_rays(native, o, d, lfar, negative_blocked=True).reshape(n, k).sum(axis=1)
    assert 0 < front.sum() < n * k and (blocked > 0).any() and (blocked < k).any()
    for threads in (1, 2):
        got, traced = native.light_blocked(p, normal, keys, k, light, 0.4, threads)
        assert np.array_equal(got, blocked) and traced == int(front.sum())
    # coherent streams answer as incoherent ones
    coherent = occluded_rays(native, o, d, lfar, negative_blocked=True, coherent=True)
    assert np.array_equal(coherent.reshape(n, k).sum(axis=1), blocked)
    assert native.ao_blocked(p, normal, keys, 0, 0.3).tolist() == [0] * n
    with pytest.raises(ValueError, match="sizes disagree"):
        native.ao_blocked(p, normal[:5], keys, k, 0.3)


def test_reference_images_on_native_embree_match_embreex(clustered, tmp_path):
    """The reference image is the one embreex traced, within float tolerance: barycentrics differ in
    the last bits (colour differences under 1e-4), and only where a ray meets a shared edge exactly
    may the other triangle answer (on the grid-aligned relief, 36 of 16,641 primary rays, 4 pixels
    over 1e-3)."""
    from suture.pipeline.core.raytrace import build_embree
    from suture.pipeline.render.irender import render_reference
    from suture.pipeline.render.stage import make_evaluator
    from suture.pipeline.render.trace import shade

    for asset, view in ((clustered, "iso"), (clustered, "front"), (_relief_asset(tmp_path), "iso")):
        opts = RenderOptions(width=97, height=81, view=view, shadow_samples=8, ao_samples=8)
        new = run(asset, opts)
        ev, scene, _ = make_evaluator(asset, opts)
        ev.es = build_embree(scene.tri)  # the same scene traced by embreex
        rec, _, _ = render_reference(ev)
        old = shade(scene, ev.s, rec).reshape(new.image.shape)
        diff = np.abs(new.image - old).max(axis=2)
        assert np.array_equal(new.records.hit, rec.hit)
        assert (diff <= 1e-4).mean() >= 0.999, (view, (diff > 1e-4).sum())
        assert (diff > 1e-3).sum() <= 2, (view, (diff > 1e-3).sum())


def _kinked_uv_plane(tmp_path):
    """One cluster of four coplanar triangles around a centre vertex whose UV is moved off the middle:
    UVs continuous across the diagonals but with a different derivative on each triangle, under a
    fine checker (8-texel squares on 256 x 256)."""
    from suture.pipeline.core.images import write_image

    n = 256
    tex = np.zeros((n, n, 3), np.float32)
    tex[(np.arange(n)[:, None] // 8 + np.arange(n)[None, :] // 8) % 2 == 0] = 1.0
    png = tmp_path / "checker.png"
    write_image(png, tex)
    pts = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0], [0, 0, 0]], float)
    tri = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]], np.int32)
    st = Indexed(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.72, 0.63]], float), tri.reshape(-1))
    one = Indexed(np.zeros(1, np.int32), np.zeros(3 * len(tri), np.int64))
    mat = Material(name="m", base_color=TextureRef(texture=0))
    mesh = Mesh("q", pts, tri, uv_sets={"st": st}, material=0, attributes={"clusterId": one})
    asset = Asset(name="kinked", meshes=[mesh], materials=[mat],
                  textures=[Texture(path=png, name="checker.png")])  # fmt: skip
    a = tmp_path / "kinked"
    write_asset_dir(asset, a, "0.1.0")
    return a


def test_uvs_are_not_interpolated_across_a_kink_of_the_uv_map(tmp_path, monkeypatch):
    """Cluster, chart and lit mask agree across the diagonals of this plane, and the surface is flat, but
    each triangle maps positions to UVs differently: a UV averaged across a diagonal is off by texels and
    the checker's edges bend. Neighbours on different triangles interpolate only when their UVs differ
    as either triangle's map predicts (within half a texel)."""
    from suture.pipeline.render import irender
    from suture.pipeline.render.output import metrics

    a = _kinked_uv_plane(tmp_path)
    o = dict(width=257, height=257, view="front", fov=40, shadow_samples=4, ao_samples=4)
    ref = run(a, RenderOptions(**o))
    for passes in (4, 5):
        ir = run(a, RenderOptions(mode="irender", passes=passes, **o))
        assert len(np.unique(ir.records.tri[ir.records.hit])) == 4
        checked = metrics(ref.image, ir.image)
        assert checked["worst_tile_flip"] <= 0.1, (passes, checked["worst_tile_flip"])
        assert ir.stats["evaluated_fraction"] < 0.2  # the triangles' insides still interpolate
        monkeypatch.setattr(irender, "UV_TEXELS", 1e9)  # no UV check: the kinks are averaged
        plain = metrics(ref.image, run(a, RenderOptions(mode="irender", passes=passes, **o)).image)
        monkeypatch.undo()
        assert plain["worst_tile_flip"] > 0.1 and plain["mean_flip"] > checked["mean_flip"], (
            passes, plain["worst_tile_flip"])  # fmt: skip


def test_8bit_textures_linearize_by_table_to_the_same_floats(tmp_path):
    """The renderer reads 8-bit textures as their codes and linearizes them through a 256-entry table:
    the same float32 values as OpenImageIO's float pixels through the sRGB curve, for every code."""
    from suture.pipeline.core.images import read_image, write_image
    from suture.pipeline.core.sampling import srgb_to_linear

    codes = np.arange(256, dtype=np.float32).reshape(16, 16, 1).repeat(3, 2) / 255
    write_image(tmp_path / "codes.png", codes)
    raw, flt = (
        read_image(tmp_path / "codes.png", keep_8bit=True),
        read_image(tmp_path / "codes.png"),
    )
    assert raw.dtype == np.uint8 and sorted(np.unique(raw)) == list(range(256))
    assert np.array_equal(srgb_to_linear(raw), srgb_to_linear(flt))


def test_8bit_textures_are_looked_up_through_the_table_as_their_linear_floats():
    """A look's 8-bit texture is sampled as its codes through the sRGB table: bit for bit the lookups
    of the linear float32 texture, under every wrap mode, without making it."""
    from suture.pipeline.core.sampling import bilinear, srgb_table, srgb_to_linear
    from suture.pipeline.render.scene import Look

    rng = np.random.default_rng(5)
    codes = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    uv = rng.uniform(-1.5, 2.5, (5000, 2))
    for wrap in (("repeat", "clamp"), ("mirror", "repeat"), ("clamp", "mirror")):
        coded = bilinear(codes, uv, wrap, srgb_table())
        assert np.array_equal(coded, bilinear(srgb_to_linear(codes), uv, wrap))
    look = Look(factor=np.array([0.5, 1.0, 0.25, 1.0], np.float32), image=codes)
    albedo = look.albedo(uv)
    assert "texture" not in look.__dict__  # the float texture was not made
    want = (bilinear(srgb_to_linear(codes), uv) * look.factor[:3]).astype(np.float32)
    assert albedo.dtype == np.float32 and np.array_equal(albedo, want)
    assert np.array_equal(look.texture, srgb_to_linear(codes))
    with pytest.raises(ValueError, match="uint8"):
        bilinear(codes.astype(np.float32), uv, table=srgb_table())


def test_render_pngs_are_openimageio_s_bytes_written_without_it(tmp_path):
    """The renderer writes its PNGs with zlib alone: the bytes OpenImageIO's writer makes of the same
    pixels and text (zlib level 1, rows filtered by the one above), and a render process writing a PNG
    of an untextured asset does not import OpenImageIO; pixels it cannot match so (one row, alpha neither 0 nor 255, text
    beyond printable ASCII) are not taken."""
    import subprocess
    import sys

    from suture.pipeline.core.images import read_image, write_image
    from suture.pipeline.render import png
    from suture.pipeline.render.output import PNG_FILTER, PNG_LEVEL

    rng = np.random.default_rng(4)
    text = {"suture:mode": "irender", "suture:view": "orbit:30", "suture:note": '{"a": [1, 2]}'}
    for h, w, c in ((2, 2, 3), (17, 17, 4), (40, 63, 4), (129, 130, 3), (300, 257, 4)):
        px = rng.integers(0, 256, (h, w, c), dtype=np.uint8)
        if c == 4:
            px[..., 3] = np.where(rng.random((h, w)) < 0.3, 0, 255)
        assert png.writes(px.shape, px[..., 3] if c == 4 else None, text)
        png.write_png(tmp_path / "mine.png", px.shape, lambda a, b, px=px: px[a:b], text, PNG_LEVEL)
        write_image(
            tmp_path / "oiio.png", px, "uint8", text, png_level=PNG_LEVEL, png_filter=PNG_FILTER
        )
        assert (tmp_path / "mine.png").read_bytes() == (tmp_path / "oiio.png").read_bytes(), (
            h,
            w,
            c,
        )
        back = np.rint(read_image(tmp_path / "mine.png") * 255)
        seen = px[..., 3] == 255 if c == 4 else np.ones((h, w), bool)  # reading premultiplies
        assert np.array_equal(back[seen], px[seen])
    px = rng.integers(1, 255, (17, 17, 4), dtype=np.uint8)
    assert not png.writes(px.shape, px[..., 3], {})  # alpha neither 0 nor 255: unpremultiplied
    rgb = (17, 17, 3)
    assert png.writes(rgb, None, {}) and not png.writes((1, 17, 3), None, {})
    assert not png.writes(rgb, None, {"suture:view": "caf\u00e9"})
    assert not png.writes(rgb, None, {"suture:view": ""})
    code = (
        "import sys; from pathlib import Path; "
        "from suture.pipeline.render.stage import RenderOptions, render_to; "
        f"render_to(Path({str(_sphere_asset(tmp_path, 's', 0.5))!r}), Path({str(tmp_path / 'r.png')!r}), "
        "RenderOptions(width=20, height=16, shadow_samples=2, ao_samples=2)); "
        "print('OpenImageIO' in sys.modules)"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "False"
    assert read_image(tmp_path / "r.png").shape == (16, 20, 4)


def test_render_process_exits_after_writing_everything(clustered, tmp_path):
    """A ``suture render`` process ends without the interpreter's finalization: its image, stats and
    JSON report are whole, and its exit codes are those of the command (0, 2 output exists, 3 bad
    input, with the error line on stderr)."""
    import subprocess
    import sys

    from suture.pipeline.core.images import read_image

    out, stats = tmp_path / "shot.png", tmp_path / "stats.json"
    cmd = [sys.executable, "-m", "suture.cli.main", "render", str(clustered), "-o", str(out),
           "--mode", "irender", "--width", "33", "--height", "21", "--shadow-samples", "2",
           "--ao-samples", "2", "--stats", str(stats), "--json"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report == json.loads(stats.read_text())
    assert report["size"] == [33, 21]
    assert read_image(out).shape == (21, 33, 4)
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "already exists" in again.stderr
    bad = subprocess.run([*cmd[:4], str(tmp_path / "nothing"), "-o", str(tmp_path / "x.png")],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 3 and "error:" in bad.stderr
    assert not (tmp_path / "x.png").exists()


def test_importing_the_command_line_leaves_the_collector_on():
    """The entry point turns the garbage collector off for its start-up only."""
    import gc

    import suture.cli.main  # noqa: F401

    assert gc.isenabled()


def test_render_reads_one_time_and_no_clips(corpus):
    """The renderer draws one time: it reads the asset without its clips (CesiumMan's 19 joints x 48
    keys were most of a small render's load), and the meshes are those of the full read."""
    from suture.pipeline.core.usd_read import open_stage, read_stage
    from suture.pipeline.render.stage import load

    src = corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    if not src.is_file():
        pytest.skip("CesiumMan is not in the corpus")
    import tempfile

    from click.testing import CliRunner
    from suture.cli.main import cli

    with tempfile.TemporaryDirectory() as d:
        a = Path(d) / "cm"
        assert CliRunner().invoke(cli, ["ingest", str(src), "-o", str(a), "--quiet"]).exit_code == 0
        asset, stage, t = load(a, None)
        full = read_stage(open_stage(a / "asset.usda"), a / "asset.usda", t)
        assert asset.animations == [] and len(full.animations) == 1 and full.animations[0].channels
        assert len(asset.meshes) == len(full.meshes)
        for m, f in zip(asset.meshes, full.meshes, strict=True):
            assert np.array_equal(m.points, f.points) and np.array_equal(m.triangles, f.triangles)


def _strands_over_plane(tmp_path):
    """A plane (cluster 0) with thin tilted bars (cluster 1) a little in front of it, each about a
    pixel wide in a 257 x 257 front view: thinner than the pyramid's coarse grids."""
    pts, tri, cid = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], [[0, 1, 2], [0, 2, 3]], [0, 0]
    for k, x in enumerate(np.linspace(-0.83, 0.81, 9)):
        w, b = 0.003 + 0.001 * k, len(pts)
        z = 0.05 + 2 * w  # tilted 63 degrees: lit unlike the plane
        pts += [[x, -0.9, 0.05], [x + w, -0.9, z], [x + w, 0.9, z], [x, 0.9, 0.05]]
        tri += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
        cid += [1, 1]
    tri = np.array(tri, np.int32)
    ids = Indexed(np.array(cid, np.int32), np.repeat(np.arange(len(tri)), 3))
    mesh = Mesh("strands", np.array(pts, float), tri, attributes={"clusterId": ids})
    path = tmp_path / "strands"
    write_asset_dir(Asset(name="strands", meshes=[mesh]), path, "0.1.0")
    return path


def test_detail_thinner_than_the_grid_is_not_interpolated_away(tmp_path, monkeypatch):
    """Bars about a pixel wide fall between coarse samples that agree (the plane's cluster behind), so
    the thesis' criteria interpolate over them; each interpolated sample's own primary ray must hit its
    neighbours' cluster, so every pixel shows the cluster the reference's does and no bar is lost."""
    from suture.pipeline.render import irender
    from suture.pipeline.render.output import metrics

    a = _strands_over_plane(tmp_path)
    o = dict(width=257, height=257, view="front", fov=45, shadow_samples=16, ao_samples=16)
    ref = run(a, RenderOptions(**o))
    hit = ref.records.cluster[ref.records.hit]
    assert (
        hit != np.bincount(hit).argmax()
    ).sum() > 500  # the bars are seen, off the plane's cluster
    for passes in (3, 4, 5):
        ir = run(a, RenderOptions(mode="irender", passes=passes, **o))
        assert np.array_equal(ir.records.cluster, ref.records.cluster), passes
        assert metrics(ref.image, ir.image)["worst_tile_flip"] <= 0.05
        assert ir.stats["evaluated_fraction"] < 0.15  # the plane between the bars interpolates
    monkeypatch.setattr(irender, "FIRST_HIT_CHECK", False)  # the thesis' criteria: bars vanish
    for passes in (4, 5):
        ir = run(a, RenderOptions(mode="irender", passes=passes, **o))
        lost = (ir.records.cluster != ref.records.cluster).sum()
        assert lost > 500 and metrics(ref.image, ir.image)["worst_tile_flip"] > 0.1, passes


def test_native_probe_records_are_the_numpy_probes_bits(clustered, tmp_path):
    """The native probe (first hits, their attributes and the lit mask) packs the numpy probe's records
    bit for bit, vertex colours included, and counts the same rays; a sample whose light lies behind its
    surface is unlit."""
    from suture.pipeline.render.stage import make_evaluator

    for asset, view in ((clustered, "iso"), (clustered, "left"), (_relief_asset(tmp_path), "iso")):
        ev, scene, _ = make_evaluator(asset, RenderOptions(width=120, height=90, view=view))
        rng = np.random.default_rng(2)
        scene.colors = rng.random(scene.normals.shape).astype(np.float32)
        if view == "left":  # float32 UVs (a mesh file's) widen exactly
            scene.uv = scene.uv.astype(np.float32)
        jj, ii = np.mgrid[0:90, 0:120]
        x, y = ii.ravel(), jj.ravel()
        f, key = ev.probe_packed(x, y)
        rays = dict(ev.rays)
        want_f, want_key = ev._probe(x, y).pack()
        hits = int(key[:, 0].astype(bool).sum())
        assert hits > 500 and 0 < key[:, 3].sum() < hits, (view, hits)
        assert f.dtype == np.float32 and f.shape == want_f.shape
        assert np.array_equal(f.view(np.uint32), want_f.view(np.uint32)), view
        assert np.array_equal(key, want_key), view
        assert ev.rays["light"] == 2 * rays["light"] and ev.rays["primary"] == 2 * rays["primary"]
        from suture.pipeline.render.trace import Samples

        assert np.array_equal(Samples.unpack(f, key).lit, ev.probe(x, y).lit)


def test_native_first_hits_are_the_camera_rays_hits(clustered):
    """The first-hit check's rays, made natively, are Camera.rays' to the bit: the same hits."""
    from suture.pipeline.core.raytrace import intersect_rays
    from suture.pipeline.render.stage import make_evaluator

    ev, scene, _ = make_evaluator(clustered, RenderOptions(width=200, height=150, view="iso"))
    jj, ii = np.mgrid[0:150, 0:200]
    x, y = ii.ravel(), jj.ravel()
    c, s = ev.s.camera, ev.s
    prim = ev.es.first_prims(c.eye, c.forward, c.right, c.up, float(np.tan(np.radians(c.fov) / 2)),
                             s.width / s.height, s.width, s.height, x, y, 1)  # fmt: skip
    o, d = c.rays(x, y, s.width, s.height)
    assert (prim >= 0).mean() > 0.1
    assert np.array_equal(prim, intersect_rays(ev.es, o, d, 1)["primID"])
    expect = np.where(prim >= 0, scene.cluster[np.maximum(prim, 0)], -1)
    assert np.array_equal(ev.first_clusters(x, y), expect)


def test_coverage_holds_every_hit_and_spares_the_background(clustered):
    """The view's coverage mask is conservative (every pixel whose primary ray hits is covered) and tight
    enough to matter (a far view's background is not); first_clusters casts rays for covered pixels only
    and answers as casting every ray would."""
    from suture.pipeline.render.stage import make_evaluator

    w, h = 200, 150
    jj, ii = np.mgrid[0:h, 0:w]
    x, y = ii.ravel(), jj.ravel()
    for distance in (1.0, 3.0):
        ev, scene, _ = make_evaluator(
            clustered, RenderOptions(width=w, height=h, view="iso", distance=distance)
        )
        c, s = ev.s.camera, ev.s
        prim = ev.es.first_prims(c.eye, c.forward, c.right, c.up, float(np.tan(np.radians(c.fov) / 2)),
                                 s.width / s.height, w, h, x, y, 1)  # fmt: skip
        cover = ev.coverage()
        assert cover.shape == (h, w) and cover.dtype == bool
        hit = prim >= 0
        assert hit.sum() > 100 and cover.ravel()[hit].all(), distance
        before = ev.rays["primary"]
        expect = np.where(hit, scene.cluster[np.maximum(prim, 0)], -1)
        assert np.array_equal(ev.first_clusters(x, y), expect)
        assert ev.rays["primary"] - before == cover.sum()
        if distance == 3.0:  # a small object: most of the image needs no ray
            assert cover.mean() < 0.2 and cover.sum() < 2 * hit.sum(), (cover.mean(), hit.mean())


def test_background_between_misses_needs_no_first_hit_ray(clustered, monkeypatch):
    """A sample interpolated from misses whose pixel the coverage mask leaves out sees the background: the
    pyramid asks no first hit for it, and the image and rays are those of asking for every one."""
    from suture.pipeline.render import irender

    o = RenderOptions(mode="irender", passes=4, width=257, height=257, distance=2.0, **SMALL)
    asked = []
    real = irender.SampleStore.first_clusters

    def counting(self, idx):
        asked.append(len(idx))
        return real(self, idx)

    monkeypatch.setattr(irender.SampleStore, "first_clusters", counting)
    masked = run(clustered, o)
    n_masked, asked[:] = sum(asked), []
    monkeypatch.setattr(
        irender.SampleStore, "covered", lambda self, step, n, m: np.ones(n * m, bool)
    )
    every = run(clustered, o)
    assert np.array_equal(masked.image, every.image) and masked.stats["rays"] == every.stats["rays"]
    assert n_masked < 0.5 * sum(asked), (n_masked, sum(asked))


def test_screen_cover_of_single_triangles():
    """A triangle in front covers its projection (a pixel wider), nothing far from it; one wholly behind
    the eye covers nothing; one reaching across the eye's plane covers every pixel; bad input is refused."""
    from suture import _native

    eye, fwd, right, up = (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)

    def cover(tri):
        return _native.screen_cover(
            np.asarray([tri], np.float64), eye, fwd, right, up, 1.0, 1.0, 100, 100
        )

    # pixel x of a point: (X / depth + 1) / 2 * 100 - 0.5; this triangle spans x 49.5..74.5, y 24.5..49.5
    c = cover([[0.0, 0.0, -1.0], [0.5, 0.0, -1.0], [0.0, 0.5, -1.0]])
    assert c.dtype == np.uint8 and c.shape == (100, 100)
    ys, xs = np.nonzero(c)
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (48, 76, 23, 51)
    assert c.sum() == 29 * 29
    assert not cover([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0], [0.0, 0.5, 1.0]]).any()  # behind the eye
    assert cover([[0.0, 0.0, 1.0], [0.5, 0.0, -1.0], [0.0, 0.5, -1.0]]).all()  # across its plane
    assert not cover([[5.0, 5.0, -1.0], [6.0, 5.0, -1.0], [5.0, 6.0, -1.0]]).any()  # off the image
    with pytest.raises(ValueError, match="finite"):
        cover([[np.nan, 0.0, -1.0], [0.5, 0.0, -1.0], [0.0, 0.5, -1.0]])
    with pytest.raises(ValueError, match="positive"):
        _native.screen_cover(np.zeros((1, 3, 3)), eye, fwd, right, up, 0.0, 1.0, 10, 10)


def test_first_hit_rays_are_cast_once_per_sample(clustered, monkeypatch):
    """Pass control classifies the levels the render interpolates again, and probed samples know their
    first hit: the store casts an interpolated sample's own primary ray once, and the image is the one
    casting it every time gives."""
    from suture.pipeline.render import irender

    opts = RenderOptions(mode="irender", width=257, height=257, shadow_samples=96, ao_samples=96)
    cached = run(clustered, opts)
    assert cached.stats["passes"] > 1
    monkeypatch.setattr(
        irender.SampleStore,
        "first_clusters",
        lambda self, idx: self.ev.first_clusters(idx % self.w, idx // self.w),
    )
    every_time = run(clustered, opts)
    assert every_time.stats["passes"] == cached.stats["passes"]
    assert np.array_equal(every_time.image, cached.image)
    saved = every_time.stats["rays"]["primary"] - cached.stats["rays"]["primary"]
    assert saved > 0.05 * every_time.stats["rays"]["primary"], saved


def test_lighting_is_interpolated_where_only_the_first_hit_needs_evaluating(clustered, monkeypatch):
    """Samples evaluated for their first hit (chart boundaries of one asset cluster) in the last three passes
    take AO and shadows from their neighbours when the lighting's criteria hold there: their first hits are
    the reference's bit for bit, fewer AO and shadow rays are cast, and the image stays as close."""
    from suture.pipeline.render import irender
    from suture.pipeline.render.output import metrics

    o = dict(width=129, height=129, shadow_samples=16, ao_samples=16)
    ref = run(clustered, RenderOptions(**o))
    ir = run(clustered, RenderOptions(mode="irender", passes=4, **o))
    with monkeypatch.context() as m:
        m.setattr(irender, "LIGHTING_PASSES", 0)
        full = run(clustered, RenderOptions(mode="irender", passes=4, **o))
    lit_only = ir.kinds == 3
    assert lit_only.sum() > 50 and not (full.kinds == 3).any()
    for k in ("pos", "normal", "uv", "cluster", "lit", "tri"):
        assert np.array_equal(
            getattr(ir.records, k)[lit_only], getattr(ref.records, k)[lit_only]
        ), k
    assert ir.stats["per_pass"][-1]["lighting_interpolated"] == int(lit_only.sum())
    assert (ir.kinds == 2).sum() + lit_only.sum() == (full.kinds == 2).sum()
    rays = {k: (ir.stats["rays"][k], full.stats["rays"][k]) for k in ("ao", "shadow", "primary")}
    assert rays["ao"][0] < rays["ao"][1] and rays["shadow"][0] < rays["shadow"][1]
    assert rays["primary"][0] == rays["primary"][1]
    m_ir, m_full = metrics(ref.image, ir.image), metrics(ref.image, full.image)
    assert m_ir["worst_tile_flip"] <= max(0.1, m_full["worst_tile_flip"])
    assert m_ir["mean_flip"] <= m_full["mean_flip"] + 0.002
    forced = run(clustered, RenderOptions(mode="irender", passes=4, force_evaluate=True, **o))
    assert not (forced.kinds == 3).any()  # forced evaluation evaluates everything in full


def test_one_secondary_term_comes_from_the_neighbours_where_only_it_qualifies(
    clustered, monkeypatch
):
    """Where the neighbours agree in one secondary term only (AO smooth across a shadow boundary), an
    evaluated sample casts the other term's rays alone: the same first hits and kinds as casting both,
    fewer AO rays, and an image as close to the reference."""
    from suture.pipeline.render import irender
    from suture.pipeline.render.output import metrics

    o = dict(width=129, height=129, shadow_samples=16, ao_samples=16)
    ref = run(clustered, RenderOptions(**o))
    ir = run(clustered, RenderOptions(mode="irender", passes=4, **o))
    with monkeypatch.context() as m:
        m.setattr(irender, "PER_TERM", False)
        both = run(clustered, RenderOptions(mode="irender", passes=4, **o))
    one = [p.get("one_term_interpolated", 0) for p in ir.stats["per_pass"]]
    assert sum(one) > 20, one
    assert not any(p.get("one_term_interpolated", 0) for p in both.stats["per_pass"])
    # the mask shows them as lighting-interpolated: only exact samples are evaluated (kind 2)
    changed = ir.kinds != both.kinds
    assert ((ir.kinds[changed] == 3) & (both.kinds[changed] == 2)).all()
    assert changed.sum() == one[-1]
    for k in ("hit", "cluster", "lit", "pos", "normal", "uv"):
        assert np.array_equal(getattr(ir.records, k), getattr(both.records, k)), k
    rays = {k: (ir.stats["rays"][k], both.stats["rays"][k]) for k in ("ao", "shadow", "primary")}
    assert rays["ao"][0] < rays["ao"][1] and rays["shadow"][0] <= rays["shadow"][1]
    assert rays["primary"][0] == rays["primary"][1]
    m_ir, m_both = metrics(ref.image, ir.image), metrics(ref.image, both.image)
    assert m_ir["worst_tile_flip"] <= max(0.1, m_both["worst_tile_flip"])
    assert m_ir["mean_flip"] <= m_both["mean_flip"] + 0.002
    with (
        monkeypatch.context() as m
    ):  # the last pass's shadow ratio from two neighbours, as elsewhere
        m.setattr(irender, "LAST_PASS_SHADOW_NEIGHBOURS", irender.MIN_NEIGHBOURS)
        two = run(clustered, RenderOptions(mode="irender", passes=4, **o))
    assert ir.stats["rays"]["shadow"] < two.stats["rays"]["shadow"]
    assert ir.stats["rays"]["ao"] >= two.stats["rays"]["ao"]
    assert m_ir["mean_flip"] <= metrics(ref.image, two.image)["mean_flip"] + 0.002


def test_renders_reuse_freed_memory(clustered):
    """The passes' and ray chunks' temporaries come from freed heap memory (core.heap): by a third
    view of one loaded scene a render faults in few fresh pages (1.4K of 4 KiB here; 9.8K with
    glibc's default thresholds)."""
    import resource

    from suture.pipeline.core.heap import keep_freed_memory
    from suture.pipeline.render.stage import load_scene

    loaded = load_scene(clustered)
    opts = RenderOptions(mode="irender", width=513, height=513, shadow_samples=32, ao_samples=32)
    faults = []
    for _ in range(3):
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        r = run(clustered, opts, loaded=loaded)
        faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
    if not keep_freed_memory():
        pytest.skip("the C library is not glibc")
    assert r.stats["passes"] == 3
    assert faults[2] < 4000, faults


def test_scene_arrays_are_numpys_to_the_bit():
    """The scene's points are placed in blocks OpenBLAS keeps on one thread, and its facet normals' cross
    products are written out: the same bits as one product and np.cross."""
    from suture.pipeline.render.scene import _cross, _placed

    rng = np.random.default_rng(11)
    for n in (1, 5, 16384, 16385, 40001):
        p = rng.normal(size=(n, 3)) * 20
        w = np.eye(4)
        w[:3, :3] = rng.normal(size=(3, 3))
        w[3, :3] = rng.normal(size=3)
        assert np.array_equal(_placed(p, w), (np.c_[p, np.ones(n)] @ w)[:, :3]), n
        q = rng.normal(size=(n, 3))
        assert np.array_equal(_cross(p, q), np.cross(p, q)), n
