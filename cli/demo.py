"""``suture demo``: every stage that exists, on the bundled fixture."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import click
from suture.cli.app import cli, common, force_option, say, warn
from suture.pipeline import __version__, export, ingest
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.staging import check_writable


def demo_fixture() -> Path:
    """The bundled demo scene: a textured xatlas torus and a capsule without UVs."""
    return Path(str(resources.files("suture.demo") / "scene.glb"))


@cli.command("demo", epilog="Example: suture demo out/demo")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@force_option
@common
def demo_cmd(out_dir: Path, force: bool) -> None:
    """Run ingest, unwrap, inspect, cluster, validate, render and export on the bundled fixture into OUT_DIR."""
    from suture.pipeline.inspect import inspect_asset
    from suture.pipeline.unwrap import unwrap_asset
    from suture.pipeline.validate import validate_stage

    check_writable(out_dir, force)
    out_dir.mkdir(parents=True, exist_ok=True)
    src = demo_fixture()
    asset = ingest.load(src)
    for w in asset.warnings:
        warn(w)
    asset_dir = out_dir / "asset"
    root = write_asset_dir(asset, asset_dir, __version__, force=True)
    say(f"ingest   {src.name} -> {root}")
    summary = unwrap_asset(asset_dir, resolution=512, padding=4, force=False, bake=True)
    for m in summary["meshes"]:
        say(
            f"unwrap   {m['mesh']}: {m['charts']} charts, L2 stretch {m['l2_stretch']:.3f} -> {asset_dir / m['texture']}"
        )
    say(f"         wrote {summary['layer']}")
    report = inspect_asset(ingest.load(asset_dir), root)
    say(
        f"inspect  {report['meshes_count']} meshes, {report['triangles']} triangles, "
        f"{report['uv_charts']} UV charts, {report['seam_edges']} seam edges, {len(report['textures'])} textures"
    )
    from suture.pipeline.cluster.preview import render_clusters
    from suture.pipeline.cluster.stage import cluster_asset
    from suture.pipeline.core.images import write_image

    cl = cluster_asset(
        asset_dir, ["visibility", "orientation", "material"], [0.4, 0.2, 0.5], viewpoints=42
    )
    write_image(out_dir / "clusters.png", render_clusters(cl["_scene"], cl["_ids"]))
    say(
        f"cluster  {cl['clusters']} clusters (visibility, orientation, material) in {cl['seconds']:.2f} s -> {cl['layer']}, {out_dir / 'clusters.png'}"
    )
    v = validate_stage(asset_dir)
    say(
        f"validate {'ok' if v['ok'] else 'FAILED: ' + '; '.join(v['usd_validation'] + v['primvar_sizes'])}"
    )
    from suture.pipeline.render.stage import RenderOptions, compare

    rep = compare(
        asset_dir,
        out_dir / "render",
        RenderOptions(width=385, height=385, shadow_samples=48, ao_samples=48),
        force=True,
    )
    say(
        f"render   reference vs I-Render ({rep['passes']} passes, {rep['evaluated_fraction']:.1%} evaluated): "
        f"speedup {rep['speedup']}x, PSNR {rep['psnr']} dB, mean FLIP {rep['mean_flip']} -> {out_dir / 'render'}"
    )
    composed = ingest.load(asset_dir)
    for name in ("scene.glb", "scene.usdz"):
        written = export.save(composed, out_dir / name, force=True)
        say(f"export   {', '.join(str(p) for p in written)}")
