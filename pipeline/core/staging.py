"""Staged output: write beside the target, rename into place on success."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from suture.pipeline.core.errors import OutputExists


def check_writable(target: Path, force: bool) -> None:
    """Refuses to replace an existing output unless ``force``."""
    if target.exists() and not force:
        raise OutputExists(target)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def publish(tmp: str | Path, target: str | Path) -> None:
    """Renames a finished temporary file onto ``target`` with ordinary permissions (mkstemp makes
    files 0600; outputs get 0666 less the umask, like any file the user creates)."""
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, target)


def atomic_write_text(target: Path, text: str) -> None:
    """Writes ``text`` to a temporary file beside ``target`` and renames it into place."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        publish(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextmanager
def staged_dir(target: Path, force: bool = False) -> Iterator[Path]:
    """Yields an empty folder that replaces ``target`` when the block succeeds."""
    target = Path(target)
    check_writable(target, force)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    os.chmod(tmp, 0o777 & ~_umask())
    try:
        yield tmp
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
            os.replace(target, old / "x")
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def staged_files(targets: list[Path], force: bool = False) -> Iterator[Path]:
    """Yields a scratch folder; files written there under the targets' names
    are moved onto the targets (all in one folder) when the block succeeds."""
    targets = [Path(t) for t in targets]
    for t in targets:
        check_writable(t, force)
    parent = targets[0].parent
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{targets[0].name}.", dir=parent))
    try:
        yield tmp
        for src in sorted(tmp.rglob("*")):
            if src.is_file():
                dst = parent / src.relative_to(tmp)
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dst)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
