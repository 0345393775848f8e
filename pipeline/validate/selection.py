"""Which rules run and how severe their findings are, from the profile and the options.

The profile's rules (the defaults, plus what it extends them with) are replaced by ``select`` when
given, extended by ``extend_select`` and narrowed by ``ignore``; the most specific selector wins, an
ignore a tie. A selector below a rule (a code, ``gltf/khronos/UNUSED_OBJECT``) filters findings.
Severities: the most specific of the options' ``severity`` over the profile's, else the issue's own,
else the rule's; the strict profile makes warnings errors.
"""

from __future__ import annotations

from suture.pipeline.validate import rules as _rules  # noqa: F401 - registers every rule
from suture.pipeline.validate.findings import Finding, Issue
from suture.pipeline.validate.options import ValidateOptions
from suture.pipeline.validate.profiles import PROFILES
from suture.pipeline.validate.registry import RULES, Rule, enabled, most_specific, ordered


class Selection:
    def __init__(self, options: ValidateOptions) -> None:
        profile = PROFILES[options.profile]
        base = [r.id for r in RULES.values() if r.default] + list(profile.extend_select)
        self.select = [
            *(base if options.select is None else options.select),
            *options.extend_select,
        ]
        self.ignore = list(options.ignore)
        self.severity = {**profile.severity, **dict(options.severity)}
        self.promote = profile.warnings_are_errors
        self._rules: list[Rule] | None = None
        self._keys: dict[str, tuple[bool, str | None]] = {}

    def rules(self) -> list[Rule]:
        """The selected rules, in registry order (a rule runs when a code below it is selected)."""
        if self._rules is None:
            self._rules = [
                r
                for r in ordered()
                if enabled(r.id, self.select, self.ignore)
                or any(s.startswith(r.id + "/") for s in self.select)
            ]
        return list(self._rules)

    def finding(self, rule: Rule, issue: Issue, fixable: bool) -> Finding | None:
        """The issue as a finding, or None when its key is ignored or its severity is off."""
        key = f"{rule.id}/{issue.code}" if issue.code else rule.id
        if key not in self._keys:  # (enabled, its severity from the options and the profile)
            self._keys[key] = (
                enabled(key, self.select, self.ignore),
                most_specific(key, self.severity),
            )
        on, chosen = self._keys[key]
        if not on:
            return None
        level = chosen or issue.severity or rule.severity
        if level == "off":
            return None
        if self.promote and level == "warning":
            level = "error"
        return Finding(rule.id, level, issue.message, issue.location, issue.code, fixable)
