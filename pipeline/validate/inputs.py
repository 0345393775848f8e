"""What ``validate`` is given, expanded: paths, folders (recursive) and glob patterns.

A folder holding ``asset.usda`` is one suture asset; any other folder is searched for asset folders
and mesh files (``ingest.MESH_FORMATS``), hidden entries skipped, in sorted order; a pattern keeps
the mesh files and asset folders it matches and searches the other folders. A pattern that matches
nothing, or a path that does not exist, stays in the list: validating it reports it as unreadable.
"""

from __future__ import annotations

import glob
from pathlib import Path

from suture.pipeline import ingest
from suture.pipeline.core.walk import ROOT, folder_inputs

GLOB_CHARS = set("*?[")


def kind_of(path: Path) -> str | None:
    """usd, gltf or mesh for what suture validates, else None."""
    if path.is_dir():
        return "usd" if (path / ROOT).is_file() else None
    ext = path.suffix.lower()
    if ext in ingest.USD_FORMATS:
        return "usd"
    if ext in (".gltf", ".glb"):
        return "gltf"
    return "mesh" if ext in ingest.MESH_FORMATS else None


def expand(inputs: list[str | Path]) -> list[Path]:
    """Every input to validate, in the order given (folders' contents sorted), each once."""
    out: list[Path] = []
    for item in inputs:
        p = Path(item)
        if not p.exists() and GLOB_CHARS & set(str(item)):
            matches = sorted(Path(m) for m in glob.glob(str(item), recursive=True))
            paths = [
                q
                for m in matches
                for q in ([m] if kind_of(m) else folder_inputs(m) if m.is_dir() else [])
            ]
            out += paths or [p]
        elif p.is_dir() and not (p / ROOT).is_file():
            out += folder_inputs(p)
        else:
            out.append(p)
    seen: set[Path] = set()
    unique = []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique
