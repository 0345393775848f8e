"""PLY reader (ascii and binary), including the old ``tristrips`` layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import read_input
from suture.pipeline.core.model import Asset, Indexed, Mesh
from suture.pipeline.core.weld import weld
from suture.pipeline.ingest.options import ReadOptions

TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


class _Element:
    def __init__(self, name: str, count: int) -> None:
        self.name, self.count = name, count
        self.props: list[tuple[str, str, str | None]] = []  # (name, type, list count type)


def _header(raw: bytes, path: Path) -> tuple[str, list[_Element], int]:
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise InputError("not a PLY file (no 'ply' magic or no end_header)", path)
    nl = raw.find(b"\n", end)
    body = nl + 1 if nl >= 0 else len(raw)
    fmt, elements = "", []
    for line in raw[:end].decode("ascii", "replace").splitlines()[1:]:
        w = line.split()
        if not w or w[0] in ("comment", "obj_info"):
            continue
        try:
            if w[0] == "format":
                fmt = w[1]
            elif w[0] == "element":
                elements.append(_Element(w[1], int(w[2])))
            elif w[0] == "property" and w[1] == "list":
                elements[-1].props.append((w[4], TYPES[w[3]], TYPES[w[2]]))
            elif w[0] == "property":
                elements[-1].props.append((w[2], TYPES[w[1]], None))
        except (IndexError, KeyError, ValueError):
            raise InputError(f"malformed PLY header line '{line}'", path) from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"unknown PLY format '{fmt}'", path)
    return fmt, elements, body


def _read_binary(el: _Element, raw: bytes, pos: int, order: str, path: Path) -> tuple[dict, int]:
    if all(p[2] is None for p in el.props):
        dt = np.dtype([(p[0], order + p[1]) for p in el.props])
        need = dt.itemsize * el.count
        if pos + need > len(raw):
            raise InputError(f"truncated PLY: element '{el.name}' needs {need} bytes", path)
        arr = np.frombuffer(raw, dtype=dt, count=el.count, offset=pos)
        return {p[0]: arr[p[0]] for p in el.props}, pos + need
    # Elements with lists: try the fixed-length fast path, else walk the rows.
    if len(el.props) == 1 and el.count > 0:
        name, vt, ct = el.props[0]
        csize = np.dtype(ct).itemsize
        if pos + csize > len(raw):
            raise InputError(f"truncated PLY: element '{el.name}'", path)
        n0 = int(np.frombuffer(raw, dtype=order + ct, count=1, offset=pos)[0])
        dt = np.dtype([("n", order + ct), ("v", order + vt, (n0,))])
        if pos + dt.itemsize * el.count <= len(raw):
            arr = np.frombuffer(raw, dtype=dt, count=el.count, offset=pos)
            if np.all(arr["n"] == n0):
                return {name: [row for row in arr["v"]]}, pos + dt.itemsize * el.count
    out: dict[str, list] = {p[0]: [] for p in el.props}
    for _ in range(el.count):
        for name, vt, ct in el.props:
            if ct is None:
                size = np.dtype(vt).itemsize
                if pos + size > len(raw):
                    raise InputError(f"truncated PLY: element '{el.name}'", path)
                out[name].append(np.frombuffer(raw, dtype=order + vt, count=1, offset=pos)[0])
                pos += size
            else:
                cs = np.dtype(ct).itemsize
                if pos + cs > len(raw):
                    raise InputError(f"truncated PLY: element '{el.name}'", path)
                n = int(np.frombuffer(raw, dtype=order + ct, count=1, offset=pos)[0])
                pos += cs
                size = np.dtype(vt).itemsize * n
                if n < 0 or pos + size > len(raw):
                    raise InputError(
                        f"truncated PLY: element '{el.name}' list runs past the end", path
                    )
                out[name].append(np.frombuffer(raw, dtype=order + vt, count=n, offset=pos))
                pos += size
    return out, pos


def _read_ascii(el: _Element, tokens: list[bytes], pos: int, path: Path) -> tuple[dict, int]:
    out: dict[str, list] = {p[0]: [] for p in el.props}
    try:
        for _ in range(el.count):
            for name, _, ct in el.props:
                if ct is None:
                    out[name].append(float(tokens[pos]))
                    pos += 1
                else:
                    n = int(tokens[pos])
                    out[name].append(np.array([float(t) for t in tokens[pos + 1 : pos + 1 + n]]))
                    if len(out[name][-1]) != n:
                        raise IndexError
                    pos += 1 + n
    except (IndexError, ValueError):
        raise InputError(f"truncated or malformed PLY data in element '{el.name}'", path) from None
    return out, pos


def _strips(strips: list[np.ndarray]) -> np.ndarray:
    """Triangles of triangle strips separated by -1, with alternating winding."""
    tris = []
    for strip in strips:
        s = np.asarray(strip, dtype=np.int64)
        cuts = np.nonzero(s < 0)[0]
        for run in np.split(s, cuts):
            run = run[run >= 0]
            if len(run) < 3:
                continue
            i = np.arange(len(run) - 2)
            odd = (i % 2).astype(bool)
            a = np.where(odd, run[i + 1], run[i])
            b = np.where(odd, run[i], run[i + 1])
            tris.append(np.stack([a, b, run[i + 2]], axis=1))
    return np.concatenate(tris) if tris else np.zeros((0, 3), dtype=np.int64)


def _fan(faces: list[np.ndarray]) -> np.ndarray:
    out = []
    for f in faces:
        f = np.asarray(f, dtype=np.int64)
        for k in range(1, len(f) - 1):
            out.append((f[0], f[k], f[k + 1]))
    return np.array(out, dtype=np.int64).reshape(-1, 3)


def read_ply(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads a PLY file: vertex positions (and u/v or s/t, colors, normals), faces or tristrips."""
    path = Path(path)
    raw = read_input(path)
    fmt, elements, pos = _header(raw, path)
    data: dict[str, dict] = {}
    tokens = raw[pos:].split() if fmt == "ascii" else []
    tpos = 0
    order = "<" if fmt == "binary_little_endian" else ">"
    for el in elements:
        if fmt == "ascii":
            data[el.name], tpos = _read_ascii(el, tokens, tpos, path)
        else:
            data[el.name], pos = _read_binary(el, raw, pos, order, path)
    vert = data.get("vertex")
    if not vert or not all(k in vert for k in "xyz"):
        raise InputError("no vertex element with x, y, z", path)
    P = np.stack([np.asarray(vert[k], dtype=np.float64) for k in "xyz"], axis=1)
    if not np.all(np.isfinite(P)):
        raise InputError("NaN/Inf vertex positions", path)
    if "face" in data:
        key = next((k for k in ("vertex_indices", "vertex_index") if k in data["face"]), None)
        if key is None:
            raise InputError("face element has no vertex_indices list", path)
        tri = _fan(data["face"][key])
    elif "tristrips" in data:
        tri = _strips(data["tristrips"].get("vertex_indices", []))
    else:
        raise InputError("no face or tristrips element", path)
    if tri.shape[0] == 0:
        raise InputError("no triangles", path)
    if tri.min() < 0 or tri.max() >= len(P):
        raise InputError(
            f"face index {int(tri.max() if tri.max() >= len(P) else tri.min())} out of range ({len(P)} vertices)",
            path,
        )
    first, inverse = weld(P)
    corners = tri.reshape(-1).astype(np.int32)
    mesh = Mesh(name=path.stem, points=P[first], triangles=inverse[tri].astype(np.int32))
    uvk = next(
        (
            k
            for k in (("u", "v"), ("s", "t"), ("texture_u", "texture_v"))
            if all(c in vert for c in k)
        ),
        None,
    )
    if uvk:
        mesh.uv_sets["st"] = Indexed(
            np.stack([np.asarray(vert[c], dtype=np.float64) for c in uvk], axis=1), corners
        )
    if all(c in vert for c in ("nx", "ny", "nz")):
        mesh.normals = Indexed(
            np.stack([np.asarray(vert[c], dtype=np.float32) for c in ("nx", "ny", "nz")], axis=1),
            corners,
        )
    if all(c in vert for c in ("red", "green", "blue")):
        rgb = [np.asarray(vert[c], dtype=np.float32) for c in ("red", "green", "blue")]
        a = np.asarray(vert["alpha"], dtype=np.float32) if "alpha" in vert else None
        scale = 255.0 if max(float(x.max()) for x in rgb) > 1.0 else 1.0
        cols = np.stack(rgb + [a if a is not None else np.full_like(rgb[0], scale)], axis=1) / scale
        mesh.colors = Indexed(cols.astype(np.float32), corners)
    return Asset(name=path.stem, meshes=[mesh], source=path)
