"""The inputs a folder holds: suture asset folders and mesh files, found recursively."""

from __future__ import annotations

import os
from pathlib import Path

from suture.pipeline.core.files import MESH_FORMATS

ROOT = "asset.usda"  # an asset folder's root layer


def is_asset_folder(path: Path) -> bool:
    return path.is_dir() and (path / ROOT).is_file()


def folder_inputs(folder: Path) -> list[Path]:
    """The asset folders (holding ``asset.usda``) and mesh files under ``folder``, sorted; hidden
    entries are skipped and an asset folder's own layers are not inputs of their own."""
    found = []
    for dirpath, dirnames, filenames in os.walk(folder):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        assets = [d for d in dirnames if (here / d / ROOT).is_file()]
        dirnames[:] = [d for d in dirnames if d not in assets]
        found += [here / d for d in assets]
        found += [
            here / f
            for f in filenames
            if not f.startswith(".") and Path(f).suffix.lower() in MESH_FORMATS
        ]
    return sorted(found)
