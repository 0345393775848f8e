"""The continuity map's sidecar files (``suture seams build``), beside the artist's untouched texture.

For a base name B (texture stem, mesh name, mip level) in ``ASSET_DIR/textures/``:

* ``B.travelers.exr`` (W x H): ``seam`` = 2 * pair + side + 1 of the seam instance whose security
  border holds the texel (0: none); ``chart`` = chart id + 1 of the texel centre (0: outside).
* ``B.cells.exr`` ((W + 1) x (H + 1), the squares between texel centres): ``cell`` = 16 * count +
  quadrants: the length of the cell's list in ``B.entries.exr`` (lists follow each other in row-major
  cell order) and 4 bits telling which quarters of the cell a listed triangle reaches (Fig. 31).
* ``B.entries.exr`` (1024 wide, row-major): the lists; an entry is 2 * triangle + side, or, stored as
  a negative int32, -(2 * pair + side) - 1 for a seam instance near the cell.
* ``B.vertices.exr`` (1024 wide): each seam pair's triangulation vertices in turn (the table gives
  how many per pair), ``texel`` = texel index j * W + i, bit 31 set for a twin texel (placed by
  T(s' -> s)).
* ``B.triangles.exr`` (1024 wide, one pixel per triangle, grouped by pair in pair order): ``v0``,
  ``v1``, ``v2`` = the vertices' positions in their pair's run of ``B.vertices.exr``.
* ``B.table.json``: the index (format, version, resolution, mesh, UV set, border, counts, file names,
  and the hashes of the texture and UV set the map was built from, ``sources``), the seam pairs (both UV instances of every seam edge, from which Eq. 7's matrices follow) and the
  non-shared triangulation (weighted-vertex triangles at seam vertices; entries 2 * (T + m) name its
  triangle m, T being the shared triangles' count) as base64 little-endian arrays; described by
  ``schemas/continuity_map.schema.json``.

Integer channels are UINT EXR channels; every EXR carries the same metadata as string attributes.
All files are zip-compressed and byte-identical for the same inputs.
"""

from __future__ import annotations

import base64
import functools
import hashlib
import json
import os
import zlib
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Usd
from suture.pipeline.core.errors import InputError, OutsidePath, StaleSidecar
from suture.pipeline.core.files import input_folder, read_input, resolve_ref
from suture.pipeline.core.images import write_rows
from suture.pipeline.core.model import Mesh, Texture
from suture.pipeline.core.schemas import load_json_schema
from suture.pipeline.core.staging import mkstemp_beside, publish
from suture.pipeline.seams.nonshared import NonShared
from suture.pipeline.seams.pairs import SeamPairs
from suture.pipeline.seams.table import SewingTable
from suture.pipeline.seams.travelers import TravelersMap

FORMAT = "suture-continuity-map"
VERSION = 3
ROW = 1024  # width of the list images
ZLIB_LEVEL = 6  # of the table's arrays


def _write_exr(path: Path, channels: dict[str, np.ndarray], meta: dict) -> None:
    names = list(channels)
    one = channels[names[0]]
    if len(names) == 1 and one.dtype == np.uint32:
        data = one[..., None]  # a view: no full-texture copy
    else:  # filled channel by channel (stacking, then casting, made two full-size temporaries)
        data = np.empty((*one.shape, len(names)), np.uint32)
        for k, n in enumerate(names):
            data[..., k] = channels[n]
    _write_pixels(path, names, data, meta)


def _write_pixels(path: Path, names: list[str], data: np.ndarray, meta: dict) -> None:
    """(H, W, C) uint32 pixels as the EXR channels ``names``."""
    _write_strips(path, names, data.shape[:2], lambda y0, y1: data[y0:y1], meta)


def _write_strips(
    path: Path,
    names: list[str],
    shape: tuple[int, int],
    strip: Callable[[int, int], np.ndarray],
    meta: dict,
) -> None:
    """An (H, W) = ``shape`` image of uint32 EXR channels ``names``, zip-compressed, whose rows y0 ..
    y1 ``strip(y0, y1)`` gives as (y1 - y0, W, C) uint32, a strip at a time
    (``core.images.write_rows``), without a texture-sized pixel array (the travelers' two channels
    were the sidecar phase's peak, 134 MB at 4096²)."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when a map is written

    h, w = shape
    spec = oiio.ImageSpec(w, h, len(names), oiio.UINT32)
    spec.channelnames = tuple(names)
    spec.attribute("compression", "zip")
    spec.attribute("DateTime", "")  # OIIO stamps the wall clock otherwise
    for k, v in sorted({f"suture:{k}": str(v) for k, v in meta.items()}.items()):
        spec.attribute(k, v)
    write_rows(
        path,
        spec,
        lambda y0, y1: np.ascontiguousarray(strip(y0, y1), np.uint32).reshape(
            y1 - y0, w, len(names)
        ),
    )


def _read_exr(path: Path, names: list[str]) -> np.ndarray:
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when a map is read

    # read straight into the array (an ImageBuf decodes into its own buffer, then copies it out)
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"cannot read sidecar: {_first_line(oiio.geterror())}", path)
    try:
        spec = inp.spec()
        have = list(spec.channelnames)  # EXR keeps channels sorted by name
        if sorted(have) != sorted(names) or spec.format != oiio.UINT32 or spec.deep:
            raise InputError(
                f"sidecar channels are {have} ({spec.format}), expected UINT {names}", path
            )
        px = inp.read_image(0, 0, 0, spec.nchannels, oiio.UINT32)
        if px is None or inp.has_error:
            raise InputError(f"cannot decode sidecar: {_first_line(inp.geterror())}", path)
    finally:
        inp.close()
    px = np.asarray(px, dtype=np.uint32).reshape(spec.height, spec.width, len(have))
    order = [have.index(n) for n in names]
    if order == sorted(order):  # a view where the order is the file's or its reverse: no copy
        return px
    return px[..., ::-1] if order == sorted(order, reverse=True) else px[..., order]


def _first_line(message: str) -> str:
    return (message.strip().splitlines() or ["unknown error"])[0]


# the pair arrays of the table: name -> (dtype, columns; 0 for a flat array)
PAIR_ARRAYS = {
    "a0": ("<f8", 2), "b0": ("<f8", 2), "a1": ("<f8", 2), "b1": ("<f8", 2),
    "f0": ("<i4", 0), "f1": ("<i4", 0), "vertices": ("<i4", 2), "mirrored": ("|u1", 0),
    "charts": ("<i4", 2), "vertex_count": ("<i4", 0), "triangle_count": ("<i4", 0),
}  # fmt: skip


# the non-shared triangulation's arrays: name -> (dtype, columns, rows). A vertex that is a texel
# centre (one row of weight 1, no frame) is implicit: only the other vertices store their position,
# and only their rows a weight and a frame.
NONSHARED_ARRAYS = {
    "explicit": ("|u1", 0, "vertices"), "xy": ("<f8", 2, "explicit"),
    "lengths": ("<u2", 0, "vertices"), "texel": ("<u4", 0, "rows"),
    "weight": ("<f8", 0, "explicit_rows"), "frame": ("<i4", 0, "explicit_rows"),
    "tri": ("<i4", 3, "triangles"), "chart": ("<i4", 0, "triangles"),
}  # fmt: skip


def _nonshared_arrays(ns: NonShared, width: int) -> dict[str, np.ndarray]:
    """The stored arrays of a non-shared triangulation (implicit texel-centre vertices left out)."""
    first = ns.start[:-1].astype(np.int64)
    lengths = np.diff(ns.start)
    implicit = np.zeros(len(ns.xy), bool)
    if len(first):
        t = ns.texel[np.minimum(first, max(len(ns.texel) - 1, 0))]
        centre = np.stack([t % width + 0.5, t // width + 0.5], 1)
        implicit = (lengths == 1) & (ns.weight[first] == 1.0) & (ns.frame[first] == -1)
        implicit &= (ns.xy == centre).all(axis=1)
    rows = np.repeat(~implicit, lengths)
    tri = ns.tri.astype(np.int64)
    delta = np.zeros_like(
        tri
    )  # first corners as steps from the previous triangle's, the others from it
    if len(tri):
        delta[:, 0] = np.diff(tri[:, 0], prepend=0)
        delta[:, 1:] = tri[:, 1:] - tri[:, :1]
    return {"explicit": (~implicit).astype(np.uint8), "xy": ns.xy[~implicit], "lengths": lengths,
            "texel": ns.texel, "weight": ns.weight[rows], "frame": ns.frame[rows], "tri": delta,
            "chart": ns.chart}  # fmt: skip


def _pack(values: np.ndarray, dtype: str) -> str:
    """An array as base64 of its zlib-compressed little-endian bytes. Level 6 (zlib's default): on
    the 4,740-chart 4096² atlas level 9 took 5.1 s of CPU for 5.92 MB, level 6 0.53 s for 6.04 MB."""
    raw = np.ascontiguousarray(values, np.dtype(dtype)).tobytes()
    return base64.b64encode(zlib.compress(raw, ZLIB_LEVEL)).decode("ascii")


def _unpack(text: str, dtype: str, count: int, columns: int) -> np.ndarray | None:
    """``_pack``'s array, or None when it does not decode to ``count`` rows."""
    try:
        raw = zlib.decompress(base64.b64decode(text, validate=True))
    except (ValueError, zlib.error):
        return None
    dt = np.dtype(dtype)
    width = max(columns, 1)
    if len(raw) != count * width * dt.itemsize:
        return None
    a = np.frombuffer(raw, dt).astype(dt.newbyteorder("="))
    return a.reshape(count, columns) if columns else a


def _local_vertices(table: SewingTable) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertex texels grouped by pair, vertices per pair, triangle corners as positions in their
    pair's run) of the table's triangles, which are grouped by pair in pair order."""
    pair = table.tri_pair.astype(np.int64)
    if len(pair) and (np.diff(pair) < 0).any():
        raise ValueError("sewing triangles must be grouped by pair")
    key = (pair[:, None] << 33) | table.tri_vertex.astype(np.int64)
    unique, inverse = np.unique(key.reshape(-1), return_inverse=True)
    n_pairs = len(table.pairs)
    per_pair = np.bincount(unique >> 33, minlength=n_pairs)
    start = np.cumsum(per_pair) - per_pair
    local = inverse.reshape(-1, 3) - start[pair][:, None]
    return unique & ((1 << 33) - 1), per_pair, local


def _rows(values: np.ndarray, count: int) -> np.ndarray:
    """A flat array as (rows, ROW, k) pixels, zero padded (one row of zeros when empty)."""
    k = values.shape[1] if values.ndim == 2 else 1
    v = values.reshape(count, k)
    rows = max(1, -(-count // ROW))
    out = np.zeros((rows * ROW, v.shape[1]), np.uint32)
    out[:count] = v
    return out.reshape(rows, ROW, v.shape[1])


def sidecar_names(base: str) -> dict[str, str]:
    """{kind: file name} of the six files of the continuity map named ``base``."""
    kinds = ("travelers", "cells", "entries", "vertices", "triangles", "table")
    return {k: f"{base}.{k}.{'json' if k == 'table' else 'exr'}" for k in kinds}


def source_hashes(mesh: Mesh, uv_set: str, texture: Texture) -> dict:
    """What a map is built from, as the table's ``sources``: SHA-256 of the mesh's triangles with the
    UV set's per-corner values, and of the base-colour texture file. A map whose sources no longer
    hash the same is stale."""
    uv = hashlib.sha256(np.ascontiguousarray(mesh.triangles, "<i4").tobytes())
    uv.update(np.ascontiguousarray(mesh.uv_sets[uv_set].corners(), "<f8").tobytes())
    return {
        "uv_set": uv_set,
        "uv_sha256": uv.hexdigest(),
        "texture": texture.name,
        "texture_sha256": hashlib.sha256(texture.read_bytes()).hexdigest(),
    }


def table_sources(table_path: Path) -> dict | None:
    """The ``sources`` a map's table records (None for tables written before suture recorded them);
    InputError when the table cannot be read, StaleSidecar when it is of another format version."""
    doc = _table_doc(Path(table_path))
    sources = doc.get("sources") if isinstance(doc, dict) else None
    return sources if isinstance(sources, dict) else None


def table_meshes(table_path: Path) -> list[str]:
    """The prim paths of the meshes a shared map covers (empty for a map of one mesh)."""
    doc = _table_doc(Path(table_path))
    meshes = doc.get("meshes") if isinstance(doc, dict) else None
    return [str(x) for x in meshes] if isinstance(meshes, list) else []


def _table_doc(table_path: Path):
    """A table's JSON, InputError when unreadable, StaleSidecar when of another format version."""
    raw = read_input(table_path, "continuity map")
    try:
        doc = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError("malformed continuity map table: not UTF-8 text", table_path) from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"malformed continuity map table: {e.msg} at line {e.lineno}", table_path
        ) from None
    except RecursionError:
        raise InputError("malformed continuity map table: nested too deep", table_path) from None
    if isinstance(doc, dict) and doc.get("format") == FORMAT and doc.get("version") != VERSION:
        raise StaleSidecar(
            f"not a continuity map table of format version {VERSION} (it has version "
            f"{doc.get('version')})",
            table_path,
        )
    return doc


def write_sidecars(
    folder: Path, base: str, table: SewingTable, travelers: TravelersMap, meta: dict
) -> dict[str, str]:
    """Writes the six files for one continuity map; returns {kind: file name}."""
    folder.mkdir(parents=True, exist_ok=True)
    names = sidecar_names(base)
    m = {"format": FORMAT, "version": VERSION, **meta}
    texel, per_pair, local = _local_vertices(table)
    pr = table.pairs
    arrays = {
        "a0": pr.a0, "b0": pr.b0, "a1": pr.a1, "b1": pr.b1, "f0": pr.f0, "f1": pr.f1,
        "vertices": pr.vertices, "mirrored": pr.mirrored, "charts": table.pair_charts,
        "vertex_count": per_pair,
        "triangle_count": np.bincount(table.tri_pair, minlength=len(pr)),
    }  # fmt: skip
    ns = _nonshared_arrays(table.nonshared, table.width)
    jobs = [(ns[k], spec[0]) for k, spec in NONSHARED_ARRAYS.items()]
    jobs += [(v, PAIR_ARRAYS[k][0]) for k, v in arrays.items()]
    # zlib and OpenImageIO both leave the GIL: the table's arrays are compressed on two threads
    # while the EXRs are written (they were one after the other)
    with ThreadPoolExecutor(2) as pool:
        futures = [pool.submit(_pack, *job) for job in jobs]

        # both channels written straight into each strip's pixels (no texture-sized copies)
        def travelers_rows(y0: int, y1: int) -> np.ndarray:
            px = np.empty((y1 - y0, table.width, 2), np.uint32)
            np.add(travelers.seam[y0:y1], 1, out=px[..., 0], casting="unsafe")
            np.add(table.chart[y0:y1], 1, out=px[..., 1], casting="unsafe")
            return px

        _write_strips(folder / names["travelers"], ["seam", "chart"], table.chart.shape, travelers_rows, m)  # fmt: skip

        # a cell's list starts where the previous cells' (row-major) end: only the counts are stored
        def cell_rows(y0: int, y1: int) -> np.ndarray:
            cell = table.cell_count[y0:y1].astype(np.uint32)
            cell <<= 4
            cell |= table.quadrants[y0:y1]
            return cell

        _write_strips(folder / names["cells"], ["cell"], table.cell_count.shape, cell_rows, m)
        entries = table.entries.astype(np.int32).view(np.uint32)
        _write_exr(folder / names["entries"], {"entry": _rows(entries, len(entries))[..., 0]}, m)
        _write_exr(folder / names["vertices"], {"texel": _rows(texel, len(texel))[..., 0]}, m)
        px = _rows(local, len(local))
        _write_exr(folder / names["triangles"], {"v0": px[..., 0], "v1": px[..., 1], "v2": px[..., 2]}, m)  # fmt: skip
        packed = iter([f.result() for f in futures])
    doc = {
        **m,
        "nonshared": {
            "vertices": len(ns["explicit"]), "rows": len(ns["texel"]), "triangles": len(ns["tri"]),
            "explicit_count": int(len(ns["xy"])), "explicit_rows": int(len(ns["weight"])),
            **{k: next(packed) for k in NONSHARED_ARRAYS},
        },
        "files": {k: v for k, v in names.items() if k != "table"},
        "counts": {"seam_edges": len(pr), "vertices": int(len(texel)), "triangles": int(len(local)), "entries": int(len(table.entries))},
        "pairs": {k: next(packed) for k in arrays},
    }  # fmt: skip
    target = folder / names["table"]
    fd, tmp = mkstemp_beside(target, ".json")
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, sort_keys=True, separators=(",", ":"))
        f.write("\n")
    publish(tmp, target)
    return names


@functools.cache
def _table_validator():
    """The table's JSON Schema validator, its schema checked once per process (``jsonschema.validate``
    checks it against the metaschema on every call: 6% of a build's task time)."""
    from jsonschema.validators import validator_for

    schema = load_json_schema("continuity_map")
    cls = validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def read_sidecars(table_path: Path) -> tuple[SewingTable, TravelersMap, dict]:
    """The continuity map stored by ``write_sidecars``, checked against its JSON Schema and sizes."""
    from jsonschema.exceptions import best_match  # deferred: 0.2 s of start-up, when a map is read

    table_path = Path(table_path)
    doc = _table_doc(table_path)
    error = best_match(_table_validator().iter_errors(doc))  # what jsonschema.validate raises
    if error is not None:
        raise InputError(f"not a continuity map table: {error.message}", table_path) from None
    w, h = doc["resolution"]
    folder = table_path.parent
    files = doc["files"]
    counts = doc["counts"]
    n_pairs, n_vert = counts["seam_edges"], counts["vertices"]
    n_tri, n_ent = counts["triangles"], counts["entries"]
    p = {}
    for k, (dtype, columns) in PAIR_ARRAYS.items():
        p[k] = _unpack(doc["pairs"][k], dtype, n_pairs, columns)
        if p[k] is None:
            raise InputError(f"continuity map table: pairs.{k} does not decode", table_path)
    nsd = doc["nonshared"]
    sizes = {k: nsd[k] for k in ("vertices", "rows", "triangles", "explicit_rows")}
    sizes["explicit"] = nsd["explicit_count"]
    sizes["vertices+1"] = nsd["vertices"] + 1
    q = {}
    for k, (dtype, columns, rows) in NONSHARED_ARRAYS.items():
        q[k] = _unpack(nsd[k], dtype, sizes[rows], columns)
        if q[k] is None:
            raise InputError(f"continuity map table: nonshared.{k} does not decode", table_path)
    lengths = q["lengths"].astype(np.int64)
    start_ns = np.r_[0, np.cumsum(lengths)]
    explicit = q["explicit"].astype(bool)
    delta = q["tri"].astype(np.int64)
    tri_ns = np.cumsum(delta[:, :1], axis=0) + np.c_[np.zeros(len(delta), np.int64), delta[:, 1:]]
    if (
        start_ns[-1] != nsd["rows"]
        or explicit.sum() != nsd["explicit_count"] or (~explicit & (lengths != 1)).any()
        or int(lengths[explicit].sum()) != nsd["explicit_rows"]
        or (tri_ns < 0).any() or (tri_ns >= nsd["vertices"]).any()
        or (q["texel"].astype(np.int64) >= w * h).any()
        or (q["frame"] < -1).any() or (q["frame"] >= 2 * n_pairs).any() or (q["chart"] < 0).any()
        or not np.isfinite(q["xy"]).all() or not np.isfinite(q["weight"]).all()
    ):  # fmt: skip
        raise InputError("continuity map table: non-shared triangulation out of range", table_path)
    texel_ns = q["texel"].astype(np.int64)
    first = texel_ns[start_ns[:-1][~explicit]]
    xy_ns = np.zeros((nsd["vertices"], 2))
    xy_ns[~explicit] = np.stack([first % w + 0.5, first // w + 0.5], 1)
    xy_ns[explicit] = q["xy"]
    rows = np.repeat(explicit, lengths)
    weight_ns, frame_ns = np.ones(nsd["rows"]), np.full(nsd["rows"], -1, np.int32)
    weight_ns[rows], frame_ns[rows] = q["weight"], q["frame"]
    for k in ("travelers", "cells", "entries", "vertices", "triangles"):  # by the path rules
        resolve_ref(files[k], table_path, f"sidecar {k}", allow_external=False)
    trav = _read_exr(folder / files["travelers"], ["seam", "chart"])
    cells = _read_exr(folder / files["cells"], ["cell"])[..., 0]
    ents = _read_exr(folder / files["entries"], ["entry"]).reshape(-1)
    verts = _read_exr(folder / files["vertices"], ["texel"]).reshape(-1)
    local = _read_exr(folder / files["triangles"], ["v0", "v1", "v2"]).reshape(-1, 3)
    per_pair = p["vertex_count"].astype(np.int64)
    tri_count = p["triangle_count"].astype(np.int64)
    if (
        trav.shape[:2] != (h, w)
        or cells.shape[:2] != (h + 1, w + 1)
        or len(ents) < n_ent
        or len(verts) < n_vert
        or len(local) < n_tri
        or (per_pair < 0).any()
        or (tri_count < 0).any()
        or int(per_pair.sum()) != n_vert
        or int(tri_count.sum()) != n_tri
    ):
        raise InputError("sidecar sizes do not match the table", table_path)
    count = (cells >> 4).view(np.int32)  # counts < 2^28: the same values, no second copy
    if int(count.sum()) != n_ent:
        raise InputError("sidecar cell counts do not add up to the table's entries", table_path)
    tri_pair = np.repeat(np.arange(n_pairs), tri_count)
    local = local[:n_tri].astype(np.int64)
    verts = verts[:n_vert].astype(np.int64)
    texel = verts & 0x7FFFFFFF
    entry = ents[:n_ent].view(np.int32).astype(np.int64)
    inst = -entry[entry < 0] - 1
    charts = p["charts"].astype(np.int64)
    if (
        (charts < 0).any()
        or (texel >= w * h).any()
        or (local >= per_pair[tri_pair][:, None]).any()
        or (entry[entry >= 0] >> 1 >= n_tri + nsd["triangles"]).any()
        or (inst >= 2 * n_pairs).any()
        or (trav[..., 0] > 2 * n_pairs).any()
    ):
        raise InputError("sidecar indices out of range (damaged or from another asset)", table_path)
    start_v = np.cumsum(per_pair) - per_pair
    tri_vertex = verts[start_v[tri_pair][:, None] + local] if n_tri else np.zeros((0, 3), np.int64)
    flat = count.reshape(-1)
    # each cell's first entry (0 for an empty cell), in place: the entries fit int32
    start = np.cumsum(flat, dtype=np.int32)
    start -= flat
    start[flat == 0] = 0
    start = start.reshape(count.shape)
    pairs = SeamPairs(
        a0=p["a0"], b0=p["b0"], a1=p["a1"], b1=p["b1"],
        f0=p["f0"].astype(np.int64), f1=p["f1"].astype(np.int64),
        vertices=p["vertices"].astype(np.int64), mirrored=p["mirrored"].astype(bool),
    )  # fmt: skip
    chart = trav[..., 1].astype(np.int32)
    chart -= 1  # in place: no second texture-sized array
    seam = trav[..., 0].astype(np.int32)
    seam -= 1
    del trav
    table = SewingTable(
        width=w, height=h, chart=chart, pairs=pairs, pair_charts=charts.astype(np.int32),
        tri_vertex=tri_vertex.reshape(-1, 3), tri_pair=tri_pair.astype(np.int32),
        cell_start=start, cell_count=count,
        quadrants=(cells & 15).astype(np.uint8), entries=ents[:n_ent].view(np.int32).copy(),
        nonshared=NonShared(
            xy=xy_ns, start=start_ns.astype(np.int32), texel=texel_ns, weight=weight_ns,
            frame=frame_ns, tri=tri_ns.astype(np.int32), chart=q["chart"].astype(np.int32),
        ),
    )  # fmt: skip
    travelers = TravelersMap(
        seam=seam,
        inside=chart >= 0,
        pairs=pairs,
        border=int(doc["border"]),
    )
    return table, travelers, doc


@dataclass(frozen=True)
class StoredMap:
    """Where an asset stores a mesh's continuity map (its ``SutureContinuityMapAPI`` attributes)."""

    table: Path  # level 0's B.table.json
    uv_set: str
    texture: Path | None  # the texture the map was built for
    mip_tables: tuple[Path, ...]  # every level's table, level 0 first (empty without --mips)


def stored_map(stage_or_path, mesh_path: str, allow_external: bool = False) -> StoredMap | None:
    """The continuity map an asset stores for a mesh, or None; ``stage_or_path``: an open stage or a
    root layer path. Its files are named by the path rules: outside the asset's folder (its root
    layer's, symlinks resolved) only with ``allow_external``."""
    stage = (
        stage_or_path
        if isinstance(stage_or_path, Usd.Stage)
        else Usd.Stage.Open(str(stage_or_path))
    )
    prim = stage.GetPrimAtPath(mesh_path) if mesh_path.startswith("/") else None
    if not prim or "SutureContinuityMapAPI" not in prim.GetAppliedSchemas():
        return None
    table = prim.GetAttribute("suture:continuity:table").Get()
    if table is None or not table.resolvedPath:
        return None
    root = stage.GetRootLayer().realPath
    folder = input_folder(Path(root)) if root and not allow_external else None

    def named(value, what: str) -> Path:
        p = Path(value.resolvedPath)
        if folder is not None and not Path(os.path.realpath(p)).is_relative_to(folder):
            problem = (
                f"continuity map {what} '{value.path}' of {mesh_path} escapes the input's folder"
            )
            raise OutsidePath(problem, root)
        return p

    tex = prim.GetAttribute("suture:continuity:texture").Get()
    return StoredMap(
        table=named(table, "table"),
        uv_set=prim.GetAttribute("suture:continuity:uvSet").Get() or "st",
        texture=named(tex, "texture") if tex is not None and tex.resolvedPath else None,
        mip_tables=tuple(
            named(t, "mip table")
            for t in prim.GetAttribute("suture:continuity:mipTables").Get() or []
            if t.resolvedPath
        ),
    )
