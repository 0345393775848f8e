"""Progress on stderr with rich: shown only on a terminal and without --quiet."""

from __future__ import annotations

import sys


def enabled(quiet: bool) -> bool:
    """Whether progress is drawn: stderr is a terminal and --quiet was not given."""
    return not quiet and sys.stderr.isatty()


def bars():
    """A started rich Progress on stderr: description, bar, i/n, elapsed and ETA."""
    from rich.console import Console  # deferred: rich is imported only to draw on a terminal
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    out = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   TextColumn("ETA"), TimeRemainingColumn(), console=Console(stderr=True), transient=True,
                   refresh_per_second=10)  # fmt: skip
    out.start()
    return out


class Progress:
    """``progress(i, n, label)`` callable of a long stage (called before item ``i`` of ``n``): one bar;
    a context manager that clears it."""

    def __init__(self, quiet: bool, title: str) -> None:
        self.enabled = enabled(quiet)
        self.title = title
        self.bars = None

    def __call__(self, i: int, n: int, label: str = "") -> None:
        if not self.enabled:
            return
        if self.bars is None:
            self.bars = bars()
            self.task = self.bars.add_task(self.title, total=n)
        self.bars.update(self.task, completed=i, total=n, description=f"{self.title}: {label}"[:80])

    def done(self) -> None:
        if self.bars is not None:
            self.bars.stop()
            self.bars = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.done()

