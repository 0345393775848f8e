"""Benchmark: cage coordinates and *Cages bind/deform.

Run: .venv/bin/python ci/bench/cage_bench.py [--points 100000]
Prints the machine; single-cage MVC and GC bind of N points in a ~100-vertex cage and their deform
times; then a *Cages rig (a 5x3x1 grid of box cages, the scale of the thesis' Table 2 in cages) on a
generated ~67K-triangle mesh: bind and deform time and stored binding size for MVC and GC *Cages, with
single-cage MVC and GC on the union's bounding cage measured in the same run, and the ratios.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE.parents[2]))


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=100_000)
    args = ap.parse_args()
    import suture.pipeline  # noqa: F401
    import trimesh
    from ingest_bench import machine
    from suture.pipeline.cages import gc_deform, green, mean_value
    from suture.pipeline.cages.rig import Rig

    from tests.test_cages_rig import hexa

    print(f"machine: {machine()}")
    cage = trimesh.creation.uv_sphere(radius=1.0, count=[8, 8])
    v, f = np.asarray(cage.vertices, float), np.asarray(cage.faces, np.int32)
    rng = np.random.default_rng(0)
    p = rng.normal(size=(args.points, 3))
    p *= (0.8 * rng.uniform(0, 1, (len(p), 1)) ** (1 / 3)) / np.linalg.norm(
        p, axis=1, keepdims=True
    )
    w, t_mvc = timed(lambda: mean_value(v, f, p))
    posed = v * [1.2, 0.9, 1.0] + [0.1, 0.0, 0.0]
    _, d_mvc = timed(lambda: w @ posed)
    (phi, psi), t_gc = timed(lambda: green(v, f, p))
    _, d_gc = timed(lambda: gc_deform(phi, psi, v, f, posed))
    print(f"single cage, {len(v)} vertices, {len(p)} points: MVC bind {t_mvc:.2f} s (target 2 s), deform {d_mvc * 1e3:.1f} ms; "
          f"GC bind {t_gc:.2f} s (target 6 s), deform {d_gc * 1e3:.1f} ms")  # fmt: skip

    # *Cages: 5 x 3 x 1 box cages around a subdivided slab of ~67K triangles.
    meshes = []
    for i in range(5):
        for j in range(3):
            cv, cf = hexa((i, j, 0), (i + 1, j + 1, 1))
            meshes.append((f"c{i}{j}", cv, cf))
    slab = trimesh.creation.box(extents=(4.9, 2.9, 0.8))
    while len(slab.faces) < 40_000:
        slab = slab.subdivide()
    slab.apply_translation([2.5, 1.5, 0.5])
    pts = np.asarray(slab.vertices, float)
    for coords in ("mvc", "gc"):
        rig = Rig.from_meshes(meshes, coords)
        bd, t_bind = timed(lambda rig=rig: rig.bind(pts))

        def bend(x):
            return x + np.c_[np.zeros((len(x), 2)), 0.3 * np.sin(x[:, 0])]

        pose = {c.name: bend(rig.vertices[c.points]) for c in rig.cages}
        _, t_def = timed(lambda bd=bd, pose=pose: bd.deform(pose))
        size = (
            bd.A.data.nbytes
            + bd.A.indices.nbytes
            + bd.A.indptr.nbytes
            + bd.B.data.nbytes
            + bd.B.indices.nbytes
            + bd.B.indptr.nbytes
        ) / 1e6
        union = Rig.from_meshes([("union", *hexa((0, 0, 0), (5, 3, 1)))], coords)
        ub, t_ubind = timed(lambda union=union: union.bind(pts))
        upose = {"union": union.vertices[union.cages[0].points] * [1.0, 1.0, 1.1]}
        _, t_udef = timed(lambda ub=ub, upose=upose: ub.deform(upose))
        print(f"*Cages {coords.upper()}: {len(rig.cages)} cages, {len(rig.vertices)} cage vertices, {len(slab.faces)} triangles ({len(pts)} points): "
              f"bind {t_bind:.2f} s, deform {t_def * 1e3:.1f} ms, stored binding {size:.1f} MB; "
              f"single-cage {coords.upper()} on the union cage: bind {t_ubind:.2f} s, deform {t_udef * 1e3:.1f} ms; "
              f"deform ratio {t_def / t_udef:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
