"""Resource limits every reader checks before it allocates.

The defaults suit a 24 GB machine. The command line reads a ``[limits]`` table from the first
``suture.toml`` found from the working folder upward, then its ``--max-*`` flags, and ``configure``s
the result for the process; a library caller uses ``configure`` or ``applied`` the same way.
Exceeding a limit raises ``LimitExceeded`` (exit 3) naming the file, the need and the limit.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from pathlib import Path

from suture.pipeline.core.errors import InputError, LimitExceeded, OptionError

KIB, MIB, GIB = 1 << 10, 1 << 20, 1 << 30
CONFIG = "suture.toml"
_SIZE = re.compile(r"^\s*(\d+(?:\.\d+)?)\s*([kmgt]?)i?b?\s*$", re.IGNORECASE)


def parse_size(text: str | int) -> int:
    """Bytes of "8G", "512M", "64k" or a plain number (powers of 1024)."""
    if isinstance(text, int) and not isinstance(text, bool):
        return text
    m = _SIZE.match(str(text))
    if not m:
        raise ValueError(f"not a size: '{text}' (e.g. 8G, 512M or a number of bytes)")
    scale = {"": 1, "k": KIB, "m": MIB, "g": GIB, "t": 1 << 40}[m.group(2).lower()]
    return int(float(m.group(1)) * scale)


def human(n: int) -> str:
    """A byte count as people read it (1.5 GiB)."""
    for unit, size in (("GiB", GIB), ("MiB", MIB), ("KiB", KIB)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n} bytes"


@dataclass(frozen=True)
class Limits:
    """What one command may ask of the machine; every field is also a ``[limits]`` key."""

    max_memory: int = 16 * GIB  # bytes one decoded array, image or file read may take
    max_texture_pixels: int = 16384 * 16384  # width x height of one texture
    max_triangles: int = 100_000_000  # triangles of one input file
    max_file_bytes: int = 4 * GIB  # size of one input file read whole
    max_json_bytes: int = 256 * MIB  # a glTF document's JSON
    max_json_depth: int = 128  # nesting of JSON arrays and objects

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                raise OptionError("Limits", f.name, f"must be a positive integer, not {v!r}")

    def check_memory(self, nbytes: int, what: str, path: str | Path | None) -> None:
        """Refuses an allocation of ``nbytes`` for ``what`` above ``max_memory``."""
        if nbytes > self.max_memory:
            raise LimitExceeded(
                f"{what} needs {human(nbytes)}, over the max_memory limit of {human(self.max_memory)}",
                path,
                "max_memory",
            )

    def check_file(self, size: int, path: str | Path, what: str = "file") -> None:
        """Refuses to read a file of ``size`` bytes whole above ``max_file_bytes``."""
        if size > self.max_file_bytes:
            raise LimitExceeded(
                f"{what} is {human(size)}, over the max_file_bytes limit of {human(self.max_file_bytes)}",
                path,
                "max_file_bytes",
            )
        self.check_memory(size, what, path)

    def check_pixels(self, width: int, height: int, what: str, path: str | Path | None) -> None:
        """Refuses a texture whose header claims more than ``max_texture_pixels`` (or whose float
        RGBA decode exceeds ``max_memory``)."""
        if width <= 0 or height <= 0:
            raise LimitExceeded(
                f"{what} claims {width}x{height} pixels", path, "max_texture_pixels"
            )
        if width * height > self.max_texture_pixels:
            raise LimitExceeded(
                f"{what} is {width}x{height} ({width * height} pixels), over the max_texture_pixels "
                f"limit of {self.max_texture_pixels}",
                path,
                "max_texture_pixels",
            )
        self.check_memory(width * height * 16, f"{what} ({width}x{height}, decoded)", path)

    def check_triangles(self, count: int, path: str | Path | None) -> None:
        """Refuses an input of more than ``max_triangles`` triangles."""
        if count > self.max_triangles:
            raise LimitExceeded(
                f"{count} triangles, over the max_triangles limit of {self.max_triangles}",
                path,
                "max_triangles",
            )


_current = Limits()


def current() -> Limits:
    """The limits in force."""
    return _current


def configure(limits: Limits) -> None:
    """Puts ``limits`` in force for the process."""
    global _current
    _current = limits


@contextmanager
def applied(limits: Limits) -> Iterator[Limits]:
    """``limits`` in force for the block."""
    before = current()
    configure(limits)
    try:
        yield limits
    finally:
        configure(before)


def find_config(start: Path) -> Path | None:
    """The first ``suture.toml`` in ``start`` or a folder above it."""
    start = Path(start).resolve()
    for folder in (start, *start.parents):
        if (folder / CONFIG).is_file():
            return folder / CONFIG
    return None


def from_config(start: Path, **overrides: int | str | None) -> Limits:
    """The defaults, then the ``[limits]`` table of the ``suture.toml`` above ``start``, then the
    ``overrides`` that are not None (sizes may be written as "8G")."""
    values: dict = {}
    path = find_config(start)
    if path is not None:
        import tomllib  # deferred: only when there is a suture.toml to read

        try:
            table = tomllib.loads(path.read_text()).get("limits", {})
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            raise InputError(f"cannot read the configuration: {e}", path) from None
        known = {f.name for f in fields(Limits)}
        if not isinstance(table, dict) or set(table) - known:
            unknown = ", ".join(sorted(set(table) - known)) if isinstance(table, dict) else "?"
            raise InputError(
                f"[limits] has unknown keys {unknown} (known: {', '.join(sorted(known))})", path
            )
        for k, v in table.items():
            try:
                values[k] = parse_size(v)
                replace(Limits(), **{k: values[k]})
            except ValueError as e:
                raise InputError(f"[limits] {k}: {e}", path) from None
            except OptionError as e:
                raise InputError(f"[limits] {k} {e.problem}", path) from None
    for k, v in overrides.items():
        if v is not None:
            try:
                values[k] = parse_size(v)
            except ValueError as e:
                raise OptionError("Limits", k, str(e)) from None
    return replace(Limits(), **values)
