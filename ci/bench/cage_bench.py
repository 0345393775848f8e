"""Benchmark: cage coordinates and *Cages bind/deform, at the scale of the thesis' Tables 1 and 2.

Run: .venv/bin/python ci/bench/cage_bench.py [--points 100000] [--quick]
Prints the machine, then
* one cage (98 vertices), 100K points: MVC and GC bind and deform; GC also by the paper's GCTriInt
  algorithm in the same run (the ratio is the closed form's gain);
* HC: suture's grid solve against libigl's igl.harmonic on a tetgen mesh of the same cage (when
  libigl is installed: pip install libigl), both timed and their linear precision measured on the
  same points (igl's interior tet nodes);
* Table 2 scale (Sintel): a 15-cage chain with 192 cage vertices around a 67K-triangle mesh, MVC and
  GC *Cages against single-cage MVC and GC on the union cage (the chain's outer surface, the same
  192 vertices), bind, deform and stored binding, with the ratios, at h = 0.6 and 0.2 (the thesis
  does not give Table 2's h);
* Table 1 scale (chinchilla): 9 cages, 117 cage vertices, 140K triangles, h = 1.0, 0.6, 0.2, beside
  the paper's memory for each h.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))


def timed(fn, repeat: int = 1, warmup: int = 0):
    for _ in range(
        warmup
    ):  # deform times are steady only after some calls (page and cache warm-up)
        fn()
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return out, best


def tube_mesh(n_theta: int, n_x: int, x1: float, radius: float = 0.4):
    """A wavy closed-ring tube along x (n_theta x n_x vertices, 2 n_theta (n_x - 1) triangles)."""
    th = 2 * np.pi * np.arange(n_theta) / n_theta
    x = np.linspace(0.02, x1 - 0.02, n_x)
    X, T = np.meshgrid(x, th, indexing="ij")
    r = radius * (1 + 0.15 * np.sin(3 * X) * np.cos(2 * T))
    pts = np.stack([X, r * np.cos(T), r * np.sin(T)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_x - 1), np.arange(n_theta), indexing="ij")
    a, b = i * n_theta + j, i * n_theta + (j + 1) % n_theta
    faces = np.concatenate(
        [np.stack([a, b, b + n_theta], -1), np.stack([a, b + n_theta, a + n_theta], -1)]
    )
    return pts, faces.reshape(-1, 3)


def binding_mb(bd) -> float:
    return bd.nbytes / 1e6


def bend(x: np.ndarray) -> np.ndarray:
    return x + np.c_[np.zeros(len(x)), 0.2 * np.sin(x[:, 0]), 0.1 * x[:, 0] * x[:, 1]]


def union_cage(rig):
    """The rig's outer surface as one cage: every face not shared by two leaf cages."""
    from suture.pipeline.cages.rig import _key

    faces = np.array([f for c in rig.cages for f in c.faces if _key(f) not in rig.shared])
    ids = np.unique(faces)
    return rig.vertices[ids], np.searchsorted(ids, faces)


def per_vertex(bd, pose, count: int = 24) -> tuple[float, float]:
    """The thesis' deform time: the mean time to update the mesh after moving one cage vertex
    (Deformed.move, which touches only the points that vertex reaches), and the largest difference
    from a full deform of the final pose."""
    from suture.pipeline.cages import Deformed

    rig = bd.rig
    live = Deformed(bd, pose)
    rng = np.random.default_rng(3)
    moves = []
    for _ in range(count):
        c = rig.cages[int(rng.integers(len(rig.cages)))]
        k = int(rng.integers(len(c.points)))
        moves.append((c.name, k, live.v[c.points[k]] + rng.normal(scale=0.05, size=3)))
    for name, k, _ in moves[:4]:  # warm-up
        live.move(name, k, live.v[rig.cages[rig.by_name[name]].points[k]])
    t = time.perf_counter()
    for name, k, target in moves:
        live.move(name, k, target)
    dt = (time.perf_counter() - t) / count
    final = {c.name: live.v[c.points] for c in rig.cages}
    return dt, float(np.abs(live.points - bd.deform(final)).max())


def stars(meshes, pts, coords, h=0.6, label=""):
    from suture.pipeline.cages.rig import Rig

    per = {n: {"h": h} for n, _, _ in meshes}
    rig = Rig.from_meshes(meshes, coords, per)
    bd, t_bind = timed(lambda: rig.bind(pts))
    pose = {c.name: bend(rig.vertices[c.points]) for c in rig.cages}
    _, t_def = timed(lambda: bd.deform(pose), repeat=30, warmup=20)
    return rig, bd, t_bind, t_def


def single(rig, pts, coords):
    from suture.pipeline.cages.rig import Rig

    uv, uf = union_cage(rig)
    one = Rig.from_meshes([("union", uv, uf)], coords)
    bd, t_bind = timed(lambda: one.bind(pts))
    pose = {"union": bend(one.vertices[one.cages[0].points])}
    _, t_def = timed(lambda: bd.deform(pose), repeat=30, warmup=20)
    return one, bd, t_bind, t_def


def single_cage(args) -> None:
    import trimesh
    from suture.pipeline.cages import gc_deform, green, mean_value
    from suture.pipeline.cages.coords import green_gctriint

    cage = trimesh.creation.uv_sphere(radius=1.0, count=[8, 8])
    v, f = np.asarray(cage.vertices, float), np.asarray(cage.faces, np.int32)
    rng = np.random.default_rng(0)
    p = rng.normal(size=(args.points, 3))
    p *= (0.8 * rng.uniform(0, 1, (len(p), 1)) ** (1 / 3)) / np.linalg.norm(
        p, axis=1, keepdims=True
    )
    w, t_mvc = timed(lambda: mean_value(v, f, p))
    posed = v * [1.2, 0.9, 1.0] + [0.1, 0.0, 0.0]
    _, d_mvc = timed(lambda: w @ posed, repeat=3)
    (phi, psi), t_gc = timed(lambda: green(v, f, p))
    _, d_gc = timed(lambda: gc_deform(phi, psi, v, f, posed), repeat=3)
    n_ref = len(p) if not args.quick else len(p) // 10
    _, t_ref = timed(lambda: green_gctriint(v, f, p[:n_ref]))
    t_ref *= len(p) / n_ref
    print(f"single cage, {len(v)} vertices, {len(f)} faces, {len(p)} points: MVC bind {t_mvc:.2f} s (target 2 s; "
          f"vectorized numpy 12.4 s here), deform {d_mvc * 1e3:.1f} ms; GC bind {t_gc:.2f} s (target 6 s; numpy 42 s), "
          f"deform {d_gc * 1e3:.1f} ms; GC by GCTriInt {t_ref:.2f} s in the same run: closed form {t_ref / t_gc:.1f}x faster")  # fmt: skip


def hc_vs_igl() -> None:
    import trimesh
    from suture.pipeline.cages import harmonic

    cage = trimesh.creation.uv_sphere(radius=1.0, count=[8, 8])
    v, f = np.asarray(cage.vertices, float), np.asarray(cage.faces, np.int64)
    try:
        import igl
        import igl.copyleft.tetgen as tetgen
    except ImportError:
        print("HC peer: libigl not installed (pip install libigl); suture's HC alone:")
        igl = None
    if igl is not None:
        vol = float(cage.volume)
        (tv, tt, *_), t_tet = timed(
            lambda: tetgen.tetrahedralize(v, f, flags=f"pq1.414Ya{vol / 29000 / 6:.6g}Q")
        )
        b = np.arange(len(v))
        W, t_igl = timed(lambda: igl.harmonic(tv, tt, b, np.eye(len(v)), 1))
        interior = np.arange(len(v), len(tv))
        err_igl = np.abs(W[interior] @ v - tv[interior]).max()
        probe = tv[interior]
        print(f"igl.harmonic: {len(tv)} tet nodes, tetgen {t_tet:.2f} s + solve {t_igl:.2f} s = {t_tet + t_igl:.2f} s, "
              f"linear precision (max |sum w v - x| at interior nodes) {err_igl:.2e}")  # fmt: skip
    else:
        rng = np.random.default_rng(1)
        probe = rng.normal(size=(20000, 3))
        probe *= (0.95 * rng.uniform(0, 1, (len(probe), 1)) ** (1 / 3)) / np.linalg.norm(
            probe, axis=1, keepdims=True
        )
        t_tet = t_igl = None
    for res in (16, 24, 32):
        hc, t = timed(lambda res=res: harmonic(v, f, resolution=res))
        err = np.abs(hc.lookup(probe) @ v - probe).max()
        ratio = (
            f" (igl.harmonic takes {(t_tet + t_igl) / t:.0f}x as long)" if t_igl is not None else ""
        )
        print(f"suture HC grid {res}^3 ({int(hc.inside.sum())} valued nodes): bind {t:.2f} s{ratio}, "
              f"linear precision on the same points {err:.2e}")  # fmt: skip


def table2() -> None:
    """The thesis does not give Table 2's h; its Table 1 shows memory nearly proportional to h, so the
    Table 2 scale is measured at the default h = 0.6 and at Table 1's lowest, 0.2."""
    from suture.pipeline.cages.shapes import tube_chain

    meshes = tube_chain(15, sides=12)
    pts, faces = tube_mesh(96, 351, 15.0)
    for coords in ("mvc", "gc"):
        paper = {"mvc": (13.54, 52.52, 3, 10, 0.20), "gc": (34.94, 155.41, 10, 20, 0.06)}[coords]
        one = ub = None
        for h in (0.6, 0.2):
            rig, bd, t_bind, t_def = stars(meshes, pts, coords, h)
            if one is None:
                one, ub, u_bind, u_def = single(rig, pts, coords)
                m_one, err_one = per_vertex(ub, {"union": bend(one.vertices[one.cages[0].points])})
            pose = {c.name: bend(rig.vertices[c.points]) for c in rig.cages}
            m_star, err_star = per_vertex(bd, pose)
            blend = float((bd.b < 1).mean())
            print(f"Table 2 scale, {coords.upper()}, h = {h}, moving one cage vertex (the thesis' deform time): *Cages {m_star * 1e3:.3f} ms, "
                  f"single cage {m_one * 1e3:.3f} ms, ratio {m_star / m_one:.2f}x (target <= 0.25x; paper {paper[4]}x); "
                  f"largest difference from a full deform {max(err_star, err_one):.1e}")  # fmt: skip
            print(f"Table 2 scale, {coords.upper()}, h = {h}: {len(rig.cages)} cages, {len(rig.vertices)} cage vertices, {len(faces)} triangles "
                  f"({len(pts)} points, {blend:.0%} with b < 1): *Cages bind {t_bind:.2f} s (target {paper[2]} s), deform {t_def * 1e3:.1f} ms "
                  f"(target {paper[3]} ms), stored {binding_mb(bd):.1f} MB (paper {paper[0]} MB, h not given); single cage "
                  f"({len(one.vertices)} vertices): bind {u_bind:.2f} s, deform {u_def * 1e3:.1f} ms, stored {binding_mb(ub):.1f} MB "
                  f"(paper {paper[1]} MB); *Cages/single: bind {t_bind / u_bind:.2f}x, deform {t_def / u_def:.2f}x "
                  f"(whole pose at once), memory {binding_mb(bd) / binding_mb(ub):.2f}x")  # fmt: skip


def table1() -> None:
    from suture.pipeline.cages.shapes import tube_chain

    meshes = tube_chain(9, sides=13, length=1.5)
    pts, faces = tube_mesh(140, 501, 13.5)
    for coords in ("mvc", "gc"):
        for h in (1.0, 0.6, 0.2):
            rig, bd, t_bind, t_def = stars(meshes, pts, coords, h)
            blend = float((bd.b < 1).mean())
            paper = {("mvc", 1.0): 45.45, ("mvc", 0.6): 29.75, ("mvc", 0.2): 14.05,
                     ("gc", 1.0): 131.27, ("gc", 0.6): 84.35, ("gc", 0.2): 37.43}[coords, h]  # fmt: skip
            print(f"Table 1 scale, {coords.upper()} *Cages h = {h}: {len(rig.cages)} cages, {len(rig.vertices)} cage vertices, "
                  f"{len(faces)} triangles: stored {binding_mb(bd):.1f} MB (paper's chinchilla {paper} MB), bind {t_bind:.2f} s, "
                  f"deform {t_def * 1e3:.1f} ms, points with b < 1: {blend:.0%}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument(
        "--quick", action="store_true", help="skip the Table 1 scale and time GCTriInt on 10%"
    )
    args = ap.parse_args()
    import suture.pipeline  # noqa: F401
    from ingest_bench import machine

    print(f"machine: {machine()}")
    single_cage(args)
    hc_vs_igl()
    table2()
    if not args.quick:
        table1()


if __name__ == "__main__":
    main()
