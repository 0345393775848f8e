"""The gltf rules carry the Khronos glTF validator's report: for every glTF/GLB of the corpus, the
findings' codes and counts equal the validator's own report run directly on the file; and every file
the validator finds no error in, suture reads (gltf/import)."""

from __future__ import annotations

import json
import os
import subprocess
from collections import Counter

import pytest
from suture.pipeline.validate import ValidateOptions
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
