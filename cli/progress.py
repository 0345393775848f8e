"""Progress on stderr: shown only on a terminal and without --quiet."""

from __future__ import annotations

import sys
import time


class Progress:
    """``progress(i, n, label)`` callable that redraws one stderr line, at most 10 times a second."""

    def __init__(self, quiet: bool, title: str) -> None:
        self.enabled = not quiet and sys.stderr.isatty()
        self.title = title
        self.last = 0.0

    def __call__(self, i: int, n: int, label: str = "") -> None:
        if not self.enabled or time.monotonic() - self.last < 0.1:
            return
        self.last = time.monotonic()
        sys.stderr.write(f"\r\033[K{self.title}: {i + 1}/{n} {label}"[:200])
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\r\033[K")
            sys.stderr.flush()
