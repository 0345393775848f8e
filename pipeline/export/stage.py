"""The export stage: any input (asset folder or mesh file) written as glTF/GLB, OBJ or one USD layer."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from suture.pipeline import ingest
from suture.pipeline.core.results import Result
from suture.pipeline.export import WriteOptions, check_format, save


@dataclass(frozen=True)
class ExportOptions:
    read: ingest.ReadOptions = ingest.ReadOptions()
    write: WriteOptions = WriteOptions()


@dataclass(frozen=True)
class ExportResult(Result):
    files: tuple[Path, ...]  # every file or folder written (the output first)
    warnings: tuple[str, ...]  # what reading the input reported


def export_file(source: Path, out: Path, options: ExportOptions = ExportOptions()) -> ExportResult:
    """Reads ``source`` and writes it to ``out``, in the format its extension names."""
    check_format(out)
    asset = ingest.load(source, options.read)
    return ExportResult(
        files=tuple(save(asset, out, options.write)), warnings=tuple(asset.warnings)
    )
