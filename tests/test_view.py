"""``suture view``: the page, and its GLSL continuity-map sampler checked against the CPU sampler in
headless Chromium (Debian's, WebGL2 through SwiftShader)."""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import sys
import urllib.request
import zlib
from pathlib import Path

import numpy as np
import pytest
from suture.pipeline import ingest, seams, view
from suture.pipeline.seams import sample_points

CHROMIUM = shutil.which("chromium")
DRIVER = shutil.which("chromedriver")
_no_browser = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None, reason="needs Debian's chromium and chromium-driver"
)


def browser_only(test):
    """Needs the browser; slow (SwiftShader: about 50 s for these tests together)."""
    return pytest.mark.slow(_no_browser(test))


@pytest.fixture(scope="module")
def torus(tmp_path_factory):
    """The torus fixture ingested, with its continuity map built (sidecars), and its page."""
    from click.testing import CliRunner
    from suture.cli.app import cli

    fixtures_dir = Path(__file__).parent.parent / "fixtures"
    root = tmp_path_factory.mktemp("view")
    asset = root / "torus"
    runner = CliRunner()
    for args in (
        ["ingest", str(fixtures_dir / "torus.glb"), "-o", str(asset)],
        ["seams", "build", str(asset)],
        [
            "seams",
            "bake",
            str(asset),
            "-o",
            str(root / "baked" / "torus.png"),
        ],  # as build lays it out
    ):
        r = runner.invoke(cli, args)
        assert r.exit_code == 0, r.output
    page = root / "view.html"
    r = runner.invoke(cli, ["view", str(asset), "-o", str(page), "--json"])
    assert r.exit_code == 0, r.output
    return asset, page, json.loads(r.output)


def _open(driver, page: Path) -> None:
    """Loads ``page`` and waits for its script (``document.body.dataset.ready``)."""
    driver.get(page.as_uri())
    state = driver.execute_async_script(
        "const done = arguments[0];"
        "const t = setInterval(() => { if (document.body.dataset.ready) { clearInterval(t);"
        " done(document.body.dataset.ready); } }, 50);"
    )
    assert state == "1", driver.find_element("id", "status").text


def _snapshot(driver, size: int = 256) -> np.ndarray:
    """(size * size, 4) int RGBA8 of the view as drawn now."""
    px = driver.execute_script("return window.suture.snapshot(arguments[0]);", size)
    return np.frombuffer(base64.b64decode(px), np.uint8).reshape(-1, 4).astype(int)


@pytest.fixture(scope="module")
def browser(torus):
    """Headless Chromium on the torus page, with its console and network logged."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--window-size=800,600",
    ):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_script_timeout(300)
    try:
        _open(driver, torus[1])
        yield driver
    finally:
        driver.quit()


def test_view_writes_one_self_contained_page(torus, run):
    import jsonschema
    from suture.pipeline.core.schemas import load_json_schema

    asset, page, rep = torus
    jsonschema.validate(rep, load_json_schema("view"))
    html = page.read_text(encoding="utf-8")
    (m,) = rep["meshes"]
    assert m["continuity_map"] == "sidecars" and m["texture"] == "torus_field.png"
    assert m["baked"] == str(asset.parent / "baked" / "torus.png")
    assert rep["bytes"] == len(html.encode("utf-8"))
    # nothing to fetch: no external script, stylesheet, image or URL
    assert (
        "<script src" not in html
        and "<link" not in html
        and "http://" not in html.split("suture-data")[0]
    )
    assert html.count("<script") == 2
    assert run("view", asset, "-o", page).code == 2  # exists: --force replaces it
    assert run("view", asset, "-o", page, "--force").code == 0
    assert page.read_text(encoding="utf-8") == html  # same inputs, same bytes
    r = run("view", asset)
    assert r.code == 2 and "--serve" in r.err
    r = run("view", asset.parent / "nope", "-o", asset.parent / "x.html")
    assert r.code == 3 and "nope" in r.err and not (asset.parent / "x.html").exists()


def _payload(page: Path) -> dict:
    html = page.read_text(encoding="utf-8")
    start = html.index('<script id="suture-data" type="application/json">') + len(
        '<script id="suture-data" type="application/json">'
    )
    return json.loads(html[start : html.index("</script>", start)])


def test_bake_layer_gives_the_baked_switch_and_keeps_the_artists_texture_for_plain(
    torus, tmp_path, run
):
    asset = tmp_path / "torus"
    shutil.copytree(torus[0], asset)
    assert run("seams", "bake", asset).code == 0  # ASSET/textures/torus_field_baked.png + bake.usda
    page = tmp_path / "v.html"
    r = run("view", asset, "-o", page, "--json")
    assert r.code == 0, r.err
    (m,) = json.loads(r.out)["meshes"]
    assert m["baked"] == str(asset / "textures" / "torus_field_baked.png")
    data = _payload(page)
    (mesh,) = data["meshes"]
    names = [img["name"] for img in data["images"]]
    assert names[mesh["baked"]] == "torus_field_baked.png"
    assert mesh["image"] == data["maps"][0]["image"] != mesh["baked"]  # plain: the artist's texture


def test_serve_prints_a_local_url_that_answers_with_the_page(torus):
    asset, page, _ = torus
    proc = subprocess.Popen(
        [sys.executable, "-m", "suture.cli.main", "view", str(asset), "--serve"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        while line and "serving" not in line:
            line = proc.stdout.readline()
        url = line.split()[1]
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=30) as resp:
            assert resp.status == 200 and resp.read() == page.read_bytes()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def _uv_probes(cmap: seams.ContinuityMap) -> np.ndarray:
    """A grid of UVs, points on both instances of every seam and the seams' end points (chart corners)."""
    g = (np.arange(96) + 0.37) / 96
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    p0, p1, _ = sample_points(cmap.pairs, cmap.width, cmap.height)
    pr = cmap.pairs
    corners = np.vstack([pr.a0, pr.b0, pr.a1, pr.b1])
    texel = (np.arange(0, cmap.width, 7) + 0.5) / cmap.width  # texel centres and cell edges
    exact = np.stack(np.meshgrid(texel, texel + 0.5 / cmap.width), -1).reshape(-1, 2)
    return np.vstack([grid, p0, p1, corners, exact])


@browser_only
def test_gpu_continuity_map_equals_the_cpu_sampler(torus, browser):
    asset, _, _ = torus
    cmap = seams.ContinuityMap.load(asset)
    uv = _uv_probes(cmap)
    tex = view.rgba8(cmap.texture).astype(np.float32) / 255.0  # what the page uploads
    # the CPU samples the exact points (on the seams, at the corners), the GPU their float32 nearest
    cpu = cmap.sample(uv, tex)
    gpu_uv = uv.astype(np.float32).reshape(-1).tolist()
    gpu = np.array(
        browser.execute_script("return window.suture.sampleUV(0, arguments[0]);", gpu_uv)
    )
    gpu = gpu.reshape(-1, 4)
    err = np.abs(gpu - cpu).max(axis=1)
    worst = int(err.argmax())
    assert err.max() < 1e-3, (
        f"{(err >= 1e-3).sum()} of {len(uv)} points differ; worst {err.max():.4f} at uv {uv[worst]} "
        f"(filter {cmap.filters(uv[worst : worst + 1])[0]})"
    )
    # every branch of the sampler was exercised (but the mean fallback: the torus has no gap the
    # non-shared triangulation could not fill; points just off its charts' corners read their seam point)
    assert set(np.unique(cmap.filters(uv))) >= {0, 1, 2, 5}
    # plain bilinear is the same function as the CPU's outside listed cells, and differs near seams
    plain = np.array(
        browser.execute_script("return window.suture.sampleUV(0, arguments[0], 'plain');", gpu_uv)
    ).reshape(-1, 4)
    assert np.abs(plain - cpu).max() > 0.05


def _seam_points(asset: Path, cmap: seams.ContinuityMap):
    mesh = ingest.load(asset).meshes[0]
    p0, p1, edge = sample_points(cmap.pairs, cmap.width, cmap.height)
    pr = cmap.pairs
    t = np.linalg.norm(p0 - pr.a0[edge], axis=1) / np.linalg.norm(pr.b0 - pr.a0, axis=1)[edge]
    a, b = mesh.points[pr.vertices[edge, 0]], mesh.points[pr.vertices[edge, 1]]
    return (
        (a + t[:, None] * (b - a)).astype(np.float32),
        p0.astype(np.float32),
        p1.astype(np.float32),
    )


@browser_only
def test_screen_space_cross_seam_difference(torus, browser):
    asset, _, _ = torus
    cmap = seams.ContinuityMap.load(asset)
    xyz, p0, p1 = _seam_points(asset, cmap)
    diffs = {}
    for mode in ("map", "plain", "baked"):
        a, b = browser.execute_script(
            "return window.suture.probe(0, arguments[0], arguments[1], arguments[2], arguments[3]);",
            xyz.reshape(-1).tolist(),
            p0.reshape(-1).tolist(),
            p1.reshape(-1).tolist(),
            mode,
        )
        a, b = (
            np.frombuffer(base64.b64decode(s), np.uint8).reshape(-1, 4).astype(int) for s in (a, b)
        )
        covered = (a[:, 3] > 0) & (b[:, 3] > 0)
        assert covered.sum() > 500  # the seams cover many pixels of the 256 x 256 view
        diffs[mode] = np.abs(a[covered, :3] - b[covered, :3]).max(axis=1)
    assert diffs["map"].max() <= 1  # within one 8-bit step
    assert diffs["plain"].max() > 20 and (diffs["plain"] > 1).mean() > 0.1
    assert diffs["baked"].max() < diffs["plain"].max()  # the bake's padding helps plain bilinear


@browser_only
def test_cross_seam_error_overlay_measures_the_filters_jump(torus, browser):
    """The heat overlay's value at a seam point is |f(point) - f(twin)|: the CPU's for plain bilinear
    (large), below 1/255 for the continuity map; on screen, hot pixels with plain and none with it."""
    from suture.pipeline.core.sampling import bilinear

    asset, page, _ = torus
    _open(browser, page)
    cmap = seams.ContinuityMap.load(asset)
    p0, p1, edge = sample_points(cmap.pairs, cmap.width, cmap.height)
    tex = view.rgba8(cmap.texture).astype(np.float64) / 255.0
    uv = p0.astype(np.float32).reshape(-1).tolist()
    js = "return window.suture.sampleUV(0, arguments[0], arguments[1]);"
    got = {
        w: np.array(browser.execute_script(js, uv, w)).reshape(-1, 4)
        for w in ("error-plain", "error-map")
    }
    assert (got["error-plain"][:, 3] == 1).all() and (got["error-map"][:, 3] == 1).all()  # in reach
    cpu_plain = np.abs(bilinear(tex, p0) - bilinear(tex, p1))[:, :3].max(axis=1)
    gpu_plain = got["error-plain"][:, :3].max(axis=1)
    # at a seam's end the nearest seam may be the neighbouring one (a tie at distance 0): its jump
    pr = cmap.pairs
    px = p0 * [cmap.width, cmap.height]
    ends = np.vstack([pr.a0, pr.b0]) * [cmap.width, cmap.height]
    inner = np.linalg.norm(px[:, None] - ends[None], axis=2).min(axis=1) > 0.05
    assert inner.mean() > 0.9
    assert np.abs(gpu_plain - cpu_plain)[inner].max() < 1e-3
    assert cpu_plain.max() > 0.1 and (cpu_plain > 1 / 255).mean() > 0.3  # plain jumps at its seams
    assert got["error-map"][:, :3].max() < 1 / 255  # the map does not
    browser.execute_script(
        "window.suture.set('lit', false); window.suture.set('overlay', 'error');"
    )
    hot = {}
    for mode in ("plain", "map"):
        browser.execute_script("window.suture.set('mode', arguments[0]);", mode)
        px = _snapshot(browser)
        hot[mode] = int((px[:, 0] - px[:, 2] >= 24).sum())  # heat >= 1/255; the rest is grey
    browser.execute_script("window.suture.set('overlay', 'none'); window.suture.set('lit', true);")
    assert hot["plain"] > 200 and hot["map"] == 0, hot


@browser_only
def test_cage_influence_overlay_shows_b(tmp_path, run, browser):
    """A cage-bound asset: the page carries the binding's b per corner and paints it red (T) to blue
    (J), as the thesis' influence map (Fig. 50)."""
    from pxr import Usd

    from tests.test_cages_stage import setup

    a, bar, _, _ = setup(tmp_path)
    assert run("cage", "bind", a, "--cages", tmp_path / "rig.usda").code == 0
    page = tmp_path / "bar.html"
    r = run("view", a, "-o", page, "--json")
    assert r.code == 0, r.err
    (m,) = json.loads(r.out)["meshes"]
    assert m["cage_influence"] is True and m["texture"] is None
    stage = Usd.Stage.Open(str(a / "asset.usda"))
    prim = stage.GetPrimAtPath("/bar/Geom/bar")
    b = np.asarray(prim.GetAttribute("suture:cage:boundaryWeight").Get(), np.float64)
    assert b.min() < 0.05 and b.max() > 0.95  # the bar spans both cages: T and J regions
    (mesh,) = _payload(page)["meshes"]
    corners = np.frombuffer(zlib.decompress(base64.b64decode(mesh["influence"])), np.float32)
    tri = ingest.load(a).meshes[0].triangles.reshape(-1)
    np.testing.assert_allclose(corners, b[tri], atol=1e-6)
    _open(browser, page)
    browser.execute_script(
        "window.suture.set('lit', false); window.suture.set('overlay', 'influence');"
    )
    px = _snapshot(browser)
    shown = px[np.any(px[:, :3] != px[0, :3], axis=1)]  # not the background (the corner's)
    assert len(shown) > 2000
    assert (shown[:, 1] == 0).all() and (np.abs(shown[:, 0] + shown[:, 2] - 255) <= 1).all()
    assert (shown[:, 0] > 240).sum() > 100 and (shown[:, 2] > 240).sum() > 100  # red and blue
    # an asset without a binding: grey
    r = run("view", bar_glb(tmp_path, bar), "-o", tmp_path / "plain.html", "--json")
    assert r.code == 0 and json.loads(r.out)["meshes"][0]["cage_influence"] is False
    _open(browser, tmp_path / "plain.html")
    browser.execute_script(
        "window.suture.set('lit', false); window.suture.set('overlay', 'influence');"
    )
    px = _snapshot(browser)
    shown = px[np.any(px[:, :3] != px[0, :3], axis=1)]
    assert len(shown) > 2000 and (np.abs(shown[:, :3] - 128) <= 1).all()


def bar_glb(tmp_path: Path, bar) -> Path:
    out = tmp_path / "bar.glb"
    bar.export(out)
    return out


@browser_only
def test_page_loads_without_console_errors_or_network_requests(torus, browser):
    _, page, _ = torus
    browser.get_log("browser"), browser.get_log("performance")  # what earlier tests left
    _open(browser, page)
    for key, value in [("mode", m) for m in ("plain", "baked", "map")] + [
        ("overlay", o) for o in ("clusters", "filter", "error", "influence", "colors", "none")
    ]:
        browser.execute_script("window.suture.set(arguments[0], arguments[1]);", key, value)
    browser.execute_script("window.suture.set('seams', true);")
    logs = browser.get_log("browser")
    bad = [e for e in logs if e["level"] in ("SEVERE", "WARNING")]
    assert not bad, bad
    requests = [
        json.loads(e["message"])["message"]
        for e in browser.get_log("performance")
        if '"Network.requestWillBeSent"' in e["message"]
    ]
    urls = [r["params"]["request"]["url"] for r in requests]
    assert urls == [page.as_uri()], urls


@browser_only
def test_untextured_asset_page_loads_clean(fixtures, tmp_path, run, browser):
    page = tmp_path / "cube.html"
    assert run("view", fixtures / "cube.stl", "-o", page).code == 0
    browser.get_log("browser")
    _open(browser, page)
    for mode in ("map", "plain"):
        for overlay in ("error", "filter", "none"):
            browser.execute_script(
                "window.suture.set('mode', arguments[0]); window.suture.set('overlay', arguments[1]);",
                mode,
                overlay,
            )
    bad = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert not bad, bad


@browser_only
def test_gpu_sampler_on_a_1024_atlas_follows_the_cpu_up_to_its_own_jumps(
    corpus, tmp_path, run, browser
):
    """CesiumMan (1024x1024, 270 seam edges): the GPU's value is the CPU's within 1e-3, except within
    float32 reach (2e-4 pixels) of a jump of the CPU sampler itself, where it is one of the values
    beside the jump."""
    glb = corpus / "draco/testdata/CesiumMan/glTF_Binary/CesiumMan.glb"
    if not glb.is_file():
        pytest.skip("CesiumMan is not in the corpus")
    asset, page = tmp_path / "cm", tmp_path / "cm.html"
    for args in (
        ("ingest", glb, "-o", asset),
        ("seams", "build", asset),
        ("view", asset, "-o", page),
    ):
        assert run(*args).code == 0
    _open(browser, page)
    cmap = seams.ContinuityMap.load(asset)
    uv = _uv_probes(cmap)
    tex = view.rgba8(cmap.texture).astype(np.float32) / 255.0
    cpu = cmap.sample(uv, tex)
    gpu = np.array(
        browser.execute_script(
            "return window.suture.sampleUV(0, arguments[0]);",
            uv.astype(np.float32).reshape(-1).tolist(),
        )
    ).reshape(-1, 4)
    err = np.abs(gpu - cpu).max(axis=1)
    off = np.flatnonzero(err >= 1e-3)
    assert len(off) <= len(uv) // 5000, f"{len(off)} of {len(uv)} points differ"
    r = 2e-4 / np.array([cmap.width, cmap.height])
    for i in off:
        near = (
            uv[i]
            + np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [-1, -1], [1, -1], [-1, 1]]) * r
        )
        jump = np.abs(cmap.sample(near, tex) - cpu[i]).max()
        assert err[i] <= jump + 1e-3, (uv[i], err[i], jump)


@browser_only
def test_validate_html_report_links_a_viewer_page_per_input(
    torus, fixtures, tmp_path, run, browser
):
    asset, page, _ = torus
    report = tmp_path / "report.html"
    args = ("validate", asset, fixtures / "cube.stl", "--select", "geometry", "--html", report)
    r = run(*args, "--views")
    assert r.code in (0, 1), r.err
    folder = tmp_path / "report_views"
    assert sorted(p.name for p in folder.iterdir()) == ["0-torus.html", "1-cube.stl.html"]
    html = report.read_text(encoding="utf-8")
    assert html.count('<p class="viewer">') == 2
    assert (
        'href="report_views/0-torus.html"' in html and 'href="report_views/1-cube.stl.html"' in html
    )
    # the page is the one suture view writes
    assert (folder / "0-torus.html").read_bytes() == page.read_bytes()
    # outputs are replaced only with --force; --views needs the report
    report.unlink()
    r = run(*args, "--views")
    assert r.code == 2 and "report_views" in r.err and not report.exists()
    assert run(*args, "--views", "--force").code in (0, 1)
    assert (folder / "0-torus.html").read_bytes() == page.read_bytes()
    r = run("validate", asset, "--views")
    assert r.code == 2 and "--views needs --html" in r.err
    # without --views the report stays self-contained: no link
    plain = tmp_path / "plain.html"
    assert run(*args[:-1], plain).code in (0, 1)
    assert "report_views" not in plain.read_text(encoding="utf-8")
    # in the browser the report's link opens the viewer
    browser.get(report.as_uri())
    browser.find_element("css selector", "p.viewer a").click()
    state = browser.execute_async_script(
        "const done = arguments[0];"
        "const t = setInterval(() => { if (document.body.dataset.ready) { clearInterval(t);"
        " done(document.body.dataset.ready); } }, 50);"
    )
    assert state == "1" and browser.current_url == (folder / "0-torus.html").as_uri()


def _hue(ids: np.ndarray) -> np.ndarray:
    """The cluster overlay's colour of each id, as the shader computes it, in 0..255."""
    h = np.modf(ids * 0.618034)[0][:, None]
    rgb = np.clip(np.abs(np.mod(h * 6.0 + np.array([0.0, 4.0, 2.0]), 6.0) - 3.0) - 1.0, 0.0, 1.0)
    return (rgb * 0.8 + 0.2) * 255.0


@browser_only
def test_cluster_overlay_and_seam_edges(torus, tmp_path, run, browser):
    """Clustered: each corner carries its triangle's cluster id and the overlay paints only the ids'
    colours; the seam-edge lines add one colour and nothing else."""
    asset = tmp_path / "torus"
    shutil.copytree(torus[0], asset)
    assert run("cluster", asset).code == 0
    page = tmp_path / "clusters.html"
    assert run("view", asset, "-o", page).code == 0
    (mesh,) = _payload(page)["meshes"]
    corners = np.frombuffer(zlib.decompress(base64.b64decode(mesh["cluster"])), np.float32)
    ids = ingest.load(asset).meshes[0].attributes["clusterId"].corners().reshape(-1)
    assert np.array_equal(corners, ids) and len(np.unique(ids)) > 3
    _open(browser, page)
    browser.execute_script(
        "window.suture.set('lit', false); window.suture.set('overlay', 'clusters');"
    )
    px = _snapshot(browser)
    shown = px[np.any(px[:, :3] != px[0, :3], axis=1), :3]
    colours = _hue(np.unique(ids))
    nearest = np.abs(shown[:, None, :] - colours[None]).max(axis=2).min(axis=1)
    assert len(shown) > 2000 and nearest.max() <= 1.0  # every pixel is some cluster's colour
    assert len({tuple(c) for c in shown}) > 3
    browser.execute_script("window.suture.set('seams', true);")
    lines = _snapshot(browser)
    browser.execute_script(
        "window.suture.set('seams', false); window.suture.set('overlay', 'none');"
    )
    changed = lines[np.any(lines != px, axis=1), :3]
    assert len(changed) > 100 and len({tuple(c) for c in changed}) == 1, changed[:5]


@browser_only
def test_gpu_samples_a_map_grown_for_charts_beyond_a_clamped_edge(browser, tmp_path, run):
    """Charts a period right of the square under clamp-to-edge: the page carries the grown grid
    (pad) and the grown texture, and the shader moves texture points onto that grid as the CPU
    sampler does: the same values on the grid of probes, the seams and the chart corners, on the
    clamped charts' seams too."""
    from suture.pipeline import export

    from tests.atlases import AtlasSpec, atlas_asset

    export.save(atlas_asset(AtlasSpec(charts=64, size=256, wrapped=(3, 10, 20), wrap="clamp"), wrap="clamp"),
                tmp_path / "c.glb")  # fmt: skip
    a, page = tmp_path / "c", tmp_path / "c.html"
    for args in (
        ("ingest", tmp_path / "c.glb", "-o", a),
        ("seams", "build", a),
        ("view", a, "-o", page),
    ):
        assert run(*args).code == 0
    cmap = seams.ContinuityMap.load(a)
    (packed,) = _payload(page)["maps"]
    assert packed["pad"] == [0, 0, cmap.padding.right, 0] and cmap.padding.right > 4
    assert (packed["width"], packed["height"]) == (cmap.table.width, 256)
    uv = _uv_probes(cmap)
    assert (uv[:, 0] > 1).sum() > 100  # on the clamped charts
    tex = view.rgba8(cmap.texture).astype(np.float32) / 255.0
    cpu = cmap.sample(uv, tex)
    try:
        _open(browser, page)
        gpu = np.array(
            browser.execute_script(
                "return window.suture.sampleUV(0, arguments[0]);",
                uv.astype(np.float32).reshape(-1).tolist(),
            )
        ).reshape(-1, 4)
    finally:
        browser.get("about:blank")
    err = np.abs(gpu - cpu).max(axis=1)
    assert err.max() < 1e-3, (
        f"{(err >= 1e-3).sum()} of {len(uv)} differ, worst {err.max():.4f} at {uv[err.argmax()]}"
    )


@browser_only
def test_a_z_up_asset_stands_up_in_the_viewer(tmp_path, run, browser):
    """The orbit turns about the stage's up axis: a Z-up post is drawn upright (it lay on its side)."""
    from tests.test_stage_frame import post

    pages = {}
    for up in ("Z", "Y"):
        assert run("ingest", post(tmp_path / f"{up}.usda", up), "-o", tmp_path / up).code == 0
        pages[up] = tmp_path / f"{up}.html"
        assert run("view", tmp_path / up, "-o", pages[up]).code == 0
    browser.get_log("browser")
    for up, page in pages.items():
        _open(browser, page)
        assert browser.execute_script("return window.suture.info().up;") == (
            [0, 0, 1] if up == "Z" else [0, 1, 0]
        )
        px = _snapshot(browser, 128).reshape(128, 128, 4)[..., :3]
        fg = np.abs(px - px[0, 0]).max(axis=2) > 8
        ys, xs = np.nonzero(fg)
        assert np.ptp(ys) > 2.5 * np.ptp(xs), up  # tall and narrow on screen
    bad = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert not bad, bad
