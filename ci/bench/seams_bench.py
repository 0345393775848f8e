"""Benchmark: continuity maps (thesis chapter 3) on generated xatlas atlases and corpus assets.

Run: .venv/bin/python ci/bench/seams_bench.py [--corpus ../shared/corpus] [--quick]
Prints the machine, then for a ~5K-triangle atlas at 1024² and an ~80K-triangle atlas at 2048²
(bumpy spheres unwrapped by xatlas, a procedural field baked on them) and CesiumMan when the corpus is
present: build time and sidecar bytes, sampler throughput beside the native plain bilinear lookup
measured in the same run (their ratio), and the cross-seam RMS (0-255) of plain bilinear, 2-pixel
dilation, a Blender-style "adjacent faces" gutter fill (each gutter texel reflected across its nearest
seam edge into the neighbouring face), suture's solved bake and the continuity map, with the time of
each fill and the fraction of chart texels it changed. Then the sidecar bytes of one atlas built at
1024, 2048 and 4096 (O(n) in the texture side, the perimeter of the charts). seam-erasure
(zfergus/seam-erasure) is the other peer the issue names: its PyPI 1.0.5 does not build and its GitHub
head cannot be fetched here, so it is reported as unavailable.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))


def unwrap_charts(mesh, size: int, charts: int):
    """An xatlas atlas with about ``charts`` charts (max_chart_area bounds each chart's share)."""
    import xatlas
    from suture.pipeline.core.model import Indexed
    from suture.pipeline.core.topology import chart_ids
    from suture.pipeline.unwrap import unmirror

    t = mesh.points[mesh.triangles]
    area = float(np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum() / 2)
    atlas = xatlas.Atlas()
    atlas.add_mesh(mesh.points.astype(np.float32), mesh.triangles.astype(np.uint32))
    co = xatlas.ChartOptions()
    co.max_chart_area = area / charts
    po = xatlas.PackOptions()
    po.resolution, po.padding, po.bilinear = size, 4, True
    atlas.generate(co, po)
    vmap, idx, uvs = atlas[0]
    uv = unmirror(mesh, Indexed(uvs.astype(np.float64), idx.reshape(-1).astype(np.int32)))
    return uv, chart_ids(mesh, uv)[0]


def sphere_atlas(triangles: int, size: int, charts: int = 100):
    """A bumpy icosphere with an xatlas atlas of about ``charts`` charts and the procedural field
    baked at ``size``."""
    import trimesh
    from suture.pipeline.core.model import Mesh
    from suture.pipeline.unwrap import bake_field

    level = 0
    while 20 * 4**level < triangles:
        level += 1
    tm = trimesh.creation.icosphere(subdivisions=level)
    if len(tm.faces) > 1.5 * triangles:  # between two subdivision levels: drop to the nearer count
        tm = trimesh.creation.icosphere(subdivisions=level - 1)
    v = np.asarray(tm.vertices, float)
    v *= 1 + 0.15 * np.sin(5 * v[:, :1]) * np.cos(4 * v[:, 1:2])
    mesh = Mesh(name="sphere", points=v, triangles=np.asarray(tm.faces, np.int32))
    uv, n_charts = unwrap_charts(mesh, size, charts)
    mesh.uv_sets["st"] = uv
    lo, hi = v.min(0), v.max(0)
    tex = bake_field(mesh.points, mesh.triangles, uv, size, lo, hi).astype(np.float32) / 255
    return mesh, tex, n_charts


def adjacent_faces_fill(tex: np.ndarray, cmap, margin: int = 2) -> np.ndarray:
    """Blender-style "adjacent faces" margin: every gutter texel within ``margin`` of a seam takes
    the texture at its centre reflected across the nearest seam edge into the neighbouring face."""
    from scipy.spatial import cKDTree
    from suture.pipeline.render.scene import bilinear

    h, w = tex.shape[:2]
    pr = cmap.pairs
    px = np.array([w, h], float)
    segs = []
    for side, (a, b) in enumerate(((pr.a0, pr.b0), (pr.a1, pr.b1))):
        n = np.maximum(2, np.ceil(np.linalg.norm((b - a) * px, axis=1) * 4)).astype(int)
        e = np.repeat(np.arange(len(a)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n - 1, n)
        segs.append((a[e] + t[:, None] * (b[e] - a[e]), 2 * e + side))
    pts = np.concatenate([s[0] for s in segs])
    inst = np.concatenate([s[1] for s in segs])
    tree = cKDTree(pts * px)
    j, i = np.nonzero(~cmap.inside)
    centre = np.stack([(i + 0.5) / w, 1 - (j + 0.5) / h], 1)
    d, k = tree.query(centre * px, distance_upper_bound=margin + 0.5)
    ok = np.isfinite(d)
    out = tex.copy()
    which = inst[k[ok]]
    pair, side = which // 2, which % 2
    fwd, back = pr.matrices(True), pr.matrices(False)
    m = np.where((side == 0)[:, None, None], fwd[pair], back[pair])
    q = np.einsum("nij,nj->ni", m[:, :2, :2], centre[ok]) + m[:, :2, 2]
    out[j[ok], i[ok]] = bilinear(tex, q)
    return out


def report(name: str, mesh, tex: np.ndarray, charts: int) -> None:
    from suture import _native
    from suture.pipeline.render.scene import bilinear
    from suture.pipeline.seams.bake import bake_solved
    from suture.pipeline.seams.measure import dilate, discontinuity
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.sidecar import write_sidecars
    from suture.pipeline.seams.travelers import build as build_travelers

    h, w = tex.shape[:2]
    t0 = time.perf_counter()
    cmap = ContinuityMap(mesh, w, h)
    travelers = build_travelers(mesh, w, h)
    t_build = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        names = write_sidecars(Path(d), "b", cmap.table, travelers, {"resolution": [w, h]})
        size = sum((Path(d) / n).stat().st_size for n in names.values())
    uv = np.random.default_rng(0).uniform(0, 1, (2_000_000, 2))
    args = list(cmap._native_args)
    zero = np.zeros_like(args[1])  # no sewing cells: the native sampler is plain bilinear
    plain_args = [args[0], zero, *args[2:]]
    texc = np.ascontiguousarray(tex, np.float32)
    _native.sew_sample(texc, 0, 0, *plain_args, uv[:1000], False)
    t = time.perf_counter()
    _native.sew_sample(texc, 0, 0, *plain_args, uv, False)
    t_plain = time.perf_counter() - t
    t = time.perf_counter()
    cmap.sample(uv, texc)
    t_sew = time.perf_counter() - t
    print(f"{name}: {len(mesh.triangles)} triangles, {charts} charts, {len(cmap.pairs)} seam edges, {w}x{h}: "
          f"build {t_build:.2f} s, sidecars {size / 1e6:.2f} MB; sampler {len(uv) / t_sew / 1e6:.1f} M samples/s, "
          f"plain bilinear (native) {len(uv) / t_plain / 1e6:.1f} M/s: {t_sew / t_plain:.2f}x its cost")  # fmt: skip
    inside = cmap.inside
    fills = {}
    t = time.perf_counter()
    fills["dilation 2 px"] = (dilate(tex, inside, 2), time.perf_counter() - t)
    t = time.perf_counter()
    fills["adjacent faces (Blender-style)"] = (
        adjacent_faces_fill(tex, cmap),
        time.perf_counter() - t,
    )
    t = time.perf_counter()
    fills["suture seams bake"] = (bake_solved(tex, cmap.pairs, travelers), time.perf_counter() - t)
    rows = [
        ("plain bilinear", discontinuity(lambda q: bilinear(tex, q), cmap.pairs, w, h), 0.0, 0.0)
    ]
    for k, (img, secs) in fills.items():
        q8 = np.round(img * 255) / 255
        changed = float((np.abs(q8[inside] - tex[inside]).max(axis=1) > 0.5 / 255).mean())
        rows.append(
            (k, discontinuity(lambda q, im=q8: bilinear(im, q), cmap.pairs, w, h), secs, changed)
        )
    rows.append(
        (
            "continuity map",
            discontinuity(lambda q: cmap.sample(q, texc), cmap.pairs, w, h),
            t_build,
            0.0,
        )
    )
    for k, r, secs, changed in rows:
        print(f"    {k:32s} RMS {r['rms']:8.4f}  max {r['max']:6.1f}  edges > 1: {r['edges_above_1']:6.1%}  "
              f"{secs:6.2f} s  chart texels changed {changed:.1%}")  # fmt: skip
    print("    seam-erasure: not available here (PyPI 1.0.5 does not build; GitHub is unreachable)")


def growth(mesh) -> None:
    from suture.pipeline.seams.sidecar import write_sidecars
    from suture.pipeline.seams.table import build_table
    from suture.pipeline.seams.travelers import build as build_travelers

    out = []
    for size in (1024, 2048, 4096):
        t = time.perf_counter()
        table = build_table(mesh, size, size)
        trav = build_travelers(mesh, size, size)
        secs = time.perf_counter() - t
        with tempfile.TemporaryDirectory() as d:
            names = write_sidecars(Path(d), "b", table, trav, {"resolution": [size, size]})
            out.append((size, sum((Path(d) / n).stat().st_size for n in names.values()), secs))
    print("sidecar growth (same atlas): " + ", ".join(f"{s}²: {b / 1e6:.2f} MB in {t:.1f} s" for s, b, t in out)
          + f"; bytes per texel of side {out[0][1] / out[0][0]:.0f}, {out[1][1] / out[1][0]:.0f}, {out[2][1] / out[2][0]:.0f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--corpus", type=Path, default=HERE.parents[3] / "shared" / "corpus")
    ap.add_argument("--quick", action="store_true", help="only the small atlas")
    args = ap.parse_args()
    import suture.pipeline  # noqa: F401
    from ingest_bench import machine

    print(f"machine: {machine()}")
    small = sphere_atlas(5000, 1024)
    report("sphere ~5K", *small)
    if args.quick:
        return
    report("sphere ~80K", *sphere_atlas(80000, 2048))
    man = args.corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    if man.exists():
        from suture.pipeline import ingest
        from suture.pipeline.core.images import read_texture

        asset = ingest.load(man)
        m = asset.meshes[0]
        tex = read_texture(asset.textures[asset.materials[m.material].base_color.texture])[..., :3]
        from suture.pipeline.core.topology import chart_ids

        report("CesiumMan (corpus)", m, np.ascontiguousarray(tex), chart_ids(m, m.uv_sets["st"])[0])
    growth(small[0])


if __name__ == "__main__":
    main()
