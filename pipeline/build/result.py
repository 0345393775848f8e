"""What a build did: per asset and stage, with the failures, as its ``--json`` report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from suture.pipeline.core.errors import SutureError
from suture.pipeline.core.results import OMIT_NONE, Result


class BuildFailed(SutureError):
    """Some assets of a build failed (the others were built)."""

    exit_code = 1

    def __init__(self, failed: int, total: int) -> None:
        super().__init__(f"{failed} of {total} assets failed")


class WorkerLost(SutureError):
    """A worker process of a local build ended abruptly (a signal, the kernel's out-of-memory
    killer); what finished before is in place and cached."""

    def __init__(self, unfinished: list[str]) -> None:
        super().__init__(
            f"a build worker process ended abruptly (killed, or out of memory?) with "
            f"{len(unfinished)} assets unfinished (the first: {unfinished[0]}); the assets built "
            "are in place and cached: run the build again to resume"
        )


@dataclass(frozen=True)
class StageOutcome:
    stage: str  # its label: export:glb
    status: str  # ran, skipped, cached, failed; with a dry run: run or cached
    seconds: float = 0.0
    why: str | None = field(default=None, metadata=OMIT_NONE)  # why it runs (a dry run)
    error: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class AssetOutcome:
    name: str
    source: str  # relative to the build's root
    status: str  # built, up to date, failed; with a dry run: would build or up to date
    stages: tuple[StageOutcome, ...]
    log: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Failure:
    asset: str
    stage: str
    error: str
    log: str


@dataclass(frozen=True)
class BuildResult(Result):
    output: Path
    cache: Path
    executor: str  # local -j N, dask LocalCluster N, dask tcp://...
    dry_run: bool
    assets: tuple[AssetOutcome, ...]
    failed: tuple[Failure, ...]
    ran: int  # stages run (skipped ones included)
    cached: int  # stages taken from the cache or already in place
    seconds: float
    # the validate HTML report written (--report)
    html_report: Path | None = field(default=None, metadata=OMIT_NONE)
