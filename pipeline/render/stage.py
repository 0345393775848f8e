"""The render stage on an asset: validation images, reference or I-Render, AOVs, stats and comparisons."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import UsageError
from suture.pipeline.render.camera import Camera, framed, from_usd
from suture.pipeline.render.irender import render_irender, render_reference
from suture.pipeline.render.output import MASK_COLORS, heat, metrics, write
from suture.pipeline.render.scene import RenderScene
from suture.pipeline.render.trace import Evaluator, Samples, Settings, shade

AOVS = ("beauty", "clusters", "mask", "depth", "normal", "albedo")


@dataclass
class RenderOptions:
    width: int = 512
    height: int = 512
    mode: str = "reference"
    passes: str = "auto"
    view: str | None = None
    fov: float = 35.0
    distance: float = 1.0  # framed views: camera distance relative to the framing distance
    shadow_samples: int = 16
    ao_samples: int = 16
    ao_radius: float = 0.0
    background: tuple[float, float, float, float] = (0.05, 0.05, 0.06, 1.0)
    time: float | None = None
    threads: int = 2
    force_evaluate: bool = False


def load(asset_path: Path, time_code: float | None):
    """The composed asset at a time code (deform layers and time samples included) and its stage."""
    from pxr import Usd
    from suture.pipeline.core.layers import root_layer_path
    from suture.pipeline.core.usd_read import open_stage, read_stage

    p = Path(asset_path)
    if p.is_dir() or p.suffix.lower() in (".usda", ".usdc", ".usd", ".usdz"):
        root = root_layer_path(p)
        stage = open_stage(root)
        t = Usd.TimeCode(time_code) if time_code is not None else Usd.TimeCode.Default()
        if time_code is None:
            # A deformed or animated asset renders its first authored time sample.
            from pxr import UsdGeom

            samples = sorted(
                {
                    s
                    for prim in stage.Traverse()
                    if prim.IsA(UsdGeom.Mesh)
                    for s in UsdGeom.Mesh(prim).GetPointsAttr().GetTimeSamples()
                }
            )
            if samples:
                t = Usd.TimeCode(samples[0])
        return read_stage(stage, root, t), stage, t
    if time_code is not None:
        raise UsageError("--time needs a USD asset")
    from suture.pipeline import ingest

    return ingest.load(p), None, None


def light_of(stage, scene: RenderScene) -> tuple[np.ndarray, float]:
    """A UsdLuxSphereLight of the asset, or the default key light above, right and in front."""
    if stage is not None:
        from pxr import UsdGeom, UsdLux

        for prim in stage.Traverse():
            if prim.IsA(UsdLux.SphereLight):
                m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0))
                radius = UsdLux.SphereLight(prim).GetRadiusAttr().Get() or 0.5
                return m[3, :3].copy(), float(radius)
    lo, hi = scene.bounds
    d = np.array([0.5, 1.0, 0.8]) / np.linalg.norm([0.5, 1.0, 0.8])
    return (lo + hi) / 2 + d * scene.radius * 3.0, 0.2 * scene.radius


def stored_maps(stage, asset) -> dict:
    """{mesh prim path: seams.ContinuityMap} of the meshes whose continuity map the asset stores for
    st, the UV set the renderer shades through (a --mirror-fix map serves st_bijective)."""
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.sidecar import read_sidecars
    from suture.pipeline.seams.stage import stored_map

    out = {}
    for m in asset.meshes:
        info = stored_map(stage, m.path)
        if info is None or info["uv_set"] != "st":
            continue
        sewing, _, _ = read_sidecars(info["table"])
        out[m.path] = ContinuityMap(None, sewing.width, sewing.height, "st", table=sewing)
    return out


def make_evaluator(asset_path: Path, opts: RenderOptions) -> tuple[Evaluator, RenderScene, dict]:
    asset, stage, t = load(asset_path, opts.time)
    maps = stored_maps(stage, asset) if stage is not None else {}
    scene = RenderScene.from_asset(asset, maps)
    cam: Camera | None = None
    if opts.view is None and stage is not None:
        cam = from_usd(stage, t)
    if cam is None:
        cam = framed(opts.view or "iso", *scene.bounds, fov=opts.fov, distance=opts.distance)
    light, radius = light_of(stage, scene)
    settings = Settings(width=opts.width, height=opts.height, camera=cam, light=light, light_radius=radius,
                        shadow_samples=opts.shadow_samples, ao_samples=opts.ao_samples, ao_radius=opts.ao_radius,
                        background=opts.background, threads=opts.threads)  # fmt: skip
    info = {
        "clusters": "asset"
        if scene.clusters_from_asset
        else "per-triangle (the asset has no cluster ids)",
        "textures": "continuity map"
        if any(k.continuity is not None for k in scene.looks)
        else "bilinear",
    }
    return Evaluator(scene, settings), scene, info


def aov_image(
    name: str, scene: RenderScene, ev: Evaluator, rec: Samples, kinds: np.ndarray
) -> np.ndarray:
    s = ev.s
    h, w = s.height, s.width
    if name == "beauty":
        return shade(scene, s, rec).reshape(h, w, 4)
    out = np.zeros((h * w, 4), np.float32)
    out[:, 3] = 1.0
    if name == "clusters":
        from suture.pipeline.cluster.preview import palette

        out[rec.hit, :3] = palette(rec.cluster[rec.hit])
    elif name == "mask":
        for k, c in MASK_COLORS.items():
            out[kinds == k, :3] = c
    elif name == "depth":
        d = np.linalg.norm(rec.pos - s.camera.eye, axis=1)
        out[:, :3] = np.where(rec.hit, d, 0.0)[:, None]
    elif name == "normal":
        out[:, :3] = np.where(rec.hit[:, None], rec.normal * 0.5 + 0.5, 0.0)
    elif name == "albedo":
        for k in np.unique(rec.look[rec.hit]):
            sel = rec.hit & (rec.look == k)
            out[sel, :3] = scene.looks[int(k)].albedo(rec.uv[sel]) * rec.color[sel]
    return out.reshape(h, w, 4)


def run(asset_path: Path, opts: RenderOptions) -> dict:
    """Renders in ``opts.mode``; returns the records, kinds, image and stats."""
    if opts.mode not in ("reference", "irender"):
        raise UsageError(f"unknown mode '{opts.mode}' (reference or irender)")
    if opts.passes != "auto":
        try:
            p = int(opts.passes)
        except ValueError:
            raise UsageError(f"--passes takes a number or 'auto', not '{opts.passes}'") from None
        if not 1 <= p <= 8:
            raise UsageError("--passes must be 1..8 or auto")
    t0 = time.perf_counter()
    ev, scene, info = make_evaluator(asset_path, opts)
    t1 = time.perf_counter()
    if opts.mode == "reference":
        rec, kinds, stats = render_reference(ev)
    else:
        rec, kinds, stats = render_irender(
            ev, opts.passes if opts.passes == "auto" else int(opts.passes), opts.force_evaluate
        )
    t2 = time.perf_counter()
    image = shade(scene, ev.s, rec).reshape(opts.height, opts.width, 4)
    t3 = time.perf_counter()
    stats = {"mode": opts.mode, **stats, "clusters": info["clusters"], "textures": info["textures"], "rays": {**ev.rays, "total": int(sum(ev.rays.values()))},
             "size": [opts.width, opts.height]}  # fmt: skip
    stats["seconds"] = {
        **stats["seconds"],
        "load": round(t1 - t0, 4),
        "render": round(t2 - t1, 4),
        "shade": round(t3 - t2, 4),
        "total": round(t3 - t0, 4),
    }
    evaluated = sum(c["evaluated"] for c in stats["per_pass"])
    stats["evaluated_fraction"] = round(evaluated / (opts.width * opts.height), 4)
    return {"image": image, "rec": rec, "kinds": kinds, "stats": stats, "ev": ev, "scene": scene}


def settings_metadata(opts: RenderOptions, stats: dict) -> dict:
    return {"mode": opts.mode, "passes": stats["passes"], "width": opts.width, "height": opts.height, "view": opts.view or "asset/iso",
            "fov": opts.fov, "shadow_samples": opts.shadow_samples, "ao_samples": opts.ao_samples, "ao_radius": opts.ao_radius,
            "time": opts.time}  # fmt: skip


def render_to(
    asset_path: Path,
    out: Path,
    opts: RenderOptions,
    aov: str = "beauty",
    stats_path: Path | None = None,
    force: bool = False,
) -> dict:
    if aov not in AOVS:
        raise UsageError(f"unknown AOV '{aov}' ({', '.join(AOVS)})")
    for p in (out, stats_path):
        if p is not None and Path(p).exists() and not force:
            raise UsageError("already exists (use --force to replace it)", p)
    r = run(asset_path, opts)
    img = aov_image(aov, r["scene"], r["ev"], r["rec"], r["kinds"])
    write(
        out,
        img,
        settings_metadata(opts, r["stats"]) | {"aov": aov},
        force=force,
        linear_data=aov != "beauty",
    )
    if stats_path is not None:
        Path(stats_path).write_text(json.dumps(r["stats"], indent=2, sort_keys=True) + "\n")
    return r


def compare(asset_path: Path, out_dir: Path, opts: RenderOptions, force: bool = False) -> dict:
    """Reference and I-Render of the same view, the FLIP error map and compare.json."""
    from dataclasses import replace

    out_dir = Path(out_dir)
    names = [
        "reference.exr",
        "reference.png",
        "irender.exr",
        "irender.png",
        "error.png",
        "compare.json",
    ]
    if any((out_dir / n).exists() for n in names) and not force:
        raise UsageError(
            "already exists (use --force to replace it)",
            out_dir / next(n for n in names if (out_dir / n).exists()),
        )
    ref = run(asset_path, replace(opts, mode="reference"))
    ir = run(asset_path, replace(opts, mode="irender"))
    m = metrics(ref["image"], ir["image"])
    for name, r in (("reference", ref), ("irender", ir)):
        meta = settings_metadata(replace(opts, mode=r["stats"]["mode"]), r["stats"])
        write(out_dir / f"{name}.exr", r["image"], meta, force=True)
        write(out_dir / f"{name}.png", r["image"], meta, force=True)
    write(out_dir / "error.png", heat(m["flip_map"]), {"aov": "flip"}, force=True, linear_data=True)
    write(
        out_dir / "mask.png",
        aov_image("mask", ir["scene"], ir["ev"], ir["rec"], ir["kinds"]),
        {"aov": "mask"},
        force=True,
        linear_data=True,
    )
    report = {
        "psnr": round(m["psnr"], 3) if np.isfinite(m["psnr"]) else None,
        "mean_flip": round(m["mean_flip"], 5),
        "reference_seconds": ref["stats"]["seconds"]["render"],
        "irender_seconds": ir["stats"]["seconds"]["render"],
        "speedup": round(
            ref["stats"]["seconds"]["render"] / max(ir["stats"]["seconds"]["render"], 1e-9), 3
        ),
        "passes": ir["stats"]["passes"],
        "evaluated_fraction": ir["stats"]["evaluated_fraction"],
        "rays": {
            "reference": ref["stats"]["rays"]["total"],
            "irender": ir["stats"]["rays"]["total"],
        },
        "irender": ir["stats"],
    }
    (out_dir / "compare.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n")
    return report
