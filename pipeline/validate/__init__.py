"""Validation (``suture validate``): a registry of rules in six categories (usd, gltf, geometry,
texture, suture, render; ``rules/``, one module each), profiles and ruff-style selection, fixes into
a fix layer, and JUnit, JSON and HTML reports; ``stage`` runs it on any number of inputs.

The names below are imported on first use (PEP 562), every rule registered first: importing one
module of the package (``khronos``, to start the validator's node process) costs nothing else, so
the command starts node before its own imports (pxr's schema modules, numpy, the stages: a quarter
of a second) and node's start-up overlaps them."""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from suture.pipeline.validate import rules
    from suture.pipeline.validate.config import find_config, options_from_config, read_config
    from suture.pipeline.validate.findings import Change, Finding, Issue
    from suture.pipeline.validate.html import html_report, write_html
    from suture.pipeline.validate.options import THRESHOLDS, ValidateOptions
    from suture.pipeline.validate.profiles import PROFILES
    from suture.pipeline.validate.registry import CATEGORIES, RULES, Rule, ordered
    from suture.pipeline.validate.results import AssetReport, ValidateResult

_FROM = {
    "find_config": "config", "options_from_config": "config", "read_config": "config",
    "Change": "findings", "Finding": "findings", "Issue": "findings",
    "html_report": "html", "write_html": "html",
    "THRESHOLDS": "options", "ValidateOptions": "options",
    "PROFILES": "profiles",
    "CATEGORIES": "registry", "RULES": "registry", "Rule": "registry", "ordered": "registry",
    "AssetReport": "results", "ValidateResult": "results",
}  # fmt: skip


def __getattr__(name: str):
    if name == "rules":
        return import_module(f"{__name__}.rules")
    module = _FROM.get(name)
    if module is None:  # a submodule not imported yet: the import system imports it
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import_module(f"{__name__}.rules")  # registers every rule
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


__all__ = [
    "CATEGORIES",
    "PROFILES",
    "RULES",
    "THRESHOLDS",
    "AssetReport",
    "Change",
    "Finding",
    "Issue",
    "Rule",
    "ValidateOptions",
    "ValidateResult",
    "find_config",
    "html_report",
    "options_from_config",
    "ordered",
    "read_config",
    "rules",
    "write_html",
]
