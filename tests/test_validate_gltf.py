"""The gltf rules carry the Khronos glTF validator's report: for every glTF/GLB of the corpus, the
findings' codes and counts equal the validator's own report run directly on the file; and every file
the validator finds no error in, suture reads (gltf/import)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections import Counter

import pytest
from suture.pipeline import export, ingest
from suture.pipeline.ingest.stage import ingest_file
from suture.pipeline.validate import ValidateOptions, khronos, ordered
from suture.pipeline.validate.stage import validate_paths

from tests.conftest import ROOT, node_validator

SEVERITY = {0: "error", 1: "warning", 2: "info", 3: "info"}  # the validator's; hints are infos


DIRECT = """
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";
const validator = createRequire(path.join(process.argv[1], "x.js"))("gltf-validator");
for (const file of process.argv.slice(2)) {
  const read = (uri) => new Uint8Array(fs.readFileSync(path.join(path.dirname(file), decodeURIComponent(uri))));
  try {
    const r = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {uri: file, maxIssues: 0,
      externalResourceFunction: (uri) => new Promise((ok, no) => { try { ok(read(uri)); } catch (e) { no(String(e)); } })});
    console.log(JSON.stringify({file, errors: r.issues.numErrors, warnings: r.issues.numWarnings, messages: r.issues.messages}));
  } catch (e) {
    console.log(JSON.stringify({file, failure: String(e)}));
  }
}
"""


def _direct(files: list) -> dict[str, dict]:
    """The validator's own report of each file, by a node script of its own (not suture's)."""
    modules = os.environ.get("SUTURE_NODE_MODULES", str(ROOT / "ci" / "node" / "node_modules"))
    p = subprocess.run(["node", "--input-type=module", "-e", DIRECT, modules, *map(str, files)],
                       capture_output=True, text=True, timeout=600, check=True)  # fmt: skip
    return {d["file"]: d for d in map(json.loads, p.stdout.splitlines())}


def test_gltf_findings_equal_the_validators_report(corpus):
    if node_validator() is None:
        pytest.skip("the Khronos glTF validator is not installed (ci/setup installs it)")
    rows = [ln.split("\t") for ln in (corpus / "MANIFEST.tsv").read_text().splitlines()[1:]]
    files = [corpus / r[0] for r in rows if r[2] in ("gltf", "glb") and (corpus / r[0]).is_file()]
    assert len(files) > 20
    direct = _direct(files)
    result = validate_paths(files, ValidateOptions(select=("gltf/khronos", "gltf/import"), jobs=2))
    compared = imported = 0
    for f, a in zip(files, result.assets, strict=True):
        want = direct[str(f)]
        if "failure" in want:  # not a glTF at all, for the validator too: unreadable, exit 3
            assert not a.readable and result.exit_code == 3, f
            continue
        assert a.readable, (f, a.problem)
        got = [x for x in a.findings if x.rule == "gltf/khronos"]
        assert Counter((x.code, x.severity, x.location) for x in got) == Counter(
            (m["code"], SEVERITY[m["severity"]], m.get("pointer", "")) for m in want["messages"]
        ), f
        assert sum(x.severity == "error" for x in got) == want["errors"], f
        assert sum(x.severity == "warning" for x in got) == want["warnings"], f
        if want["errors"] == 0:  # valid glTF (no meshes, points and lines included) imports
            assert [
                x.message for x in a.findings if x.rule == "gltf/import" and x.severity == "error"
            ] == [], f
            imported += 1
        compared += 1
    assert compared > 20 and imported > 20


def test_queued_files_are_answered_in_order(fixtures, tmp_path):
    """The validator process takes files queued while suture works on other rules: each answer is
    its own file's, in order, as asked one at a time; self-contained bytes it validated before are
    answered again, not validated again; the GLB exported for gltf/export is removed once answered."""
    if node_validator() is None:
        pytest.skip("the Khronos glTF validator is not installed (ci/setup installs it)")
    v = khronos.Validator(khronos.node_modules())
    files = [fixtures / "torus.glb", fixtures / "malformed" / "index_out_of_range.gltf",
             fixtures / "two_meshes.gltf"] * 2  # fmt: skip
    answered = []
    queued = [v.submit(f, then=lambda f=f: answered.append(f)) for f in files]
    reports = [q.result(120) for q in queued]
    assert answered == files
    assert [v.report(f) for f in files[:3]] == reports[:3] == reports[3:]
    assert reports[0]["errors"] == 0 and reports[1]["errors"] > 0
    assert "ACCESSOR_INDEX_OOB" in {m["code"] for m in reports[1]["messages"]}
    # torus.glb and the data-URI glTF again, twice each; two_meshes.gltf reads two_meshes.bin
    assert v.reused == 4
    v.close()
    assert v.proc.returncode == 0
    assert v.submit(files[0]).result(10) == {"failure": khronos.ENDED}  # a closed one answers so
    assets = [tmp_path / f"torus{i}" for i in range(3)]
    for a in assets:
        ingest_file(fixtures / "torus.glb", a)
    r = validate_paths(assets, ValidateOptions(select=("gltf/export",)))
    assert [a.rules for a in r.assets] == [("gltf/export",)] * 3
    assert len({tuple(a.findings) for a in r.assets}) == 1
    scratch = khronos.validator().scratch()
    assert list(scratch.iterdir()) == []
    # the gltf rules collect their answers after the others ran; the report keeps registry order
    (a,) = validate_paths([assets[0]], ValidateOptions()).assets
    assert "gltf/export" in a.rules and "geometry/degenerate-faces" in a.rules
    assert list(a.rules) == [r.id for r in ordered() if r.id in a.rules]
    assert list(scratch.iterdir()) == []


def test_bytes_validated_again_when_they_load_external_resources(fixtures, tmp_path):
    """The same glTF bytes with another .bin beside them are validated again (the answer depends
    on the resource), while the GLB exported from an asset ingested from a GLB of the run gets the
    GLB's own answer: the same findings, the exported GLB's with its prefix."""
    if node_validator() is None:
        pytest.skip("the Khronos glTF validator is not installed (ci/setup installs it)")
    v = khronos.Validator(khronos.node_modules())
    gltf = tmp_path / "two_meshes.gltf"
    gltf.write_bytes((fixtures / "two_meshes.gltf").read_bytes())
    (tmp_path / "two_meshes.bin").write_bytes((fixtures / "two_meshes.bin").read_bytes())
    whole = v.report(gltf)
    (tmp_path / "two_meshes.bin").write_bytes((fixtures / "two_meshes.bin").read_bytes()[:16])
    cut = v.report(gltf)
    assert whole["errors"] == 0 and cut["errors"] > 0 and v.reused == 0
    assert "BUFFER_BYTE_LENGTH_MISMATCH" in {m["code"] for m in cut["messages"]}
    v.close()
    # a GLB suture exported (quad.ply's: an UNUSED_OBJECT info), and the folder ingested from it,
    # which exports the same bytes: its gltf/export findings are the GLB's gltf/khronos findings,
    # validated once (this process's validator counts the answer given again)
    ingest_file(fixtures / "quad.ply", tmp_path / "quad")
    export.save(ingest.load(tmp_path / "quad" / "asset.usda"), tmp_path / "quad.glb")
    ingest_file(tmp_path / "quad.glb", tmp_path / "again")
    export.save(ingest.load(tmp_path / "again" / "asset.usda"), tmp_path / "again.glb")
    assert (tmp_path / "again.glb").read_bytes() == (tmp_path / "quad.glb").read_bytes()
    # a fresh process validator: one that answered these bytes in an earlier test (quad.ply's GLB)
    # would give both answers again
    khronos.validator().close()
    before = khronos.validator().reused
    glb, folder = validate_paths(
        [tmp_path / "quad.glb", tmp_path / "again"],
        ValidateOptions(profile="strict", select=("gltf/khronos", "gltf/export")),
    ).assets
    assert khronos.validator().reused - before == 1
    assert [(f.code, f.severity, f.location) for f in glb.findings] == [
        ("UNUSED_OBJECT", "info", "/meshes/0/primitives/0/attributes/TEXCOORD_0")
    ]
    assert [(f.code, f.severity, f.location, "in the exported GLB: " + f.message)
            for f in glb.findings] == [(f.code, f.severity, f.location, f.message)
                                       for f in folder.findings]  # fmt: skip


def test_node_starts_before_the_command_is_imported_and_gltf_is_queued_first(
    fixtures, run, monkeypatch
):
    """``suture validate INPUTS`` starts the validator's node process before importing the command
    (its start-up overlaps the imports), listing the rules or asking for help starts none; a glTF
    input is queued to the validator before suture reads its model, so node validates it while
    this process reads it."""
    from suture.pipeline.validate import subject

    events = []
    monkeypatch.setattr(khronos, "validator", lambda real=khronos.validator: events.append("node") or real())  # fmt: skip
    assert run("validate", "--list-rules").code == 0
    assert run("validate", "--help").code == 0
    assert events == []
    queue, load = subject.Subject.queue_gltf, ingest.load
    monkeypatch.setattr(subject.Subject, "queue_gltf", lambda s: events.append("queue") or queue(s))
    monkeypatch.setattr(ingest, "load", lambda *a, **k: events.append("load") or load(*a, **k))
    r = run("validate", fixtures / "torus.glb", "--select", "gltf")
    assert r.code == 0, r.err
    assert events[0] == "node"
    if khronos.node_modules() is not None:
        assert events.index("queue") < events.index("load")


def test_files_named_on_the_command_line_are_validated_while_it_imports(
    fixtures, tmp_path, monkeypatch
):
    """``prestart`` queues the glTF/GLB files after ``validate`` on the command line, largest
    first and one at a time, until the command begins its inputs (``stop_early``); an input's
    gltf/khronos answer is then the one queued early, and the reports are those of a run without."""
    if node_validator() is None:
        pytest.skip("the Khronos glTF validator is not installed (ci/setup installs it)")
    bad = fixtures / "malformed" / "index_out_of_range.gltf"
    files = [bad, fixtures / "two_meshes.gltf", fixtures / "torus.glb"]
    opts = ValidateOptions(select=("gltf",))
    khronos.validator().close()
    alone = validate_paths(files, opts).assets
    submitted = []
    submit = khronos.Validator.submit
    monkeypatch.setattr(
        khronos.Validator,
        "submit",
        lambda v, p, then=None: submitted.append(p) or submit(v, p, then),
    )
    khronos.validator().close()  # a fresh one, which has validated none of them
    argv = ["suture", "-q", "validate", *map(str, files), "--junit", str(fixtures / "torus.glb")]
    monkeypatch.setattr(sys, "argv", argv)
    khronos.prestart()
    by_size = sorted(files, key=lambda f: -f.stat().st_size)  # torus.glb named twice: queued once
    deadline = time.monotonic() + 60
    for f in by_size:  # each queued once the one before is answered
        while (answer := khronos._early.get(str(f.resolve()))) is None:
            assert time.monotonic() < deadline, f"{f} was never queued"
            time.sleep(0.01)
        answer.result(60)
    assert submitted == [str(f.resolve()) for f in by_size]
    early = dict(khronos._early)
    assert validate_paths(files, opts).assets == alone
    assert khronos._early == {} and len(submitted) == len(files)  # each answer taken, none again
    assert all(f.done() for f in early.values())
    # stopped: the file queued stays the last one
    submitted.clear()
    khronos.early([str(f) for f in files])
    khronos.stop_early()
    khronos._early[str(by_size[0].resolve())].result(60)
    assert submitted == [str(by_size[0].resolve())]
    khronos._early.clear()


def test_a_process_ends_without_waiting_for_its_exporter_thread():
    """The thread exporting ``gltf/export``'s GLBs never holds its process's exit: a build worker
    stopped by Ctrl-C with an export queued (or while that thread started) ends at once."""
    code = (
        "import threading\n"
        "from suture.pipeline.validate import subject\n"
        "subject._export_later(threading.Event().wait)\n"  # work that never ends
        "subject._export_later(print)\n"
        "print(sorted(t.name for t in threading.enumerate()))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (r.returncode, r.stdout, r.stderr) == (0, "['MainThread', 'suture-export']\n", "")
