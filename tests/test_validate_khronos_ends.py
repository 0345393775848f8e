"""When the Khronos validator's node process ends on a file (node out of memory, or the validator
throwing outside the promise it returns, as gltf-validator does on a data URI whose media type
holds a stray '%'), that file's gltf/khronos finding says so, the files after it are validated by
a new process, and validate exits 1, not 4 ("internal error: RuntimeError: the Khronos glTF
validator process ended"). A fake gltf-validator package stands in for the real one here."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import pytest

FAKE = """
module.exports.validateBytes = async (bytes, opts) => {
  if (opts.uri.startsWith("die")) process.exit(1);
  if (opts.uri.startsWith("throws")) {
    setTimeout(() => { throw new Error("thrown outside its promise"); }, 0);
    return new Promise(() => {});
  }
  return { issues: { numErrors: 0, numWarnings: 0, numInfos: 0, numHints: 0, messages: [] },
           info: { resources: [] } };
};
"""


def _padded(glb: Path, spaces: int) -> bytes:
    """The GLB with its JSON chunk ``spaces`` (a multiple of 4) longer: the same document."""
    data = glb.read_bytes()
    (n,) = struct.unpack_from("<I", data, 12)
    chunk = data[20 : 20 + n] + b" " * spaces
    rest = data[20 + n :]
    body = struct.pack("<II", len(chunk), 0x4E4F534A) + chunk + rest
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


@pytest.fixture
def fake_validator(tmp_path, monkeypatch):
    if shutil.which("node") is None:
        pytest.skip("node is not installed")
    pkg = tmp_path / "node_modules" / "gltf-validator"
    pkg.mkdir(parents=True)
    (pkg / "package.json").write_text(json.dumps({"name": "gltf-validator", "main": "index.js"}))
    (pkg / "index.js").write_text(FAKE)
    monkeypatch.setenv("SUTURE_NODE_MODULES", str(tmp_path / "node_modules"))


def test_a_file_that_ends_the_validator_is_its_finding_and_the_rest_go_on(
    fixtures, tmp_path, run_process, fake_validator
):
    files = [tmp_path / name for name in ("a.glb", "die.glb", "b.glb", "throws.glb", "c.glb")]
    for k, f in enumerate(files):  # bytes of their own each: node answers equal bytes once
        f.write_bytes(_padded(fixtures / "torus.glb", 4 * (k + 1)))
    report = tmp_path / "r.json"
    r = run_process("validate", *files, "--select", "gltf/khronos", "--report-json", report)
    assert r.code == 1, r.err
    assert "internal error" not in r.err and "Traceback" not in r.err
    found = {
        a["input"].rsplit("/", 1)[-1]: [f["message"] for f in a["findings"]]
        for a in json.loads(report.read_text())["assets"]
    }
    assert found == {
        "a.glb": [],
        "die.glb": ["the validator failed: the Khronos glTF validator process ended while validating the file"],
        "b.glb": [],
        "throws.glb": ["the validator failed: Error: thrown outside its promise"],
        "c.glb": [],
    }  # fmt: skip
