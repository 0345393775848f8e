"""Reading input files, and the path rules for the files an input names.

Every reader opens files through here: only regular files are read (never a FIFO, a device or a
folder), within ``core.limits``; a file an input names (a texture, a buffer, a material library, a
layer) must lie in the input's own folder, symlinks resolved first, unless external files are
allowed. Backslashes in a written path are read as separators.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import BinaryIO

from suture.pipeline.core.errors import InputError, MissingFile, OutsidePath
from suture.pipeline.core.limits import current

_DRIVE = re.compile(r"^[A-Za-z]:/")
_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)

MESH_FORMATS = (".gltf", ".glb", ".obj", ".ply", ".stl", ".off", ".usda", ".usdc", ".usd", ".usdz")
USD_FORMATS = (".usda", ".usdc", ".usd", ".usdz")


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def regular_file(path: str | Path, what: str = "file", named_by: Path | None = None) -> int:
    """The size of ``path`` once checked to be a regular file within the file-size limit.

    Errors say ``what`` and name ``named_by`` (the file that referred to ``path``), else ``path``."""
    where = named_by or path
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MissingFile(f"missing {what}" if named_by else "no such file", where) from None
    except OSError as e:
        raise InputError(f"cannot read {what} ({e.strerror})", where) from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{what} is not a regular file ({_kind(st.st_mode)})", where)
    current().check_file(st.st_size, where, what)
    return st.st_size


def open_input(path: str | Path, what: str = "file", named_by: Path | None = None) -> BinaryIO:
    """``path`` opened for reading after ``regular_file``'s checks (never blocks on a FIFO)."""
    regular_file(path, what, named_by)
    where = named_by or path
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as e:
        raise InputError(f"cannot read {what} ({e.strerror})", where) from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):  # swapped for something else since the check
        os.close(fd)
        raise InputError(f"{what} is not a regular file", where)
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def read_input(path: str | Path, what: str = "file", named_by: Path | None = None) -> bytes:
    """The bytes of a regular file within the limits; InputError when unreadable or empty."""
    size = regular_file(path, what, named_by)
    where = named_by or path
    with open_input(path, what, named_by) as f:
        try:
            raw = f.read(size + 1)
        except OSError as e:
            raise InputError(f"cannot read {what} ({e.strerror})", where) from None
    if len(raw) > size:  # grew while read: read no more than the checked size
        current().check_file(len(raw), where, what)
    if not raw:
        raise InputError(f"{what} is empty" if named_by else "file is empty", where)
    return raw


def input_folder(source: Path) -> Path:
    """The folder whose files an input may name: its own, symlinks resolved."""
    return Path(os.path.realpath(source)).parent


def normalize_ref(ref: str, what: str, source: Path, warnings: list[str] | None) -> str:
    """A written path with backslashes read as separators (with a warning); refuses NUL bytes."""
    if "\0" in ref:
        raise InputError(f"{what} path {ref!r} contains a NUL byte", source)
    if "\\" in ref:
        fixed = ref.replace("\\", "/")
        if warnings is not None:
            warnings.append(f"{what} path '{ref}' uses backslashes; read as '{fixed}'")
        return fixed
    return ref


def is_absolute_ref(ref: str) -> bool:
    """A POSIX absolute path or a Windows drive path."""
    return ref.startswith("/") or bool(_DRIVE.match(ref))


def resolve_ref(
    ref: str,
    source: Path,
    what: str,
    allow_external: bool,
    warnings: list[str] | None = None,
    folder: Path | None = None,
    root: Path | None = None,
) -> Path:
    """The regular file that ``ref``, written in ``source``, names, by the path rules.

    ``ref`` is relative to ``folder`` (by default ``source``'s own) and must lie in ``root`` (by
    default ``source``'s folder), symlinks resolved. Raises ``OutsidePath`` for an absolute path or
    one that leaves ``root`` unless ``allow_external``, ``MissingFile`` when it does not exist,
    ``InputError`` when it is not a regular file or is over the size limit."""
    written = ref
    ref = normalize_ref(ref, what, source, warnings)
    base = input_folder(source) if folder is None else Path(os.path.realpath(folder))
    allowed = input_folder(source) if root is None else Path(os.path.realpath(root))
    absolute = is_absolute_ref(ref)
    if absolute and not allow_external:
        raise OutsidePath(f"{what} '{written}' is absolute", source)
    real = Path(os.path.realpath(ref if absolute else base / ref))
    if not allow_external and not real.is_relative_to(allowed):
        raise OutsidePath(f"{what} '{written}' escapes the input's folder", source)
    try:
        real.stat()
    except FileNotFoundError:
        raise MissingFile(f"missing {what} file '{written}'", source, authored=written) from None
    except OSError as e:  # a name too long, a loop of links: the reference is at fault
        raise InputError(f"cannot read {what} '{written[:80]}' ({e.strerror})", source) from None
    regular_file(real, f"{what} '{written}'", named_by=source)
    return real
