"""The render stage on an asset: validation images, reference or I-Render, AOVs, stats and comparisons."""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from suture.pipeline.core.errors import InputError, OptionError, OutputExists, UsageError
from suture.pipeline.core.gcpause import gc_paused
from suture.pipeline.core.heap import keep_freed_memory
from suture.pipeline.core.model import Asset
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.results import INTERNAL, Result
from suture.pipeline.core.transforms import from_y_up
from suture.pipeline.render.camera import Camera, check_view, framed, from_usd
from suture.pipeline.render.irender import MAX_PASSES, render_irender, render_reference
from suture.pipeline.render.output import MASK_COLORS, heat, metrics, write
from suture.pipeline.render.scene import RenderScene
from suture.pipeline.render.trace import Evaluator, Samples, Settings, shade

if TYPE_CHECKING:
    from pxr import Usd

AOVS = ("beauty", "clusters", "mask", "depth", "normal", "albedo")
MODES = ("reference", "irender")
COMPARE_FILES = (
    "reference.exr",
    "reference.png",
    "irender.exr",
    "irender.png",
    "error.png",
    "compare.json",
)


def _bad(option: str, problem: str) -> OptionError:
    return OptionError("RenderOptions", option, problem)


@dataclass(frozen=True)
class RenderOptions:
    width: int = 512
    height: int = 512
    mode: str = "reference"  # reference (every pixel ray traced) or irender
    passes: int | str = "auto"  # I-Render passes, 1..MAX_PASSES, or "auto" (pass control, 5.3.2)
    view: str | None = (
        None  # front/back/left/right/top/iso/orbit:DEG; None: the asset's camera, else iso
    )
    fov: float = 35.0  # vertical, degrees (framed views)
    distance: float = 1.0  # framed views: camera distance relative to the framing distance
    shadow_samples: int = 16
    ao_samples: int = 16
    ao_radius: float = 0.0  # 0: a quarter of the scene radius
    background: tuple[float, float, float, float] = (0.05, 0.05, 0.06, 1.0)  # linear RGBA, 0..1
    time: float | None = None  # USD time code (None: the first authored time sample, if any)
    threads: int = 2
    force_evaluate: bool = False  # I-Render evaluates every pixel (a test of its bookkeeping)
    aov: str = "beauty"
    force: bool = False  # replace existing outputs
    read: ReadOptions = ReadOptions()  # how the asset's layers and textures are read

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            if not 1 <= getattr(self, name) <= 16384:
                raise _bad(name, f"must be 1..16384, not {getattr(self, name)}")
        if self.mode not in MODES:
            raise _bad("mode", f"must be reference or irender, not '{self.mode}'")
        if self.passes != "auto" and (
            not isinstance(self.passes, int)
            or isinstance(self.passes, bool)
            or not 1 <= self.passes <= MAX_PASSES
        ):
            raise _bad("passes", f"must be 1..{MAX_PASSES} or auto, not '{self.passes}'")
        if self.view is not None:
            check_view(self.view, "RenderOptions")
        if not (math.isfinite(self.fov) and 0 < self.fov < 180):
            raise _bad("fov", f"must lie strictly between 0 and 180 degrees, not {self.fov}")
        if not (math.isfinite(self.distance) and self.distance > 0):
            raise _bad("distance", f"must be a positive number, not {self.distance}")
        for name in ("shadow_samples", "ao_samples"):
            if not 0 <= getattr(self, name) <= 4096:
                raise _bad(name, f"must be 0..4096, not {getattr(self, name)}")
        if not (math.isfinite(self.ao_radius) and self.ao_radius >= 0):
            raise _bad("ao_radius", f"must be 0 or more, not {self.ao_radius}")
        if len(self.background) != 4 or not all(
            math.isfinite(c) and 0 <= c <= 1 for c in self.background
        ):
            raise _bad(
                "background",
                f"takes r,g,b(,a) in linear 0..1, not {', '.join(map(str, self.background))}",
            )
        if self.time is not None and not math.isfinite(self.time):
            raise _bad("time", f"must be a finite time code, not {self.time}")
        if not 1 <= self.threads <= 256:
            raise _bad("threads", f"must be 1..256, not {self.threads}")
        if self.aov not in AOVS:
            raise _bad("aov", f"must be one of {', '.join(AOVS)}, not '{self.aov}'")


@dataclass(frozen=True)
class Render(Result):
    """One rendered image and what produced it; ``report()`` is its stats."""

    stats: dict = field(metadata=INTERNAL)
    image: np.ndarray = field(metadata=INTERNAL, compare=False)  # (H, W, 4) linear RGBA beauty
    records: Samples = field(metadata=INTERNAL, compare=False)  # the final I-Buffer
    kinds: np.ndarray = field(
        metadata=INTERNAL, compare=False
    )  # per pixel: 0 reused, 1 interpolated, 2 evaluated
    evaluator: Evaluator = field(metadata=INTERNAL, compare=False)
    scene: RenderScene = field(metadata=INTERNAL, compare=False)
    path: Path | None = field(default=None, metadata=INTERNAL, compare=False)  # the image written

    def report(self) -> dict:
        return self.stats

    def aov(self, name: str) -> np.ndarray:
        """(H, W, 4) image of an AOV of this render (the beauty is ``image``, shaded once: not again for
        writing it)."""
        if name == "beauty":
            return self.image
        return aov_image(name, self.scene, self.evaluator, self.records, self.kinds)


@dataclass(frozen=True)
class CompareResult(Result):
    psnr: float | None  # None when the images are identical
    mean_flip: float
    worst_tile_flip: float  # the largest mean FLIP of a 16 x 16 tile
    reference_seconds: float
    irender_seconds: float
    speedup: float
    passes: int
    evaluated_fraction: float
    rays: dict
    irender: dict  # I-Render's stats

    @property
    def psnr_text(self) -> str:
        """The PSNR as a report line shows it ("identical" when the images are)."""
        return "identical images" if self.psnr is None else f"PSNR {self.psnr} dB"


def load(
    asset_path: Path, time_code: float | None, read: ReadOptions = ReadOptions()
) -> tuple[Asset, Usd.Stage | None, Usd.TimeCode | None]:
    """The composed asset at a time code (deform layers and time samples included) and its stage."""
    p = Path(asset_path)
    if not (p.is_dir() or p.suffix.lower().startswith(".usd")):  # .usda, .usdc, .usd, .usdz
        if time_code is not None:
            raise _bad("time", "needs a USD asset")
        from suture.pipeline import ingest  # deferred: the mesh readers, only for a non-USD input

        return ingest.load(p, read), None, None
    return _load_usd(p, time_code, read)


def _load_usd(
    p: Path, time_code: float | None, read: ReadOptions
) -> tuple[Asset, Usd.Stage, Usd.TimeCode]:
    # deferred: pxr and suture's USD readers, imported only for a USD input (a mesh file renders
    # without them); with the collector off, as the command's own imports (cli.main): it would
    # otherwise walk pxr's new objects some 20 times over (10-20 ms)
    with gc_paused():
        from pxr import Usd, UsdGeom
        from suture.pipeline.core.layers import root_layer_path
        from suture.pipeline.core.usd_instances import mesh_prims
        from suture.pipeline.core.usd_read import open_stage, read_stage

    root = root_layer_path(p)
    warnings: list[str] = []
    stage = open_stage(root, None, read, warnings)
    t = Usd.TimeCode(time_code) if time_code is not None else Usd.TimeCode.Default()
    if time_code is None:
        # A deformed or animated asset renders its first authored time sample.
        samples = sorted(
            {
                s
                for prim, _ in mesh_prims(stage)
                for s in UsdGeom.Mesh(prim).GetPointsAttr().GetTimeSamples()
            }
        )
        if samples:
            t = Usd.TimeCode(samples[0])
    # one time is drawn: the clips' channels are not read
    asset = read_stage(stage, root, t, read, animations=False)
    asset.warnings[:0] = warnings
    return asset, stage, t


def light_of(stage, scene: RenderScene, up_axis: str = "Y") -> tuple[np.ndarray, float]:
    """A UsdLuxSphereLight of the asset, or the default key light above, right and in front."""
    if stage is not None:
        for prim in stage.Traverse():
            if prim.GetTypeName() == "SphereLight":
                from pxr import UsdGeom, UsdLux  # deferred: only an asset with a light needs them

                m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0))
                radius = UsdLux.SphereLight(prim).GetRadiusAttr().Get() or 0.5
                return m[3, :3].copy(), float(radius)
    lo, hi = scene.bounds
    d = from_y_up(np.array([0.5, 1.0, 0.8]) / np.linalg.norm([0.5, 1.0, 0.8]), up_axis)
    return (lo + hi) / 2 + d * scene.radius * 3.0, 0.2 * scene.radius


def stored_maps(stage, asset: Asset, allow_external: bool = False) -> dict:
    """{mesh prim path: seams.ContinuityMap} of the meshes whose continuity map the asset stores for
    st, the UV set the renderer shades through (a mirror-fix map serves st_bijective)."""
    out = {}
    mapped = [m for m in asset.meshes if _has_map(stage, m.path)]
    if not mapped:
        return out
    from suture.pipeline import seams  # deferred: the seams stage, for stored maps only

    for m in mapped:
        cmap = seams.ContinuityMap.stored(stage, m.path, "st", allow_external=allow_external)
        if cmap is not None:
            out[m.path] = cmap
    return out


def _has_map(stage, path: str) -> bool:
    prim = stage.GetPrimAtPath(path) if path.startswith("/") else None
    return bool(prim) and "SutureContinuityMapAPI" in prim.GetAppliedSchemas()


@dataclass
class Loaded:
    """What every view of one asset shares: the render scene (its BVH is built once, on first use), the
    light, and the stage the asset's camera comes from."""

    scene: RenderScene
    stage: Usd.Stage | None
    time: Usd.TimeCode | None
    light: tuple[np.ndarray, float]
    info: dict
    seconds: float  # what loading took
    up_axis: str = "Y"  # the stage's, which the named views and the default light stand up in


def load_scene(
    asset_path: Path, time_code: float | None = None, read: ReadOptions = ReadOptions()
) -> Loaded:
    """The asset read and turned into a render scene once, for any number of views; what its
    reading warned of is ``info["warnings"]`` (and the stats')."""
    t0 = time.perf_counter()
    asset, stage, t = load(asset_path, time_code, read)
    if not asset.meshes:  # points and lines only: the renderer traces triangles
        raise InputError(
            "no triangle meshes to render (points and lines are not drawn)", asset_path
        )
    maps = stored_maps(stage, asset, read.allow_external) if stage is not None else {}
    scene = RenderScene.from_asset(asset, maps)
    info = {
        "clusters": "asset"
        if scene.clusters_from_asset
        else "per-triangle (the asset has no cluster ids)",
        "textures": "continuity map"
        if any(k.continuity is not None for k in scene.looks)
        else "bilinear",
    }
    if asset.warnings:
        info["warnings"] = list(asset.warnings)
    light = light_of(stage, scene, asset.up_axis)
    return Loaded(scene, stage, t, light, info, time.perf_counter() - t0, asset.up_axis)


def make_evaluator(
    asset_path: Path, opts: RenderOptions, loaded: Loaded | None = None
) -> tuple[Evaluator, RenderScene, dict]:
    """An evaluator of ``opts``' view; ``loaded`` (from ``load_scene``) is reused when given."""
    loaded = loaded or load_scene(asset_path, opts.time, opts.read)
    scene = loaded.scene
    cam: Camera | None = None
    if opts.view is None and loaded.stage is not None:
        cam = from_usd(loaded.stage, loaded.time)
    if cam is None:
        cam = framed(
            opts.view or "iso",
            *scene.bounds,
            fov=opts.fov,
            distance=opts.distance,
            up_axis=loaded.up_axis,
        )
    light, radius = loaded.light
    settings = Settings(width=opts.width, height=opts.height, camera=cam, light=light, light_radius=radius,
                        shadow_samples=opts.shadow_samples, ao_samples=opts.ao_samples, ao_radius=opts.ao_radius,
                        background=opts.background, threads=opts.threads)  # fmt: skip
    return Evaluator(scene, settings), scene, loaded.info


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
        from suture.pipeline import cluster  # deferred: the clustering stage, only for its palette

        out[rec.hit, :3] = cluster.palette(rec.cluster[rec.hit])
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


def run(
    asset_path: Path, opts: RenderOptions, progress=None, loaded: Loaded | None = None
) -> Render:
    """Renders in ``opts.mode`` (nothing written); ``progress(i, n, label)`` hears of each pass;
    ``loaded`` (``load_scene``) shares one scene and its BVH between renders."""
    # the passes' and ray chunks' arrays of a few MB reuse freed heap memory instead of faulting in
    # fresh pages (CesiumMan's close I-Render at 1025²: 57K page faults -> 37K, a second view 32K -> 78)
    keep_freed_memory()
    t0, c0 = time.perf_counter(), time.process_time()
    ev, scene, info = make_evaluator(asset_path, opts, loaded)
    t1, c1 = time.perf_counter(), time.process_time()
    if opts.mode == "reference":
        if progress:
            progress(0, 1, "reference")
        rec, kinds, stats = render_reference(ev)
    else:
        rec, kinds, stats = render_irender(ev, opts.passes, opts.force_evaluate, progress)
    t2, c2 = time.perf_counter(), time.process_time()
    image = shade(scene, ev.s, rec).reshape(opts.height, opts.width, 4)
    t3, c3 = time.perf_counter(), time.process_time()
    stats = {"mode": opts.mode, **stats, "clusters": info["clusters"], "textures": info["textures"], "rays": {**ev.rays, "total": int(sum(ev.rays.values()))},
             "size": [opts.width, opts.height]}  # fmt: skip
    if "warnings" in info:
        stats["warnings"] = info["warnings"]
    stats["seconds"] = {
        **stats["seconds"],
        "load": round(t1 - t0, 4),
        "render": round(t2 - t1, 4),
        "shade": round(t3 - t2, 4),
        "total": round(t3 - t0, 4),
    }
    # the process's CPU time (every thread), steadier than wall time on a shared machine
    stats["cpu_seconds"] = {
        "render": round(c2 - c1, 4),
        "shade": round(c3 - c2, 4),
        "total": round(c3 - c0, 4),
    }
    evaluated = sum(c["evaluated"] for c in stats["per_pass"])
    stats["evaluated_fraction"] = round(evaluated / (opts.width * opts.height), 4)
    return Render(stats=stats, image=image, records=rec, kinds=kinds, evaluator=ev, scene=scene)


def settings_metadata(opts: RenderOptions, stats: dict) -> dict:
    return {"mode": opts.mode, "passes": stats["passes"], "width": opts.width, "height": opts.height, "view": opts.view or "asset/iso",
            "fov": opts.fov, "shadow_samples": opts.shadow_samples, "ao_samples": opts.ao_samples, "ao_radius": opts.ao_radius,
            "time": opts.time}  # fmt: skip


def view_name(view: str | None) -> str:
    """A view as it goes into file names (``{view}``): orbit:30 is orbit30, the asset's camera is camera."""
    return "camera" if view is None else view.replace(":", "")


def view_path(pattern: Path, view: str | None) -> Path:
    return Path(str(pattern).replace("{view}", view_name(view)))


def render_views(
    asset_path: Path,
    out: Path,
    opts: RenderOptions,
    views: tuple[str | None, ...],
    stats_path: Path | None = None,
    progress=None,
) -> list[Render]:
    """Renders ``opts.aov`` of every view to ``out`` with ``{view}`` replaced by the view's name (and the
    stats to ``stats_path`` likewise); the asset, its scene and BVH are loaded and built once."""
    views = tuple(dict.fromkeys(views)) or (opts.view,)
    for v in views:
        if v is not None:
            check_view(v, "RenderOptions")
    for p in (out, stats_path):
        if p is not None and len(views) > 1 and "{view}" not in str(p):
            raise UsageError(f"{len(views)} views need {{view}} in the output name", Path(p))
    targets = [(view_path(out, v), view_path(stats_path, v) if stats_path else None) for v in views]
    for pair in targets:
        for p in pair:
            if p is not None and p.exists() and not opts.force:
                raise OutputExists(p)
    loaded = load_scene(asset_path, opts.time, opts.read)
    renders = []
    for k, (v, (image_path, stats_file)) in enumerate(zip(views, targets, strict=True)):
        view_opts = replace(opts, view=v)
        label = _labelled(progress, view_name(v)) if len(views) > 1 else progress
        r = run(asset_path, view_opts, label, loaded)
        if len(views) > 1:
            r.stats["view"] = view_name(v)
        if k == 0:  # the first view reports the loading every view shares
            for key in ("load", "total"):
                r.stats["seconds"][key] = round(r.stats["seconds"][key] + loaded.seconds, 4)
        write(image_path, r.aov(opts.aov), settings_metadata(view_opts, r.stats) | {"aov": opts.aov},
              force=opts.force, linear_data=opts.aov != "beauty")  # fmt: skip
        if stats_file is not None:
            stats_file.write_text(json.dumps(r.stats, indent=2, sort_keys=True) + "\n")
        renders.append(replace(r, path=image_path))
    return renders


def render_to(
    asset_path: Path,
    out: Path,
    opts: RenderOptions = RenderOptions(),
    stats_path: Path | None = None,
    progress=None,
) -> Render:
    """Renders ``opts.aov`` to ``out`` (.exr linear with the settings as metadata, .png sRGB), and the
    stats as JSON to ``stats_path``."""
    return render_views(asset_path, out, opts, (opts.view,), stats_path, progress)[0]


def compare(
    asset_path: Path, out_dir: Path, opts: RenderOptions = RenderOptions(), progress=None
) -> CompareResult:
    """Reference and I-Render of the same view, the FLIP error map, the R/I/E mask and compare.json;
    ``progress(i, n, label)`` hears of each render's passes."""
    out_dir = Path(out_dir)
    existing = [out_dir / n for n in COMPARE_FILES if (out_dir / n).exists()]
    if existing and not opts.force:
        raise OutputExists(existing[0])
    loaded = load_scene(asset_path, opts.time, opts.read)  # one scene and BVH for both
    ref = run(asset_path, replace(opts, mode="reference"), _labelled(progress, "reference"), loaded)
    ir = run(asset_path, replace(opts, mode="irender"), _labelled(progress, "I-Render"), loaded)
    m = metrics(ref.image, ir.image)
    for name, r in (("reference", ref), ("irender", ir)):
        meta = settings_metadata(replace(opts, mode=r.stats["mode"]), r.stats)
        write(out_dir / f"{name}.exr", r.image, meta, force=True)
        write(out_dir / f"{name}.png", r.image, meta, force=True)
    write(out_dir / "error.png", heat(m["flip_map"]), {"aov": "flip"}, force=True, linear_data=True)
    write(out_dir / "mask.png", ir.aov("mask"), {"aov": "mask"}, force=True, linear_data=True)
    ref_s, ir_s = ref.stats["seconds"]["render"], ir.stats["seconds"]["render"]
    result = CompareResult(
        psnr=round(m["psnr"], 3) if np.isfinite(m["psnr"]) else None,
        mean_flip=round(m["mean_flip"], 5),
        worst_tile_flip=round(m["worst_tile_flip"], 5),
        reference_seconds=ref_s,
        irender_seconds=ir_s,
        speedup=round(ref_s / max(ir_s, 1e-9), 3),
        passes=ir.stats["passes"],
        evaluated_fraction=ir.stats["evaluated_fraction"],
        rays={"reference": ref.stats["rays"]["total"], "irender": ir.stats["rays"]["total"]},
        irender=ir.stats,
    )
    (out_dir / "compare.json").write_text(
        json.dumps(result.report(), indent=2, sort_keys=True) + "\n"
    )
    return result


def _labelled(progress, prefix: str):
    """``progress`` with ``prefix`` before each label."""
    if progress is None:
        return None
    return lambda i, n, label: progress(i, n, f"{prefix} {label}")
