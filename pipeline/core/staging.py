"""Staged output: write beside the target, swap it into place on success, never a half-written one.

Every temporary entry is a sibling named ``.NAME.PID.stage-XXXX``, so what a killed run left is
recognised (its process is gone) and swept by the next write of NAME. A folder replaces an existing
one in one ``renameat2(RENAME_EXCHANGE)``: at every instant NAME is either the old complete folder
or the new one. The swap itself runs under an advisory lock on the parent folder, so concurrent
writers of one output (``--force``) take turns instead of tripping over each other.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from suture.pipeline.core.errors import OutputExists, OutputUnwritable

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_libc = ctypes.CDLL(None, use_errno=True)
_renameat2 = getattr(_libc, "renameat2", None)


def check_writable(target: Path, force: bool) -> None:
    """Refuses to replace an existing output unless ``force``."""
    if os.path.lexists(target) and not force:
        raise OutputExists(target)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _prefix(target: Path) -> str:
    return f".{target.name}.{os.getpid()}.stage-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep(target: str | Path) -> int:
    """Removes the staging entries beside ``target`` whose process is gone; returns how many."""
    target = Path(target)
    stale = re.compile(re.escape(f".{target.name}.") + r"(\d+)\.stage-")
    removed = 0
    try:
        entries = list(os.scandir(target.parent))
    except OSError:
        return 0
    for entry in entries:
        m = stale.match(entry.name)
        if not m or _alive(int(m.group(1))):
            continue
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(entry.path, ignore_errors=True)
        else:
            try:
                os.unlink(entry.path)
            except OSError:
                continue
        removed += 1
    return removed


def _unwritable(e: OSError, target: Path) -> OutputUnwritable:
    for folder in Path(target).parents:  # mkdir's EEXIST for a file in the way says too little
        if folder.exists() or folder.is_symlink():
            if not folder.is_dir():
                return OutputUnwritable(
                    f"cannot write the output here ({folder} is a file)", target
                )
            break
    return OutputUnwritable(f"cannot write the output here ({e.strerror})", target)


def _prepare(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _unwritable(e, target) from None
    sweep(target)


def mkstemp_beside(target: str | Path, suffix: str = "") -> tuple[int, str]:
    """(fd, path) of a new temporary file beside ``target``, to be ``publish``ed onto it."""
    target = Path(target)
    _prepare(target)
    try:
        return tempfile.mkstemp(prefix=_prefix(target), suffix=suffix, dir=target.parent)
    except OSError as e:
        raise _unwritable(e, target) from None


def publish(tmp: str | Path, target: str | Path) -> None:
    """Renames a finished temporary file onto ``target`` with ordinary permissions (mkstemp makes
    files 0600; outputs get 0666 less the umask, like any file the user creates)."""
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        os.replace(tmp, target)
    except OSError as e:
        raise _unwritable(e, Path(target)) from None


@contextmanager
def _locked(folder: Path) -> Iterator[None]:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _exchange(a: Path, b: Path) -> bool:
    """Swaps two paths atomically; False where the system or file system cannot."""
    if _renameat2 is None:
        return False
    if _renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _swap_in(tmp: Path, target: Path) -> None:
    """Puts the folder ``tmp`` at ``target``; what was there ends up at ``tmp``, to be removed."""
    if not os.path.lexists(target):
        os.replace(tmp, target)
        return
    if target.is_dir() and not target.is_symlink() and _exchange(tmp, target):
        return
    # No atomic exchange here: move the old one aside under a staging name (swept if killed).
    old = Path(tempfile.mkdtemp(prefix=_prefix(target), dir=target.parent))
    os.replace(target, old / "old")
    os.replace(tmp, target)
    os.rename(old, tmp)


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
    _prepare(target)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=_prefix(target), dir=target.parent))
        os.chmod(tmp, 0o777 & ~_umask())
    except OSError as e:
        raise _unwritable(e, target) from None
    try:
        yield tmp
        with _locked(target.parent):
            check_writable(target, force)  # another run may have written it meanwhile
            try:
                _swap_in(tmp, target)
            except OSError as e:
                raise _unwritable(e, target) from None
    finally:
        if os.path.lexists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)


@contextmanager
def staged_files(targets: list[Path], force: bool = False) -> Iterator[Path]:
    """Yields a scratch folder; files written there under the targets' names
    are moved onto the targets (all in one folder) when the block succeeds."""
    targets = [Path(t) for t in targets]
    for t in targets:
        check_writable(t, force)
    parent = targets[0].parent
    for t in targets:
        _prepare(t)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=_prefix(targets[0]), dir=parent))
    except OSError as e:
        raise _unwritable(e, targets[0]) from None
    try:
        yield tmp
        with _locked(parent):
            for src in sorted(tmp.rglob("*")):
                if src.is_file():
                    dst = parent / src.relative_to(tmp)
                    try:
                        dst.parent.mkdir(parents=True, exist_ok=True)
                        os.replace(src, dst)
                    except OSError as e:
                        raise _unwritable(e, dst) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
