"""STL and OFF: binary STL read here, ASCII STL through trimesh once its header checks out (no
processing: suture welds by exact position itself), OFF by ``ingest.off``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import open_input, read_input, regular_file
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset, Mesh
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.weld import weld
from suture.pipeline.ingest.off import read_off

STL_RECORD = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def _stl(path: Path, size: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a binary STL, None for an ASCII one; refuses anything else."""
    with open_input(path) as f:
        head = f.read(84)
    count = int(np.frombuffer(head[80:84], "<u4")[0]) if len(head) == 84 else -1
    if count >= 0 and size == 84 + STL_RECORD.itemsize * count:
        current().check_triangles(count, path)
        rec = np.frombuffer(read_input(path), STL_RECORD, count=count, offset=84)
        v = rec["vertices"].reshape(-1, 3).astype(np.float64)
        return v, np.arange(len(v), dtype=np.int64).reshape(-1, 3)
    if head.lstrip()[:5].lower() == b"solid" and b"\0" not in head:
        return None
    claim = f"its header claims {count} triangles ({84 + 50 * count} bytes), " if count >= 0 else ""
    raise InputError(
        f"not an STL file: {claim}the file has {size} bytes and is not ASCII STL", path
    )


def read_trimesh(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads STL or OFF geometry."""
    path = Path(path)
    size = regular_file(path)
    if size == 0:
        raise InputError("file is empty", path)
    if path.suffix.lower() != ".stl":
        return read_off(path, size)
    binary = _stl(path, size)
    if binary is not None:
        V, F = binary
    else:
        import trimesh  # deferred: 1.2 s of start-up, only for ASCII STL and OFF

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
    current().check_triangles(len(F), path)
    if not np.all(np.isfinite(V)):
        raise InputError("NaN/Inf vertex positions", path)
    if F.min() < 0 or F.max() >= len(V):
        raise InputError("face index out of range", path)
    first, inverse = weld(V)
    mesh = Mesh(name=path.stem, points=V[first], triangles=inverse[F].astype(np.int32))
    return Asset(name=path.stem, meshes=[mesh], source=path)
