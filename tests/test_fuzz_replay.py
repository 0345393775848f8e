"""The fuzz targets (ci/fuzz/harnesses.py) on what they once broke and on the malformed fixtures:
every reader refuses them with suture's own errors, never another exception."""

from __future__ import annotations

import sys

import pytest

from tests.conftest import FIXTURES, ROOT

sys.path.insert(0, str(ROOT / "ci" / "fuzz"))
from harnesses import TARGETS, found_inputs  # noqa: E402

MALFORMED = sorted(p for p in (FIXTURES / "malformed").iterdir() if p.is_file())


@pytest.mark.parametrize(
    "target, path", found_inputs(), ids=[f"{t}/{p.name}" for t, p in found_inputs()]
)
def test_found_inputs_replay(target, path):
    TARGETS[target].run(path.read_bytes())


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_malformed_fixtures_through_every_reader(target):
    for p in MALFORMED:
        TARGETS[target].run(p.read_bytes())


def test_every_target_has_seeds():
    assert {name for name, t in TARGETS.items() if not t.seeds()} == set()


EXT = {"gltf": ".gltf", "gltf-json": ".gltf", "glb": ".glb", "glb-json": ".glb", "obj": ".obj", "ply": ".ply", "stl": ".stl", "off": ".off",
       "usda": ".usda", "skel": ".usda", "draco": ".glb", "meshopt": ".glb"}  # fmt: skip
AS_FILES = [(t, p) for t, p in found_inputs() if t in EXT]


@pytest.mark.parametrize("target, path", AS_FILES, ids=[f"{t}/{p.name}" for t, p in AS_FILES])
def test_found_inputs_are_one_line_errors_of_the_cli(target, path, tmp_path, run):
    """As a command meets them: exit 0, or exit 3 with one line naming the file, never 4."""
    src = tmp_path / f"in{EXT[target]}"
    src.write_bytes(path.read_bytes())
    r = run("inspect", src)
    assert r.code in (0, 3), r.err
    assert "Traceback" not in r.err and "internal error" not in r.err
    if r.code == 3:
        assert r.err.count("\n") == 1 and r.err.startswith(f"suture: error: {src}: "), r.err
