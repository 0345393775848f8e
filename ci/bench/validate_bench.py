"""Benchmark: suture validate (every default rule) against the two validators it wraps, alone.

Generates SMALL small and LARGE large textured assets (a wavy grid, 2k and 400k triangles, a 256²
and a 2048² texture), each as a GLB and as the asset folder ``suture ingest`` makes of it. Then,
whole processes on the same files in the same run:

* baseline: ``pxr.UsdValidation`` (every validator, as usdchecker runs them) on the asset folders,
  one Python process; the Khronos glTF validator on the GLBs, one node process;
* ``suture validate`` on the asset folders and the GLBs with ``-j 1`` and ``-j 2``;
* with ``--baseline OTHER/.venv/bin/suture``, another checkout's ``suture validate`` the same way,
  in the same rounds (the code before a change, measured beside it);

for the small assets, the large ones and all of them. Prints the machine, the load average, wall and
CPU seconds (of each process and its children: node included), seconds per asset, the ratio to the
validators alone (the issue's target: at most 2x) and, per rule, where suture's seconds go.

Run: .venv/bin/python ci/bench/validate_bench.py [--small 100] [--large 5] [--repeat 1]
     [--baseline OTHER/.venv/bin/suture]
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import suture.cli
from suture.pipeline import export
from suture.pipeline.core.images import write_image
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Sampler, Texture, TextureRef
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate import ValidateOptions
from suture.pipeline.validate.stage import input_size, planned_workers, validate_in_order
from suture.pipeline.validate.subject import measure_cpu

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


def byte_compile(checkouts: tuple[Path, ...] = ()) -> None:
    """Byte-compiles suture's modules (those missing or older than their source) as an installed
    package holds them: pip compiles a wheel's modules when it installs them, and the validators'
    own Python modules are installed so. Where PYTHONDONTWRITEBYTECODE is set, an editable
    checkout's modules are otherwise compiled again by every process (0.1 s CPU of each
    ``suture`` start-up); ``checkouts``: other source trees, their pipeline/ and cli/."""
    roots = [Path(export.__file__).resolve().parents[1], Path(suture.cli.__file__).parent]
    roots += [c / d for c in checkouts for d in ("pipeline", "cli")]
    for root in roots:
        compileall.compile_dir(root, quiet=1)


def timed(cmd: list[str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall seconds, CPU seconds of the process and its children, the process)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, p


def measure(
    name: str,
    folder: Path,
    glbs: list[Path],
    assets: list[Path],
    sutures: dict[str, str],
    repeat: int,
) -> dict:
    """Baseline and suture validate -j 1 / -j 2 (of each checkout in ``sutures``, by label) on one
    group of assets (each as GLB and folder), whole processes, one after the other in this run;
    ``repeat`` rounds of them all, each figure the least of its rounds (on a shared machine the
    other load only ever adds)."""
    n = len(glbs)
    runs: dict[str, list[tuple[float, float]]] = defaultdict(list)
    docs = {}
    loads = []
    for round_ in range(repeat):
        loads.append(os.getloadavg()[0])
        usd_s, usd_cpu, p = timed([sys.executable, "-c", USD_ALONE, *map(str, assets)])
        assert p.returncode == 0, p.stderr
        runs["usd"].append((usd_s, usd_cpu))
        gltf_s, gltf_cpu, p = timed(
            ["node", "--input-type=module", "-e", KHRONOS_ALONE, str(MODULES), *map(str, glbs)]
        )
        assert p.returncode == 0, p.stderr
        runs["gltf"].append((gltf_s, gltf_cpu))
        runs["base"].append((usd_s + gltf_s, usd_cpu + gltf_cpu))
        for label, exe in sutures.items():
            for jobs in (1, 2):
                report = folder / f"report-{name}-{label}-{jobs}-{round_}.json"
                s, cpu, p = timed([exe, "validate", *map(str, assets), *map(str, glbs), "-j", str(jobs),
                                   "--report-json", str(report), "-q"])  # fmt: skip
                assert p.returncode in (0, 1), p.stderr
                doc = json.loads(report.read_text())
                assert doc["totals"]["unreadable"] == 0, doc["totals"]
                assert doc["totals"]["assets"] == 2 * n, doc["totals"]
                runs[f"{label}j{jobs}"].append((s, cpu))
                docs[label, jobs] = (doc, p.returncode)
        loads.append(os.getloadavg()[0])

    def least(key: str) -> tuple[float, float]:
        return min(w for w, _ in runs[key]), min(c for _, c in runs[key])

    (base, base_cpu), (usd_s, _), (gltf_s, _) = least("base"), least("usd"), least("gltf")
    print(
        f"{name}: {n} assets, load average {min(loads):.2f}-{max(loads):.2f}, least of {repeat} rounds"
    )
    print(f"  validators alone   {base:7.2f} s wall {base_cpu:7.2f} s CPU = {base / n:.3f} s per asset "
          f"(UsdValidation {usd_s:.2f} s, Khronos {gltf_s:.2f} s)")  # fmt: skip
    row = {"assets": n, "baseline_s": base, "baseline_cpu": base_cpu}
    for label in sutures:
        for jobs in (1, 2):
            s, cpu = least(f"{label}j{jobs}")
            doc, code = docs[label, jobs]
            workers = planned_workers([input_size(x) for x in [*assets, *glbs]], jobs)
            who = "suture validate" if label == "" else f"{label} validate"
            print(f"  {who} -j {jobs} {s:7.2f} s wall {cpu:7.2f} s CPU = {s / n:.3f} s per asset, "
                  f"{s / base:.2f}x the validators alone, {cpu / base_cpu:.2f}x their CPU ({workers} workers "
                  f"started, {doc['totals']['rules_run']} rule runs, {doc['totals']['errors']} errors, exit {code})")  # fmt: skip
            row[f"{label}j{jobs}_s"], row[f"{label}j{jobs}_cpu"] = s, cpu
    return row


def per_rule(glbs: list[Path], assets: list[Path]) -> None:
    """Where suture's seconds go, in this process (-j 1, inputs pipelined as the command does):
    wall and CPU seconds per rule summed over the inputs ("(open)": opening them and finding which
    rules apply, which reads the asset model; a rule that collects the Khronos validator's answer
    counts the wait for it). CPU seconds are those of the thread running the rule, and gltf/export's
    include the exporter thread's export of the GLB (its wall too, though it overlaps the others):
    the process's CPU seconds are about their sum."""
    measure_cpu()
    wall, cpu = defaultdict(float), defaultdict(float)
    t, c = time.perf_counter(), time.process_time()
    for r in validate_in_order([*assets, *glbs], ValidateOptions()):
        for rule, sec in r.seconds.items():
            wall[rule] += sec
            cpu[rule] += r.cpu_seconds[rule]
    t, c = time.perf_counter() - t, time.process_time() - c
    top = sorted(cpu, key=lambda k: -cpu[k])[:8]
    print(f"    {len(assets)} folders + {len(glbs)} GLBs in {t:.2f} s wall, {c:.2f} s CPU (this "
          f"process): " + ", ".join(f"{k} {wall[k]:.2f}/{cpu[k]:.2f}" for k in top))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=100)
    ap.add_argument("--large", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=1, help="rounds; each figure the least of them")
    ap.add_argument(
        "--baseline", type=Path, help="another checkout's suture (e.g. main/.venv/bin/suture)"
    )
    args = ap.parse_args()
    sutures = {"": str(Path(sys.executable).with_name("suture"))}
    if args.baseline is not None:
        sutures["baseline"] = str(args.baseline)
    print(f"machine: {machine()}")
    # OTHER/.venv/bin/suture: its checkout is OTHER (an editable install runs its sources)
    byte_compile(() if args.baseline is None else (args.baseline.resolve().parents[2],))
    print("suture's modules byte-compiled, as an installed package holds them")
    with tempfile.TemporaryDirectory(prefix="suture-validate-bench-") as tmp:
        folder = Path(tmp)
        t = time.perf_counter()
        glbs, assets = make_assets(folder, args.small, args.large)
        print(f"assets: {args.small} small (2k triangles, 256² texture) + {args.large} large (400k triangles, "
              f"2048²), each as GLB and asset folder; generated in {time.perf_counter() - t:.1f} s")  # fmt: skip
        k = args.small
        groups = [("small", slice(0, k)), ("large", slice(k, None)), ("all", slice(None))]
        groups = [(name, part) for name, part in groups if glbs[part]]
        if not (args.small and args.large):
            groups = groups[:1]  # "all" would repeat the one group there is
        rows = [
            measure(name, folder, glbs[part], assets[part], sutures, args.repeat)
            for name, part in groups
        ]
        print(
            "seconds per asset (GLB + asset folder), whole processes, and the ratio to the validators alone:"
        )
        print("  group   assets  alone     -j 1            -j 2           CPU ratio -j 1, -j 2")
        for label in sutures:
            if label:
                print(f"  {label}:")
            for (name, _), r in zip(groups, rows, strict=True):
                n, b, bc = r["assets"], r["baseline_s"], r["baseline_cpu"]
                j1, j2 = r[f"{label}j1_s"], r[f"{label}j2_s"]
                c1, c2 = r[f"{label}j1_cpu"], r[f"{label}j2_cpu"]
                print(f"  {name:6s} {n:6d} {b / n:7.3f}  {j1 / n:7.3f} {j1 / b:5.2f}x  "
                      f"{j2 / n:7.3f} {j2 / b:5.2f}x  {c1 / bc:5.2f}x {c2 / bc:5.2f}x")  # fmt: skip
        print("  per rule (in-process, -j 1), wall/CPU seconds:")
        if k:
            per_rule(glbs[: min(k, 20)], assets[: min(k, 20)])
        if args.large:
            per_rule(glbs[k:], assets[k:])


if __name__ == "__main__":
    main()
