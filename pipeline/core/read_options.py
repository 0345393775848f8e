"""What every reader is told about the file it reads (the ingest readers, the USD readers of core)."""

from __future__ import annotations

from dataclasses import dataclass

from suture.pipeline.core.errors import OptionError


@dataclass(frozen=True)
class ReadOptions:
    """Reader settings shared by every format."""

    allow_external: bool = False  # follow references that leave the input file's folder
    allow_missing: bool = False  # a missing texture or layer: a warning, its path kept
    fps: float = 30.0  # USD timeCodesPerSecond of an animated glTF; CUBICSPLINE keys sampled at it
    include_purposes: tuple[str, ...] = ()  # USD purposes read besides default/render: proxy, guide
    allow_empty: bool = False  # a glTF without meshes reads as an asset with none (validate)

    def __post_init__(self) -> None:
        if not (isinstance(self.fps, int | float) and 0 < self.fps <= 1000):
            raise OptionError("ReadOptions", "fps", f"must be in (0, 1000], not {self.fps!r}")
        bad = [p for p in self.include_purposes if p not in ("proxy", "guide")]
        if bad:
            raise OptionError(
                "ReadOptions", "include_purposes", f"must be proxy or guide, not {bad[0]!r}"
            )
