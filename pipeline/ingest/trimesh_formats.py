"""STL and OFF through trimesh (no processing: suture welds by exact position itself)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.model import Asset, Mesh
from suture.pipeline.core.weld import weld
from suture.pipeline.ingest.options import ReadOptions


def read_trimesh(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads STL or OFF geometry."""
    import trimesh  # deferred: 1.2 s of start-up, only for STL and OFF

    path = Path(path)
    if not path.is_file():
        raise InputError("no such file", path)
    if path.stat().st_size == 0:
        raise InputError("file is empty", path)
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for malformed files
        raise InputError(
            f"cannot parse {path.suffix[1:].upper()}: {e}".splitlines()[0], path
        ) from None
    V = np.asarray(loaded.vertices, dtype=np.float64)
    F = np.asarray(loaded.faces, dtype=np.int64)
    if len(F) == 0:
        raise InputError("no triangles", path)
    if not np.all(np.isfinite(V)):
        raise InputError("NaN/Inf vertex positions", path)
    if F.min() < 0 or F.max() >= len(V):
        raise InputError("face index out of range", path)
    first, inverse = weld(V)
    mesh = Mesh(name=path.stem, points=V[first], triangles=inverse[F].astype(np.int32))
    return Asset(name=path.stem, meshes=[mesh], source=path)
