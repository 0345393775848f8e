"""What a rule reports: issues (from a check) become findings (with their resolved severity)."""

from __future__ import annotations

from dataclasses import dataclass

SEVERITIES = ("error", "warning", "info")


@dataclass(frozen=True)
class Issue:
    """One problem a rule's check found; ``severity`` None takes the rule's."""

    message: str
    location: str = ""  # a prim or property path, a JSON pointer, a file
    code: str = ""  # a sub-code: the Khronos validator's code, a UsdValidation error name
    severity: str | None = None


@dataclass(frozen=True)
class Finding:
    """An issue as reported, its severity resolved by the profile and configuration."""

    rule: str
    severity: str
    message: str
    location: str = ""
    code: str = ""
    fixable: bool = False

    @property
    def key(self) -> str:
        """The selector that names it: the rule id, and its code below it."""
        return f"{self.rule}/{self.code}" if self.code else self.rule

    def line(self) -> str:
        where = f" {self.location}:" if self.location else ""
        return f"{self.severity} {self.key}{where} {self.message}"


@dataclass(frozen=True)
class Change:
    """What a fixer changed (or, with dry_run, would change) in the fix layer."""

    rule: str
    location: str
    change: str
