"""Benchmark: suture build of N assets (the fixtures, small corpus assets when present, generated
textured boxes) against the same stages run as single commands in a shell loop, in one run.

Run: .venv/bin/python ci/bench/build_bench.py [--assets 50] [--no-shell-loop] [--repeat 3]
     [--baseline OTHER/.venv/bin/suture]
Prints the machine and, as whole-process wall times beside the CPU time of every process each
started (the build, its pool's or LocalCluster's processes, node; this process is their
subreaper, so what they leave behind is counted too) and the load average as each ended: the cold
build with -j 1 and -j 2, the warm build (everything cached), the build after one touched
texture, the cold build on a 2-worker Dask LocalCluster and the shell loop; then the ratios the
issue sets targets for (warm <= 1 s, -j 2 >= 1.7x -j 1, the build >= 2x the shell loop,
LocalCluster within 15% of the local pool). The cold builds run in --repeat rounds (after one
uncounted build that compiles bytecode and fills the page cache), interleaved and each round in
the other order, on the same files; each is printed as its median with the least and greatest,
and each ratio is taken within a round (the same load) and printed the same way. With
--baseline, another installation's cold builds (the code before a change) run in the same rounds,
each beside this one's, with their ratios and this code's time over theirs per round.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))
from suture.pipeline.build.inputs import references  # noqa: E402
from suture.pipeline.core.images import read_image, write_image  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from ingest_bench import machine  # noqa: E402

from tests.build_inputs import STAGES, make_inputs  # noqa: E402

SUTURE = Path(sys.executable).parent / "suture"
CORPUS = REPO.parent / "shared" / "corpus"
if not CORPUS.is_dir():
    CORPUS = Path(os.environ.get("SUTURE_CORPUS", "/work/shared/corpus"))
CORPUS_MAX_TRIANGLES = 12000


def corpus_assets(root: Path, limit: int) -> int:
    """Copies up to ``limit`` small valid corpus assets (with the files they reference) into
    ``root/corpus``; returns how many."""
    manifest = CORPUS / "MANIFEST.tsv"
    if not manifest.is_file():
        return 0
    n = 0
    with manifest.open() as f:
        for row in csv.DictReader(f, delimiter="\t"):
            if n >= limit:
                break
            if row["category"] not in ("uv_textured", "gltf_sample") or row["format"] not in (
                "glb",
                "gltf",
                "obj",
            ):
                continue
            try:
                if not 0 < int(row["triangles"] or 0) <= CORPUS_MAX_TRIANGLES:
                    continue
            except ValueError:
                continue
            # resolved as references() resolves what it names: a corpus reached through a
            # symlink (REPO/../shared -> the real folder) left every referenced file out
            src = (CORPUS / row["path"]).resolve()
            if not src.is_file():
                continue
            files, textures = references(src)
            dst = root / "corpus" / f"c{n:02d}" / src.name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            for ref in (*files, *textures):
                try:
                    target = dst.parent / ref.relative_to(src.parent)
                except ValueError:
                    continue
                if ref.is_file():
                    target.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(ref, target)
            n += 1
    return n


PR_SET_CHILD_SUBREAPER = 36


def subreaper() -> None:
    """Makes this process the parent of what its children leave running (a pool's forkserver, a
    LocalCluster's processes), so ``measured`` can wait for them and count their CPU time."""
    if sys.platform == "linux":
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)


def reap() -> None:
    while True:
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            return


def measured(run) -> tuple[float, float, float, object]:
    """``run()``'s wall seconds, the CPU seconds of every process it started (all reaped), the
    1-minute load average after it, and what it returned."""
    reap()
    r0, t = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    value = run()
    wall = time.perf_counter() - t
    reap()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return wall, cpu, os.getloadavg()[0], value


def timed(args: list, cwd: Path, exe: Path = SUTURE) -> tuple[tuple[float, float, float], dict | None]:  # fmt: skip
    def run():
        return subprocess.run([str(exe), *map(str, args)], cwd=cwd, capture_output=True, text=True)

    wall, cpu, load, p = measured(run)
    if p.returncode not in (0, 1):
        sys.exit(f"suture {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr[-2000:]}")
    return (wall, cpu, load), (json.loads(p.stdout) if p.stdout.strip().startswith("{") else None)


def shell_loop(root: Path, summary: dict, out: Path) -> tuple[float, float, float]:
    """The build's stages for every asset, one ``suture`` process each, as a shell script would."""
    lines = ["set -u"]
    cl = "--channels orientation,stretch --thresholds 0.3,0.1"
    for a in summary["assets"]:
        if a["status"] == "failed":
            continue
        d, src = out / a["name"], root / a["source"]
        cmds = [f"ingest '{src}' -o '{d}/asset'", f"unwrap '{d}/asset' --resolution 256",
                f"seams build '{d}/asset'", f"cluster '{d}/asset' {cl}"]  # fmt: skip
        if a["name"].startswith("generated/"):
            cmds.append(f"cage bind '{d}/asset' --cages '{root / 'rig.usda'}'")
        cmds += [f"validate '{d}/asset' --json > '{d}/validate.json'", f"export '{d}/asset' -o '{d}/{src.stem}.glb'"]  # fmt: skip
        lines += [f"mkdir -p '{d}'"] + [f"'{SUTURE}' -q {c} || true" for c in cmds]
    script = out.parent / "loop.sh"
    script.write_text("\n".join(lines) + "\n")
    wall, cpu, load, _ = measured(
        lambda: subprocess.run(["bash", str(script)], capture_output=True)
    )
    return wall, cpu, load


def spread(values: list[float]) -> str:
    """The median of ``values`` with their least and greatest: "median (min-max)"."""
    return f"{statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--assets", type=int, default=50)
    ap.add_argument("--no-shell-loop", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of the cold builds (interleaved); medians, spreads and per-round ratios")  # fmt: skip
    ap.add_argument("--baseline", type=Path, metavar="SUTURE", help="another installation's suture command (the code before a change): its cold builds run in the same rounds, each beside this one's")  # fmt: skip
    args = ap.parse_args()
    print(f"machine: {machine()}; load average {os.getloadavg()[0]:.2f} at the start", flush=True)
    subreaper()
    with tempfile.TemporaryDirectory(prefix="suture-build-bench-") as tmp:
        root = Path(tmp)
        make_inputs(root, boxes=0)
        fixtures = len([p for p in (root / "fixtures").rglob("*") if p.suffix in (".glb", ".gltf", ".obj", ".stl", ".off", ".ply")])  # fmt: skip
        corpus = corpus_assets(root, max(0, min(10, args.assets - fixtures - 1)))
        boxes = max(1, args.assets - fixtures - corpus)
        make_inputs(root, fixtures=(), boxes=boxes)
        toml = (root / "suture.toml").read_text().replace('"generated/*.obj"]', '"generated/*.obj", "corpus/**/*.{glb,gltf,obj}"]')  # fmt: skip
        (root / "suture.toml").write_text(toml)
        print(f"inputs: {fixtures} fixtures, {corpus} corpus assets, {boxes} generated boxes; stages {','.join(STAGES)} (+cage for the boxes)")  # fmt: skip
        # the first build of all only compiles bytecode and warms the page cache: not counted
        timed(["build", "--json", "-j", "2", "-o", "warmup"], root)
        shutil.rmtree(root / "warmup")
        cold = {"cold -j 1": ["-j", "1"], "cold -j 2": ["-j", "2"], "cold Dask LocalCluster 2": ["--dask-local", "2"]}  # fmt: skip
        exes = {"": SUTURE} | ({" (baseline)": args.baseline} if args.baseline else {})
        runs: dict[str, list[tuple[float, float, float]]] = {name + b: [] for name in cold for b in exes}  # fmt: skip
        summaries = {}
        for rep in range(args.repeat):  # interleaved, so a change in the load hits each alike
            order = [(name, flags, out, b, exe) for (name, flags), out in zip(cold.items(), ("j1", "j2", "dask"), strict=True) for b, exe in exes.items()]  # fmt: skip
            if rep % 2:  # and in turn first and last in a round
                order.reverse()
            for name, flags, out, b, exe in order:
                row, summaries[name + b] = timed(["build", "--json", *flags, "-o", f"{out}{'-base' if b else ''}-{rep}"], root, exe)  # fmt: skip
                runs[name + b].append(row)
        s2 = summaries["cold -j 2"]
        rows = {}
        rows["warm -j 2"], warm = timed(["build", "--json", "-j", "2", "-o", "j2-0"], root)
        tex = sorted((root / "generated").glob("*.png"))[0]
        img = read_image(tex)
        img[:8, :8] = 0.0
        write_image(tex, np.round(img[..., :3] * 255).astype(np.uint8))
        rows["one touched texture -j 2"], touched = timed(["build", "--json", "-j", "2", "-o", "j2-0"], root)  # fmt: skip
        if not args.no_shell_loop:
            rows["shell loop of single commands"] = shell_loop(root, s2, root / "loop")
        n = len(s2["assets"])
        stages = s2["ran"]
        failed = len(s2["failed"])
        print(f"{n} assets, {stages} stages run cold ({failed} assets failed: {', '.join(f['asset'] + ' at ' + f['stage'] + ' (' + f['error'] + ')' for f in s2['failed']) or 'none'})")  # fmt: skip
        print(f"{args.repeat} rounds of cold builds: median (least-greatest) of each")
        print(f"  {'':32s} {'wall s':>17s}   {'CPU s':>17s}   {'load':>17s}")
        for name, rs in runs.items():
            wall, cpu, load = ([r[i] for r in rs] for i in range(3))
            print(f"  {name:32s} {spread(wall):>17s}   {spread(cpu):>17s}   {spread(load):>17s}")
        for name, (wall, cpu, load) in rows.items():
            print(f"  {name:32s} {wall:17.2f}   {cpu:17.2f}   {load:17.2f}")
        print(f"  warm build: {warm['ran']} stages ran, {warm['cached']} cached; touched texture: {touched['ran']} stages ran")  # fmt: skip

        def ratios(a: str, b: str, i: int = 0) -> str:  # a / b in each round (the same load)
            return spread([ra[i] / rb[i] for ra, rb in zip(runs[a], runs[b], strict=True)])

        print("ratios per round, median (least-greatest):")
        print(f"  -j 2 vs -j 1 {ratios('cold -j 1', 'cold -j 2')}x (target >= 1.7x on 2 free cores); CPU -j 2 / -j 1 {ratios('cold -j 2', 'cold -j 1', 1)}")  # fmt: skip
        print(f"  LocalCluster / local pool {ratios('cold Dask LocalCluster 2', 'cold -j 2')} (target <= 1.15); CPU {ratios('cold Dask LocalCluster 2', 'cold -j 2', 1)}")  # fmt: skip
        if args.baseline:
            b = " (baseline)"
            print(f"  baseline: -j 2 vs -j 1 {ratios('cold -j 1' + b, 'cold -j 2' + b)}x, LocalCluster / local pool {ratios('cold Dask LocalCluster 2' + b, 'cold -j 2' + b)}")  # fmt: skip
            for name in cold:
                print(f"  {name} / baseline: wall {ratios(name, name + b)}, CPU {ratios(name, name + b, 1)}")  # fmt: skip
        print(f"  warm {rows['warm -j 2'][0]:.2f} s (target <= 1 s)")
        if "shell loop of single commands" in rows:
            loop = rows["shell loop of single commands"][0]
            j1 = statistics.median(r[0] for r in runs["cold -j 1"])
            j2 = statistics.median(r[0] for r in runs["cold -j 2"])
            print(f"  shell loop vs build -j 1 {loop / j1:.2f}x, -j 2 {loop / j2:.2f}x (medians; target >= 2x)")  # fmt: skip
        failed = [
            [(f["asset"], f["stage"], f["error"]) for f in s["failed"]] for s in summaries.values()
        ]
        # the same assets fail at the same stages on every executor
        assert len({tuple(f[:2] for f in fs) for fs in failed}) == 1, failed


if __name__ == "__main__":
    main()
