"""The ``[validate]`` table of ``suture.toml``, found from a folder upward (as ruff finds its
configuration)::

    [validate]
    profile = "web"
    select = ["usd", "gltf", "geometry"]      # replaces the profile's rules
    extend-select = ["suture/continuity-map-present"]
    ignore = ["geometry/non-manifold-edges", "gltf/khronos/UNUSED_OBJECT"]
    max-warnings = 0
    golden = "golden"                          # relative to this file

    [validate.severity]
    "texture/non-power-of-two" = "error"
    "geometry" = "warning"

    [validate.thresholds]
    flip-mean = 0.002
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from suture.pipeline.core.errors import InputError, OptionError
from suture.pipeline.validate.options import ValidateOptions

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

NAME = "suture.toml"
KEYS = {
    "profile": str, "select": list, "extend-select": list, "ignore": list, "severity": dict,
    "thresholds": dict, "max-warnings": int, "golden": str,
}  # fmt: skip


def find_config(start: Path) -> Path | None:
    """The nearest ``suture.toml`` in ``start`` or a folder above it."""
    start = Path(start).resolve()
    for folder in (start, *start.parents):
        if (folder / NAME).is_file():
            return folder / NAME
    return None


def read_config(path: Path) -> dict:
    """The ValidateOptions fields the file's ``[validate]`` table sets (checked: a bad value is a
    InputError naming the file: a bad configuration is bad input, exit 3)."""
    try:
        doc = tomllib.loads(Path(path).read_text())
    except OSError as e:
        raise InputError(f"cannot read configuration ({e.strerror})", path) from None
    except UnicodeDecodeError as e:
        raise InputError(f"not UTF-8 text ({e.reason} at byte {e.start})", path) from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"malformed TOML: {e}", path) from None
    table = doc.get("validate", {})
    if not isinstance(table, dict):
        raise InputError("[validate] must be a table", path)
    fields = {}
    for key, value in table.items():
        kind = KEYS.get(key)
        if kind is None:
            raise InputError(f"[validate] has no key '{key}' (keys: {', '.join(KEYS)})", path)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise InputError(f"[validate] {key} must be a {kind.__name__}", path)
        if kind is list and not all(isinstance(v, str) for v in value):
            raise InputError(f"[validate] {key} must list selectors (strings)", path)
        name = key.replace("-", "_")
        if kind is list:
            value = tuple(value)
        elif kind is dict:
            value = tuple(sorted(value.items()))
        elif key == "golden":
            value = (Path(path).parent / value).resolve()
        fields[name] = value
    try:
        ValidateOptions(**fields)
    except OptionError as e:
        raise InputError(f"[validate] {e.option.replace('_', '-')} {e.problem}", path) from None
    return fields


def options_from_config(
    start: Path | None = None, config: Path | None = None, **overrides
) -> ValidateOptions:
    """ValidateOptions from ``config`` (else the ``suture.toml`` found from ``start``, else the
    current folder, upward), with ``overrides`` on top."""
    path = config or find_config(start or Path.cwd())
    fields = read_config(path) if path is not None else {}
    return dataclasses.replace(ValidateOptions(**fields), **overrides)
