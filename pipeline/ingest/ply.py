"""PLY reader (ascii and binary), including the old ``tristrips`` layout.

The header is read and checked first (element counts against the file's size and the limits);
rows whose lists all have the first row's lengths are read in one numpy pass, others row by row.
Vertex colours are kept, and a ``comment TextureFile NAME`` gives the mesh a base-colour texture.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError, MissingFile
from suture.pipeline.core.files import normalize_ref, open_input, read_input, resolve_ref
from suture.pipeline.core.limits import current
from suture.pipeline.core.model import Asset, Indexed, Material, Mesh, Texture, TextureRef
from suture.pipeline.core.polygons import triangulate
from suture.pipeline.core.read_options import ReadOptions
from suture.pipeline.core.weld import weld

TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
MAX_HEADER = 1 << 20
MAX_CORNERS = 1 << 16  # corners of one polygon


class _Element:
    def __init__(self, name: str, count: int) -> None:
        self.name, self.count = name, count
        self.props: list[tuple[str, str, str | None]] = []  # (name, type, list count type)


class _Header:
    def __init__(self, fmt: str, elements: list[_Element], body: int, texture: str | None) -> None:
        self.fmt, self.elements, self.body, self.texture = fmt, elements, body, texture


def _header(path: Path) -> _Header:
    with open_input(path) as f:
        head = f.read(MAX_HEADER)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        what = "no end_header in the first 1 MiB" if head.startswith(b"ply") else "no 'ply' magic"
        raise InputError(f"not a PLY file ({what})", path)
    nl = head.find(b"\n", end)
    body = nl + 1 if nl >= 0 else len(head)
    fmt, elements, texture = "", [], None
    for line in head[:end].decode("ascii", "replace").splitlines()[1:]:
        w = line.split()
        if len(w) >= 3 and w[0] == "comment" and w[1].lower() == "texturefile":
            texture = line.split(None, 2)[2].strip()
            continue
        if not w or w[0] in ("comment", "obj_info"):
            continue
        try:
            if w[0] == "format":
                fmt = w[1]
            elif w[0] == "element":
                elements.append(_Element(w[1], int(w[2])))
                if elements[-1].count < 0:
                    raise ValueError
            elif w[0] == "property" and w[1] == "list":
                elements[-1].props.append((w[4], TYPES[w[3]], TYPES[w[2]]))
            elif w[0] == "property":
                elements[-1].props.append((w[2], TYPES[w[1]], None))
        except (IndexError, KeyError, ValueError):
            raise InputError(f"malformed PLY header line '{line}'", path) from None
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"unknown PLY format '{fmt}'", path)
    for el in elements:
        names = [n for n, _, ct in el.props for n in ((n, f"{n}#n") if ct else (n,))]
        twice = next((n for n in names if names.count(n) > 1), None)
        if twice is not None:
            raise InputError(f"element '{el.name}' has property '{twice}' twice", path)
    return _Header(fmt, elements, body, texture)


def _check_sizes(h: _Header, size: int, path: Path) -> None:
    """Element counts a file of ``size`` bytes cannot hold are refused before anything is read."""
    left = size - h.body
    for el in h.elements:
        if h.fmt == "ascii":
            row = 2 * len(el.props)  # a number and a separator per property at least
        else:
            row = sum(np.dtype(ct if ct else t).itemsize for _, t, ct in el.props)
        if el.count and el.count * row > left:
            raise InputError(
                f"element '{el.name}' claims {el.count} rows, more than the file's {left} bytes of data hold",
                path,
            )
        left -= el.count * row
        if el.name == "face":
            current().check_triangles(el.count, path)


def _fixed_dtype(el: _Element, counts: list[int], order: str) -> np.dtype:
    fields = []
    k = 0
    for name, vt, ct in el.props:
        if ct is None:
            fields.append((name, order + vt))
        else:
            fields.append((f"{name}#n", order + ct))
            fields.append((name, order + vt, (counts[k],)))
            k += 1
    return np.dtype(fields)


def _read_binary(
    el: _Element, raw: memoryview, pos: int, order: str, path: Path
) -> tuple[dict, int]:
    if el.count == 0:
        return {p[0]: np.zeros(0) if p[2] is None else [] for p in el.props}, pos
    # The first row's list lengths; when every row has them, one structured read.
    counts, p = [], pos
    for _, vt, ct in el.props:
        if ct is None:
            p += np.dtype(vt).itemsize
            continue
        cs = np.dtype(ct).itemsize
        if p + cs > len(raw):
            raise InputError(f"truncated PLY: element '{el.name}'", path)
        n = int(np.frombuffer(raw, dtype=order + ct, count=1, offset=p)[0])
        if not 0 <= n <= MAX_CORNERS:
            raise InputError(f"element '{el.name}' has a list of {n} entries", path)
        counts.append(n)
        p += cs + n * np.dtype(vt).itemsize
    dt = _fixed_dtype(el, counts, order)
    if pos + dt.itemsize * el.count <= len(raw):
        arr = np.frombuffer(raw, dtype=dt, count=el.count, offset=pos)
        if all(np.all(arr[f"{name}#n"] == n) for (name, _, ct), n in
               zip([q for q in el.props if q[2]], counts, strict=True)):  # fmt: skip
            return {q[0]: arr[q[0]] for q in el.props}, pos + dt.itemsize * el.count
    if not counts:
        raise InputError(
            f"truncated PLY: element '{el.name}' needs {dt.itemsize * el.count} bytes", path
        )
    out: dict[str, list] = {q[0]: [] for q in el.props}
    for _ in range(el.count):
        for name, vt, ct in el.props:
            if ct is None:
                size = np.dtype(vt).itemsize
                if pos + size > len(raw):
                    raise InputError(f"truncated PLY: element '{el.name}'", path)
                out[name].append(np.frombuffer(raw, dtype=order + vt, count=1, offset=pos)[0])
                pos += size
                continue
            cs = np.dtype(ct).itemsize
            if pos + cs > len(raw):
                raise InputError(f"truncated PLY: element '{el.name}'", path)
            n = int(np.frombuffer(raw, dtype=order + ct, count=1, offset=pos)[0])
            pos += cs
            size = np.dtype(vt).itemsize * max(n, 0)
            if not 0 <= n <= MAX_CORNERS or pos + size > len(raw):
                raise InputError(f"truncated PLY: element '{el.name}' list runs past the end", path)
            out[name].append(np.frombuffer(raw, dtype=order + vt, count=n, offset=pos))
            pos += size
    return out, pos


def _read_ascii(el: _Element, vals: np.ndarray, pos: int, path: Path) -> tuple[dict, int]:
    """Rows from the file's numbers; fixed-length rows at once, others one by one."""
    if el.count == 0:  # no rows: their lists' lengths are not in the file
        return {name: [] for name, _, _ in el.props}, pos
    width, counts, p = 0, [], pos
    try:
        for _, _, ct in el.props:
            if ct is None:
                width += 1
            else:
                n = int(vals[p + width])
                if n != vals[p + width] or not 0 <= n <= MAX_CORNERS:
                    raise InputError(
                        f"element '{el.name}' has a list of {vals[p + width]} entries", path
                    )
                counts.append(n)
                width += 1 + n
    except IndexError:
        raise InputError(f"truncated PLY data in element '{el.name}'", path) from None
    rows = vals[pos : pos + width * el.count]
    if el.count == 0 or (
        len(rows) == width * el.count and counts and _fixed(rows, el, counts, width)
    ):
        rows = rows.reshape(el.count, width)
        out, c, k = {}, 0, 0
        for name, _, ct in el.props:
            if ct is None:
                out[name] = rows[:, c]
                c += 1
            else:
                out[name] = rows[:, c + 1 : c + 1 + counts[k]]
                c += 1 + counts[k]
                k += 1
        return out, pos + width * el.count
    if not counts:
        if len(rows) != width * el.count:
            raise InputError(f"truncated PLY data in element '{el.name}'", path)
        rows = rows.reshape(el.count, width)
        return {name: rows[:, i] for i, (name, _, _) in enumerate(el.props)}, pos + width * el.count
    out = {q[0]: [] for q in el.props}
    try:
        for _ in range(el.count):
            for name, _, ct in el.props:
                if ct is None:
                    out[name].append(vals[pos])
                    pos += 1
                else:
                    n = int(vals[pos])
                    if not 0 <= n <= MAX_CORNERS or pos + 1 + n > len(vals):
                        raise IndexError
                    out[name].append(vals[pos + 1 : pos + 1 + n])
                    pos += 1 + n
    except IndexError:
        raise InputError(f"truncated or malformed PLY data in element '{el.name}'", path) from None
    return out, pos


def _fixed(rows: np.ndarray, el: _Element, counts: list[int], width: int) -> bool:
    """Whether every row has the first row's list lengths."""
    r = rows.reshape(el.count, width)
    c, k = 0, 0
    for _, _, ct in el.props:
        if ct is not None:
            if not np.all(r[:, c] == counts[k]):
                return False
            c += 1 + counts[k]
            k += 1
        else:
            c += 1
    return True


def _strips(strips) -> np.ndarray:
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


def _lists(rows) -> tuple[np.ndarray, np.ndarray]:
    """(the entries laid end to end, each row's count) of a list property: a (F, n) array or a
    list of arrays."""
    if isinstance(rows, np.ndarray) and rows.ndim == 2:
        return rows.reshape(-1), np.full(len(rows), rows.shape[1], np.int64)
    n = np.array([len(f) for f in rows], dtype=np.int64)
    return (np.concatenate([np.asarray(f) for f in rows]) if len(rows) else np.zeros(0)), n


def _polygons(faces, points: np.ndarray, path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, 3) vertex ids of the faces' triangles (concave polygons triangulated, not fanned),
    (T, 3) the ids of their corners among the faces' corners laid end to end, and each face's
    corner count."""
    flat, n = _lists(faces)
    flat = np.asarray(flat).astype(np.int64)
    if len(flat) and (flat.min() < 0 or flat.max() >= len(points)):
        bad = int(flat.max() if flat.max() >= len(points) else flat.min())
        raise InputError(f"face index {bad} out of range ({len(points)} vertices)", path)
    corner, _ = triangulate(points, flat, n)
    return flat[corner], corner, n


def _texture(ref: str, path: Path, options: ReadOptions, asset: Asset) -> None:
    try:
        p = resolve_ref(ref, path, "texture", options.allow_external, asset.warnings)
        tex = Texture(path=p, name=p.name)
    except MissingFile as e:
        if not options.allow_missing:
            raise
        written = normalize_ref(ref, "texture", path, None)
        asset.warnings.append(f"{e.problem}; the material keeps its path")
        tex = Texture(path=Path(written), name=Path(written).name, missing=True)
    asset.textures.append(tex)
    asset.materials.append(Material(name=f"{path.stem}_material", metallic_factor=0.0,
                                    base_color=TextureRef(texture=0)))  # fmt: skip


def read_ply(path: Path, options: ReadOptions = ReadOptions()) -> Asset:
    """Reads a PLY file: vertex positions (and u/v or s/t, colors, normals), faces or tristrips."""
    path = Path(path)
    h = _header(path)
    raw = memoryview(read_input(path))
    _check_sizes(h, len(raw), path)
    data: dict[str, dict] = {}
    pos = h.body
    if h.fmt == "ascii":
        try:
            vals = np.fromstring(bytes(raw[h.body :]), dtype=np.float64, sep=" ")
        except ValueError:
            raise InputError("malformed PLY data (not a number)", path) from None
        pos = 0
    order = "<" if h.fmt == "binary_little_endian" else ">"
    for el in h.elements:
        if h.fmt == "ascii":
            data[el.name], pos = _read_ascii(el, vals, pos, path)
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
        tri, face_corner, corners_per_face = _polygons(data["face"][key], P, path)
    elif "tristrips" in data:
        tri = _strips(data["tristrips"].get("vertex_indices", []))
        face_corner = None
    else:
        raise InputError("no face or tristrips element", path)
    current().check_triangles(tri.shape[0], path)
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
    asset = Asset(name=path.stem, meshes=[mesh], source=path)
    uvk = next(
        (
            k
            for k in (
                ("u", "v"),
                ("s", "t"),
                ("texture_u", "texture_v"),
                ("texture_s", "texture_t"),
            )
            if all(c in vert for c in k)
        ),
        None,
    )
    if uvk:
        mesh.uv_sets["st"] = Indexed(
            np.stack([np.asarray(vert[c], dtype=np.float64) for c in uvk], axis=1), corners
        )
    elif face_corner is not None and "texcoord" in data["face"]:  # MeshLab: u, v per face corner
        uv, n = _lists(data["face"]["texcoord"])
        if len(n) != len(corners_per_face) or not np.array_equal(n, 2 * corners_per_face):
            raise InputError("face texcoord lists do not hold 2 numbers per face corner", path)
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        mesh.uv_sets["st"] = Indexed(uv, face_corner.reshape(-1).astype(np.int32))
    if all(c in vert for c in ("nx", "ny", "nz")):
        mesh.normals = Indexed(
            np.stack([np.asarray(vert[c], dtype=np.float32) for c in ("nx", "ny", "nz")], axis=1),
            corners,
        )
    names = next((n for n in (("red", "green", "blue"), ("diffuse_red", "diffuse_green", "diffuse_blue"))
                  if all(c in vert for c in n)), None)  # fmt: skip
    if names:
        # integer channels are 0..255 (or 0..65535); float ones 0..1
        kind = {n: t for n, t, _ in next(e for e in h.elements if e.name == "vertex").props}
        cols = []
        for c in (*names, "alpha"):
            if c not in vert:
                cols.append(np.ones(len(P), np.float32))
                continue
            t = np.dtype(kind[c])
            scale = float(np.iinfo(t).max) if t.kind in "iu" else 1.0
            cols.append(np.asarray(vert[c], dtype=np.float32) / np.float32(scale))
        mesh.colors = Indexed(np.stack(cols, axis=1), corners)
    if h.texture:
        _texture(h.texture, path, options, asset)
        mesh.material = 0
    return asset
