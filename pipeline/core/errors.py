"""Errors with the exit codes a script can rely on.

0 success, 1 validation failure, 2 usage (including refusing to replace an output that exists),
3 bad input, 4 internal error. Messages name the problem in the library's terms; the command-line
tool adds the flag that changes the outcome (``cli.app.flag_hint``).
"""

from __future__ import annotations

from pathlib import Path


class SutureError(Exception):
    """Base class; ``exit_code`` is what the command-line tool exits with."""

    exit_code = 4

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = None if path is None else str(path)
        self.problem = message
        super().__init__(f"{self.path}: {message}" if self.path else message)


class InputError(SutureError):
    """The input file is unreadable, malformed or unsupported."""

    exit_code = 3


class UsageError(SutureError):
    """The call itself is wrong (a bad option, an output that exists)."""

    exit_code = 2


class ValidationFailed(SutureError):
    """An asset was read fine but does not pass validation."""

    exit_code = 1


class OutputExists(UsageError):
    """An output is there already and the call did not ask to replace it (``force``)."""

    def __init__(self, path: str | Path) -> None:
        super().__init__("already exists", path)


class OptionError(UsageError):
    """A field of a stage's options object has a value the stage cannot take."""

    def __init__(self, owner: str, option: str, problem: str) -> None:
        self.owner, self.option = owner, option
        super().__init__(f"{owner}.{option} {problem}")
        self.problem = problem


class OutsidePath(InputError):
    """A file names another outside its own folder, and external files were not allowed."""


class MissingFile(InputError):
    """A file names another (a texture, a material library, a layer) that does not exist."""

    def __init__(self, message: str, path: str | Path | None = None, authored: str = "") -> None:
        super().__init__(message, path)
        self.authored = authored  # the reference as the file wrote it


class LimitExceeded(InputError):
    """An input needs more than a resource limit allows (``core.limits``); ``limit`` names it."""

    def __init__(self, message: str, path: str | Path | None, limit: str) -> None:
        super().__init__(message, path)
        self.limit = limit


class OutputUnwritable(UsageError):
    """An output cannot be created where it was asked for (read-only, a file in the way, ...)."""


class StaleSidecar(InputError):
    """A continuity map written by an older suture: the asset's map must be rebuilt."""
