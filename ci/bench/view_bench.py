"""Benchmark: the viewer's continuity-map fragment shader against plain bilinear in headless Chromium,
in one run. Software-rendered: Debian's chromium draws WebGL2 through SwiftShader on the CPU, so the
figures are CPU time of the shader, not a GPU's.

Run: .venv/bin/python ci/bench/view_bench.py [--size 1024] [--frames 5]
Builds the torus fixture's continuity map and page, then prints the machine and, per frame at
size x size: a full-screen UV-space pass in which every pixel samples the map (the shader's own
texelFetch bilinear as the baseline, and the continuity map), and the mesh view (the torus filling
part of the frame; plain = the hardware-path bilinear), with the map's cost as a ratio of plain's.
The thesis (3.7) reports more than 1150 fps with continuity mapping against 2400 fps with regular
filtering on an Nvidia GeForce GTX 280, at most about 2.1x plain's frame time; printed beside ours,
which are the same ratio on a software rasterizer.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).parent))
from ingest_bench import machine  # noqa: E402

SUTURE = Path(sys.executable).parent / "suture"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--frames", type=int, default=5)
    args = ap.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    work = Path(tempfile.mkdtemp(prefix="view_bench."))
    try:
        asset, page = work / "torus", work / "view.html"
        t0 = time.perf_counter()
        for cmd in (
            ["ingest", str(REPO / "fixtures" / "torus.glb"), "-o", str(asset)],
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
            js = "return window.suture.passTime(0, arguments[0], arguments[1], arguments[2]);"
            plain_pass = driver.execute_script(js, True, f, n)
            map_pass = driver.execute_script(js, False, f, n)
            js = "return window.suture.frameTime(arguments[0], arguments[1], arguments[2]);"
            plain_view = driver.execute_script(js, "plain", f, n)
            map_view = driver.execute_script(js, "map", f, n)
        finally:
            driver.quit()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"machine: {machine()}")
    print(f"renderer: {renderer} (software: SwiftShader on the CPU)")
    print(
        f"whole processes: ingest + seams build {t1 - t0:.1f} s, suture view {t2 - t1:.1f} s "
        f"({page.name}), page load in chromium {t4 - t3:.1f} s"
    )
    print(f"full-screen UV pass at {n}x{n}, {f} frames:")
    print(f"  bilinear (texelFetch) {plain_pass:8.1f} ms/frame")
    print(
        f"  continuity map        {map_pass:8.1f} ms/frame  ({map_pass / plain_pass:.2f}x bilinear)"
    )
    print(f"torus view at {n}x{n}, {f} frames:")
    print(f"  plain bilinear        {plain_view:8.1f} ms/frame")
    print(f"  continuity map        {map_view:8.1f} ms/frame  ({map_view / plain_view:.2f}x plain)")
    print("thesis (GTX 280): > 1150 fps against 2400 fps plain, <= 2.1x plain's frame time")


if __name__ == "__main__":
    main()
