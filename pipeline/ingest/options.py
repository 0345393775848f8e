"""What every reader is told about the file it reads."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ReadOptions:
    """Reader settings shared by every format."""

    allow_external: bool = False  # follow references that leave the input file's folder
    allow_missing: bool = False  # a missing texture or layer: a warning, its path kept
