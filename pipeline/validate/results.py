"""The validate stage's typed results: one report per input, and the run's."""

from __future__ import annotations

from dataclasses import dataclass, field

from suture.pipeline.core.results import INTERNAL, OMIT_NONE, Result
from suture.pipeline.validate.findings import Change, Finding


@dataclass(frozen=True)
class AssetReport(Result):
    input: str  # the path validated (as given or found in a folder)
    kind: str | None  # usd, gltf, mesh; None for what suture does not read
    readable: bool
    rules: tuple[str, ...]  # the rules that ran (one JUnit test case each)
    findings: tuple[Finding, ...]
    errors: int
    warnings: int
    infos: int
    failed_rules: tuple[str, ...]  # rules with an error finding
    fixes: tuple[Change, ...] = ()  # what --fix changed (with dry_run: would change)
    file: str | None = field(default=None, metadata=OMIT_NONE)  # the root layer or file read
    problem: str | None = field(default=None, metadata=OMIT_NONE)  # why it is unreadable
    fix_layer: str | None = field(default=None, metadata=OMIT_NONE)  # the fix layer written
    golden: dict | None = field(default=None, metadata=OMIT_NONE)  # the golden comparison
    pictures: dict = field(default_factory=dict, metadata=INTERNAL, compare=False)  # name -> PNG
    # per rule (its check, and its background work's start), "(open)" for opening the input: wall
    # seconds, and (with ``subject.measure_cpu``; else none) CPU seconds of the thread running it
    seconds: dict = field(default_factory=dict, metadata=INTERNAL, compare=False)
    cpu_seconds: dict = field(default_factory=dict, metadata=INTERNAL, compare=False)

    @property
    def ok(self) -> bool:
        return self.readable and not self.errors


@dataclass(frozen=True)
class ValidateResult(Result):
    ok: bool
    exit_code: int  # 0 clean, 1 an error finding or too many warnings, 3 an unreadable input
    profile: str
    totals: dict  # assets, unreadable, failed, errors, warnings, infos, rules_run, failed_rules
    assets: tuple[AssetReport, ...]
    warnings: tuple[str, ...]  # about the run itself (a validator that is not installed)
    max_warnings: int | None = field(default=None, metadata=OMIT_NONE)
