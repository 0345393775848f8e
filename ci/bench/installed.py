"""Benches time suture's commands as an installed suture runs them."""

from __future__ import annotations

import compileall
from pathlib import Path


def byte_compile() -> None:
    """Byte-compiles suture's modules (those missing or older than their source) as an installed
    package holds them: pip compiles a wheel's modules when it installs them. Where
    PYTHONDONTWRITEBYTECODE is set, an editable checkout's modules are otherwise compiled again by
    every process (0.1-0.4 s CPU of each ``suture`` start-up)."""
    import suture.cli
    import suture.pipeline

    for package in (suture.pipeline, suture.cli):
        compileall.compile_dir(Path(package.__file__).parent, quiet=1)
