"""Typed stage results: frozen dataclasses whose ``report()`` is the JSON a command prints.

Fields marked ``field(metadata=INTERNAL)`` (arrays, scenes) travel with the result for Python callers
and stay out of the report; ``OMIT_NONE`` fields appear only when set.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

INTERNAL = {"report": False}
OMIT_NONE = {"omit_none": True}  # a field left out of the report when it is None


def plain(value):
    """``value`` as JSON data: dataclasses as objects, paths as strings, numpy scalars as numbers."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if f.metadata.get("report", True)
            and not (f.metadata.get("omit_none") and getattr(value, f.name) is None)
        }
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    # numpy is not imported for this: a process that has not imported it (suture build's own, which
    # runs no stage) holds no numpy scalar
    np = sys.modules.get("numpy")
    if np is not None and isinstance(value, np.generic):
        return value.item()
    return value


class Result:
    """Mixin of the stage results."""

    def report(self) -> dict:
        """The result as the JSON report its command prints with ``--json``."""
        return plain(self)
