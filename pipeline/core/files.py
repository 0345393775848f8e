"""Reading input files with the one-line errors every reader gives."""

from __future__ import annotations

from pathlib import Path

from suture.pipeline.core.errors import InputError

MESH_FORMATS = (".gltf", ".glb", ".obj", ".ply", ".stl", ".off", ".usda", ".usdc", ".usd", ".usdz")
USD_FORMATS = (".usda", ".usdc", ".usd", ".usdz")


def read_input(path: Path) -> bytes:
    """The file's bytes; InputError when it cannot be read or is empty."""
    try:
        raw = Path(path).read_bytes()
    except OSError as e:
        raise InputError(f"cannot read file ({e.strerror})", path) from None
    if not raw:
        raise InputError("file is empty", path)
    return raw
