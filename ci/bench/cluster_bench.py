"""Benchmark: three channels (visibility, orientation, stretch) on generated ~25K and ~100K meshes.

Run: .venv/bin/python ci/bench/cluster_bench.py [--sizes 25000,100000] [--corpus ../shared/corpus]
Each size runs in its own process so its memory peak is its own. Prints time per channel,
peak RSS, cluster counts, and the measured error of the binned orientation channel
against the exact O(M) definition (the baseline method) on a 2K-triangle sample.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()


def torus(triangles: int):
    """A bumpy torus with its angle parameterization as UVs (stretch varies over it)."""
    from suture.pipeline.core.model import Asset, Indexed, Mesh

    n = int(np.sqrt(triangles / 2 * 1.25))
    m = max(int(triangles / 2 / n), 3)
    u, v = np.meshgrid(np.arange(n) / n, np.arange(m) / m, indexing="ij")
    a, b = 2 * np.pi * u, 2 * np.pi * v
    r = 0.35 * (1 + 0.15 * np.sin(7 * a) * np.cos(5 * b))
    pts = np.stack(
        [(1 + r * np.cos(b)) * np.cos(a), (1 + r * np.cos(b)) * np.sin(a), r * np.sin(b)], -1
    ).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    p00 = i * m + j
    p10 = ((i + 1) % n) * m + j
    p01 = i * m + (j + 1) % m
    p11 = ((i + 1) % n) * m + (j + 1) % m
    tri = np.concatenate(
        [np.stack([p00, p10, p11], -1).reshape(-1, 3), np.stack([p00, p11, p01], -1).reshape(-1, 3)]
    ).astype(np.int32)
    st = np.stack([u.ravel(), v.ravel()], 1)
    return Asset(
        name="torus", meshes=[Mesh("torus", pts, tri, uv_sets={"st": Indexed(st, tri.reshape(-1))})]
    )


def run_one(size: int, corpus_path: str | None) -> dict:
    import suture.pipeline  # noqa: F401
    from suture.pipeline.cluster import (
        OrientationChannel,
        Scene,
        StretchChannel,
        Tuning,
        VisibilityChannel,
        cluster_channel,
    )

    if corpus_path:
        from suture.pipeline import ingest

        asset = ingest.load(corpus_path)
    else:
        asset = torus(size)
    scene = Scene.from_asset(asset)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    chans = [(VisibilityChannel(42), 0.5), (OrientationChannel(), 0.3), (StretchChannel(), 0.1)]
    clusters = [np.arange(scene.count)]
    times, counts = {}, {}
    t_all = time.perf_counter()
    for ch, th in chans:
        t = time.perf_counter()
        out = []
        for cl in clusters:
            out.extend(cluster_channel(scene, cl, ch, th, 0, Tuning()))
        clusters = out
        times[ch.name] = round(time.perf_counter() - t, 3)
        counts[ch.name] = len(clusters)
    total = time.perf_counter() - t_all
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"triangles": scene.count, "seconds": times, "total_seconds": round(total, 3), "clusters_after": counts,
            "peak_rss_mb": round(rss / 1024, 1), "rss_before_mb": round(rss0 / 1024, 1)}  # fmt: skip


def binning_error() -> dict:
    import suture.pipeline  # noqa: F401
    from suture.pipeline.cluster import OrientationChannel, Scene
    from suture.pipeline.cluster.channels import ChannelData
    from suture.pipeline.cluster.divergence import Divergence

    asset = torus(2000)
    s = Scene.from_asset(asset)
    tris = np.arange(s.count)
    t = time.perf_counter()
    binned = Divergence(OrientationChannel().init(s, tris, 0))
    t_binned = time.perf_counter() - t
    n = s.normals()
    t = time.perf_counter()
    rows = np.maximum(1 - n @ n.T, 0)
    rows /= rows.sum(1, keepdims=True)
    exact = Divergence(ChannelData(np.full(s.count, 1 / s.count), rows.astype(np.float32)))
    t_exact = time.perf_counter() - t
    rng = np.random.default_rng(1)
    a, b = rng.integers(0, s.count, 20000), rng.integers(0, s.count, 20000)
    t = time.perf_counter()
    jb = binned.pairs(a, b)
    t_pb = time.perf_counter() - t
    t = time.perf_counter()
    je = exact.pairs(a, b)
    t_pe = time.perf_counter() - t
    err = np.abs(jb - je)
    return {"triangles": s.count, "bins": binned.rows.shape[1], "max_abs_error": float(err.max()), "mean_abs_error": float(err.mean()),
            "pairs_per_s_binned": round(len(a) / t_pb), "pairs_per_s_exact": round(len(a) / t_pe),
            "setup_s_binned": round(t_binned, 4), "setup_s_exact": round(t_exact, 4)}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="25000,100000")
    ap.add_argument("--corpus", default=str(HERE.parents[2].parent / "shared" / "corpus"))
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--file", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one is not None:
        print(json.dumps(run_one(args.one, args.file)))
        return
    sys.path.insert(0, str(HERE.parents[2]))
    sys.path.insert(0, str(HERE.parent))
    from ingest_bench import machine

    print(f"machine: {machine()}")
    e = binning_error()
    print(f"orientation binning vs exact O(M) rows ({e['triangles']} triangles, {e['bins']} bins): max |dJS| {e['max_abs_error']:.2e}, mean {e['mean_abs_error']:.2e}; "
          f"JS pairs/s binned {e['pairs_per_s_binned']:,} vs exact {e['pairs_per_s_exact']:,} ({e['pairs_per_s_binned'] / e['pairs_per_s_exact']:.0f}x)")  # fmt: skip
    jobs = [(int(s), None) for s in args.sizes.split(",")]
    corpus = Path(args.corpus)
    for rel in (
        "odedstein-meshes/objects/fish/fish.obj",
        "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb",
    ):
        if (corpus / rel).is_file():
            jobs.append((0, str(corpus / rel)))
    for size, f in jobs:
        cmd = [sys.executable, str(HERE), "--one", str(size)] + (["--file", f] if f else [])
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)
        name = Path(f).name if f else f"torus ~{size // 1000}K"
        print(f"{name}: {r['triangles']} triangles, total {r['total_seconds']} s (target <= 30 s at 100K); per channel {r['seconds']}; "
              f"clusters after each {r['clusters_after']}; peak RSS {r['peak_rss_mb']} MB (after loading {r['rss_before_mb']} MB)")  # fmt: skip


if __name__ == "__main__":
    main()
