"""The demo: every stage, on the bundled fixture (a textured xatlas torus and a capsule without UVs)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from suture.pipeline import __version__, cages, export, ingest, seams
from suture.pipeline.cages.stage import BindOptions, bind_asset, deform_asset, influence_asset
from suture.pipeline.cluster.stage import ClusterOptions, cluster_asset
from suture.pipeline.core.images import write_image
from suture.pipeline.core.layers import write_asset_dir
from suture.pipeline.core.model import Asset, Mesh
from suture.pipeline.core.results import Result
from suture.pipeline.core.staging import check_writable
from suture.pipeline.inspect import inspect_file
from suture.pipeline.render.stage import RenderOptions, compare
from suture.pipeline.seams.stage import build_asset
from suture.pipeline.unwrap.stage import UnwrapOptions, unwrap_asset
from suture.pipeline.validate.stage import validate_asset

FORCE = export.WriteOptions(force=True)


@dataclass(frozen=True)
class DemoOptions:
    force: bool = False  # write into an existing OUT_DIR


@dataclass(frozen=True)
class Step:
    stage: str
    message: str


@dataclass(frozen=True)
class DemoResult(Result):
    out_dir: Path
    asset: Path  # the asset folder all stages wrote into
    steps: tuple[Step, ...]  # what each stage did, in order


def demo_fixture() -> Path:
    """The bundled demo scene."""
    return Path(str(resources.files("suture.demo") / "scene.glb"))


def demo_rig(out_dir: Path, asset: Asset) -> tuple[Path, Path]:
    """Two box cages around the scene, split between the torus and the capsule, and a pose bending the right one."""
    pts = np.concatenate(
        [
            (np.c_[m.points, np.ones(len(m.points))] @ asset.world_matrix(m.node))[:, :3]
            for m in asset.meshes
        ]
    )
    lo, hi = pts.min(0) - 0.1, pts.max(0) + 0.1
    split = 1.6

    def box(x0: float, x1: float) -> tuple[np.ndarray, np.ndarray]:
        return cages.box_cage((x0, lo[1], lo[2]), (x1, hi[1], hi[2]))

    (lv, lf), (rv, rf) = box(lo[0], split), box(split, hi[0])
    rig = out_dir / "rig.usda"
    export.save(Asset(name="rig", meshes=[Mesh("left", lv, lf), Mesh("right", rv, rf)]), rig, FORCE)
    bent = rv.copy()
    far = bent[:, 0] > split + 1e-6
    bent[far] += [0.0, 0.6, -0.3]
    pose = out_dir / "pose.usda"
    export.save(Asset(name="pose", meshes=[Mesh("right", bent, rf)]), pose, FORCE)
    return rig, pose


def run_demo(
    out_dir: Path,
    options: DemoOptions = DemoOptions(),
    on_step: Callable[[Step], None] | None = None,
) -> DemoResult:
    """Ingest, unwrap, inspect, seams, cluster, cage, validate, render and export on the bundled
    fixture into ``out_dir``; ``on_step`` hears of each step as it ends."""
    out_dir = Path(out_dir)
    check_writable(out_dir, options.force)
    out_dir.mkdir(parents=True, exist_ok=True)
    steps: list[Step] = []

    def step(stage: str, message: str) -> None:
        steps.append(Step(stage, message))
        if on_step:
            on_step(steps[-1])

    src = demo_fixture()
    asset = ingest.load(src)
    for w in asset.warnings:
        step("ingest", f"warning: {w}")
    asset_dir = out_dir / "asset"
    root = write_asset_dir(asset, asset_dir, __version__, force=True)
    step("ingest", f"{src.name} -> {root}")
    unwrapped = unwrap_asset(asset_dir, UnwrapOptions(resolution=512, padding=4, bake_field=True))
    for m in unwrapped.meshes:
        step(
            "unwrap",
            f"{m.mesh}: {m.charts} charts, L2 stretch {m.l2_stretch:.3f} -> {asset_dir / m.texture}",
        )
    step("unwrap", f"wrote {unwrapped.layer}")
    r = inspect_file(asset_dir)
    step(
        "inspect",
        f"{r.meshes_count} meshes, {r.triangles} triangles, {r.uv_charts} UV charts, "
        f"{r.seam_edges} seam edges, {len(r.textures)} textures",
    )
    _seams(asset_dir, out_dir, step)
    cl = cluster_asset(
        asset_dir,
        ClusterOptions(
            ("visibility", "orientation", "material"),
            (0.4, 0.2, 0.5),
            42,
            preview=out_dir / "clusters.png",
            force=True,
        ),  # fmt: skip
    )
    step(
        "cluster",
        f"{cl.clusters} clusters (visibility, orientation, material) in {cl.seconds:.2f} s -> {cl.layer}, {cl.preview}",
    )
    rig, pose = demo_rig(out_dir, ingest.load(asset_dir))
    bound = bind_asset(asset_dir, rig, BindOptions("mvc", {"right": {"coords": "gc", "h": 0.5}}))
    step(
        "cage",
        f"bound {', '.join(m.mesh for m in bound.meshes)} to cages left (MVC) and right (GC) -> {bound.layer}",
    )
    step("cage", f"posed the right cage -> {deform_asset(asset_dir, pose).layer}")
    v = validate_asset(asset_dir)
    step(
        "validate",
        "ok"
        if v.ok
        else "FAILED: " + "; ".join(f.line() for f in v.findings if f.severity == "error"),
    )
    rep = compare(
        asset_dir,
        out_dir / "render",
        RenderOptions(width=385, height=385, shadow_samples=48, ao_samples=48, force=True),
    )
    step(
        "render",
        f"reference vs I-Render ({rep.passes} passes, {rep.evaluated_fraction:.1%} evaluated): "
        f"speedup {rep.speedup}x, {rep.psnr_text}, mean FLIP {rep.mean_flip} -> {out_dir / 'render'}",
    )
    step("cage", f"influence map (b as displayColor) -> {influence_asset(asset_dir).layer}")
    composed = ingest.load(asset_dir)
    for name in ("scene.glb", "scene.usdz"):
        step("export", ", ".join(str(p) for p in export.save(composed, out_dir / name, FORCE)))
    return DemoResult(out_dir=out_dir, asset=asset_dir, steps=tuple(steps))


def _seams(asset_dir: Path, out_dir: Path, step) -> None:
    """The continuity maps, then per mesh the seam-aware bake and the cross-seam error of each filter."""
    built = build_asset(asset_dir)
    for m in built.maps:
        step(
            "seams",
            f"continuity map of {m.mesh}: {m.seam_edges} seam edges, {m.triangles} shared and "
            f"{m.nonshared_triangles} non-shared sewing triangles, {m.sidecar_bytes / 1e3:.0f} kB of sidecars "
            f"-> {built.layer}",
        )
    composed = ingest.load(asset_dir)
    for m in built.maps:
        mesh = next(x for x in composed.meshes if x.path == m.mesh)
        cmap = seams.ContinuityMap.load(asset_dir, m.mesh)
        out = out_dir / f"baked_{Path(m.texture).stem}.png"
        write_image(out, seams.bake_solved(cmap.texture, cmap.pairs, cmap.travelers(), cmap.wrap))
        err = seams.measure_texture(
            cmap.texture, mesh.uv_sets["st"].corners(), cmap.pairs, cmap.wrap, cmap
        )
        step(
            "seams",
            "{} cross-seam RMS (0-255): plain bilinear {:.2f}, 2-px dilation {:.2f}, baked {:.2f}, "
            "continuity map {:.4f} -> {}".format(
                m.mesh.rsplit("/", 1)[-1], err["plain_bilinear"]["rms"], err["dilation_2px"]["rms"],
                err["baked"]["rms"], err["continuity_map"]["rms"], out,
            ),
        )  # fmt: skip
