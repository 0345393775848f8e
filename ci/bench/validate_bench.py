"""Benchmark: suture validate (every default rule) against the two validators it wraps, alone.

Generates SMALL small and LARGE large textured assets (a wavy grid, 2k and 400k triangles, a 256²
and a 2048² texture), each as a GLB and as the asset folder ``suture ingest`` makes of it. Then,
whole processes on the same files in the same run:

* baseline: ``pxr.UsdValidation`` (every validator, as usdchecker runs them) on the asset folders,
  one Python process; the Khronos glTF validator on the GLBs, one node process;
* ``suture validate`` on the asset folders and the GLBs with ``-j 1`` and ``-j 2``.

Prints the machine, seconds per asset of each, the ratio to the baseline (the issue's target: at most
2x) and, per rule, where suture's seconds go (from the JSON report's runs, -j 1).

Run: .venv/bin/python ci/bench/validate_bench.py [--small 100] [--large 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from suture.pipeline import export
from suture.pipeline.core.images import write_image
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Sampler, Texture, TextureRef
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate.stage import validate_asset

ROOT = Path(__file__).resolve().parents[2]
MODULES = Path(os.environ.get("SUTURE_NODE_MODULES", ROOT / "ci" / "node" / "node_modules"))

USD_ALONE = """
import sys
from pxr import Usd, UsdValidation
validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
for path in sys.argv[1:]:
    UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(path + "/asset.usda"))
"""
KHRONOS_ALONE = """
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";
const validator = createRequire(path.join(process.argv[1], "x.js"))("gltf-validator");
for (const file of process.argv.slice(2)) {
  await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {uri: file, maxIssues: 0});
}
"""


def machine() -> str:
    cpu = platform.processor() or "cpu"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"


def make_assets(folder: Path, small: int, large: int) -> tuple[list[Path], list[Path]]:
    """(GLBs, asset folders)."""
    rng = np.random.default_rng(0)
    glbs, assets = [], []
    for i, (tris, res) in enumerate([(2_000, 256)] * small + [(400_000, 2048)] * large):
        n = int(np.ceil(np.sqrt(tris / 2))) + 1
        u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
        z = 0.05 * np.sin(12 * u + i) * np.cos(9 * v)
        pts = np.stack([u.ravel(), v.ravel(), z.ravel()], 1)
        k = np.arange(n - 1)
        a = (k[:, None] * n + k[None, :]).ravel()
        tri = np.concatenate(
            [np.stack([a, a + 1, a + n + 1], 1), np.stack([a, a + n + 1, a + n], 1)]
        )
        tri = tri.astype(np.int32)
        png = folder / f"tex{i}.png"
        write_image(png, rng.random((res, res, 3), dtype=np.float32))
        mesh = Mesh(name="grid", points=pts, triangles=tri, material=0,
                    uv_sets={"st": Indexed(np.stack([u.ravel(), v.ravel()], 1), tri.reshape(-1))})  # fmt: skip
        mat = Material(name="m", base_color=TextureRef(0, "st", Sampler()))
        asset = Asset(
            name=f"a{i}", meshes=[mesh], materials=[mat], textures=[Texture(png, png.name)]
        )
        glb = folder / "glb" / f"a{i:03d}.glb"
        glb.parent.mkdir(exist_ok=True)
        export.save(asset, glb)
        ingest_file(glb, folder / "usd" / f"a{i:03d}")
        glbs.append(glb)
        assets.append(folder / "usd" / f"a{i:03d}")
    return glbs, assets


def timed(cmd: list[str]) -> tuple[float, subprocess.CompletedProcess]:
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    return time.perf_counter() - t, p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=100)
    ap.add_argument("--large", type=int, default=5)
    args = ap.parse_args()
    suture = str(Path(sys.executable).with_name("suture"))
    print(f"machine: {machine()}")
    with tempfile.TemporaryDirectory(prefix="suture-validate-bench-") as tmp:
        folder = Path(tmp)
        t = time.perf_counter()
        glbs, assets = make_assets(folder, args.small, args.large)
        n = len(glbs)
        print(f"assets: {args.small} small (2k triangles, 256² texture) + {args.large} large (400k triangles, "
              f"2048²), each as GLB and asset folder; generated in {time.perf_counter() - t:.1f} s")  # fmt: skip
        usd_s, p = timed([sys.executable, "-c", USD_ALONE, *map(str, assets)])
        assert p.returncode == 0, p.stderr
        gltf_s, p = timed(
            ["node", "--input-type=module", "-e", KHRONOS_ALONE, str(MODULES), *map(str, glbs)]
        )
        assert p.returncode == 0, p.stderr
        base = usd_s + gltf_s
        print(f"baseline  UsdValidation alone {usd_s:7.2f} s  Khronos alone {gltf_s:7.2f} s  "
              f"together {base:7.2f} s = {base / n:.3f} s per asset (whole processes)")  # fmt: skip
        for jobs in (1, 2):
            report = folder / f"report{jobs}.json"
            s, p = timed([suture, "validate", str(folder / "usd"), str(folder / "glb"), "-j", str(jobs),
                          "--report-json", str(report), "-q"])  # fmt: skip
            doc = json.loads(report.read_text())
            assert doc["totals"]["unreadable"] == 0, doc["totals"]
            print(f"suture validate -j {jobs}  {s:7.2f} s = {s / n:.3f} s per asset, {s / base:.2f}x the "
                  f"baseline ({doc['totals']['rules_run']} rule runs, {doc['totals']['errors']} errors, "
                  f"exit {p.returncode})")  # fmt: skip
            if jobs == 1:
                per_rule = defaultdict(float)
                for a in (assets[0], glbs[0], *assets[args.small :][:1]):
                    for rule, sec in validate_asset(a).seconds.items():
                        per_rule[rule] += sec
                top = sorted(per_rule.items(), key=lambda kv: -kv[1])[:6]
                print("  in-process phases, one small USD + one small GLB + one large USD: "
                      + ", ".join(f"{r} {sec:.2f} s" for r, sec in top))  # fmt: skip


if __name__ == "__main__":
    main()
