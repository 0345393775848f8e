"""Benchmark: continuity maps (thesis chapter 3) on generated xatlas atlases and corpus assets.

Run: .venv/bin/python ci/bench/seams_bench.py [--corpus ../shared/corpus] [--quick] [--production 4k]
Prints the machine, then for a ~5K-triangle atlas at 1024² and an ~80K-triangle atlas at 2048²
(bumpy spheres unwrapped by xatlas, a procedural field baked on them) and CesiumMan when the corpus is
present: build time and sidecar bytes, sampler throughput beside the native plain bilinear lookup
measured in the same run (their ratio), and the cross-seam RMS (0-255) of plain bilinear, 2-pixel
dilation, a Blender-style "adjacent faces" gutter fill (each gutter texel reflected across its nearest
seam edge into the neighbouring face), suture's solved bake and the continuity map, with the time of
each fill and the fraction of chart texels it changed. Then the sidecar bytes of one atlas built at
1024, 2048 and 4096 (O(n) in the texture side, the perimeter of the charts).

Production atlases (``--production``, both by default): a generated 4,740-chart atlas at 4096² and a
10,000-chart one at 8192² (``tests/atlases.py``), ``suture seams build``, ``measure`` and ``bake`` each
in its own process with its wall time and peak RSS, and as a ratio to a baseline process measured in
the same run that only loads the asset and decodes its texture (what every one of them must do).

seam-erasure (zfergus/seam-erasure), the other peer, when installed. Its PyPI 1.0.5 sdist builds only
without build isolation, with its imports present (GitHub, whose head is fixed, is unreachable here):

    .venv/bin/pip install tqdm recordclass pillow wheel cvxopt
    .venv/bin/pip install --no-build-isolation --no-deps seam-erasure==1.0.5

1.0.5 also uses two SciPy APIs that SciPy 1.14 removed, and the bench adapts both before importing it
(the GitHub head made the same changes): sparse matrices' ``.A`` becomes ``toarray()``, and
``cg(tol=...)`` becomes ``cg(rtol=...)``. It runs on textures up to ``--seam-erasure-max`` texels
(default 512²): above about 2M non-zeros it switches from its direct solver to conjugate gradients,
which had not converged after 10 minutes on the 1024² atlas here, so the ~5K atlas is also packed and
measured at 512² for it. With the production atlases it also runs on their layout (charts in proportion
to the texels, so each chart has as many texels as at 4096²) at 256², 512², ... 4096², each size in its
own process with ``--seam-erasure-limit`` seconds (300), up to the largest size it finishes, whose
``suture seams bake`` is measured in the same run; without it installed the bench says so.
"""

from __future__ import annotations

import argparse
import json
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
    from suture.pipeline.core.sampling import bilinear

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


def report(name: str, mesh, tex: np.ndarray, charts: int, max_texels: int = 1 << 18) -> None:
    from suture import _native
    from suture.pipeline.core.sampling import bilinear
    from suture.pipeline.seams.bake import bake_solved, bake_solved_edits
    from suture.pipeline.seams.measure import discontinuity
    from suture.pipeline.seams.sewing import ContinuityMap
    from suture.pipeline.seams.sidecar import write_sidecars
    from suture.pipeline.seams.texels import dilate
    from suture.pipeline.seams.travelers import build as build_travelers

    h, w = tex.shape[:2]
    t0 = time.perf_counter()
    cmap = ContinuityMap(mesh, w, h)
    travelers = build_travelers(mesh, w, h, pairs=cmap.pairs, inside=cmap.inside)  # as seams build
    t_build = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        names = write_sidecars(Path(d), "b", cmap.table, travelers, {"resolution": [w, h]})
        size = sum((Path(d) / n).stat().st_size for n in names.values())
    uv = np.random.default_rng(0).uniform(0, 1, (2_000_000, 2))
    # no sewing cells: the native sampler is plain bilinear
    plain = cmap._pack(cell_count=np.zeros_like(cmap.table.cell_count))
    texc = np.ascontiguousarray(tex, np.float32)
    _native.sew_sample(texc, 0, 0, plain, uv[:1000], False)
    t = time.perf_counter()
    _native.sew_sample(texc, 0, 0, plain, uv, False)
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
    t = time.perf_counter()
    edited = bake_solved_edits(tex, cmap.pairs, travelers, edit_charts=True)[0]
    fills["  --allow-chart-edits"] = (edited, time.perf_counter() - t)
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
    print("    " + seam_erasure_peer(mesh, tex, cmap.pairs, cmap.inside, max_texels))


SEAM_ERASURE = f"{'seam-erasure (zfergus, 1.0.5)':32s}"


def _import_seam_erasure():
    """seam-erasure's modules, adapted to SciPy 1.14+ (see the docstring), or the ImportError."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    for cls in (sp.coo_matrix, sp.csr_matrix, sp.csc_matrix, sp.lil_matrix, sp.dok_matrix):
        if not hasattr(cls, "A"):  # removed in SciPy 1.14; 1.0.5 still reads it
            cls.A = property(lambda self: self.toarray())
    if not getattr(spla.cg, "_tol_adapter", False):  # 1.0.5 passes tol=, SciPy 1.14 takes rtol=
        plain_cg = spla.cg

        def cg(a, b, x0=None, tol=None, **kw):
            if tol is not None:
                kw.setdefault("rtol", tol)
            return plain_cg(a, np.ravel(b), x0=x0, **kw)

        cg._tol_adapter = True
        spla.cg = cg
    try:
        from seam_erasure import obj_reader, seam_erasure
    except ImportError as e:
        return e
    return obj_reader, seam_erasure


def seam_erasure_peer(mesh, tex: np.ndarray, pairs, inside: np.ndarray, max_texels: int) -> str:
    """seam-erasure's erased texture, measured like the fills above; a line saying why when it cannot run."""
    from suture.pipeline.core.sampling import bilinear
    from suture.pipeline.seams.measure import discontinuity

    name = SEAM_ERASURE
    h, w = tex.shape[:2]
    if h * w > max_texels:
        return f"{name} skipped: {w}x{h} is over --seam-erasure-max {max_texels}"
    mods = _import_seam_erasure()
    if isinstance(mods, ImportError):
        return f"{name} not installed ({mods}; see this file's docstring)"
    obj_reader, seam_erasure = mods
    import logging

    logging.getLogger().setLevel(logging.ERROR)  # its progress and solver-choice lines
    uv = mesh.uv_sets["st"]
    idx = np.asarray(uv.indices).reshape(-1, 3)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "mesh.obj"
        with open(path, "w") as f:
            f.write("".join("v %.9g %.9g %.9g\n" % tuple(p) for p in mesh.points))
            f.write("".join("vt %.9g %.9g\n" % tuple(t) for t in uv.values))
            f.write("".join(f"f {a + 1}/{x + 1} {b + 1}/{y + 1} {c + 1}/{z + 1}\n"
                            for (a, b, c), (x, y, z) in zip(mesh.triangles, idx, strict=True)))  # fmt: skip
        m = obj_reader.quads_to_triangles(obj_reader.load_obj(str(path)))
    t = time.perf_counter()
    # its rows run from v = 0 up (y = v h - 0.5)
    out = seam_erasure.erase_seam(m, np.ascontiguousarray(tex[::-1], np.float64))
    secs = time.perf_counter() - t
    img = np.clip(np.asarray(out).reshape(h, w, -1)[::-1], 0.0, 1.0)
    q8 = np.round(img * 255) / 255
    changed = float((np.abs(q8[inside] - tex[inside]).max(axis=1) > 0.5 / 255).mean())
    r = discontinuity(lambda q: bilinear(q8, q), pairs, w, h)
    return (f"{name} RMS {r['rms']:8.4f}  max {r['max']:6.1f}  edges > 1: {r['edges_above_1']:6.1%}  "
            f"{secs:6.2f} s  chart texels changed {changed:.1%}")  # fmt: skip


def growth(mesh) -> None:
    from suture.pipeline.seams.sidecar import write_sidecars
    from suture.pipeline.seams.table import build_table
    from suture.pipeline.seams.travelers import build as build_travelers

    out = []
    for size in (1024, 2048, 4096):
        t = time.perf_counter()
        table = build_table(mesh, size, size)
        trav = build_travelers(mesh, size, size, pairs=table.pairs, inside=table.inside)
        secs = time.perf_counter() - t
        with tempfile.TemporaryDirectory() as d:
            names = write_sidecars(Path(d), "b", table, trav, {"resolution": [size, size]})
            out.append((size, sum((Path(d) / n).stat().st_size for n in names.values()), secs))
    print("sidecar growth (same atlas): " + ", ".join(f"{s}²: {b / 1e6:.2f} MB in {t:.1f} s" for s, b, t in out)
          + f"; bytes per texel of side {out[0][1] / out[0][0]:.0f}, {out[1][1] / out[1][0]:.0f}, {out[2][1] / out[2][0]:.0f}")  # fmt: skip


def _run_measured(
    args: list[str], stdout: Path | None = None
) -> tuple[float, float, int, float, float]:
    """(wall seconds, peak RSS in GB, exit status, CPU seconds (user + system), the 1-minute load
    average when it started) of one command in its own process (its standard output into
    ``stdout`` when given)."""
    import os
    import subprocess

    load = os.getloadavg()[0]
    t = time.perf_counter()
    out = open(stdout, "wb") if stdout is not None else subprocess.DEVNULL  # noqa: SIM115
    p = subprocess.Popen(args, stdout=out, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    secs = time.perf_counter() - t
    err = p.stderr.read().decode(errors="replace").strip() if p.stderr else ""
    p.stderr.close()
    if stdout is not None:
        out.close()
    code = os.waitstatus_to_exitcode(status)
    if code:
        print(f"    {' '.join(args[1:4])} failed ({code}): {err.splitlines()[-1] if err else ''}")
    cpu = usage.ru_utime + usage.ru_stime
    return secs, usage.ru_maxrss / 1e6, code, cpu, load  # ru_maxrss is in KB on Linux


def production(charts: int, size: int) -> None:
    """``seams build``, ``measure`` and ``bake`` on a generated production-size atlas (``tests.atlases``:
    square charts on a torus, each rotated and scaled into its own tile), each in its own process for
    its peak RSS, beside a baseline process that only loads the asset and decodes its texture."""
    sys.path.insert(0, str(HERE.parents[2]))
    from installed import byte_compile
    from suture.pipeline import export
    from suture.pipeline.ingest.stage import IngestOptions, ingest_file

    from tests.atlases import AtlasSpec, atlas_asset

    exe = Path(sys.executable)
    suture_cli = [str(exe.parent / "suture")]
    byte_compile()  # each command timed as an installed suture starts, not compiling its modules
    t = time.perf_counter()
    asset = atlas_asset(AtlasSpec(charts=charts, size=size))
    tris = len(asset.meshes[0].triangles)
    with tempfile.TemporaryDirectory() as d:
        glb, folder = Path(d) / "atlas.glb", Path(d) / "atlas"
        export.save(asset, glb)
        del asset
        ingest_file(glb, folder, IngestOptions())
        gen = time.perf_counter() - t
        base = [str(exe), "-c", "import sys, suture.pipeline; from suture.pipeline import ingest; "
                "from suture.pipeline.core.images import read_texture; "
                "a = ingest.load(sys.argv[1]); read_texture(a.textures[0])", str(folder)]  # fmt: skip
        b_s, b_gb, _, b_cpu, b_load = _run_measured(base)
        report = Path(d) / "measure.json"
        rows = [
            ("build", _run_measured([*suture_cli, "seams", "build", str(folder), "--quiet"])),
            ("measure", _run_measured([*suture_cli, "seams", "measure", str(folder), "--json"], report)),
            ("bake", _run_measured([*suture_cli, "seams", "bake", str(folder), "-o", str(Path(d) / "baked.png")])),
        ]  # fmt: skip
        measured = json.loads(report.read_text())["meshes"][0] if report.stat().st_size else None
    print(f"production atlas: {charts} charts, {tris} triangles, {size}x{size} (generated in {gen:.1f} s); "
          f"baseline (load the asset, decode the texture) {b_s:.2f} s, CPU {b_cpu:.2f} s, {b_gb:.2f} GB, "
          f"load average {b_load:.1f}")  # fmt: skip
    for name, (secs, gb, _, cpu, load) in rows:
        print(f"    seams {name:8s} {secs:7.2f} s ({secs / b_s:5.1f}x baseline)  CPU {cpu:7.2f} s  "
              f"peak RSS {gb:5.2f} GB  load average {load:4.1f}")  # fmt: skip
    if measured is not None:  # the cross-seam difference (0-255) seams measure reported
        print("    cross-seam " + ", ".join(
            f"{k} RMS {measured[k]['rms']:.4f} max {measured[k]['max']:.2f}"
            for k in ("plain_bilinear", "dilation_2px", "baked", "continuity_map")
        ))  # fmt: skip


def _run_limited(args: list[str], limit: float) -> tuple[float, float, int | None, float, str]:
    """(wall seconds, peak RSS in GB, exit status or None when killed at ``limit`` seconds, CPU
    seconds, standard output) of one command in its own process."""
    import os
    import subprocess

    t = time.perf_counter()
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    out = b""
    os.set_blocking(p.stdout.fileno(), False)
    while True:
        pid, status, usage = os.wait4(p.pid, os.WNOHANG)
        out += p.stdout.read() or b""
        if pid:
            break
        if time.perf_counter() - t > limit:
            p.kill()
            _, status, usage = os.wait4(p.pid, 0)
            status = None
            break
        time.sleep(0.2)
    out += p.stdout.read() or b""
    p.stdout.close()
    code = None if status is None else os.waitstatus_to_exitcode(status)
    return (time.perf_counter() - t, usage.ru_maxrss / 1e6, code, usage.ru_utime + usage.ru_stime,
            out.decode(errors="replace").strip())  # fmt: skip


def _grid_atlas(size: int):
    """The production atlases' layout at ``size`` (charts in proportion to the texels: each chart
    has as many texels as on the 4,740-chart 4096² atlas): (mesh, float texture, charts)."""
    sys.path.insert(0, str(HERE.parents[2]))
    from tests.atlases import AtlasSpec, grid_atlas

    charts = max(16, round(4740 * (size / 4096) ** 2))
    mesh, tex = grid_atlas(AtlasSpec(charts=charts, size=size))
    return mesh, tex.astype(np.float32) / 255, charts


def seam_erasure_child(size: int) -> None:
    """(In its own process, for its time and memory) seam-erasure on ``_grid_atlas(size)``: its line."""
    from suture.pipeline.seams.pairs import seam_pairs
    from suture.pipeline.seams.texels import coverage

    mesh, tex, _ = _grid_atlas(size)
    inside = coverage(mesh.uv_sets["st"].corners(), size, size)
    print(seam_erasure_peer(mesh, tex, seam_pairs(mesh), inside, size * size), flush=True)


def seam_erasure_largest(sizes: tuple[int, ...], limit: float) -> None:
    """seam-erasure at the largest size it finishes: ``_grid_atlas`` at each size in turn, in its own
    process with ``limit`` seconds, until one does not finish; then ``suture seams bake`` of the
    largest it finished, in the same run (its cross-seam RMS measured like seam-erasure's)."""
    import os

    from suture.pipeline import export
    from suture.pipeline.core.images import read_image
    from suture.pipeline.core.sampling import bilinear
    from suture.pipeline.ingest.stage import IngestOptions, ingest_file
    from suture.pipeline.seams.measure import discontinuity
    from suture.pipeline.seams.pairs import seam_pairs

    from tests.atlases import AtlasSpec, atlas_asset

    if isinstance(_import_seam_erasure(), ImportError):
        print(f"seam-erasure on the production layout: not installed ({_import_seam_erasure()}; "
              "see this file's docstring), so no row")  # fmt: skip
        return
    best = None
    print(f"seam-erasure on the production layout (charts in proportion to texels), {limit:.0f} s a size, "
          f"load average {os.getloadavg()[0]:.1f}:")  # fmt: skip
    for size in sizes:
        secs, gb, code, cpu, line = _run_limited(
            [sys.executable, str(HERE), "--seam-erasure-child", str(size)], limit
        )
        charts = max(16, round(4740 * (size / 4096) ** 2))
        if code != 0:
            why = f"not finished in {limit:.0f} s" if code is None else f"failed ({code})"
            print(f"    {size}² ({charts} charts): {why}, peak RSS {gb:.2f} GB; stopping")
            break
        print(f"    {size}² ({charts} charts): {secs:.1f} s wall, CPU {cpu:.1f} s, peak RSS {gb:.2f} GB: "
              f"{line.strip()}")  # fmt: skip
        best = size
    if best is None:
        return
    charts = max(16, round(4740 * (best / 4096) ** 2))
    exe = Path(sys.executable)
    with tempfile.TemporaryDirectory() as d:
        glb, folder, out = Path(d) / "atlas.glb", Path(d) / "atlas", Path(d) / "baked.png"
        asset = atlas_asset(AtlasSpec(charts=charts, size=best))
        mesh = asset.meshes[0]
        export.save(asset, glb)
        ingest_file(glb, folder, IngestOptions())
        secs, gb, code, cpu, _ = _run_measured(
            [str(exe.parent / "suture"), "seams", "bake", str(folder), "-o", str(out)]
        )
        if code:
            return
        baked = read_image(out)
        r = discontinuity(lambda q: bilinear(baked, q), seam_pairs(mesh), best, best)
    print(f"    largest finished {best}²; suture seams bake of it: {secs:.2f} s wall, CPU {cpu:.2f} s, "
          f"peak RSS {gb:.2f} GB, RMS {r['rms']:.4f} max {r['max']:.1f} (chart texels unchanged)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--corpus", type=Path, default=HERE.parents[3] / "shared" / "corpus")
    ap.add_argument("--quick", action="store_true", help="only the small atlas")
    ap.add_argument("--production", choices=["none", "4k", "all"], default="all",
                    help="the generated 4,740-chart 4096² (4k) and 10,000-chart 8192² atlases")  # fmt: skip
    ap.add_argument("--seam-erasure-max", type=int, default=1 << 18,
                    help="largest texture (texels) the seam-erasure peer runs on")  # fmt: skip
    ap.add_argument("--seam-erasure-limit", type=float, default=300.0,
                    help="seconds seam-erasure gets at each size of the production layout")  # fmt: skip
    ap.add_argument("--seam-erasure-child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.seam_erasure_child:
        import suture.pipeline  # noqa: F401

        seam_erasure_child(args.seam_erasure_child)
        return
    import suture.pipeline  # noqa: F401
    from ingest_bench import machine

    print(f"machine: {machine()}")
    small = sphere_atlas(5000, 1024)
    cap = args.seam_erasure_max
    report("sphere ~5K", *small, cap)
    report("sphere ~5K at 512² (seam-erasure's direct-solver size)", *sphere_atlas(5000, 512), cap)
    if args.quick:
        return
    if args.production != "none":
        production(4740, 4096)
    if args.production == "all":
        production(10000, 8192)
    if args.production != "none":
        seam_erasure_largest((256, 512, 1024, 2048, 4096), args.seam_erasure_limit)
    report("sphere ~80K", *sphere_atlas(80000, 2048), cap)
    man = args.corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    if man.exists():
        from suture.pipeline import ingest
        from suture.pipeline.core.images import read_texture

        asset = ingest.load(man)
        m = asset.meshes[0]
        tex = read_texture(asset.textures[asset.materials[m.material].base_color.texture])[..., :3]
        from suture.pipeline.core.topology import chart_ids

        charts = chart_ids(m, m.uv_sets["st"])[0]
        report("CesiumMan (corpus)", m, np.ascontiguousarray(tex), charts, cap)
    growth(small[0])


if __name__ == "__main__":
    main()
