"""suture validate as a CI gate: inputs (paths, folders, globs, every kind), exit codes, stderr,
configuration, --fix, and the JSON and JUnit reports."""

from __future__ import annotations

import json
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate import RULES
from suture.pipeline.validate import stage as validate_stage
from suture.pipeline.validate.registry import markdown_table

from tests.conftest import ROOT
from tests.validate_cases import usd_mesh

SCHEMA = json.loads((resources.files("suture.schemas") / "validate.schema.json").read_text())
UVS = [(0, 0), (1, 0), (1, 1), (0, 1)]


def _report(r) -> dict:
    doc = json.loads(r.out)
    jsonschema.validate(doc, SCHEMA)
    return doc


@pytest.fixture
def tree(fixtures, tmp_path):
    """A folder of inputs: an asset folder, a clean USD layer, a glTF, an STL in a subfolder."""
    t = tmp_path / "tree"
    ingest_file(fixtures / "torus.glb", t / "torus")
    usd_mesh(t / "quad.usda")
    shutil.copy(fixtures / "two_meshes.gltf", t)
    shutil.copy(fixtures / "two_meshes.bin", t)
    (t / "sub").mkdir()
    shutil.copy(fixtures / "cube.stl", t / "sub")
    (t / "notes.txt").write_text("not an input")
    return t


def _files(folder) -> dict:
    return {f: f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}


def test_folders_globs_and_every_kind(tree, run):
    before = _files(tree)
    doc = _report(run("validate", tree, "--json"))
    assert _files(tree) == before  # read in memory: nothing written beside the inputs, none changed
    assert doc["exit_code"] == 0 and doc["ok"]
    got = [(a["input"].removeprefix(str(tree) + "/"), a["kind"]) for a in doc["assets"]]
    assert got == [
        ("quad.usda", "usd"),
        ("sub/cube.stl", "mesh"),
        ("torus", "usd"),
        ("two_meshes.gltf", "gltf"),
    ]
    assert all(a["readable"] and a["rules"] for a in doc["assets"])
    globbed = _report(run("validate", f"{tree}/**/*.stl", f"{tree}/*.gltf", "--json"))
    assert [a["kind"] for a in globbed["assets"]] == ["mesh", "gltf"]
    assert "gltf/khronos" in globbed["assets"][1]["rules"]


def test_exit_codes_and_one_line_per_failing_asset(tree, fixtures, tmp_path, run_process):
    bad = tmp_path / "bad.usda"
    usd_mesh(bad, normals=[(0, 0, 2)] * 4)
    r = run_process("validate", tree / "quad.usda", bad)
    assert r.code == 1
    assert "error geometry/normals /Root/M: 4 of 4 normals are not of unit length" in r.out
    assert r.err.splitlines() == [f"suture: {bad}: FAILED (1 errors, 0 warnings)"]

    not_glb = tmp_path / "x.glb"  # the new user's first try: not USD, and here not even a GLB
    shutil.copy(fixtures / "cube.stl", not_glb)
    r = run_process("validate", not_glb, tree / "quad.usda", tmp_path / "nothere.obj")
    assert r.code == 3
    assert r.err.splitlines() == [
        f"suture: {not_glb}: unreadable: not a GLB file (bad magic)",
        f"suture: {tmp_path / 'nothere.obj'}: unreadable: no such file",
    ]
    assert run_process("validate", fixtures / "malformed" / "unsupported.fbx").code == 3

    r = run_process("validate", bad, "--max-warnings", "0", "--ignore", "geometry/normals")
    assert r.code == 0
    warned = tmp_path / "warned.usda"
    usd_mesh(warned, up=None, meters=1.0)
    r = run_process("validate", warned, "--select", "geometry/up-axis", "--max-warnings", "0")
    assert r.code == 1 and "1 warnings, more than the 0 allowed" in r.err


def test_every_malformed_fixture_is_a_finding_or_unreadable(fixtures, run_process):
    """The malformed fixtures and the fuzz run's regression files (a USD attribute of an unknown
    value type exited 4 here): each input's one stderr line, no internal error, no pxr output."""
    r = run_process("validate", fixtures / "malformed", "--isolated", "--json")
    doc = json.loads(r.out)
    assert r.code == 3 and doc["totals"]["unreadable"] > 0 and doc["totals"]["failed"] > 10
    inputs = {a["input"] for a in doc["assets"]}
    assert str(fixtures / "malformed" / "fuzz" / "usda" / "unknown_value_type.usda") in inputs
    for line in r.err.splitlines():
        path, _, rest = line.removeprefix("suture: ").partition(": ")
        assert path in inputs and (
            rest.startswith("unreadable: ") or rest.startswith("FAILED (")
        ), line
    bad = next(a for a in doc["assets"] if a["input"].endswith("unknown_value_type.usda"))
    assert "points holds no usable value (declared 'point1f[]')" in [
        f["message"] for f in bad["findings"] if f["rule"] == "geometry/topology"
    ]


def test_unresolvable_texture_is_a_finding_not_a_crash(tmp_path, run_process):
    """It exited 4 with an AttributeError after raw pxr warnings."""
    p = tmp_path / "tex.usda"
    usd_mesh(p, uvs=UVS, texture="./nope.png")
    sub = tmp_path / "sub.usda"
    stage = usd_mesh(sub)
    stage.GetRootLayer().subLayerPaths.append("./missing_sub.usda")
    stage.GetRootLayer().Save()
    r = run_process("validate", p, sub)
    assert r.code == 1
    assert (
        "error texture/missing /Root/M_mat/tex: texture file './nope.png' does not resolve" in r.out
    )
    assert "UnresolvableDependency" in r.out and "CompositionError" in r.out
    assert "Warning" not in r.err and "Traceback" not in r.err
    assert len(r.err.splitlines()) == 2
    # the exported GLB names the missing image by its path: the validator's IO_ERROR (quoting a
    # temporary folder, so the report changed run to run) and URI_GLB said it twice more
    assert "gltf/export" not in r.out and "suture-validate-" not in r.out


def test_list_rules_is_the_readme_table(run):
    r = run("validate", "--list-rules")
    assert r.code == 0 and r.out == markdown_table()
    assert markdown_table() in (ROOT / "README.md").read_text()
    doc = json.loads(run("validate", "--list-rules", "--json").out)
    assert [x["id"] for x in doc["rules"]][:3] and len(doc["rules"]) == len(RULES)
    cats = {x["category"] for x in doc["rules"]}
    assert cats == {"usd", "gltf", "geometry", "texture", "suture", "render"}
    assert all(
        x["description"] and x["severity"] in ("error", "warning", "info") for x in doc["rules"]
    )


def _validation_section() -> str:
    text = (ROOT / "README.md").read_text()
    return text[text.index("## Validation") : text.index("## Library")]


def test_readme_gives_every_option_an_example_and_every_threshold():
    """The README's Validation section: a row per option of `suture validate --help` whose example
    is a validate command using it, and the thresholds table with each default."""
    from suture.cli.validate import validate_cmd
    from suture.pipeline.validate import THRESHOLDS

    rows = {}
    for line in _validation_section().splitlines():
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        if len(cells) == 3 and cells[1].startswith("`suture validate"):
            rows[cells[0]] = cells[1].strip("`") + " "
    options = [p for p in validate_cmd.params if p.param_type_name == "option"]
    assert len(options) > 20 and len(rows) == len(options), sorted(rows)
    for opt in options:
        [(names, example)] = [(k, v) for k, v in rows.items() if f"`{opt.opts[-1]}" in k]
        assert any(f" {o} " in example or f" {o}=" in example for o in opt.opts), (names, example)
    for name, (default, _) in THRESHOLDS.items():
        assert f"| `{name}` | {default:g} |" in _validation_section(), name


def test_without_the_khronos_validator_says_how_to_get_it(fixtures, run_process, monkeypatch):
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent))  # no node on it
    r = run_process("validate", fixtures / "torus.glb", "--json")
    doc = json.loads(r.out)
    assert r.code == 0 and not any(x.startswith("gltf/khronos") for x in doc["assets"][0]["rules"])
    assert "gltf/import" in doc["assets"][0]["rules"]
    assert r.err == (
        "suture: warning: the Khronos glTF validator is not installed: the gltf rules did not run "
        "(install node and 'npm install gltf-validator', then set SUTURE_NODE_MODULES to that "
        "node_modules folder)\n"
    )


def test_config_file_profiles_and_selection(tmp_path, run, monkeypatch):
    p = tmp_path / "odd.usda"
    from suture.pipeline.core.images import write_image

    write_image(tmp_path / "odd.png", np.full((60, 100, 3), 0.5, np.float32))
    usd_mesh(p, uvs=UVS, texture="./odd.png")

    def npot(doc):
        return [
            f["severity"]
            for f in doc["assets"][0]["findings"]
            if f["rule"] == "texture/non-power-of-two"
        ]

    doc = _report(run("validate", p, "--json"))
    assert npot(doc) == ["info"] and doc["exit_code"] == 0
    assert npot(_report(run("validate", p, "--json", "--profile", "web"))) == ["warning"]
    strict = _report(run("validate", p, "--json", "--profile", "strict"))
    assert npot(strict) == ["info"] and strict["exit_code"] == 0  # infos stay infos
    promoted = _report(
        run("validate", p, "--json", "--profile", "strict", "--threshold", "max-texture-size=64")
    )
    assert promoted["exit_code"] == 1
    assert [
        f["severity"]
        for f in promoted["assets"][0]["findings"]
        if f["rule"] == "texture/resolution"
    ] == ["error"]

    (tmp_path / "suture.toml").write_text(
        '[validate]\nignore = ["geometry"]\n[validate.severity]\n"texture/non-power-of-two" = "error"\n'
    )
    sub = tmp_path / "deeper"
    sub.mkdir()
    monkeypatch.chdir(sub)  # found from the current folder upward
    doc = _report(run("validate", p, "--json"))
    assert npot(doc) == ["error"] and not any(
        f["rule"].startswith("geometry") for f in doc["assets"][0]["findings"]
    )
    assert doc["exit_code"] == 1
    assert _report(run("validate", p, "--json", "--isolated"))["exit_code"] == 0
    (tmp_path / "suture.toml").write_text('[validate]\nselect = ["nonsense"]\n')
    r = run("validate", p)
    assert r.code == 3 and "names no rule or category: 'nonsense'" in r.err


def test_parallel_gives_the_same_report(tree, run, monkeypatch):
    one = _report(run("validate", tree, "--json"))
    monkeypatch.setattr(
        validate_stage, "WORKER_START_S", 1e-9
    )  # a worker repays itself on any work
    two = _report(run("validate", tree, "--json", "-j", "2"))
    assert one == two


def test_inputs_in_flight_give_the_same_reports_in_order(tree, fixtures, monkeypatch):
    """Up to IN_FLIGHT inputs are begun before the oldest is finished (the validator may lag behind):
    the reports are those of one input at a time, each announced in input order."""
    from suture.pipeline.validate import ValidateOptions
    from suture.pipeline.validate.inputs import expand

    paths = [*expand([tree]), fixtures / "missing.glb", *expand([tree])]
    got = {}
    for flight in (1, 4):
        monkeypatch.setattr(validate_stage, "IN_FLIGHT", flight)
        order = []
        reports = validate_stage.validate_in_order(paths, ValidateOptions(), lambda k, r, o=order: o.append((k, r.input)))  # fmt: skip
        assert order == [(k, str(p)) for k, p in enumerate(paths)]
        got[flight] = [(r.input, r.readable, r.rules, r.findings) for r in reports]
    assert got[1] == got[4] and not got[4][len(paths) // 2][1]


def test_one_process_begins_the_largest_input_first_and_reports_in_input_order(tree, monkeypatch):
    """Without workers, the inputs are begun largest first (a large input's export and Khronos run
    beside the small ones); the result lists the reports in the inputs' order, each as validated alone."""
    from suture.pipeline.validate import ValidateOptions
    from suture.pipeline.validate.inputs import expand

    paths = expand([tree])
    sizes = [validate_stage.input_size(p) for p in paths]
    assert len(set(sizes)) == len(sizes)  # the order below is the sizes' alone
    begun = []
    begin = validate_stage.begin_input
    monkeypatch.setattr(
        validate_stage, "begin_input", lambda p, *a: begun.append(p) or begin(p, *a)
    )
    result = validate_stage.validate_paths([tree], ValidateOptions())
    assert begun == sorted(paths, key=lambda p: -validate_stage.input_size(p))
    assert begun[0] != paths[0]  # expand's order is not already the largest first
    assert [r.input for r in result.assets] == [str(p) for p in paths]
    alone = [validate_stage.validate_asset(p, ValidateOptions()) for p in paths]
    assert [(r.rules, r.findings) for r in result.assets] == [(r.rules, r.findings) for r in alone]


def test_inputs_in_flight_are_bounded_by_count_and_by_their_files_bytes(tree, monkeypatch):
    """Once an input is begun, the oldest are finished until at most IN_FLIGHT inputs and at most
    IN_FLIGHT_BYTES of their files wait (a folder counts the files at its top): an input larger
    than the budget is finished before the next begins."""
    from suture.pipeline.validate import ValidateOptions
    from suture.pipeline.validate.inputs import expand

    paths = expand([tree])
    sizes = [validate_stage._held_bytes(p) for p in paths]
    folder = next(i for i, p in enumerate(paths) if p.is_dir())
    assert sizes[folder] == sum(f.stat().st_size for f in paths[folder].iterdir() if f.is_file())
    assert all(sizes[i] == p.stat().st_size for i, p in enumerate(paths) if i != folder)
    monkeypatch.setattr(validate_stage, "_ready", lambda begun: False)  # answers never in time
    begin = validate_stage.begin_input

    def events(count: int, budget: int) -> list:
        monkeypatch.setattr(validate_stage, "IN_FLIGHT", count)
        monkeypatch.setattr(validate_stage, "IN_FLIGHT_BYTES", budget)
        out = []
        monkeypatch.setattr(validate_stage, "begin_input", lambda p, *a: out.append(("begin", p)) or begin(p, *a))  # fmt: skip
        validate_stage.validate_in_order(paths, ValidateOptions(), lambda k, r: out.append(("done", k)))  # fmt: skip
        return [(e, k if e == "done" else paths.index(k)) for e, k in out]

    n = len(paths)
    assert events(64, 1 << 40) == [("begin", k) for k in range(n)] + [("done", k) for k in range(n)]
    assert events(64, 1) == [e for k in range(n) for e in (("begin", k), ("done", k))]
    one_behind = [e for k in range(1, n) for e in (("begin", k), ("done", k - 1))]
    assert events(1, 1 << 40) == [("begin", 0), *one_behind, ("done", n - 1)]
    two = sizes[0] + sizes[1]  # the first two fit, a third more does not (when it has bytes)
    got = events(64, two)
    assert got[:2] == [("begin", 0), ("begin", 1)] and got[-1] == ("done", n - 1)
    held = 0
    for e, k in got:  # what waits when the next input begins: within the budget
        assert e == "done" or held <= two
        held += sizes[k] if e == "begin" else -sizes[k]
    assert held == 0 and got.index(("done", 0)) < got.index(("begin", n - 1))  # not all at once


def test_rule_cpu_seconds_only_when_asked(tree, monkeypatch):
    """Each rule's wall seconds are in every report; its CPU seconds (the thread's CPU clock, a
    system call per reading) only once ``measure_cpu`` asked for them, for the same keys."""
    from suture.pipeline.validate import ValidateOptions, subject
    from suture.pipeline.validate.inputs import expand

    paths = expand([tree])
    monkeypatch.setattr(subject, "CPU_SECONDS", False)
    plain = validate_stage.validate_in_order(paths, ValidateOptions())
    assert all(r.seconds and not r.cpu_seconds for r in plain)
    subject.measure_cpu()
    timed = validate_stage.validate_in_order(paths, ValidateOptions())
    for a, b in zip(plain, timed, strict=True):
        assert b.cpu_seconds.keys() == b.seconds.keys() == a.seconds.keys()
        assert all(v >= 0 for v in b.cpu_seconds.values()) and "(open)" in b.cpu_seconds
        assert (a.rules, a.findings) == (b.rules, b.findings)
    assert any("gltf/export" in r.cpu_seconds for r in timed)  # the exporter thread's, added


def test_workers_start_where_the_work_repays_them():
    """-j N starts a worker per 4 start-ups of estimated work (from the inputs' sizes), never more
    than N - 1 or the CPUs but one: 200 small assets' folders and GLBs are not worth a second
    process (its start-up is most of what it would take), 40 large ones are."""
    cpus = len(os.sched_getaffinity(0))
    small, large = [120_000] * 200, [20_000_000] * 40
    assert validate_stage.planned_workers(small, 2) == 0
    assert validate_stage.planned_workers(large, 1) == 0
    assert validate_stage.planned_workers(large, 2) == min(1, cpus - 1)
    assert validate_stage.planned_workers(large, 64) == min(63, cpus - 1, 2)
    assert validate_stage.planned_workers(large[:1], 8) == 0


def test_fix_validates_clean_and_leaves_the_inputs(tmp_path, run):
    p = tmp_path / "fixme.usda"
    usd_mesh(p, meters=None, up=None, default_prim=False, extent=False, normals=[(0, 0, 2)] * 4)
    before = p.read_bytes()
    dry = _report(
        run(
            "validate",
            p,
            "--fix",
            "--dry-run",
            "--meters-per-unit",
            "0.01",
            "--up-axis",
            "Z",
            "--json",
        )
    )
    changes = [c["change"] for c in dry["assets"][0]["fixes"]]
    assert changes == [
        "defaultPrim = Root",
        "metersPerUnit = 0.01",
        "upAxis = Z",
        "extent computed from the points",
        "primvars:normals recomputed (area-weighted, per vertex)",
    ]
    assert "fix_layer" not in dry["assets"][0] and not (tmp_path / "fixme.fix.usda").exists()
    doc = _report(
        run("validate", p, "--fix", "--meters-per-unit", "0.01", "--up-axis", "Z", "--json")
    )
    assert doc["assets"][0]["fix_layer"] == str(tmp_path / "fixme.fix.usda")
    assert p.read_bytes() == before
    clean = _report(run("validate", tmp_path / "fixme.fix.usda", "--json"))
    assert clean["exit_code"] == 0 and clean["totals"]["warnings"] == 0, clean
    assert run("validate", p, "--fix").code == 2  # the fix layer exists: --force replaces it


def test_junit_counts_equal_the_json_report(tree, tmp_path, run, monkeypatch):
    bad = tree / "bad.usda"
    usd_mesh(bad, normals=[(0, 0, 2)] * 4)
    (tree / "broken.obj").write_text("v 0 0 0\nf 1 2 3\n")
    junit, js = tmp_path / "r.xml", tmp_path / "r.json"
    r = run("validate", tree, "--junit", junit, "--report-json", js)
    assert r.code == 3
    doc = json.loads(js.read_text())
    jsonschema.validate(doc, SCHEMA)
    root = ET.parse(junit).getroot()
    suites = root.findall("testsuite")
    assert [s.get("name") for s in suites] == [a["input"] for a in doc["assets"]]
    readable = [a for a in doc["assets"] if a["readable"]]
    assert int(root.get("tests")) == doc["totals"]["rules_run"] + doc["totals"]["unreadable"]
    assert int(root.get("failures")) == doc["totals"]["failed_rules"] == 1
    assert int(root.get("errors")) == doc["totals"]["unreadable"] == 1
    assert len(root.findall(".//testcase")) == int(root.get("tests"))
    for s, a in zip(suites, doc["assets"], strict=True):
        if a["readable"]:
            assert [c.get("name") for c in s.findall("testcase")] == a["rules"]
    fail = root.find(".//testcase[@name='geometry/normals']/failure")
    assert "4 of 4 normals are not of unit length" in fail.text
    assert len(readable) == 5
    monkeypatch.setattr(
        validate_stage, "WORKER_START_S", 1e-9
    )  # a worker repays itself on any work
    again = run("validate", tree, "--junit", tmp_path / "r2.xml", "--report-json", tmp_path / "r2.json",
                "-j", "2")  # fmt: skip
    assert again.code == 3  # the same inputs and flags, in two workers: byte-identical reports
    assert (tmp_path / "r2.xml").read_bytes() == junit.read_bytes()
    assert (tmp_path / "r2.json").read_bytes() == js.read_bytes()


def test_fix_rebuilds_a_stale_continuity_map(fixtures, tmp_path, run):
    from suture.pipeline.core.images import read_image, write_image
    from suture.pipeline.seams.stage import build_asset

    a = tmp_path / "torus"
    ingest_file(fixtures / "torus.glb", a)
    build_asset(a)
    tex = a / "textures" / "torus_field.png"
    img = read_image(tex)
    img[64:80, 64:80, :3] = 1.0 - img[64:80, 64:80, :3]
    write_image(tex, img)
    before = {p: p.read_bytes() for p in sorted(a.rglob("*")) if p.is_file()}
    doc = _report(run("validate", a, "--fix", "--json"))
    assert [f["code"] for f in doc["assets"][0]["findings"]] == ["stale"]
    assert [c["change"] for c in doc["assets"][0]["fixes"]] == [
        "continuity maps rebuilt (border 2)"
    ]
    assert {p: p.read_bytes() for p in before} == before
    assert (a / "fix_textures" / "torus_field.torus.table.json").is_file()
    clean = _report(run("validate", a / "fix.usda", "--json"))
    assert clean["exit_code"] == 0 and clean["assets"][0]["findings"] == [], clean
    assert (
        _report(run("validate", a, "--json"))["exit_code"] == 1
    )  # the input still has its stale map
