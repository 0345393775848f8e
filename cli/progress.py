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

    def done(self, finished: bool = True) -> None:
        """Clears the bar, filled first when the stage ``finished`` (the calls come before each
        item, so the last one said n - 1)."""
        if self.bars is not None:
            if finished:
                self.bars.update(self.task, completed=self.bars.tasks[0].total)
                self.bars.refresh()
            self.bars.stop()
            self.bars = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, kind, *exc) -> None:
        self.done(kind is None)


class BuildDisplay:
    """The build's display, fed the build's events: assets done / running / failed with the ETA,
    one bar per stage, and one line per running asset with its stage's own progress."""

    def __init__(self, quiet: bool) -> None:
        self.enabled = enabled(quiet)
        self.bars = None
        self.stages: dict[str, int] = {}
        self.running: dict[str, int] = {}  # asset: its line
        self.done = self.failed = 0

    def __call__(self, event: dict) -> None:
        if not self.enabled:
            return
        kind = event["event"]
        if kind == "plan":
            self._plan(event)
            return
        if self.bars is None:
            return
        if kind == "planned":  # a worker planned an asset: its stages that will run
            for stage in event["stages"]:
                self._count(stage)
            return
        asset = event.get("asset")
        if kind == "dropped":  # an asset failed: its later stages will not run
            for stage in event["stages"]:
                self._count(stage, -1)
        elif kind == "start":
            self._line(asset, f"  {asset}: {event['stage']}", None)
        elif kind == "progress":
            self._line(asset, f"  {asset}: {event['stage']} {event['label']}"[:70], event["n"], event["i"])  # fmt: skip
        elif kind in ("done", "failed"):
            self._drop(asset)
            if event["stage"] in self.stages:
                self.bars.advance(self.stages[event["stage"]])
        elif kind == "asset":
            self._drop(asset)
            self.failed += event["failed"]
            self.done += not event["failed"]
            self.bars.advance(self.overall)
        self._title()

    def _plan(self, event: dict) -> None:
        if not event["todo"]:
            return
        self.bars = bars()
        self.overall = self.bars.add_task("", total=event["todo"])
        for stage, n in event["stages"].items():
            self._count(stage, n)
        self._title()

    def _count(self, stage: str, n: int = 1) -> None:
        """``n`` more of ``stage`` to run."""
        if stage not in self.stages:
            self.stages[stage] = self.bars.add_task(f"  {stage}", total=0)
        task = self.bars.tasks[[t.id for t in self.bars.tasks].index(self.stages[stage])]
        self.bars.update(self.stages[stage], total=(task.total or 0) + n)

    def _title(self) -> None:
        text = f"assets: {self.done} done, {len(self.running)} running, {self.failed} failed"
        self.bars.update(self.overall, description=text)

    def _line(self, asset: str, text: str, total: int | None, completed: int = 0) -> None:
        task = self.running.get(asset)
        if task is None:
            self.running[asset] = self.bars.add_task(text, total=total, completed=completed)
        else:
            self.bars.update(task, description=text, total=total, completed=completed)

    def _drop(self, asset: str) -> None:
        task = self.running.pop(asset, None)
        if task is not None:
            self.bars.remove_task(task)

    def __enter__(self) -> BuildDisplay:
        return self

    def __exit__(self, *exc) -> None:
        if self.bars is not None:
            self.bars.stop()
            self.bars = None
