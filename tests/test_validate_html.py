"""The HTML report of suture validate opened in headless Chromium (Debian's chromium and
chromium-driver, driven by selenium): self-contained, no console errors, every picture decoded, the
filters hide rows and the columns sort."""

from __future__ import annotations

import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pytest
from suture.pipeline.cages.stage import influence_asset
from suture.pipeline.cluster.stage import cluster_asset
from suture.pipeline.core.images import read_image, write_image
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.seams.stage import build_asset

from tests.validate_cases import bound_bar, usd_mesh

CHROMIUM = shutil.which("chromium")
DRIVER = shutil.which("chromedriver")


class _Refs(HTMLParser):
    """Every URL-valued attribute of the page."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.urls += [v or "" for k, v in attrs if k in ("src", "href", "action", "poster")]


@pytest.fixture
def browser():
    if not (CHROMIUM and DRIVER):
        pytest.skip("chromium and chromium-driver are not installed (ci/setup installs them)")
    from selenium import webdriver  # deferred: only this test drives a browser
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield driver
    driver.quit()


@pytest.fixture
def report(fixtures, tmp_path, run) -> Path:
    """A report over a clustered asset whose texture changed since its golden image and continuity
    map were made, a USD file with an error and a warning, and a cage-bound asset with its
    influence map."""
    a = tmp_path / "torus"
    ingest_file(fixtures / "torus.glb", a)
    build_asset(a)
    cluster_asset(a)
    golden = tmp_path / "golden"
    assert run("validate", a, "--golden", golden, "--update-golden", "--select", "render").code == 0
    tex = a / "textures" / "torus_field.png"  # one block of texels changed: golden and map fail
    img = read_image(tex)
    img[64:80, 64:80, :3] = 1.0 - img[64:80, 64:80, :3]
    write_image(tex, img)
    bad = tmp_path / "bad.usda"
    usd_mesh(bad, normals=[(0, 0, 2)] * 4, extent=False)
    bar = bound_bar(tmp_path)
    influence_asset(bar)
    out = tmp_path / "report.html"
    r = run("validate", a, bad, bar, "--golden", golden, "--html", out)
    assert r.code == 1, r.err
    return out


def _visible(driver) -> list[tuple[str, str]]:
    rows = driver.find_elements("css selector", "#findings tbody tr")
    return [
        (r.get_attribute("data-severity"), r.get_attribute("data-rule"))
        for r in rows
        if r.is_displayed()
    ]


def test_html_report_in_chromium(report, browser):
    html = report.read_text()
    refs = _Refs()
    refs.feed(html)
    assert refs.urls and all(u.startswith(("data:", "#")) for u in refs.urls), refs.urls
    assert not re.search(r"url\((?!data:)", html) and "@import" not in html

    browser.get(report.as_uri())
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]);"
    )
    alts = [alt for alt, _, _ in images]
    for want in ("rendered by suture", "golden image", "FLIP error against the golden image",
                 "seam heat map: cross-seam difference on the UV layout", "cluster preview",
                 "cage influence map"):  # fmt: skip
        assert want in alts, alts
    assert all(done and width > 0 for _, done, width in images), images

    everything = _visible(browser)
    severities = {s for s, _ in everything}
    assert {"error", "warning"} <= severities
    assert ("error", "render/golden/changed") in everything
    assert ("error", "suture/continuity-map-current/stale") in everything

    from selenium.webdriver.support.ui import Select

    Select(browser.find_element("id", "severity-filter")).select_by_value("warning")
    shown = _visible(browser)
    assert shown and {s for s, _ in shown} == {"warning"} and len(shown) < len(everything)
    Select(browser.find_element("id", "severity-filter")).select_by_value("")
    browser.find_element("id", "rule-filter").send_keys("geometry/normals")
    assert _visible(browser) == [("error", "geometry/normals")]
    browser.find_element("id", "rule-filter").clear()
    browser.execute_script(
        "document.getElementById('rule-filter').dispatchEvent(new Event('input'));"
    )
    assert len(_visible(browser)) == len(everything)

    header = browser.find_elements("css selector", "#findings thead th")[2]  # the rule column
    ordered = "return arguments[0].every((x, i, a) => i == 0 || arguments[1] * a[i - 1].localeCompare(x, undefined, {numeric: true}) <= 0);"
    header.click()
    rules = [r for _, r in _visible(browser)]
    assert len(set(rules)) > 2 and browser.execute_script(ordered, rules, 1)
    header.click()
    assert browser.execute_script(ordered, [r for _, r in _visible(browser)], -1)
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []
