"""Staged output: write beside the target, swap it into place on success, never a half-written one.

Every temporary entry is a sibling named ``.NAME.PID.stage-XXXX``, so what a killed run left is
recognised (its process is gone) and swept by the next write of NAME. A folder replaces an existing
one in one ``renameat2(RENAME_EXCHANGE)``: at every instant NAME is either the old complete folder
or the new one. A set of files (``write_set``: a .gltf with its .bin and images, an .obj with its
.mtl and textures, a .usda with its texture folder) is swapped so that the main file always names a
complete set, the old one or the new one (see ``write_set``). Each swap runs under an advisory lock
of its output (``output_lock``), so concurrent writers of one output (``--force``) take turns
instead of tripping over each other.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import filecmp
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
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
def output_lock(target: str | Path) -> Iterator[None]:
    """An advisory lock on one output for the block: ``flock`` of ``.NAME.lock`` beside it, the
    file removed when the block ends (one a killed holder left is taken over, then removed)."""
    target = Path(target)
    path = target.parent / f".{target.name}.lock"
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666 & ~_umask())
        except OSError as e:
            raise _unwritable(e, target) from None
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:  # the file locked must still be the one at the path (its holder removes it)
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        yield
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass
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
        with output_lock(target):
            check_writable(target, force)  # another run may have written it meanwhile
            try:
                _swap_in(tmp, target)
            except OSError as e:
                raise _unwritable(e, target) from None
    finally:
        if os.path.lexists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)


Writer = Callable[[Path, Callable[[str], str]], None]


def write_set(main: Path, sidecars: Sequence[str], write: Writer, force: bool = False) -> None:
    """Writes ``main`` and the files or folders ``sidecars`` (names beside it) that it names, as
    one set. ``write(folder, name_of)`` writes ``main``'s name and, for each sidecar ``s``,
    ``name_of(s)`` in ``folder``, naming each sidecar as ``name_of(s)`` in the files it writes.

    The guarantee: at every instant (so after a SIGKILL at any point) ``main`` is the old file,
    naming the old complete set, or a new one naming a complete new set. The set is written in a
    staging folder first. Where no sidecar beside ``main`` would change (none there yet, or the
    same bytes) the new sidecars are renamed into place, then ``main``. Where one would, the new
    set is first published under hidden names (``.MAIN.swap-DIGEST.NAME``, DIGEST of the new
    set's bytes) and ``main`` renamed onto a version naming them; then the sidecars are renamed
    into place, ``main`` onto the final version (byte-identical to a fresh write) and the hidden
    copies removed. A run killed in between leaves ``main`` on the hidden copies (the new set,
    complete) or the old set; the next write of ``main`` replaces them and sweeps what the killed
    run left. Without ``force``, an existing ``main`` or a sidecar with other bytes is refused.
    """
    main = Path(main)
    parent = main.parent
    check_writable(main, force)
    _prepare(main)
    try:
        stage = Path(tempfile.mkdtemp(prefix=_prefix(main), dir=parent))
    except OSError as e:
        raise _unwritable(e, main) from None
    try:
        final = stage / "final"
        final.mkdir()
        write(final, lambda s: s)
        written = sorted(os.listdir(final))
        if written != sorted({main.name, *sidecars}):
            raise RuntimeError(
                f"the writer of {main} wrote {written}, not {[main.name, *sidecars]}"
            )
        with output_lock(main):
            check_writable(main, force)  # another run may have written it meanwhile
            changed = [s for s in sidecars if os.path.lexists(parent / s) and not _same(final / s, parent / s)]  # fmt: skip
            if changed and not force:
                raise OutputExists(parent / changed[0])
            try:
                if changed:
                    tag = _digest(final)
                    hidden = {s: f".{main.name}.swap-{tag}.{s}" for s in sidecars}
                    interim = stage / "interim"
                    interim.mkdir()
                    write(interim, hidden.__getitem__)
                    for s in sidecars:
                        _put(interim / hidden[s], parent / hidden[s])
                    _put(interim / main.name, main)  # main names the new set, hidden
                for s in sidecars:
                    if not (os.path.lexists(parent / s) and s not in changed):
                        _put(final / s, parent / s)
                _put(final / main.name, main)
                _drop_swaps(main)
            except OSError as e:
                raise _unwritable(e, main) from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _same(a: Path, b: Path) -> bool:
    """Whether two files, or two folders, hold the same bytes under the same names."""
    if b.is_symlink() or a.is_dir() != b.is_dir():
        return False
    if a.is_file():
        return b.is_file() and filecmp.cmp(a, b, shallow=False)
    names = sorted(os.listdir(a))
    return names == sorted(os.listdir(b)) and all(_same(a / n, b / n) for n in names)


def _digest(folder: Path) -> str:
    """12 hex digits of SHA-256 over every file's path and bytes under ``folder``."""
    import hashlib  # deferred: OpenSSL's load, for digests only

    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(p.relative_to(folder).as_posix().encode() + b"\0")
            h.update(p.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:12]


def _put(src: Path, dst: Path) -> None:
    """Renames ``src`` onto ``dst`` in one step: a file over a file, or a folder exchanged with
    the folder there (the old one then removed)."""
    if not src.is_dir() or not os.path.lexists(dst):
        os.replace(src, dst)
        return
    if dst.is_dir() and not dst.is_symlink() and _exchange(src, dst):
        shutil.rmtree(src, ignore_errors=True)
        return
    _swap_in(src, dst)  # no atomic exchange on this file system
    shutil.rmtree(src, ignore_errors=True)


def _drop_swaps(main: Path) -> None:
    """Removes the hidden copies of ``main``'s set that earlier swaps left (``main`` names none)."""
    prefix = f".{main.name}.swap-"
    for entry in os.scandir(main.parent):
        if entry.name.startswith(prefix):
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
