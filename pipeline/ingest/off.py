"""Geomview OFF (and its COFF, NOFF, STOFF, 4OFF variants): positions, normals, vertex colours and
texture coordinates, polygons triangulated (``core.polygons``); the counts the header declares are
checked against the file, so a truncated file is refused instead of read short."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import read_input
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset, Indexed, Mesh
from suture.pipeline.core.polygons import triangulate
from suture.pipeline.core.weld import weld

_KEYWORD = re.compile(rb"(ST)?(C)?(N)?(4)?(n)?OFF")
_COMMENT = re.compile(rb"#[^\n]*")
MAX_CORNERS = 1 << 16  # corners of one face, at most


def read_off(path: Path, size: int) -> Asset:
    """Reads an OFF file of ``size`` bytes."""
    text = _COMMENT.sub(b"", read_input(path, "OFF file"))
    if b"\0" in text:
        raise InputError("not an OFF file (binary data; binary OFF is not read)", path)
    lines = [ln for ln in text.split(b"\n") if ln.strip()]
    if not lines:
        raise InputError("not an OFF file (no OFF header with vertex and face counts)", path)
    head = lines[0].split()
    m = _KEYWORD.fullmatch(head[0]) if head else None
    if m is None:
        raise InputError("not an OFF file (no OFF header with vertex and face counts)", path)
    if m.group(5):
        raise InputError("nOFF (vertices of other than 3 or 4 dimensions) is not read", path)
    rest, at = head[1:], 1
    if not rest:  # the counts on the next line
        rest, at = (lines[1].split(), 2) if len(lines) > 1 else ([], 1)
    try:
        nv, nf = int(rest[0]), int(rest[1])
    except (IndexError, ValueError):
        raise InputError("OFF header has no vertex and face counts", path) from None
    if nv < 0 or nf < 0:
        raise InputError(f"OFF header claims {nv} vertices and {nf} faces", path)
    current().check_triangles(nf, path)
    if 6 * nv + 8 * nf > size:
        raise InputError(
            f"OFF header claims {nv} vertices and {nf} faces, more than {size} bytes hold", path
        )
    vlines, flines = lines[at : at + nv], lines[at + nv : at + nv + nf]
    if len(vlines) < nv or len(flines) < nf:
        raise InputError(
            f"truncated OFF: its header claims {nv} vertices and {nf} faces, the file holds "
            f"{len(vlines)} and {len(flines)}",
            path,
        )
    asset = Asset(name=path.stem, source=path)
    if len(lines) > at + nv + nf:
        asset.warnings.append(
            f"{len(lines) - at - nv - nf} lines after the {nf} faces the header claims: not read"
        )
    dims = 4 if m.group(4) else 3
    V, normals, colours, uvs = _vertices(vlines, dims, bool(m.group(3)), bool(m.group(2)),
                                         bool(m.group(1)), path)  # fmt: skip
    corners, counts = _faces(flines, nv, path)
    if not np.all(np.isfinite(V)):
        raise InputError("NaN/Inf vertex positions", path)
    tri_corners, _ = triangulate(V, corners, counts)
    tri = corners[tri_corners]
    if len(tri) == 0:
        raise InputError("no triangles", path)
    current().check_triangles(len(tri), path)
    first, inverse = weld(V)
    mesh = Mesh(name=path.stem, points=V[first], triangles=inverse[tri].astype(np.int32))
    flat = tri.reshape(-1).astype(np.int32)
    if normals is not None:
        mesh.normals = Indexed(normals.astype(np.float32), flat)
    if colours is not None:
        mesh.colors = Indexed(colours, flat)
    if uvs is not None:
        mesh.uv_sets["st"] = Indexed(uvs, flat)
    asset.meshes.append(mesh)
    return asset


def _numbers(lines: list[bytes], what: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(the numbers of the lines laid end to end, each line's count)."""
    counts = np.fromiter((len(ln.split()) for ln in lines), np.int64, len(lines))
    try:
        vals = np.fromstring(b" ".join(lines), dtype=np.float64, sep=" ")
    except ValueError:
        vals = np.zeros(0)
    if len(vals) != int(counts.sum()):
        raise InputError(f"malformed OFF {what} line (not a number)", path)
    return vals, counts


def _vertices(lines, dims: int, has_n: bool, has_c: bool, has_st: bool, path: Path):
    """(positions, normals, RGBA colours, UVs) of the vertex lines (None where the file has none)."""
    vals, counts = _numbers(lines, "vertex", path)
    base = dims + 3 * has_n + 2 * has_st
    if len(counts) and counts.min() < base:
        raise InputError(f"an OFF vertex line has {int(counts.min())} numbers, needs {base}", path)
    width = int(counts[0]) if len(counts) else base
    if len(counts) and not (counts == width).all():
        raise InputError("OFF vertex lines of different lengths", path)
    rows = vals.reshape(len(lines), width) if len(lines) else np.zeros((0, width))
    V = rows[:, :3].copy()
    if dims == 4:  # homogeneous coordinates
        w = rows[:, 3:4]
        if (w == 0).any():
            raise InputError("a 4OFF vertex with w = 0", path)
        V /= w
    c = dims
    normals = rows[:, c : c + 3] if has_n else None
    c += 3 * has_n
    colours = None
    ncol = width - base
    if has_c and ncol in (3, 4):
        rgba = np.ones((len(rows), 4), np.float32)
        rgba[:, :ncol] = rows[:, c : c + ncol]
        if rgba.max() > 1.0:  # 0..255 integers
            rgba[:, :ncol] /= 255.0
        colours = np.clip(rgba, 0.0, 1.0)
    c += ncol if has_c else 0
    uvs = rows[:, c : c + 2].copy() if has_st else None
    return V, normals, colours, uvs


def _faces(lines, nv: int, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(the faces' vertex ids laid end to end, each face's corner count); colours after the ids
    are skipped."""
    vals, counts = _numbers(lines, "face", path)
    line_start = np.cumsum(counts) - counts
    n = vals[line_start] if len(lines) else np.zeros(0)
    if len(n) and (n.min() < 3 or n.max() > MAX_CORNERS or (n != np.round(n)).any()):
        raise InputError("an OFF face with fewer than 3 corners (or not a count)", path)
    n = n.astype(np.int64)
    if len(n) and (counts < n + 1).any():
        raise InputError("an OFF face line has fewer vertex ids than its count", path)
    ids = vals[
        np.repeat(line_start + 1, n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))
    ]
    if len(ids) and (ids != np.round(ids)).any():
        raise InputError("an OFF face vertex id is not an integer", path)
    ids = ids.astype(np.int64)
    if len(ids) and (ids.min() < 0 or ids.max() >= nv):
        raise InputError(f"OFF face vertex id out of range ({nv} vertices)", path)
    return ids, n
