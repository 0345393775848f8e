"""The Khronos glTF validator (npm ``gltf-validator``), run by node as one long-lived process per
worker (``khronos.mjs``), so its start-up (half a second) is paid once."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).with_name("khronos.mjs")
HOW_TO_GET = (
    "the Khronos glTF validator is not installed: the gltf rules did not run (install node and "
    "'npm install gltf-validator', then set SUTURE_NODE_MODULES to that node_modules folder)"
)
SEVERITY = {0: "error", 1: "warning", 2: "info", 3: "info"}  # hints are reported as info


def node_modules() -> Path | None:
    """The node_modules folder holding gltf-validator: SUTURE_NODE_MODULES, else the source tree's
    ci/node/node_modules (where ci/setup installs it); None without node or the package."""
    if shutil.which("node") is None:
        return None
    env = os.environ.get("SUTURE_NODE_MODULES")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parents[2] / "ci" / "node" / "node_modules")
    return next((c for c in candidates if (c / "gltf-validator").is_dir()), None)


class Validator:
    """One node process answering file after file."""

    def __init__(self, modules: Path) -> None:
        self.proc = subprocess.Popen(
            ["node", str(SCRIPT), str(modules)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            bufsize=1,
        )

    def report(self, path: Path) -> dict:
        """The validator's report of one file: counts and messages (code, severity, pointer,
        message), or {"failure": why} when it could not validate it."""
        self.proc.stdin.write(str(Path(path).resolve()) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("the Khronos glTF validator process ended")
        return json.loads(line)


_validator: Validator | None = None


def validator() -> Validator | None:
    """This process's validator (started on first use), or None when it is not installed."""
    global _validator
    if _validator is None or _validator.proc.poll() is not None:
        modules = node_modules()
        _validator = Validator(modules) if modules is not None else None
    return _validator
