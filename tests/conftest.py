"""Shared test fixtures: paths, the CLI runner, the optional real-world corpus."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import suture.pipeline  # noqa: F401 - registers the USD schemas
from click.testing import CliRunner
from suture.cli.main import cli

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures"
CORPUS = ROOT.parent / "shared" / "corpus"
if not CORPUS.is_dir():
    CORPUS = Path(os.environ.get("SUTURE_CORPUS", "/nonexistent"))


@pytest.fixture
def fixtures() -> Path:
    return FIXTURES


@pytest.fixture
def corpus() -> Path:
    if not CORPUS.is_dir():
        pytest.skip("../shared/corpus is not present")
    return CORPUS


class Result:
    def __init__(self, code: int, out: str, err: str) -> None:
        self.code, self.out, self.err = code, out, err


@pytest.fixture
def run():
    """Runs ``suture ARGS`` in-process; returns exit code, stdout and stderr."""

    def _run(*args: str) -> Result:
        r = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
        return Result(r.exit_code, r.stdout, r.stderr)

    return _run


@pytest.fixture
def run_process():
    """Runs the installed ``suture`` console script in a subprocess."""
    exe = shutil.which("suture", path=str(Path(sys.executable).parent)) or "suture"

    def _run(*args: str, cwd: Path | None = None) -> Result:
        p = subprocess.run(
            [exe, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300
        )
        return Result(p.returncode, p.stdout, p.stderr)

    return _run


def node_validator() -> list[str] | None:
    """The command that runs the Khronos glTF validator, or None when it is not installed."""
    modules = os.environ.get("SUTURE_NODE_MODULES", str(ROOT / "ci" / "node" / "node_modules"))
    if shutil.which("node") and (Path(modules) / "gltf-validator").is_dir():
        return ["node", str(ROOT / "ci" / "gltf_validate.mjs")]
    return None
