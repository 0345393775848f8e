"""Validation (``suture validate``): a registry of rules in six categories (usd, gltf, geometry,
texture, suture, render; ``rules/``, one module each), profiles and ruff-style selection, fixes into
a fix layer, and JUnit, JSON and HTML reports; ``stage`` runs it on any number of inputs."""

from suture.pipeline.validate import rules
from suture.pipeline.validate.config import find_config, options_from_config, read_config
from suture.pipeline.validate.findings import Change, Finding, Issue
from suture.pipeline.validate.html import html_report, write_html
from suture.pipeline.validate.options import THRESHOLDS, ValidateOptions
from suture.pipeline.validate.profiles import PROFILES
from suture.pipeline.validate.registry import CATEGORIES, RULES, Rule, ordered
from suture.pipeline.validate.results import AssetReport, ValidateResult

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
