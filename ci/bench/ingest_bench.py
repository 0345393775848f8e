"""Benchmark: native glTF ingest vs trimesh.load, and convert to .usdc, on a generated >=1M-triangle GLB.

Run: .venv/bin/python ci/bench/ingest_bench.py [--triangles 1000000]
Prints the machine, each figure, and ratios against the baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import suture.pipeline  # noqa: F401
from suture.pipeline import export, ingest
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh


def machine() -> str:
    cpu = platform.processor() or "cpu"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def wavy_grid(triangles: int) -> Asset:
    """A height-field grid with UVs and normals, about ``triangles`` triangles."""
    n = int(np.ceil(np.sqrt(triangles / 2))) + 1
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    z = 0.05 * np.sin(12 * u) * np.cos(9 * v)
    pts = np.stack([u.ravel(), v.ravel(), z.ravel()], 1)
    i = np.arange(n - 1)
    a = (i[:, None] * n + i[None, :]).ravel()
    tri = np.concatenate(
        [np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)]
    ).astype(np.int32)
    corners = tri.reshape(-1)
    normals = np.tile(np.float32([0, 0, 1]), (len(pts), 1))
    mesh = Mesh(name="grid", points=pts, triangles=tri, material=0,
                uv_sets={"st": Indexed(np.stack([u.ravel(), v.ravel()], 1), corners)}, normals=Indexed(normals, corners))  # fmt: skip
    return Asset(name="grid", meshes=[mesh], materials=[Material(name="m")])


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--triangles", type=int, default=1_000_000)
    args = ap.parse_args()
    import trimesh

    with tempfile.TemporaryDirectory() as d:
        glb = Path(d) / "grid.glb"
        export.save(wavy_grid(args.triangles), glb)
        tris = ingest.load(glb).meshes[0].triangles.shape[0]
        print(f"machine: {machine()}")
        print(f"input: {glb.stat().st_size / 1e6:.1f} MB GLB, {tris} triangles")
        from suture import _native

        def native_arrays():
            doc = _native.load_gltf(str(glb), True, False)
            return [doc.accessor_float(k) for k in range(doc.accessor_count - 1)] + [
                doc.accessor_indices(doc.accessor_count - 1)
            ]

        t_load = best(native_arrays)
        t_ingest = best(lambda: ingest.load(glb))
        t_trimesh = best(lambda: trimesh.load(str(glb)))
        print(f"native loader (tinygltf parse + every accessor decoded to numpy): {t_load:.3f} s")
        print(f"suture ingest (native loader + weld + model, what commands use):  {t_ingest:.3f} s")
        print(
            f"trimesh.load (baseline, same file, arrays only, no weld):          {t_trimesh:.3f} s"
        )
        print(f"ratio trimesh/native loader: {t_trimesh / t_load:.2f}x (target >= 3x)")
        print(f"ratio trimesh/suture ingest: {t_trimesh / t_ingest:.2f}x")
        exe = Path(sys.executable).parent / "suture"
        out = Path(d) / "grid.usdc"
        t = time.perf_counter()
        subprocess.run([str(exe), "convert", str(glb), str(out), "--quiet"], check=True)
        t_convert = time.perf_counter() - t
        print(
            f"suture convert grid.glb grid.usdc (whole process): {t_convert:.3f} s (target <= 5 s)"
        )


if __name__ == "__main__":
    main()
