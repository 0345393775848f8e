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
