"""Benchmark: the viewer's continuity-map fragment shader against plain bilinear in headless Chromium,
in one run. Software-rendered: Debian's chromium draws WebGL2 through SwiftShader on the CPU, so the
figures are CPU time of the shader, not a GPU's.

Run: .venv/bin/python ci/bench/view_bench.py [--size 1024] [--frames 3] [--rounds 3] [--input MODEL]
Builds the continuity map and page of MODEL (default the torus fixture, 256^2 atlas; e.g. the
corpus' CesiumMan.glb for a 1024^2 one), then prints the machine and, per frame at
size x size: a full-screen UV-space pass in which every pixel samples the map (the shader's own
texelFetch bilinear as the baseline, and the continuity map), and the mesh view (the model filling
part of the frame; plain = the hardware-path bilinear), with the map's cost as a ratio of plain's.
The thesis (3.7) reports more than 1150 fps with continuity mapping against 2400 fps with regular
filtering on an Nvidia GeForce GTX 280, at most about 2.1x plain's frame time; printed beside ours,
which are the same ratio on a software rasterizer.
"""

from __future__ import annotations

import argparse
import base64
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).parent))
from ingest_bench import machine  # noqa: E402

SUTURE = Path(sys.executable).parent / "suture"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--input", type=Path, default=REPO / "fixtures" / "torus.glb")
    args = ap.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    work = Path(tempfile.mkdtemp(prefix="view_bench."))
    try:
        asset, page = work / "asset", work / "view.html"
        t0 = time.perf_counter()
        for cmd in (
            ["ingest", str(args.input), "-o", str(asset)],
            ["seams", "build", str(asset)],
        ):
            subprocess.run([str(SUTURE), *cmd, "-q"], check=True)
        t1 = time.perf_counter()
        subprocess.run([str(SUTURE), "view", str(asset), "-o", str(page), "-q"], check=True)
        t2 = time.perf_counter()
        opts = webdriver.ChromeOptions()
        opts.binary_location = shutil.which("chromium") or "chromium"
        for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage"):
            opts.add_argument(a)
        for a in ("--use-angle=swiftshader", "--enable-unsafe-swiftshader"):
            opts.add_argument(a)
        driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
        driver.set_script_timeout(600)
        try:
            t3 = time.perf_counter()
            driver.get(page.as_uri())
            while not driver.execute_script("return document.body.dataset.ready"):
                time.sleep(0.05)
            t4 = time.perf_counter()
            renderer = driver.execute_script(
                "const gl = document.createElement('canvas').getContext('webgl2');"
                "const e = gl.getExtension('WEBGL_debug_renderer_info');"
                "return e ? gl.getParameter(e.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);"
            )
            n, f = args.size, args.frames
            # alternating rounds, the best of each: on a shared machine the other load only adds
            passes = "return window.suture.passTime(0, arguments[0], arguments[1], arguments[2]);"
            views = "return window.suture.frameTime(arguments[0], arguments[1], arguments[2]);"
            best = {}
            for _ in range(args.rounds):
                for key, js, arg in (("plain_pass", passes, True), ("map_pass", passes, False),
                                     ("plain_view", views, "plain"), ("map_view", views, "map")):  # fmt: skip
                    ms = driver.execute_script(js, arg, f, n)
                    best[key] = min(best.get(key, ms), ms)
            plain_pass, map_pass = best["plain_pass"], best["map_pass"]
            plain_view, map_view = best["plain_view"], best["map_view"]
            shot = driver.execute_script("return window.suture.snapshot(arguments[0]);", n)
            px = np.frombuffer(base64.b64decode(shot), np.uint8).reshape(-1, 4)[:, :3]
            covered = float(np.any(px != px[0], axis=1).mean())  # not the background's colour
        finally:
            driver.quit()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"machine: {machine()}, load average {os.getloadavg()[0]:.1f} at the end")
    print(f"renderer: {renderer} (software: SwiftShader on the CPU)")
    print(
        f"whole processes: ingest + seams build {t1 - t0:.1f} s, suture view {t2 - t1:.1f} s "
        f"({page.name}), page load in chromium {t4 - t3:.1f} s"
    )
    print(f"full-screen UV pass at {n}x{n}, best of {args.rounds} rounds of {f} frames:")
    print(f"  bilinear (texelFetch) {plain_pass:8.1f} ms/frame")
    print(
        f"  continuity map        {map_pass:8.1f} ms/frame  ({map_pass / plain_pass:.2f}x bilinear)"
    )
    print(f"{args.input.name} view at {n}x{n} (it covers {covered:.0%} of the frame), same rounds:")
    print(f"  plain bilinear        {plain_view:8.1f} ms/frame")
    print(f"  continuity map        {map_view:8.1f} ms/frame  ({map_view / plain_view:.2f}x plain)")
    print("thesis (GTX 280): > 1150 fps against 2400 fps plain, <= 2.1x plain's frame time")


if __name__ == "__main__":
    main()
