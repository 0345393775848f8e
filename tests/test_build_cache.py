"""suture build on the local process pool: the fixtures and 10 generated assets, the cache (a
rerun runs nothing, a touched texture or a changed option reruns exactly what reads it), outputs
identical to the commands run one by one, and failures that stop only their asset."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from suture.pipeline.core.images import read_image, write_image

from tests.build_inputs import (
    BOX_STAGES,
    CLUSTER,
    STAGES,
    SUTURE,
    left_running,
    make_inputs,
    suture,
    tree_digest,
)

PRELOAD = "preload.json"  # the file a prestarted fork server waits for
TEXTURED = ("fixtures/torus", "fixtures/capsule/capsule", "fixtures/demo/scene")


def build(root: Path, *args: str):
    r = suture("build", "-j", "2", "--json", *args, cwd=root)
    return r, (json.loads(r.out) if r.out.strip().startswith("{") else None)


def stages_by_status(summary: dict, name: str) -> dict[str, list[str]]:
    asset = next(a for a in summary["assets"] if a["name"] == name)
    out: dict[str, list[str]] = {}
    for s in asset["stages"]:
        out.setdefault(s["status"], []).append(s["stage"])
    return out


def ran(summary: dict) -> dict[str, list[str]]:
    """{asset: stages that ran} of a build summary, assets that ran none left out."""
    out = {}
    for a in summary["assets"]:
        mine = [s["stage"] for s in a["stages"] if s["status"] in ("ran", "skipped")]
        if mine:
            out[a["name"]] = mine
    return out


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The fixtures and 10 generated boxes, built once; (root, first summary)."""
    root = make_inputs(tmp_path_factory.mktemp("build"))
    r, summary = build(root)
    assert r.code == 0, r.err
    return root, summary


@pytest.fixture
def copy_of(tmp_path):
    """A copy of a built root (inputs, outputs and cache), to change without touching the shared one."""

    def _copy(root: Path) -> Path:
        dst = tmp_path / "copy"
        shutil.copytree(root, dst, symlinks=True)
        return dst

    return _copy


def test_the_fixtures_and_generated_assets_build(built):
    root, summary = built
    spec = json.loads((resources.files("suture.schemas") / "build.schema.json").read_text())
    jsonschema.validate(summary, spec)
    names = {a["name"] for a in summary["assets"]}
    assert len(names) == 19 and {f"generated/box{i}" for i in range(10)} <= names
    assert {
        "fixtures/cube_stl",
        "fixtures/cube_off",
    } <= names  # same stem: the extension tells them apart
    assert summary["failed"] == [] and summary["cached"] == 0
    for a in summary["assets"]:
        assert a["status"] == "built"
        labels = [s["stage"] for s in a["stages"]]
        assert labels == (BOX_STAGES if a["name"].startswith("generated/") else STAGES)
        out = root / "out" / a["name"]
        assert (out / "asset" / "asset.usda").is_file()
        assert (out / f"{Path(a['source']).stem}.glb").stat().st_size > 0
        assert json.loads((out / "validate.json").read_text())["ok"] is True
        assert "export:glb: ran" in (root / "out" / "logs" / f"{a['name']}.log").read_text()
        seams = next(s for s in a["stages"] if s["stage"] == "seams")
        textured = a["name"] in TEXTURED or a["name"].startswith("generated/")
        assert seams["status"] == ("ran" if textured else "skipped"), a["name"]
        assert (out / "asset" / "seams.usda").exists() == textured
    box = root / "out" / "generated" / "box0" / "asset"
    assert {"cage.usdc", "clusters.usda", "seams.usda"} <= {p.name for p in box.iterdir()}
    # the torus has UVs, so unwrap writes no layer and seams (two reads) gets unwrap's model
    log = (root / "out" / "logs" / "fixtures" / "torus.log").read_text()
    assert "asset model: read 2 times, kept in memory for 2 more reads" in log


def test_a_second_run_executes_no_stage(built):
    root, _ = built
    before = {p: p.stat().st_mtime_ns for p in (root / "out").rglob("*.glb")}
    r, summary = build(root)
    assert r.code == 0, r.err
    assert summary["ran"] == 0 and ran(summary) == {}
    assert {a["status"] for a in summary["assets"]} == {"up to date"}
    assert {p: p.stat().st_mtime_ns for p in (root / "out").rglob("*.glb")} == before


def _one_by_one(run, root: Path, src: str, out: Path, cage: bool) -> None:
    """The build's pipeline as single commands (in-process, as a script would call them)."""
    asset = out / "asset"
    assert run("ingest", root / src, "-o", asset).code == 0
    assert run("unwrap", asset, "--resolution", "256").code == 0
    run("seams", "build", asset)  # exit 3 on an untextured asset: the build skips it
    r = run("cluster", asset, "--channels", ",".join(CLUSTER["channels"]),
            "--thresholds", ",".join(map(str, CLUSTER["thresholds"])))  # fmt: skip
    assert r.code == 0, r.err
    if cage:
        assert run("cage", "bind", asset, "--cages", root / "rig.usda").code == 0
    assert run("validate", asset).code == 0
    assert run("export", asset, "-o", out / f"{Path(src).stem}.glb").code == 0


@pytest.mark.parametrize(
    "name, src",
    [("fixtures/torus", "fixtures/torus.glb"), ("fixtures/capsule/capsule", "fixtures/capsule/capsule.gltf"),
     ("fixtures/no_uv", "fixtures/no_uv.obj"), ("generated/box0", "generated/box0.obj")],
)  # fmt: skip
def test_outputs_are_those_of_the_commands_run_one_by_one(built, run, tmp_path, name, src):
    root, _ = built
    _one_by_one(run, root, src, tmp_path, cage=name.startswith("generated/"))
    built_tree = tree_digest(root / "out" / name, skip=("validate.json",))
    assert built_tree == tree_digest(tmp_path) and len(built_tree) >= 4


def touch_texture(path: Path) -> None:
    """Changes a few texels of a PNG texture."""
    pixels = read_image(path)
    pixels[:8, :8] = 0.0
    write_image(path, np.round(pixels[..., :3] * 255).astype(np.uint8))


def test_a_touched_texture_reruns_exactly_the_stages_that_read_it(built, copy_of, run, tmp_path):
    root = copy_of(built[0])
    texture = root / "generated" / "box3.png"
    touch_texture(texture)
    r = suture("build", "--dry-run", cwd=root)
    assert r.code == 0, r.err
    assert "generated/box3: would build" in r.out
    assert "  seams: runs (texture box3.png changed)" in r.out
    assert "generated/box2: up to date" in r.out
    r, summary = build(root)
    assert r.code == 0, r.err
    assert ran(summary) == {"generated/box3": ["seams", "validate", "export:glb"]}
    cached = stages_by_status(summary, "generated/box3")["cached"]
    assert cached == ["ingest", "unwrap", "cluster", "cage"]
    out = root / "out" / "generated" / "box3"
    assert (out / "asset" / "textures" / "box3.png").read_bytes() == texture.read_bytes()
    _one_by_one(run, root, "generated/box3.obj", tmp_path / "one", cage=True)
    assert tree_digest(out, skip=("validate.json",)) == tree_digest(tmp_path / "one")


def test_a_changed_option_reruns_that_stage_and_what_depends_on_it(built, copy_of):
    root = copy_of(built[0])
    r, summary = build(root, "-O", "cluster.thresholds=0.4,0.1")
    assert r.code == 0, r.err
    assert len(ran(summary)) == 19
    assert all(v == ["cluster", "validate", "export:glb"] for v in ran(summary).values())
    r, summary = build(root, "-O", "unwrap.padding=2")
    after = {"fixtures/torus": STAGES[1:], "generated/box1": BOX_STAGES[1:]}
    assert {k: ran(summary)[k] for k in after} == after


def test_an_edited_output_is_restored_from_the_cache(built, copy_of):
    root = copy_of(built[0])
    glb = root / "out" / "generated" / "box5" / "box5.glb"
    good = glb.read_bytes()
    glb.write_bytes(b"edited by hand")
    r, summary = build(root)
    assert r.code == 0, r.err
    assert summary["ran"] == 0 and glb.read_bytes() == good
    assert next(a for a in summary["assets"] if a["name"] == "generated/box5")["status"] == "built"


def test_a_failing_asset_stops_only_itself(tmp_path):
    root = make_inputs(tmp_path, fixtures=("torus.glb", "no_uv.obj"), boxes=1)
    (root / "fixtures" / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00" + b"\x00" * 12)
    r, summary = build(root)
    assert r.code == 1
    assert "suture: fixtures/broken failed at ingest: " in r.err
    assert [(f["asset"], f["stage"]) for f in summary["failed"]] == [("fixtures/broken", "ingest")]
    status = {a["name"]: a["status"] for a in summary["assets"]}
    assert status == {"fixtures/broken": "failed", "fixtures/no_uv": "built",
                      "fixtures/torus": "built", "generated/box0": "built"}  # fmt: skip
    assert not (root / "out" / "fixtures" / "broken").exists()
    assert "ingest: FAILED: " in (root / "out" / "logs" / "fixtures" / "broken.log").read_text()
    assert (root / "out" / "fixtures" / "torus" / "torus.glb").is_file()
    jsonschema.validate(summary, json.loads((resources.files("suture.schemas") / "build.schema.json").read_text()))  # fmt: skip
    r, summary = build(root)  # the good ones are up to date, the bad one is tried again
    assert r.code == 1 and ran(summary) == {}
    assert {a["name"]: a["status"] for a in summary["assets"]}["fixtures/torus"] == "up to date"


def test_a_shared_cache_builds_a_second_output_without_running_a_stage(tmp_path):
    root = make_inputs(tmp_path, fixtures=("torus.glb",), boxes=1)
    r, first = build(root, "-o", "a", "--cache", "shared")
    assert r.code == 0, r.err
    assert first["ran"] == 13 and not (root / "a" / ".suture-cache").exists()
    r, second = build(root, "-o", "b", "--cache", "shared")
    assert r.code == 0, r.err
    assert second["ran"] == 0 and second["cached"] == 13
    assert {a["status"] for a in second["assets"]} == {"built"}
    assert tree_digest(root / "a", skip=("logs/",)) == tree_digest(root / "b", skip=("logs/",))
    r, forced = build(root, "-o", "b", "--cache", "shared", "--force")
    assert forced["ran"] == 13 and tree_digest(root / "b", skip=("logs/",)) == tree_digest(root / "a", skip=("logs/",))  # fmt: skip
    r = suture(
        "build", "-o", "b", "--cache", "shared", "--dry-run", "-O", "unwrap.padding=2", cwd=root
    )
    assert "  unwrap: runs (options changed)" in r.out and "  seams: runs (after unwrap)" in r.out


def test_a_bad_stage_option_stops_the_build_with_a_usage_error(tmp_path):
    root = make_inputs(tmp_path, fixtures=("no_uv.obj",), boxes=0)
    for args, message in [
        (("-O", "unwrap.resolution=3"), "stage option unwrap.resolution must be 16..16384, not 3"),
        (("-O", "cluster.colour=red", "--dry-run"), "stage option cluster.colour is not an option (choose from channels, thresholds, viewpoints)"),
        (("-O", "validate.profile=nope"), "stage option validate.profile must be one of default, web, film, strict, not 'nope'"),
        (("--stages", "ingest,export:fbx"), "--stages has 'export:fbx': export writes glb, gltf, usdz, usdc, usda, obj"),
    ]:  # fmt: skip
        r = suture("build", *args, cwd=root)
        assert (r.code, r.err.strip()) == (2, f"suture: error: {message}")
    assert not (root / "out" / "fixtures").exists()


def test_report_writes_the_validate_html_of_every_asset(tmp_path):
    root = make_inputs(tmp_path, fixtures=("torus.glb", "no_uv.obj"), boxes=1)
    (root / "fixtures" / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00")
    with (root / "suture.toml").open("a") as f:  # the torus's one info finding made an error
        f.write('\n[[build.override]]\nglob = "fixtures/torus*"\n'
                '[build.override.options.validate]\nseverity = [["gltf/export", "error"]]\n')  # fmt: skip
    r, summary = build(root, "--report", "report.html", "-O", "validate.pictures=true")
    assert r.code == 1, r.err
    assert summary["html_report"] == str(root / "report.html")
    jsonschema.validate(summary, json.loads((resources.files("suture.schemas") / "build.schema.json").read_text()))  # fmt: skip
    assert [(f["asset"], f["stage"]) for f in summary["failed"]] == [("fixtures/broken", "ingest"), ("fixtures/torus", "validate")]  # fmt: skip
    html = (root / "report.html").read_text()
    sections = {s.split("</h2>")[0]: s for s in html.split("<h2>")[1:]}
    assert list(sections) == [
        "fixtures/broken",
        "fixtures/no_uv",
        "fixtures/torus",
        "generated/box0",
    ]
    assert "unreadable: failed at ingest, before validate: " in sections["fixtures/broken"]
    assert '<span class="failed">FAILED</span>: 1 errors' in sections["fixtures/torus"]
    assert 'data-rule="gltf/export/UNSUPPORTED_EXTENSION"' in html and "EXT_mesh_features" in html
    assert '<span class="ok">ok</span>' in sections["generated/box0"]
    captions = {name: s.count("<figure>") for name, s in sections.items()}
    assert captions == {
        "fixtures/broken": 0,
        "fixtures/no_uv": 2,
        "fixtures/torus": 3,
        "generated/box0": 4,
    }
    assert (
        "cage influence map" in sections["generated/box0"]
        and "seam heat map" in sections["fixtures/torus"]
    )
    box = root / "out" / "generated" / "box0"
    assert json.loads((box / "validate.json").read_text())["pictures"] == ["thumbnail", "clusters", "influence", "seams"]  # fmt: skip
    assert (box / "validate" / "thumbnail.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    first = (root / "report.html").read_bytes()
    r, summary = build(root, "--report", "report.html", "-O", "validate.pictures=true")
    assert (
        r.code == 1 and ran(summary) == {}
    )  # torus's validate runs (and fails) again: not counted as ran
    assert (root / "report.html").read_bytes() == first
    r = suture("build", "fixtures/torus.glb", "--stages", "ingest", "--report", "x.html", cwd=root)
    assert (r.code, r.err.strip()) == (2, "suture: error: --report needs the validate stage (no input's stages have it)")  # fmt: skip
    assert not (root / "x.html").exists()


def test_tuple_options_take_toml_lists_item_by_item():
    from suture.pipeline.build.config import make_options
    from suture.pipeline.core.errors import OptionError
    from suture.pipeline.validate import ValidateOptions

    o = make_options(ValidateOptions, {"thresholds": [["max-texture-size", 4096]], "severity": [["gltf", "error"]]}, "validate")  # fmt: skip
    assert (o.thresholds, o.severity) == ((("max-texture-size", 4096.0),), (("gltf", "error"),))
    with pytest.raises(OptionError, match=r"thresholds takes 2 values, not \['max-texture-size'\]"):
        make_options(ValidateOptions, {"thresholds": [["max-texture-size"]]}, "validate")


ALL_STAGES = "ingest,unwrap,seams,bake,cluster,cage,validate,export:glb,render:png"


def test_a_touched_texture_reruns_seams_bake_validate_export_and_render_only(tmp_path):
    root = make_inputs(tmp_path, fixtures=(), boxes=2)
    (root / "suture.toml").write_text(f"""
[build]
inputs = ["generated/*.obj"]
output = "out"
stages = {ALL_STAGES.split(",")}
[build.options.unwrap]
resolution = 256
[build.options.cage]
cages = "rig.usda"
[build.options.render]
width = 32
height = 32
shadow_samples = 1
ao_samples = 1
""")
    r, first = build(root)
    assert r.code == 0, r.err
    assert ran(first) == {f"generated/box{i}": ALL_STAGES.split(",") for i in range(2)}
    out = root / "out" / "generated" / "box1"
    before = {p: p.read_bytes() for p in (out / "render.png", out / "baked" / "box1.png", out / "box1.glb")}  # fmt: skip
    tex = root / "generated" / "box1.png"  # every texel changed, so the 32² render sees it
    write_image(tex, np.round((1.0 - read_image(tex)[..., :3]) * 255).astype(np.uint8))
    r = suture("build", "--dry-run", cwd=root)
    reads = ["seams", "bake", "validate", "export:glb", "render:png"]
    assert [line.strip() for line in r.out.splitlines() if "runs (" in line] == [f"{s}: runs (texture box1.png changed)" for s in reads]  # fmt: skip
    r, summary = build(root)
    assert r.code == 0, r.err
    assert ran(summary) == {"generated/box1": reads}
    assert stages_by_status(summary, "generated/box1")["cached"] == ["ingest", "unwrap", "cluster", "cage"]  # fmt: skip
    assert all(p.read_bytes() != data for p, data in before.items())  # each reader's output changed


def test_two_builds_at_once_share_one_cache(tmp_path):
    root = make_inputs(tmp_path, fixtures=("torus.glb", "no_uv.obj"), boxes=2)
    args = [str(SUTURE), "build", "--json", "-j", "1", "--cache", "shared", "-o"]
    procs = [subprocess.Popen([*args, out], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for out in ("a", "b")]  # fmt: skip
    done = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], done[0][1] + done[1][1]
    summaries = [json.loads(out) for out, _ in done]
    assert all(s["failed"] == [] and s["ran"] + s["cached"] == 26 for s in summaries)
    assert tree_digest(root / "a", skip=("logs/",)) == tree_digest(root / "b", skip=("logs/",))
    shared = root / "shared"
    assert list((shared / "tmp").iterdir()) == []  # every write renamed into place
    for entry in (shared / "entries").rglob("*.json"):
        for digest in json.loads(entry.read_text())["files"].values():
            assert isinstance(digest, dict) or (shared / "objects" / digest[:2] / digest).is_file()
    r, third = build(root, "-o", "c", "--cache", "shared")
    assert r.code == 0 and third["ran"] == 0 and third["cached"] == 26


def test_a_dask_worker_keeps_an_asset_s_folder_for_its_next_stage(tmp_path):
    """What a Dask task does, in-process: each stage in the folder the one before left (not one
    refilled from the cache), removed after the last; a stage not in it is refilled."""
    from suture.pipeline import __version__
    from suture.pipeline.build import task
    from suture.pipeline.build.cache import digest_file
    from suture.pipeline.build.inputs import source
    from suture.pipeline.build.plan import Request, plan_asset
    from suture.pipeline.build.stage import STAGES

    root = make_inputs(tmp_path, fixtures=("no_uv.obj",), boxes=0)
    labels = ("ingest", "unwrap", "cluster", "export:glb")
    src = source(root / "fixtures" / "no_uv.obj", "fixtures/no_uv")
    req = Request(src, "fixtures/no_uv.obj", root / "out" / "fixtures" / "no_uv", labels,
                  {"unwrap": {"resolution": 256}}, root, __version__, STAGES)  # fmt: skip
    asset = plan_asset(req, digest_file)
    cache = root / "cache"
    before, kept = None, []
    for i in range(len(labels)):
        before = task.run_one(asset, i, cache, False, before)
        assert not before["failed"], before
        kept.append([(s.path, s.index) for s in task._scratch.values()])
    scratch = kept[0][0][0]
    assert kept == [[(scratch, 0)], [(scratch, 1)], [(scratch, 2)], []] and not scratch.exists()
    done = task.assemble(asset, cache, root / "logs", before)
    glb = root / "out" / "fixtures" / "no_uv" / "no_uv.glb"
    assert not done.failed and glb.stat().st_size > 0
    first = glb.read_bytes()
    (cache / "entries" / asset.stages[3].key[:2] / f"{asset.stages[3].key}.json").unlink()
    before = None
    for i in range(len(labels)):  # 0..2 cached; export runs in a folder refilled from the cache
        before = task.run_one(asset, i, cache, False, before)
    assert [s.status for s in before["stages"]] == ["cached", "cached", "cached", "ran"]
    task.assemble(asset, cache, root / "logs", before)
    assert glb.read_bytes() == first and task._scratch == {}


def test_a_dask_stage_on_another_worker_waits_for_the_entries_it_needs_or_runs_them(tmp_path, monkeypatch):  # fmt: skip
    """A stage task leaves its cache writes to its asset's writer thread and ends; the asset's
    next stage on another worker (here: this worker's folder forgotten) replays the entries once
    they land, and runs a stage whose entry never landed (its worker lost first) itself: the
    same output and cache entries either way."""
    from suture.pipeline import __version__
    from suture.pipeline.build import task
    from suture.pipeline.build.cache import digest_file
    from suture.pipeline.build.inputs import source
    from suture.pipeline.build.plan import Request, plan_asset
    from suture.pipeline.build.stage import STAGES

    monkeypatch.setattr(task, "SETTLE_SECONDS", 0.2)
    root = make_inputs(tmp_path, fixtures=("no_uv.obj",), boxes=0)
    labels = ("ingest", "unwrap", "export:glb")
    src = source(root / "fixtures" / "no_uv.obj", "fixtures/no_uv")
    glb = root / "out" / "fixtures" / "no_uv" / "no_uv.glb"

    def run(cache: Path, lose: bool) -> tuple[dict, bytes, dict]:
        req = Request(src, "fixtures/no_uv.obj", root / "out" / "fixtures" / "no_uv", labels,
                      {"unwrap": {"resolution": 256}}, root, __version__, STAGES)  # fmt: skip
        asset = plan_asset(req, digest_file)
        before = task.run_one(asset, 0, cache, False, None)
        other = task._scratch.pop(next(iter(task._scratch)))  # stage 1 runs on "another worker"
        other.remove()  # its writes land (the worker goes on) ...
        if lose:  # ... or never do: the worker was lost before they landed
            (cache / "entries" / asset.stages[0].key[:2] / f"{asset.stages[0].key}.json").unlink()
        for i in (1, 2):
            before = task.run_one(asset, i, cache, False, before)
        done = task.assemble(asset, cache, root / "logs", before)
        assert not done.failed and task._scratch == {}
        return before, glb.read_bytes(), tree_digest(cache / "entries")

    landed, first, entries = run(root / "c1", lose=False)
    lost, second, again = run(root / "c2", lose=True)
    assert [s.status for s in landed["stages"]] == [s.status for s in lost["stages"]] == ["ran"] * 3
    ingests = [[line.split(" in ")[0] for line in r["log"] if line.startswith("ingest:")] for r in (landed, lost)]  # fmt: skip
    assert ingests == [["ingest: ran"], ["ingest: ran", "ingest: ran"]]  # run again in the second
    assert first == second and entries == again


def test_deferred_cache_writes_land_in_order_and_are_read_back_before_they_land(tmp_path):
    """A deferred cache (the local pool's) renames each write into place from its own thread, in
    the order written; an entry still queued is read back (get, has) as written, and ``close``
    leaves every write in place and nothing in tmp/."""
    from suture.pipeline.build.cache import Cache, Entry, digest_file

    data = tmp_path / "data.bin"
    data.write_bytes(b"suture" * 1000)
    digest = digest_file(data)
    cache = Cache(tmp_path / "cache", deferred=True)
    cache.put_object(data, digest)
    cache.put("ab" * 32, Entry("ran", {"data.bin": digest}))
    assert cache.has("ab" * 32) and cache.get("ab" * 32) == Entry("ran", {"data.bin": digest})
    cache.put("cd" * 32, Entry("skipped"))
    cache.close()
    assert (tmp_path / "cache" / "objects" / digest[:2] / digest).read_bytes() == data.read_bytes()
    assert Cache(tmp_path / "cache").get("cd" * 32) == Entry("skipped")
    assert list((tmp_path / "cache" / "tmp").iterdir()) == []
    assert cache._thread is None


def test_a_failed_deferred_write_is_raised_and_nothing_after_it_lands(tmp_path):
    """When a deferred write cannot be put in place, ``flush`` raises its error and the writes
    queued after it (an entry that may name it) are dropped, their temporary files removed."""
    from suture.pipeline.build.cache import Cache, Entry

    root = tmp_path / "cache"
    (root / "entries").mkdir(parents=True)
    (root / "entries" / "ab").write_text("not a folder")  # entries/ab/KEY.json cannot be made
    cache = Cache(root, deferred=True)
    cache.put("ab" * 32, Entry("ran"))
    cache.put("cd" * 32, Entry("ran"))
    with pytest.raises(OSError):
        cache.close()
    assert not (root / "entries" / "cd").exists() and list((root / "tmp").iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="reads /proc")
def test_nothing_a_local_build_started_runs_on_once_it_has_exited(tmp_path):
    """The pool's fork server is ended with the build: left to itself it outlived the build by
    the teardown of an interpreter holding the stages' libraries, holding the build's stdout."""
    root = make_inputs(tmp_path, fixtures=("torus.glb",), boxes=1)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    assert left_running(root, "-j", "2", "--json", tmp=tmp) == []
    assert len(list((root / "out").glob("*/*/.suture-build.json"))) == 2
    # nor any temporary folder: the workers end by os._exit, their validators' scratch removed
    assert sorted(p.name for p in tmp.iterdir() if p.name.startswith("suture-")) == []
    # the fork server started before the build knew it had nothing to run ends with it too
    assert left_running(root, "-j", "2", "--json") == [] and "up to date" in (root / "build-output.txt").read_text()  # fmt: skip
    assert left_running(root, "--dry-run") == []


def test_a_prestarted_fork_server_imports_what_it_is_told_with_the_threads_given(tmp_path):
    """The fork server ``prestart`` starts waits for the file naming the modules to import and the
    numeric libraries' thread counts, which come before they load; its workers get Ctrl-C's
    handler back."""
    told = tmp_path / PRELOAD
    told.write_text(json.dumps({"modules": ["json.tool", "no_such_module_here"], "environment": {"OPENBLAS_NUM_THREADS": "3"}}))  # fmt: skip
    code = "import os, signal, sys, suture.pipeline.build.preload; print('json.tool' in sys.modules, os.environ['OPENBLAS_NUM_THREADS'], 'SUTURE_BUILD_PRELOAD' in os.environ, signal.getsignal(signal.SIGINT) is signal.default_int_handler)"  # fmt: skip
    env = {**os.environ, "SUTURE_BUILD_PRELOAD": str(told), "OPENBLAS_NUM_THREADS": "1"}
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert (p.returncode, p.stdout.split()) == (0, ["True", "3", "False", "True"]), p.stderr[-2000:]


def test_the_local_pool_takes_the_largest_assets_first(tmp_path):
    """Assets are handed to the workers by the bytes of their files (the largest first), so the
    few large ones do not run alone at the end of the build."""
    from suture.pipeline.build import load_config
    from suture.pipeline.build.inputs import input_bytes, source
    from suture.pipeline.build.stage import build as run_build

    root = make_inputs(tmp_path, fixtures=("torus.glb", "two_meshes.gltf", "two_meshes.bin", "no_uv.obj"), boxes=1)  # fmt: skip
    events: list[dict] = []
    result = run_build(load_config(cwd=root, jobs=1), events.append)
    assert result.failed == ()
    order = [e["asset"] for e in events if e["event"] == "planned"]
    sizes = {
        "fixtures/torus": input_bytes(source(root / "fixtures" / "torus.glb", "")),
        "fixtures/two_meshes": input_bytes(source(root / "fixtures" / "two_meshes.gltf", "")),
        "fixtures/no_uv": (root / "fixtures" / "no_uv.obj").stat().st_size,
        "generated/box0": input_bytes(source(root / "generated" / "box0.obj", "")),
    }
    assert sizes["fixtures/two_meshes"] > (root / "fixtures" / "two_meshes.gltf").stat().st_size
    assert len(set(sizes.values())) == 4 and order == sorted(sizes, key=lambda n: -sizes[n])


def test_each_worker_gets_its_share_of_the_cores_for_the_numeric_libraries(monkeypatch):
    """The fork server's environment gives OpenBLAS and OpenMP the cores divided among the pool's
    workers, at least one (an idle OpenBLAS thread spins beside the other worker); a value the
    user set is kept, and the build's own environment is as it was once the server is started."""
    import os

    from suture.pipeline.build import server

    monkeypatch.setattr(server, "_cores", lambda: 4)
    for name in server.THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    with server._library_threads(2):
        assert (os.environ["OPENBLAS_NUM_THREADS"], os.environ["OMP_NUM_THREADS"]) == ("2", "2")
        assert os.environ["MKL_NUM_THREADS"] == "3"
    with server._library_threads(8):
        assert (os.environ["OPENBLAS_NUM_THREADS"], os.environ["OMP_NUM_THREADS"]) == ("1", "1")
    assert "OPENBLAS_NUM_THREADS" not in os.environ and "OMP_NUM_THREADS" not in os.environ
    assert os.environ["MKL_NUM_THREADS"] == "3"


def test_a_changed_map_of_a_packed_texture_makes_ingest_run_again(tmp_path):
    """Ingest's key holds the source's images by name (the images it copies are read again on
    replay), but an MTL's map_Pr is packed into a texture ingest makes: a replay brought back the
    roughness of the map as it was, or another asset's of the same files' names."""
    root = tmp_path / "p"
    for folder, value in (("src", 204), ("twin", 20)):  # the same OBJ and MTL, their own maps
        (root / folder).mkdir(parents=True)
        write_image(root / folder / "r.png", np.full((4, 4, 3), value, np.uint8))
        (root / folder / "m.mtl").write_text("newmtl m\nmap_Pr r.png\n")
        (root / folder / "a.obj").write_text(
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\n"
            "f 1/1 2/2 3/3\n"
        )
    (root / "suture.toml").write_text(
        '[build]\ninputs = ["src/*.obj", "twin/*.obj"]\noutput = "out"\n'
        'stages = ["ingest", "export:glb"]\n'
    )

    def roughness(project: Path, folder: str = "src") -> int:
        from suture.pipeline import ingest
        from suture.pipeline.core.images import read_texture

        a = ingest.load(project / "out" / folder / "a" / "a.glb")
        tex = a.textures[a.materials[0].metallic_roughness.texture]
        return int(read_texture(tex, keep_8bit=True)[0, 0, 1])

    r, _ = build(root)
    assert r.code == 0, r.err
    assert (roughness(root), roughness(root, "twin")) == (204, 20)
    write_image(root / "src" / "r.png", np.full((4, 4, 3), 60, np.uint8))
    r = suture("build", "--dry-run", cwd=root)
    assert "  ingest: runs (texture r.png changed)" in r.out, r.out
    r, summary = build(root)
    assert r.code == 0, r.err
    assert ran(summary)["src/a"] == ["ingest", "export:glb"]
    assert (roughness(root), roughness(root, "twin")) == (60, 20)
    r, summary = build(root)  # made again for each: a replay is right
    assert r.code == 0, r.err
    assert (roughness(root), roughness(root, "twin")) == (60, 20)
    moved = tmp_path / "moved"  # the entries name images by their names in the source's folder
    shutil.copytree(root, moved)
    for folder in ("src", "twin"):  # the outputs gone, the cache kept: replayed from it
        shutil.rmtree(moved / "out" / folder)
    r, summary = build(moved)
    assert r.code == 0, r.err
    # src is replayed; the twin shares its key, and the entry is src's (made of src's images)
    assert ran(summary) == {"twin/a": ["ingest"]}
    assert (roughness(moved), roughness(moved, "twin")) == (60, 20)
