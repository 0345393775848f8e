"""``suture demo``: every stage that exists, on the bundled fixture."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import click
from suture.cli.app import cli, common, force_option, say, warn
from suture.pipeline import __version__, export, ingest
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.staging import check_writable


def demo_rig(out_dir: Path, asset) -> tuple[Path, Path]:
    """Two box cages around the scene, split between the torus and the capsule, and a pose bending the right one."""
    import numpy as np
    from suture.pipeline.cages.shapes import box_cage
    from suture.pipeline.core.model import Asset, Mesh

    pts = np.concatenate(
        [
            (np.c_[m.points, np.ones(len(m.points))] @ asset.world_matrix(m.node))[:, :3]
            for m in asset.meshes
        ]
    )
    lo, hi = pts.min(0) - 0.1, pts.max(0) + 0.1
    split = 1.6

    def box(x0: float, x1: float) -> tuple[np.ndarray, np.ndarray]:
        return box_cage((x0, lo[1], lo[2]), (x1, hi[1], hi[2]))

    (lv, lf), (rv, rf) = box(lo[0], split), box(split, hi[0])
    rig = out_dir / "rig.usda"
    export.save(
        Asset(name="rig", meshes=[Mesh("left", lv, lf), Mesh("right", rv, rf)]), rig, force=True
    )
    bent = rv.copy()
    far = bent[:, 0] > split + 1e-6
    bent[far] += [0.0, 0.6, -0.3]
    pose = out_dir / "pose.usda"
    export.save(Asset(name="pose", meshes=[Mesh("right", bent, rf)]), pose, force=True)
    return rig, pose


def demo_fixture() -> Path:
    """The bundled demo scene: a textured xatlas torus and a capsule without UVs."""
    return Path(str(resources.files("suture.demo") / "scene.glb"))


@cli.command("demo", epilog="Example: suture demo out/demo")
@click.argument("out_dir", type=click.Path(file_okay=False, path_type=Path))
@force_option
@common
def demo_cmd(out_dir: Path, force: bool) -> None:
    """Run ingest, unwrap, inspect, seams, cluster, cage, validate, render and export on the bundled fixture into OUT_DIR."""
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
    from suture.pipeline.core.images import write_image
    from suture.pipeline.seams.bake import bake_solved
    from suture.pipeline.seams.measure import measure_texture
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.stage import build_asset

    built = build_asset(asset_dir)
    for m in built["maps"]:
        say(
            f"seams    continuity map of {m['mesh']}: {m['seam_edges']} seam edges, {m['triangles']} shared and "
            f"{m['nonshared_triangles']} non-shared sewing triangles, {m['sidecar_bytes'] / 1e3:.0f} kB of sidecars "
            f"-> {built['layer']}"
        )
    composed = ingest.load(asset_dir)
    for m in built["maps"]:
        mesh = next(x for x in composed.meshes if x.path == m["mesh"])
        cmap = ContinuityMap.load(asset_dir, m["mesh"])
        baked = bake_solved(cmap.texture, cmap.pairs, cmap.travelers(), cmap.wrap)
        out = out_dir / f"baked_{Path(m['texture']).stem}.png"
        write_image(out, baked)
        err = measure_texture(
            cmap.texture, mesh.uv_sets["st"].corners(), cmap.pairs, cmap.wrap, cmap
        )
        say(
            "seams    {} cross-seam RMS (0-255): plain bilinear {:.2f}, 2-px dilation {:.2f}, baked {:.2f}, "
            "continuity map {:.4f} -> {}".format(
                m["mesh"].rsplit("/", 1)[-1], err["plain_bilinear"]["rms"], err["dilation_2px"]["rms"],
                err["baked"]["rms"], err["continuity_map"]["rms"], out,
            )
        )  # fmt: skip
    from suture.pipeline.cluster.preview import render_clusters
    from suture.pipeline.cluster.stage import cluster_asset

    cl = cluster_asset(
        asset_dir, ["visibility", "orientation", "material"], [0.4, 0.2, 0.5], viewpoints=42
    )
    write_image(out_dir / "clusters.png", render_clusters(cl["_scene"], cl["_ids"]))
    say(
        f"cluster  {cl['clusters']} clusters (visibility, orientation, material) in {cl['seconds']:.2f} s -> {cl['layer']}, {out_dir / 'clusters.png'}"
    )
    rig, pose = demo_rig(out_dir, ingest.load(asset_dir))
    from suture.pipeline.cages.stage import bind_asset, deform_asset, influence_asset

    bound = bind_asset(asset_dir, rig, "mvc", {"right": {"coords": "gc", "h": 0.5}})
    say(
        f"cage     bound {', '.join(m['mesh'] for m in bound['meshes'])} to cages left (MVC) and right (GC) -> {bound['layer']}"
    )
    say(f"         posed the right cage -> {deform_asset(asset_dir, pose)['layer']}")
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
    say(f"cage     influence map (b as displayColor) -> {influence_asset(asset_dir)['layer']}")
    composed = ingest.load(asset_dir)
    for name in ("scene.glb", "scene.usdz"):
        written = export.save(composed, out_dir / name, force=True)
        say(f"export   {', '.join(str(p) for p in written)}")
