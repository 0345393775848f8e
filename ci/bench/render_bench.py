"""Benchmark: reference ray tracing vs I-Render, and the equal-time OIDN-denoised peer.

Run: .venv/bin/python ci/bench/render_bench.py [--size 1025] [--samples 64] [--corpus ../shared/corpus]
[--head SCAN.obj] (a scanned head for the fine-detail scenes; none is bundled or in the corpus)
(The OIDN peer needs `pip install pyoidn`; it is skipped when that is missing.)
For close, medium and far views of a textured corpus asset (CesiumMan) and a generated ~100K-triangle
mesh, each clustered first: reference seconds, I-Render seconds, speedup measured in the same run,
evaluated fraction, PSNR, mean FLIP and the worst 16x16 tile's mean FLIP, beside I-Render with the
thesis' criteria alone (no geometry check) in the same run; then the reference at the AO/shadow sample count that takes
about I-Render's time, denoised with OIDN (albedo and normal AOVs; at its fast and its high quality,
the fast one being the nearest OIDN gets to equal time), with its PSNR and FLIP. Also the
reference's rays per CPU-second with 1 and 2 threads against embreex's raw rate on the same rays.
First, a pass-control sweep on small scenes (a small sphere far and near, the demo fixture; 129-513
pixels, 4-64 samples) with the slowest I-Render time against the reference's.
Render phases are given in wall and CPU seconds (the process's, every thread: steadier on a shared
machine), the load average beside; the close view also without the coarser rate of the secondary terms
(irender.LIGHTING_PASSES 0), in the same run. --skip-sweep, --skip-detail and --views close,medium,far
run parts.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))


def prepare(src, out: Path, cluster: bool = True) -> Path:
    from click.testing import CliRunner
    from suture.cli.main import cli

    r = CliRunner()
    if isinstance(src, Path):
        assert r.invoke(cli, ["ingest", str(src), "-o", str(out)]).exit_code == 0
    else:
        from suture.pipeline.core.layers import write_asset_dir

        write_asset_dir(src, out, "bench")
    if not cluster:
        return out
    t = time.perf_counter()
    res = r.invoke(
        cli,
        [
            "cluster",
            str(out),
            "--channels",
            "visibility,orientation,material",
            "--thresholds",
            "0.4,0.2,0.5",
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    print(f"  clustered in {time.perf_counter() - t:.1f} s")
    return out


def raw_rate(asset: Path, opts) -> dict:
    """Rays per CPU-second: the reference end to end (1 and 2 threads; rays over the process CPU time
    of a render and its shading, the scene loaded and its BVH built before), and raw queries on the same rays, one thread, best of 3, in one run: embreex
    (one call per 65536-ray batch) against the native Embree scene (16-ray packets for the primary
    rays, 256-ray streams for the AO rays), the primary rays also sorted into 4x4 pixel tiles."""
    from suture import _native
    from suture.pipeline.core.raytrace import build_embree, intersect_rays, occluded_rays
    from suture.pipeline.render.stage import load_scene, make_evaluator, run

    out = {}
    loaded = load_scene(asset)
    run(asset, opts, loaded=loaded)  # the BVH, built once
    for threads in (1, 2):
        c = time.process_time()
        r = run(asset, replace(opts, threads=threads), loaded=loaded)
        out[f"reference {threads}"] = r.stats["rays"]["total"] / (time.process_time() - c)
    ev, scene, _ = make_evaluator(asset, replace(opts, threads=1))
    jj, ii = np.mgrid[0 : opts.height, 0 : opts.width]
    rec = ev.probe(ii.ravel(), jj.ravel())
    hit = np.nonzero(rec.hit)[0]
    k = opts.ao_samples
    pix = (jj.ravel()[hit] * 65536 + ii.ravel()[hit]).astype(np.uint32)
    orig = np.empty((len(hit) * k, 3), np.float32)
    dirs = np.empty_like(orig)
    _native.ao_rays(
        np.ascontiguousarray(rec.pos[hit] + rec.offset[hit], np.float64),
        np.ascontiguousarray(rec.normal[hit]),
        pix,
        k,
        orig,
        dirs,
        1,
    )
    far = np.full(len(orig), ev.ao_radius, np.float32)
    po, pd = (np.ascontiguousarray(a, np.float32) for a in opts_rays(ev, ii.ravel(), jj.ravel()))
    embreex = build_embree(scene.tri)
    x, y = ii.ravel(), jj.ravel()
    tiles = np.lexsort((x % 4, y % 4, x // 4, y // 4))
    to, td = np.ascontiguousarray(po[tiles]), np.ascontiguousarray(pd[tiles])

    def best(f) -> float:
        t = float("inf")
        for _ in range(3):
            c = time.process_time()
            f()
            t = min(t, time.process_time() - c)
        return t

    for name, es in (("embreex", embreex), ("native", ev.es)):
        out[f"{name} ao"] = len(orig) / best(
            lambda es=es: occluded_rays(es, orig, dirs, far, threads=1)
        )
        out[f"{name} primary"] = len(po) / best(lambda es=es: intersect_rays(es, po, pd, threads=1))
        # the same rays sorted into 4x4 pixel tiles (a packet of 16 is a tile, not 16 pixels of a row):
        # how much the packets' coherence is worth (the renderer casts them in rows)
        out[f"{name} primary tiles"] = len(po) / best(
            lambda es=es: intersect_rays(es, to, td, threads=1)
        )
    return out


def opts_rays(ev, x: np.ndarray, y: np.ndarray):
    """The primary rays (origins, directions) of pixels (x, y) of an evaluator's view."""
    return ev.s.camera.rays(x, y, ev.s.width, ev.s.height)


def oidn_peer(
    asset: Path, opts, budget: float, reference_image: np.ndarray, quality: str = "high"
) -> dict | None:
    try:
        import pyoidn
    except ImportError:
        return None
    from suture.pipeline.render.output import metrics
    from suture.pipeline.render.stage import aov_image, run

    samples = max(1, opts.ao_samples)
    while samples > 1:
        trial = run(asset, replace(opts, ao_samples=samples, shadow_samples=samples))
        if trial.stats["seconds"]["render"] <= budget:
            break
        samples //= 2
    r = run(asset, replace(opts, ao_samples=samples, shadow_samples=samples))
    t = time.perf_counter()
    albedo = aov_image("albedo", r.scene, r.evaluator, r.records, r.kinds)[..., :3]
    normal = (
        np.where(r.records.hit[:, None], r.records.normal, 0)
        .reshape(opts.height, opts.width, 3)
        .astype(np.float32)
    )
    # OIDN prefilters the AOVs (clean_aux=True, for these one-sample first-hit AOVs, was both slower
    # and worse: FLIP 0.0117 vs 0.0087 on CesiumMan close)
    den = pyoidn.denoise(
        np.ascontiguousarray(r.image[..., :3]), np.ascontiguousarray(albedo), normal, hdr=True,
        quality=quality,
    )  # fmt: skip
    t_den = time.perf_counter() - t
    img = r.image.copy()
    img[..., :3] = den
    m = metrics(reference_image, img)
    return {
        "samples": samples,
        "quality": quality,
        "seconds": r.stats["seconds"]["render"] + t_den,
        "psnr": m["psnr"],
        "mean_flip": m["mean_flip"],
    }


def whole_process(args: list, repeat: int = 3, exe: Path | None = None) -> tuple[float, float]:
    """(best wall seconds, best CPU seconds) of ``suture ARGS`` run as a fresh process: start-up,
    imports, load, BVH, render and image writing, what a user waits for. CPU seconds (user + system,
    from the child's rusage) are steadier than wall time on a shared machine."""
    exe = exe or Path(sys.executable).with_name("suture")
    # as an installed suture runs: its modules' bytecode cached (a shell that sets
    # PYTHONDONTWRITEBYTECODE would compile every module of the editable install on every start)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    wall = cpu = float("inf")
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = time.perf_counter()
        subprocess.run([str(exe), *map(str, args), "--force", "--quiet"], check=True, env=env)
        wall = min(wall, time.perf_counter() - t)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = min(cpu, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return wall, cpu


def end_to_end(work: Path, asset: Path, size: int, samples: int, baseline: Path | None) -> None:
    """Whole-process timings, cold processes, in one run: Python's start-up with the render command's
    imports; a 17x17 render and the close view (the speedup a user sees) in both modes, of the asset
    folder and of the asset exported as a GLB (a mesh file, read in memory without pxr: the issue's "glTF
    sample" as a user renders it), the two close views' images compared (``same_images``);
    three views in one process (one load, one BVH) against three processes; with ``baseline`` (the
    ``suture`` of another checkout's venv) the 17x17 renders and the close view by it too."""
    out = work / "e2e"
    out.mkdir(exist_ok=True)
    glb = out / f"{asset.name}.glb"
    subprocess.run([Path(sys.executable).with_name("suture"), "export", asset, "-o", glb, "-f", "-q"],
                   check=True)  # fmt: skip
    t = time.perf_counter()
    for _ in range(3):
        subprocess.run([sys.executable, "-c", "import suture.cli.render"], check=True)
    imports = (time.perf_counter() - t) / 3
    print(
        f"  whole process (best wall s / CPU s): Python with the render command's imports {imports:.2f} s"
    )
    tiny = ["render", asset, "--view", "iso", "--width", 17, "--height", 17, "--shadow-samples", 16,
            "--ao-samples", 16]  # fmt: skip
    close = ["render", asset, "--view", "iso", "--distance", 0.55, "--width", size, "--height", size,
             "--shadow-samples", samples, "--ao-samples", samples]  # fmt: skip
    tiny_glb = ["render", glb, *tiny[2:]]
    close_glb = ["render", glb, *close[2:]]
    runs = [("17x17", tiny, 5), ("17x17 GLB", tiny_glb, 5), (f"close {size}x{size}", close, 1),
            (f"close {size}x{size} GLB", close_glb, 1)]  # fmt: skip
    for label, args, repeat in runs:
        row = {}
        for who, exe in (("", None), ("baseline ", baseline)):
            if who and exe is None:
                continue
            for mode in ("reference", "irender"):
                png = out / f"{label.replace(' ', '_')}_{who.strip()}{mode}.png"
                row[who + mode] = whole_process([*args, "--mode", mode, "-o", png], repeat, exe)
        cells = ", ".join(f"{k} {w:.2f} / {c:.2f}" for k, (w, c) in row.items())
        ratio = row["reference"][0] / row["irender"][0]
        print(f"  {label}: {cells}; I-Render {ratio:.2f}x the reference (wall)")
        if "baseline irender" in row:
            print(f"    this checkout vs the baseline, I-Render: {row['baseline irender'][0] / row['irender'][0]:.2f}x (wall), "
                  f"{row['baseline irender'][1] / row['irender'][1]:.2f}x (CPU)")  # fmt: skip
    same_images(out, asset, glb, close, size)
    views = ["front", "iso", "orbit:120"]
    small = ["render", asset, "--width", 129, "--height", 129, "--mode", "irender"]
    one = whole_process(
        [*small, *sum((["--view", v] for v in views), []), "-o", out / "v_{view}.png"], 2
    )
    three = [whole_process([*small, "--view", v, "-o", out / f"p_{v}.png"], 2) for v in views]
    wall3, cpu3 = sum(w for w, _ in three), sum(c for _, c in three)
    print(f"  three 129x129 views: one process {one[0]:.2f} / {one[1]:.2f} s, three processes {wall3:.2f} / {cpu3:.2f} s "
          f"({wall3 / one[0]:.2f}x wall, {cpu3 / one[1]:.2f}x CPU)")  # fmt: skip


def same_images(out: Path, asset: Path, glb: Path, close: list, size: int) -> None:
    """Whether the exported GLB renders the folder's close view: its PNGs (written by the processes above)
    byte for byte in both modes, the clusters the render found (the GLB's cluster ids), else the FLIP
    between the two I-Render images."""
    from suture.pipeline.render.output import metrics
    from suture.pipeline.render.stage import RenderOptions, run

    label = f"close_{size}x{size}"
    cells = []
    for mode in ("reference", "irender"):
        a, b = (out / f"{label}{tag}_{mode}.png" for tag in ("", "_GLB"))
        cells.append(
            f"{mode} {'byte-identical' if a.read_bytes() == b.read_bytes() else 'different'}"
        )
    samples = int(close[close.index("--ao-samples") + 1])
    opts = RenderOptions(width=size, height=size, shadow_samples=samples, ao_samples=samples, view="iso",
                         distance=float(close[close.index("--distance") + 1]), mode="irender")  # fmt: skip
    folder, mesh = run(asset, opts), run(glb, opts)
    m = metrics(folder.image, mesh.image)
    print(f"  the GLB's close view against the folder's: PNGs {', '.join(cells)}; I-Render in process: clusters "
          f"{folder.stats['clusters']} / {mesh.stats['clusters']}, {folder.stats['passes']} / {mesh.stats['passes']} passes, "
          f"rays {folder.stats['rays']['total']} / {mesh.stats['rays']['total']}, images "
          f"{'equal' if np.array_equal(folder.image, mesh.image) else 'differ'} (mean FLIP {m['mean_flip']:.4f}, "
          f"worst tile {m['worst_tile_flip']:.4f})")  # fmt: skip


def pass_control_sweep(work: Path) -> None:
    """I-Render with --passes auto against the reference on small scenes where the reference is cheap:
    a small sphere (a cluster id per triangle) far and near, and the demo fixture, at 129-513 pixels and
    4-64 samples, measured end to end (cold processes, best of 4 at 129 pixels and 2 at 513; ratios of CPU seconds, steadier
    than wall time on a shared machine, with wall beside, and the reference's rays over I-Render's). Pass
    control must never be slower."""
    import trimesh
    from suture.pipeline.core.model import Asset, Mesh
    from suture.pipeline.render.stage import RenderOptions, run

    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    sphere = prepare(
        Asset(
            name="s",
            meshes=[Mesh("s", np.asarray(ico.vertices, float), np.asarray(ico.faces, np.int32))],
        ),
        work / "sphere",
        cluster=False,
    )
    demo = prepare(HERE.parents[2] / "fixtures" / "demo" / "scene.glb", work / "demo")
    worst = (0.0, "")
    for asset, label, view, dist in ((sphere, "sphere far", "front", 3.0), (sphere, "sphere near", "front", 0.3), (demo, "demo", "iso", 1.0)):  # fmt: skip
        cells = []
        for size in (129, 513):
            for samples in (4, 64):
                args = ["render", asset, "--view", view, "--distance", dist, "--width", size, "--height", size,
                        "--shadow-samples", samples, "--ao-samples", samples]  # fmt: skip
                png = work / "sweep.png"
                reps = (
                    4 if size < 513 else 2
                )  # short processes: more tries against a shared machine
                w_ref, c_ref = whole_process([*args, "-o", png], reps)
                w_ir, c_ir = whole_process([*args, "--mode", "irender", "-o", png], reps)
                o = dict(width=size, height=size, view=view, distance=dist, shadow_samples=samples, ao_samples=samples)  # fmt: skip
                ir = run(asset, RenderOptions(mode="irender", **o)).stats
                ref_rays = run(asset, RenderOptions(**o)).stats["rays"]["total"]
                passes, rays = ir["passes"], ref_rays / ir["rays"]["total"]
                # the rays, unlike the times, do not depend on the machine's load: with one pass I-Render
                # does the reference's work (and its rays) plus pass control's few probes
                cells.append(f"{size}/{samples}: {c_ref / c_ir:.2f}x CPU, {w_ref / w_ir:.2f}x wall, "
                             f"{rays:.2f}x rays ({passes})")  # fmt: skip
                worst = max(worst, (c_ir / c_ref, f"{label} {size}² {samples} samples"))
        print(f"  {label}: speedup (passes) at size/samples " + ", ".join(cells))
    print(
        f"  slowest I-Render against the reference, whole process: {worst[0]:.2f}x the reference's CPU time ({worst[1]})"
    )


def hair_like(strands: int = 600, seed: int = 7):
    """A head-sized sphere with thin curled strands (triangular prisms, 12 segments each) standing on
    it: detail finer than I-Render's coarse passes, inside clusters."""
    import trimesh
    from suture.pipeline.core.model import Asset, Mesh

    rng = np.random.default_rng(seed)
    head = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    pts, tris = [np.asarray(head.vertices)], [np.asarray(head.faces)]
    base = len(pts[0])
    roots = rng.normal(size=(strands, 3))
    roots /= np.linalg.norm(roots, axis=1, keepdims=True)
    roots = roots[roots[:, 1] > -0.2]  # a scalp, not a beard
    seg, width = 12, 0.012
    for r in roots:
        side = np.cross(r, [0.3, 1.0, 0.1])
        side /= np.linalg.norm(side)
        up = np.cross(r, side)
        t = np.linspace(0, 1, seg + 1)[:, None]
        curl = 0.08 * (np.sin(9 * t + rng.uniform(0, 6)) * side + np.cos(9 * t) * up)
        axis = r * (1.0 + 0.35 * t) + curl
        ring = np.stack(
            [axis + width * np.cos(a) * side + width * np.sin(a) * up for a in (0, 2.1, 4.2)], 1
        )
        pts.append(ring.reshape(-1, 3))
        k = np.arange(seg)[:, None] * 3 + base
        for a in range(3):
            b = (a + 1) % 3
            tris.append(np.c_[k + a, k + b, k + 3 + b])
            tris.append(np.c_[k + a, k + 3 + b, k + 3 + a])
        base += ring.size // 3
    mesh = Mesh("hair", np.concatenate(pts), np.concatenate(tris).astype(np.int32))
    return Asset(name="hair", meshes=[mesh])


def detail_scenes(work: Path, size: int, samples: int, head: Path | None = None) -> None:
    """Worst 16x16 tile and mean FLIP of I-Render (--passes auto) with the geometry check and with the
    thesis' criteria alone, on a hair-like mesh (clustered), the tests' relief (a crease and a crack
    in one cluster) and, given ``head``, a scanned head, close views."""
    import importlib.util

    from suture.pipeline.render.output import metrics
    from suture.pipeline.render.stage import RenderOptions, run

    spec = importlib.util.spec_from_file_location(
        "test_render", HERE.parents[2] / "tests" / "test_render.py"
    )
    tests = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tests)
    (work / "relief").mkdir(exist_ok=True)
    scenes = [("hair-like strands", prepare(hair_like(), work / "hair"), "front", 0.8),
              ("relief (crease, crack)", tests._relief_asset(work / "relief"), "front", 1.0)]  # fmt: skip
    if head is not None:  # a scanned head (any file ingest reads), clustered like the others
        scenes.append((f"scanned head {head.name}", prepare(head, work / "head"), "front", 0.8))
    for name, asset, view, dist in scenes:
        opts = RenderOptions(width=size, height=size, view=view, distance=dist, shadow_samples=samples, ao_samples=samples)  # fmt: skip
        ref = run(asset, opts)
        ir = run(asset, replace(opts, mode="irender"))
        with thesis_criteria_only():
            plain = run(asset, replace(opts, mode="irender"))
        row = []
        for label, r in (("with the geometry check", ir), ("thesis' criteria alone", plain)):
            m = metrics(ref.image, r.image)
            t = ref.stats["seconds"]["render"] / r.stats["seconds"]["render"]
            row.append(f"{label}: worst tile {m['worst_tile_flip']:.4f}, mean FLIP {m['mean_flip']:.4f}, "
                       f"{r.stats['passes']} passes, evaluated {r.stats['evaluated_fraction']:.1%}, {t:.2f}x")  # fmt: skip
        print(f"  {name} ({len(ref.scene.tri)} triangles): " + "; ".join(row))


@contextmanager
def lighting_at_full_rate():
    """I-Render with every evaluated sample's AO and shadows cast (no secondary terms at a coarser rate):
    the renderer before LIGHTING_PASSES."""
    from suture.pipeline.render import irender

    saved = irender.LIGHTING_PASSES
    irender.LIGHTING_PASSES = 0
    try:
        yield
    finally:
        irender.LIGHTING_PASSES = saved


@contextmanager
def thesis_criteria_only():
    """I-Render as the thesis states it (cluster ids and lit masks), without the geometry check and
    the interpolated samples' own primary rays."""
    from suture.pipeline.render import irender

    names = ("CREASE_DEGREES", "SLOPE_DEGREES", "UV_TEXELS", "FIRST_HIT_CHECK", "LIGHTING_CONTRAST")
    saved = [getattr(irender, k) for k in names]
    # every normal, chord, UV and lighting difference passes, and interpolated samples cast no primary ray
    # of their own
    for k, v in zip(names, (180.0, 90.0, 1e30, False, -1.0), strict=True):
        setattr(irender, k, v)
    try:
        yield
    finally:
        for k, v in zip(names, saved, strict=True):
            setattr(irender, k, v)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1025)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--corpus", default=str(HERE.parents[2].parent / "shared" / "corpus"))
    ap.add_argument(
        "--baseline", type=Path, help="another checkout's suture (e.g. main/.venv/bin/suture)"
    )
    ap.add_argument("--skip-sweep", action="store_true", help="leave out the pass-control sweep")
    ap.add_argument("--skip-detail", action="store_true", help="leave out the fine-detail scenes")
    ap.add_argument(
        "--views", default="close,medium,far", help="the views timed per subject (close,medium,far)"
    )
    ap.add_argument(
        "--head", type=Path, help="a scanned head mesh for the fine-detail scenes (none is bundled)"
    )
    args = ap.parse_args()
    import suture.pipeline  # noqa: F401
    from cluster_bench import torus
    from ingest_bench import machine
    from suture.pipeline.render.output import metrics
    from suture.pipeline.render.stage import RenderOptions, run

    print(
        f"machine: {machine()}; {args.size}x{args.size}, {args.samples} AO + {args.samples} shadow samples; "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    work = Path(tempfile.mkdtemp(prefix="suture-render-bench-"))
    if not args.skip_sweep:
        print(
            "pass control on small scenes, whole processes (reference / I-Render, passes chosen):"
        )
        pass_control_sweep(work)
    if not args.skip_detail:
        print("fine geometric detail inside clusters (render phase):")
        detail_scenes(work, args.size, args.samples, args.head)
    subjects = []
    cesium = Path(args.corpus) / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    if cesium.is_file():
        subjects.append(("CesiumMan (corpus, textured)", cesium))
    subjects.append(("torus ~100K (generated)", torus(100_000)))
    for name, src in subjects:
        print(f"{name}:")
        asset = prepare(src, work / name.split()[0])
        end_to_end(work, asset, args.size, args.samples, args.baseline)
        base = RenderOptions(
            width=args.size,
            height=args.size,
            shadow_samples=args.samples,
            ao_samples=args.samples,
            view="iso",
        )
        views = [
            v
            for v in (("close", 0.55), ("medium", 1.0), ("far", 4.0))
            if v[0] in args.views.split(",")
        ]
        for label, dist in views:
            opts = replace(base, distance=dist)
            ref = run(asset, opts)
            ir = run(asset, replace(opts, mode="irender"))
            m = metrics(ref.image, ir.image)
            with thesis_criteria_only():
                plain = run(asset, replace(opts, mode="irender"))
            m_plain = metrics(ref.image, plain.image)
            t_plain = plain.stats["seconds"]["render"]
            t_ref, t_ir = ref.stats["seconds"]["render"], ir.stats["seconds"]["render"]
            s_ref, s_ir = ref.stats["seconds"]["shade"], ir.stats["seconds"]["shade"]
            c_ref, c_ir = ref.stats["cpu_seconds"]["render"], ir.stats["cpu_seconds"]["render"]
            # best of interleaved runs (5 for short renders, 3 otherwise), so timer noise and the first
            # run's warm-up do not decide
            for _ in range(4 if t_ref < 2.0 else 2):
                st = run(asset, opts).stats
                sec = st["seconds"]
                t_ref, s_ref = min(t_ref, sec["render"]), min(s_ref, sec["shade"])
                c_ref = min(c_ref, st["cpu_seconds"]["render"])
                st = run(asset, replace(opts, mode="irender")).stats
                sec = st["seconds"]
                t_ir, s_ir = min(t_ir, sec["render"]), min(s_ir, sec["shade"])
                c_ir = min(c_ir, st["cpu_seconds"]["render"])
                with thesis_criteria_only():
                    t_plain = min(
                        t_plain,
                        run(asset, replace(opts, mode="irender")).stats["seconds"]["render"],
                    )
            # render: tracing and interpolation; shading (texture and Lambert per final pixel) is the
            # same work in both modes and is printed apart, with the speedup it leaves
            print(f"  {label:6s}: reference {t_ref:.3f} s, I-Render {t_ir:.3f} s ({ir.stats['passes']} passes), speedup {t_ref / t_ir:.2f}x, "
                  f"evaluated {ir.stats['evaluated_fraction']:.1%}, PSNR {m['psnr']:.2f} dB, mean FLIP {m['mean_flip']:.4f}, worst tile {m['worst_tile_flip']:.4f}; "
                  f"shading {s_ref:.3f} / {s_ir:.3f} s, with it {(t_ref + s_ref) / (t_ir + s_ir):.2f}x; "
                  f"CPU s {c_ref:.3f} / {c_ir:.3f}, {c_ref / c_ir:.2f}x")  # fmt: skip
            print(f"          thesis' criteria alone (no geometry check): {t_plain:.3f} s ({plain.stats['passes']} passes), speedup {t_ref / t_plain:.2f}x, "
                  f"evaluated {plain.stats['evaluated_fraction']:.1%}, mean FLIP {m_plain['mean_flip']:.4f}, worst tile {m_plain['worst_tile_flip']:.4f}")  # fmt: skip
            if label == "close":  # the same run without the coarser rate of the secondary terms
                with lighting_at_full_rate():
                    full = [run(asset, replace(opts, mode="irender")) for _ in range(3)]
                t_full = min(r.stats["seconds"]["render"] for r in full)
                c_full = min(r.stats["cpu_seconds"]["render"] for r in full)
                m_full = metrics(ref.image, full[0].image)
                rays_ref, rays_ir, rays_full = (
                    r.stats["rays"]["total"] for r in (ref, ir, full[0])
                )
                print(f"          AO and shadows at the first hit's rate (every evaluated sample cast): {t_full:.3f} s, speedup {t_ref / t_full:.2f}x, CPU {c_full:.3f} s, {c_ref / c_full:.2f}x, "
                      f"rays {rays_full / 1e6:.2f}M against {rays_ir / 1e6:.2f}M (the reference's {rays_ref / 1e6:.2f}M: {rays_ref / rays_full:.2f}x and {rays_ref / rays_ir:.2f}x), "
                      f"mean FLIP {m_full['mean_flip']:.4f}, worst tile {m_full['worst_tile_flip']:.4f}")  # fmt: skip
            peers = [oidn_peer(asset, opts, t_ir, ref.image, q) for q in ("fast", "high")] if label == "close" else []  # fmt: skip
            for peer in filter(None, peers):
                print(
                    f"          equal-time peer: reference at {peer['samples']} samples + OIDN ({peer['quality']} quality), {peer['seconds']:.2f} s, PSNR {peer['psnr']:.2f} dB, mean FLIP {peer['mean_flip']:.4f}"
                )
            if label == "close" and not any(peers):
                print("          equal-time OIDN peer skipped: pyoidn is not installed")
        rate = raw_rate(asset, replace(base, width=min(args.size, 513), height=min(args.size, 513)))
        m = {k: v / 1e6 for k, v in rate.items()}
        print(f"  load average {os.getloadavg()[0]:.1f}")
        print(f"  rays per CPU-second (M): reference end to end {m['reference 1']:.2f} (1 thread), {m['reference 2']:.2f} (2 threads); "
              f"raw, same rays, one run: AO embreex {m['embreex ao']:.2f}, native streams {m['native ao']:.2f} ({rate['native ao'] / rate['embreex ao']:.2f}x); "
              f"primary embreex {m['embreex primary']:.2f}, native packets {m['native primary']:.2f} ({rate['native primary'] / rate['embreex primary']:.2f}x; "
              f"sorted into 4x4 tiles: embreex {m['embreex primary tiles']:.2f}, native {m['native primary tiles']:.2f}, {rate['native primary tiles'] / rate['embreex primary tiles']:.2f}x); "
              f"reference end to end / embreex raw AO {rate['reference 1'] / rate['embreex ao']:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
