"""The continuity map's sidecar files (``suture seams build``), beside the artist's untouched texture.

For a base name B (texture stem, mesh name, mip level) in ``ASSET_DIR/textures/``:

* ``B.travelers.exr`` (W x H): ``seam`` = 2 * pair + side + 1 of the seam instance whose security
  border holds the texel (0: none); ``chart`` = chart id + 1 of the texel centre (0: outside).
* ``B.cells.exr`` ((W + 1) x (H + 1), the squares between texel centres): ``start`` and ``count`` of
  the cell's list in ``B.entries.exr``, and ``quadrants``, 4 bits telling which quarters of the cell
  a listed triangle reaches (Fig. 31).
* ``B.entries.exr`` (1024 wide, row-major): the lists; an entry is 2 * triangle + side, or, stored as
  a negative int32, -(2 * pair + side) - 1 for a seam instance near the cell.
* ``B.triangles.exr`` (1024 wide, one pixel per triangle): ``v0``, ``v1``, ``v2`` = texel index
  j * W + i of each vertex (bit 31 set for a twin texel, placed by T(s' -> s)) and ``pair``.
* ``B.table.json``: the index (format, version, resolution, mesh, UV set, border, counts, file names)
  and the seam pairs (both UV instances of every seam edge, from which Eq. 7's matrices follow);
  described by ``schemas/continuity_map.schema.json``.

Integer channels are UINT EXR channels; every EXR carries the same metadata as string attributes.
All files are zip-compressed and byte-identical for the same inputs.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.staging import publish
from suture.pipeline.seams.pairs import SeamPairs
from suture.pipeline.seams.table import SewingTable
from suture.pipeline.seams.travelers import TravelersMap

FORMAT = "suture-continuity-map"
VERSION = 1
ROW = 1024  # width of the list images


def _write_exr(path: Path, channels: dict[str, np.ndarray], meta: dict) -> None:
    from suture.pipeline.core.images import write_image

    names = list(channels)
    data = np.stack([channels[n] for n in names], -1).astype(np.uint32)
    attributes = {f"suture:{k}": str(v) for k, v in meta.items()}
    write_image(path, data, "uint32", attributes, channel_names=names)


def _read_exr(path: Path, names: list[str]) -> np.ndarray:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise InputError(f"cannot read sidecar: {buf.geterror().splitlines()[0]}", path)
    spec = buf.spec()
    have = list(spec.channelnames)  # EXR keeps channels sorted by name
    if sorted(have) != sorted(names) or spec.format != oiio.UINT32:
        raise InputError(
            f"sidecar channels are {have} ({spec.format}), expected UINT {names}", path
        )
    px = buf.get_pixels(oiio.UINT32)
    if px is None or buf.has_error:
        raise InputError("cannot decode sidecar", path)
    px = np.asarray(px, dtype=np.uint32).reshape(spec.height, spec.width, len(have))
    return px[..., [have.index(n) for n in names]]


def _rows(values: np.ndarray, count: int) -> np.ndarray:
    """A flat array as (rows, ROW, k) pixels, zero padded (one row of zeros when empty)."""
    k = values.shape[1] if values.ndim == 2 else 1
    v = values.reshape(count, k)
    rows = max(1, -(-count // ROW))
    out = np.zeros((rows * ROW, v.shape[1]), np.uint32)
    out[:count] = v
    return out.reshape(rows, ROW, v.shape[1])


def write_sidecars(
    folder: Path, base: str, table: SewingTable, travelers: TravelersMap, meta: dict
) -> dict[str, str]:
    """Writes the five files for one continuity map; returns {kind: file name}."""
    folder.mkdir(parents=True, exist_ok=True)
    names = {
        k: f"{base}.{k}.{'json' if k == 'table' else 'exr'}"
        for k in ("travelers", "cells", "entries", "triangles", "table")
    }
    m = {"format": FORMAT, "version": VERSION, **meta}
    chart = table.chart
    _write_exr(folder / names["travelers"], {"seam": travelers.seam + 1, "chart": chart + 1}, m)
    # a cell's list starts where the previous cells' (row-major) end: only the counts are stored
    _write_exr(
        folder / names["cells"], {"count": table.cell_count, "quadrants": table.quadrants}, m
    )
    entries = table.entries.astype(np.int32).view(np.uint32)
    _write_exr(folder / names["entries"], {"entry": _rows(entries, len(entries))[..., 0]}, m)
    tri = np.concatenate(
        [table.tri_vertex.astype(np.uint32), table.tri_pair.astype(np.uint32)[:, None]], 1
    )
    px = _rows(tri, len(tri))
    _write_exr(folder / names["triangles"], {"v0": px[..., 0], "v1": px[..., 1], "v2": px[..., 2], "pair": px[..., 3]}, m)  # fmt: skip
    pr = table.pairs
    doc = {
        **m,
        "files": {k: v for k, v in names.items() if k != "table"},
        "counts": {"seam_edges": len(pr), "triangles": int(len(table.tri_vertex)), "entries": int(len(table.entries))},
        "pairs": {
            "a0": pr.a0.tolist(), "b0": pr.b0.tolist(), "a1": pr.a1.tolist(), "b1": pr.b1.tolist(),
            "f0": pr.f0.tolist(), "f1": pr.f1.tolist(), "vertices": pr.vertices.tolist(),
            "mirrored": pr.mirrored.tolist(), "charts": table.pair_charts.tolist(),
        },
    }  # fmt: skip
    target = folder / names["table"]
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".json", dir=folder)
    with os.fdopen(fd, "w") as f:
        json.dump(doc, f, sort_keys=True, separators=(",", ":"))
        f.write("\n")
    publish(tmp, target)
    return names


def read_sidecars(table_path: Path) -> tuple[SewingTable, TravelersMap, dict]:
    """The continuity map stored by ``write_sidecars``, checked against its JSON Schema and sizes."""
    import jsonschema
    from suture.pipeline.core.schemas import load_json_schema

    table_path = Path(table_path)
    try:
        doc = json.loads(table_path.read_text())
    except OSError as e:
        raise InputError(f"cannot read continuity map ({e.strerror})", table_path) from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"malformed continuity map table: {e.msg} at line {e.lineno}", table_path
        ) from None
    try:
        jsonschema.validate(doc, load_json_schema("continuity_map"))
    except jsonschema.ValidationError as e:
        raise InputError(f"not a continuity map table: {e.message}", table_path) from None
    w, h = doc["resolution"]
    folder = table_path.parent
    files = doc["files"]
    trav = _read_exr(folder / files["travelers"], ["seam", "chart"])
    cells = _read_exr(folder / files["cells"], ["count", "quadrants"])
    ents = _read_exr(folder / files["entries"], ["entry"]).reshape(-1)
    tris = _read_exr(folder / files["triangles"], ["v0", "v1", "v2", "pair"]).reshape(-1, 4)
    n_tri, n_ent = doc["counts"]["triangles"], doc["counts"]["entries"]
    if (
        trav.shape[:2] != (h, w)
        or cells.shape[:2] != (h + 1, w + 1)
        or len(ents) < n_ent
        or len(tris) < n_tri
    ):
        raise InputError("sidecar sizes do not match the table", table_path)
    count = cells[..., 0].astype(np.int64)
    if int(count.sum()) != n_ent:
        raise InputError("sidecar cell counts do not add up to the table's entries", table_path)
    n_pairs = len(doc["pairs"]["f0"])
    texel = tris[:n_tri, :3].astype(np.int64) & 0x7FFFFFFF
    entry = ents[:n_ent].view(np.int32).astype(np.int64)
    inst = -entry[entry < 0] - 1
    charts = np.asarray(doc["pairs"]["charts"], np.int64).reshape(-1, 2)
    if (
        len(charts) != n_pairs
        or (charts < 0).any()
        or (texel >= w * h).any()
        or (tris[:n_tri, 3].astype(np.int64) >= n_pairs).any()
        or (entry[entry >= 0] >> 1 >= n_tri).any()
        or (inst >= 2 * n_pairs).any()
        or (trav[..., 0].astype(np.int64) > 2 * n_pairs).any()
    ):
        raise InputError("sidecar indices out of range (damaged or from another asset)", table_path)
    flat = count.reshape(-1)
    start = np.where(flat > 0, np.cumsum(flat) - flat, 0).reshape(count.shape)
    p = doc["pairs"]

    def arr(k, dt):
        return (
            np.asarray(p[k], dt).reshape(len(p["f0"]), -1)
            if k not in ("f0", "f1", "mirrored")
            else np.asarray(p[k], dt)
        )  # noqa: E731

    pairs = SeamPairs(
        a0=arr("a0", float), b0=arr("b0", float), a1=arr("a1", float), b1=arr("b1", float),
        f0=arr("f0", np.int64), f1=arr("f1", np.int64), vertices=arr("vertices", np.int64),
        mirrored=arr("mirrored", bool),
    )  # fmt: skip
    chart = trav[..., 1].astype(np.int64) - 1
    table = SewingTable(
        width=w, height=h, chart=chart, pairs=pairs,
        pair_charts=np.asarray(p["charts"], np.int32).reshape(-1, 2),
        tri_vertex=tris[:n_tri, :3].astype(np.int64), tri_pair=tris[:n_tri, 3].astype(np.int32),
        cell_start=start.astype(np.int32), cell_count=count.astype(np.int32),
        quadrants=cells[..., 1].astype(np.uint8), entries=ents[:n_ent].view(np.int32).copy(),
    )  # fmt: skip
    travelers = TravelersMap(
        seam=trav[..., 0].astype(np.int32) - 1,
        inside=chart >= 0,
        pairs=pairs,
        border=int(doc["border"]),
    )
    return table, travelers, doc
