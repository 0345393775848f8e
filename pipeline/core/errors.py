"""Errors with the exit codes a script can rely on.

0 success, 1 validation failure, 2 usage (including refusing to replace an
output without --force), 3 bad input, 4 internal error.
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
    """The call itself is wrong (bad option, output exists without --force)."""

    exit_code = 2


class ValidationFailed(SutureError):
    """An asset was read fine but does not pass validation."""

    exit_code = 1
