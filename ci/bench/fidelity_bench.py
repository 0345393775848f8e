"""Benchmark: ingest and export of a 1M-triangle mesh and of a 1,000-instance scene, each a whole
`suture` process, against trimesh (load + GLB export in one process) and, for the scene, against the
expanded path (the same placements as 1,000 separate meshes), all in one run: wall time and peak
memory (the child's max RSS), and the instanced USD's size against one instance plus its table.

Run: .venv/bin/python ci/bench/fidelity_bench.py [--triangles 1000000] [--instances 1000]
Targets: 1M triangles ingest <= 2 s and <= 600 MB; the 1,000-instance USD <= 1.1x one instance's USD
plus the instance table (a 4x4 double matrix per instance).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import suture.pipeline  # noqa: F401
from suture.pipeline import export

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ingest_bench import machine, wavy_grid  # noqa: E402

EXE = Path(sys.executable).parent / "suture"
TIME = "/usr/bin/time"  # GNU time (Debian package time)
TRIMESH = "import sys, trimesh; s = trimesh.load(sys.argv[1]); s.export(sys.argv[2])"  # the baseline: trimesh's own load and GLB export of the same file


def run(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one child process, as GNU time reports them (a child of
    this process would count this process's pages in its peak)."""
    p = subprocess.run(
        [TIME, "-f", "suture-bench %e %M", *cmd], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    lines = [x for x in p.stderr.decode().splitlines() if x.startswith("suture-bench ")]
    if p.returncode != 0 or not lines:
        raise SystemExit(f"{' '.join(cmd)} failed: {p.stderr.decode()[-500:]}")
    _, wall, kb = lines[-1].split()
    return float(wall), float(kb) / 1024


def scene(path: Path, copies: int, triangles: int, expanded: bool) -> Path:
    """One ``triangles``-triangle mesh placed ``copies`` times (one glTF mesh used by every node,
    or with ``expanded`` one mesh per node)."""
    from suture.pipeline.core.model import Node

    base = wavy_grid(triangles)
    rng = np.random.default_rng(1)
    nodes, meshes = [], []
    for i in range(copies):
        m = np.eye(4)
        m[3, :3] = rng.uniform(-100, 100, 3)
        nodes.append(Node(name=f"n{i}", matrix=m))
    first = base.meshes[0]
    first.node = 0
    if expanded:
        for i in range(copies):
            mesh = type(first)(**{**vars(first), "name": f"grid{i}", "node": i, "instances": []})
            meshes.append(mesh)
    else:
        first.instances = list(range(1, copies))
        meshes = [first]
    base.nodes, base.meshes = nodes, meshes
    export.save(base, path)
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--triangles", type=int, default=1_000_000)
    ap.add_argument("--instances", type=int, default=1000)
    ap.add_argument("--instance-triangles", type=int, default=2000)
    args = ap.parse_args()
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        big = tmp / "grid.glb"
        export.save(wavy_grid(args.triangles), big)
        print(f"mesh: {big.stat().st_size / 1e6:.1f} MB GLB, about {args.triangles} triangles")
        rows = [
            ("suture ingest", [str(EXE), "ingest", str(big), "-o", str(tmp / "g"), "--quiet"]),
            ("suture export", [str(EXE), "export", str(tmp / "g"), "-o", str(tmp / "g.glb")]),
            ("trimesh load+export", [sys.executable, "-c", TRIMESH, str(big), str(tmp / "t.glb")]),
        ]
        figures = {}
        for label, cmd in rows:
            figures[label] = run(cmd)
            wall, rss = figures[label]
            print(f"  {label:<22} {wall:7.3f} s  {rss:7.0f} MB peak (whole process)")
        from suture.pipeline.export.stage import export_file
        from suture.pipeline.ingest.stage import ingest_file

        t = time.perf_counter()
        ingest_file(big, tmp / "p")
        t_in = time.perf_counter() - t
        t = time.perf_counter()
        export_file(tmp / "p", tmp / "p.glb")
        print(
            f"  phases in one process (imports excluded): ingest {t_in:.3f} s, export {time.perf_counter() - t:.3f} s"
        )
        wall, rss = figures["suture ingest"]
        print(f"  ingest targets: <= 2 s ({wall:.3f}), <= 600 MB ({rss:.0f})")
        ratio = figures["trimesh load+export"][0] / (wall + figures["suture export"][0])
        print(f"  trimesh / suture (ingest + export): {ratio:.2f}x")

        n, k = args.instances, args.instance_triangles
        inst = scene(tmp / "inst.glb", n, k, expanded=False)
        flat = scene(tmp / "flat.glb", n, k, expanded=True)
        one = scene(tmp / "one.glb", 1, k, expanded=False)
        print(
            f"scene: {n} placements of a {k}-triangle mesh: instanced GLB {inst.stat().st_size / 1e6:.2f} MB, expanded {flat.stat().st_size / 1e6:.2f} MB"
        )
        for name, src in (("instanced", inst), ("expanded", flat), ("one", one)):
            cmds = [
                ("suture ingest", [str(EXE), "ingest", str(src), "-o", str(tmp / name), "--quiet"]),
                (
                    "suture export",
                    [str(EXE), "export", str(tmp / name), "-o", str(tmp / f"{name}.out.glb")],
                ),  # fmt: skip
                (
                    "trimesh load+export",
                    [sys.executable, "-c", TRIMESH, str(src), str(tmp / f"{name}.t.glb")],
                ),  # fmt: skip
            ]
            if name == "one":
                cmds = cmds[:1]
            for label, cmd in cmds:
                wall, rss = run(cmd)
                print(f"  {name:<9} {label:<22} {wall:7.3f} s  {rss:7.0f} MB peak")
        usd = {name: (tmp / name / "geom.usdc").stat().st_size for name in ("instanced", "expanded", "one")}  # fmt: skip
        table = n * 16 * 8
        bound = usd["one"] + table
        print(
            f"  geom.usdc: instanced {usd['instanced'] / 1e3:.0f} kB, expanded {usd['expanded'] / 1e3:.0f} kB, one instance {usd['one'] / 1e3:.0f} kB + table {table / 1e3:.0f} kB"
        )
        print(
            f"  instanced / (one instance + table): {usd['instanced'] / bound:.2f}x (target <= 1.1x); expanded / instanced: {usd['expanded'] / usd['instanced']:.1f}x"
        )
        out = {name: (tmp / f"{name}.out.glb").stat().st_size for name in ("instanced", "expanded")}
        print(
            f"  re-exported GLB: instanced {out['instanced'] / 1e6:.2f} MB ({out['instanced'] / inst.stat().st_size:.2f}x its source), expanded {out['expanded'] / 1e6:.2f} MB"
        )


if __name__ == "__main__":
    main()
