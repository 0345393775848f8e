"""``export --compress``: the built glTF document's geometry compressed with EXT_meshopt_compression
(lossless: the meshoptimizer vertex and index codecs, no filters) or KHR_draco_mesh_compression
(DracoPy; positions quantized to 16 bits, normals and the first UV set to 12 and 14, other attributes
lossless). Each encoded stream is decoded again and checked before it is written."""

from __future__ import annotations

import numpy as np
from suture.pipeline.core.errors import SutureError

METHODS = ("draco", "meshopt")
MESHOPT = "EXT_meshopt_compression"
DRACO = "KHR_draco_mesh_compression"
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}  # fmt: skip
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
POSITION_BITS, NORMAL_BITS, UV_BITS = 16, 12, 14


def compress(doc: dict, data: bytes, method: str) -> tuple[dict, bytes]:
    """(document, buffer 0's bytes) with the geometry compressed by ``method``."""
    if method == "meshopt":
        return _meshopt(doc, data)
    if method == "draco":
        return _draco(doc, data)
    raise ValueError(f"unknown compression {method!r}")


def _require(doc: dict, name: str) -> None:
    for key in ("extensionsUsed", "extensionsRequired"):
        doc[key] = sorted({*doc.get(key, []), name})


def _view_bytes(doc: dict, data: bytes, index: int) -> bytes:
    v = doc["bufferViews"][index]
    off = v.get("byteOffset", 0)
    return data[off : off + v["byteLength"]]


def _users(doc: dict) -> dict[int, list[dict]]:
    out: dict[int, list[dict]] = {}
    for acc in doc.get("accessors", []):
        if "bufferView" in acc:
            out.setdefault(acc["bufferView"], []).append(acc)
    return out


class _Blob:
    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0

    def add(self, raw: bytes) -> int:
        pad = -self.size % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        self.parts.append(raw)
        self.size += len(raw)
        return self.size - len(raw)

    def bytes(self) -> bytes:
        return b"".join(self.parts) + b"\0" * (-self.size % 4)


def _meshopt(doc: dict, data: bytes) -> tuple[dict, bytes]:
    # deferred: the meshoptimizer package, only when compressing
    import meshoptimizer

    users = _users(doc)
    blob, fallback = _Blob(), 0
    views = []
    for i, view in enumerate(doc.get("bufferViews", [])):
        raw = _view_bytes(doc, data, i)
        accs = users.get(i, [])
        v = {k: val for k, val in view.items() if k not in ("buffer", "byteOffset")}
        encoded = None
        if len(accs) == 1 and view.get("target") in (ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER):
            acc = accs[0]
            dtype = np.dtype(COMPONENT[acc["componentType"]])
            stride = dtype.itemsize * WIDTH.get(acc["type"], 0)
            count = acc["count"]
            if view["target"] == ELEMENT_ARRAY_BUFFER and count % 3 == 0 and stride in (2, 4):
                idx = np.frombuffer(raw, dtype=dtype)
                enc = meshoptimizer.encode_index_buffer(idx, count, int(idx.max(initial=0)) + 1)
                dec = meshoptimizer.decode_index_buffer(count, stride, enc)
                back = dec.view(np.uint8)[: count * stride].view(dtype)
                ok = np.array_equal(_canonical(back), _canonical(idx))
                encoded = (enc, stride, count, "TRIANGLES", ok)
            elif view["target"] == ARRAY_BUFFER and stride and stride % 4 == 0 and stride <= 252:
                rows = np.frombuffer(raw, dtype=np.uint8).reshape(count, stride)
                enc = meshoptimizer.encode_vertex_buffer(rows, count, stride)
                dec = meshoptimizer.decode_vertex_buffer(count, stride, enc)
                ok = dec.view(np.uint8).tobytes() == raw
                encoded = (enc, stride, count, "ATTRIBUTES", ok)
        if encoded is not None and len(encoded[0]) < len(raw):
            enc, stride, count, mode, ok = encoded
            if not ok:
                raise SutureError(f"internal: meshopt {mode} of bufferView {i} did not round-trip")
            fallback += -fallback % 4
            v.update(buffer=1, byteOffset=fallback)
            fallback += len(raw)
            if mode == "ATTRIBUTES":
                v["byteStride"] = stride
            ext = {"buffer": 0, "byteOffset": blob.add(enc), "byteLength": len(enc)}
            ext.update(byteStride=stride, count=count, mode=mode)
            v.setdefault("extensions", {})[MESHOPT] = ext
        else:
            v.update(buffer=0, byteOffset=blob.add(raw))
        views.append(dict(sorted(v.items())))
    out = dict(doc, bufferViews=views)
    body = blob.bytes()
    out["buffers"] = [{"byteLength": len(body)}]
    if fallback:
        out["buffers"].append({"byteLength": fallback, "extensions": {MESHOPT: {"fallback": True}}})
        _require(out, MESHOPT)
    return out, body


def _canonical(indices: np.ndarray) -> np.ndarray:
    """Triangles rotated to start at their smallest index (the index codec may rotate them)."""
    tri = indices.reshape(-1, 3).astype(np.int64)
    k = np.argmin(tri, axis=1)
    rows = np.arange(len(tri))[:, None]
    return tri[rows, (k[:, None] + np.arange(3)) % 3]


def _accessor_array(doc: dict, data: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    width = WIDTH[acc["type"]]
    view = doc["bufferViews"][acc["bufferView"]]
    raw = _view_bytes(doc, data, acc["bufferView"])
    dtype = np.dtype(COMPONENT[acc["componentType"]])
    if view.get("byteStride", dtype.itemsize * width) != dtype.itemsize * width:
        raise SutureError("internal: interleaved accessor in a compressed export")
    start = acc.get("byteOffset", 0)
    flat = np.frombuffer(raw, dtype=dtype, count=acc["count"] * width, offset=start)
    return flat.reshape(acc["count"], width)


def _draco(doc: dict, data: bytes) -> tuple[dict, bytes]:
    # deferred: DracoPy, only when compressing
    import DracoPy

    doc = dict(doc, accessors=[dict(a) for a in doc.get("accessors", [])])
    extra: list[bytes] = []  # the Draco streams, appended as new bufferViews
    pending: list[dict] = []  # each stream's extension object, whose bufferView is set at the end
    dropped: set[int] = set()
    meshes = []
    for mi, mesh in enumerate(doc.get("meshes", [])):
        prims = []
        for pi, prim in enumerate(mesh["primitives"]):
            if prim.get("mode", 4) != 4 or "indices" not in prim or prim.get("targets"):
                prims.append(prim)  # morph targets need the uncompressed vertex order
                continue
            attrs = prim["attributes"]
            arrays = {name: _accessor_array(doc, data, a) for name, a in attrs.items()}
            faces = _accessor_array(doc, data, prim["indices"]).reshape(-1, 3).astype(np.uint32)
            generic = {n: a for n, a in arrays.items() if n not in ("POSITION", "NORMAL")}
            uv = generic.pop("TEXCOORD_0", None)
            normals = arrays.get("NORMAL")
            buf = DracoPy.encode(
                arrays["POSITION"],
                faces,
                quantization_bits=POSITION_BITS,
                normals=None if normals is None else normals.astype(np.float64),
                normal_quantization_bits=NORMAL_BITS,
                tex_coord=None if uv is None else uv.astype(np.float64),
                tex_coord_quantization_bits=UV_BITS,
                generic_attributes=generic or None,
            )
            dec = DracoPy.decode(buf)  # Draco reorders vertices and faces: counts from the decode
            ids = _draco_ids(dec, list(arrays), uv is not None)
            what = f"mesh {mi} primitive {pi}"
            if len(dec.faces) != len(faces):
                raise SutureError(f"internal: Draco changed the triangle count of {what}")
            span = np.ptp(arrays["POSITION"], axis=0).max() or 1.0
            if (
                _set_distance(np.asarray(dec.points), arrays["POSITION"])
                > span * 2.0**-POSITION_BITS
            ):
                raise SutureError(f"internal: Draco positions of {what} did not round-trip")
            for a in attrs.values():
                acc = doc["accessors"][a]
                dropped.add(acc.pop("bufferView"))
                acc.pop("byteOffset", None)
                acc["count"] = len(dec.points)
            ia = doc["accessors"][prim["indices"]]
            dropped.add(ia.pop("bufferView"))
            ia.pop("byteOffset", None)
            ia["count"] = 3 * len(dec.faces)
            if len(dec.points) > 65535:
                ia["componentType"] = 5125
            pos = doc["accessors"][attrs["POSITION"]]
            pos["min"] = [float(x) for x in dec.points.min(0)]
            pos["max"] = [float(x) for x in dec.points.max(0)]
            extra.append(buf)
            ext = {"bufferView": -1, "attributes": ids}
            pending.append(ext)
            prims.append({**prim, "extensions": {**prim.get("extensions", {}), DRACO: ext}})
        meshes.append({**mesh, "primitives": prims})
    if not extra:
        return doc, data
    # the views Draco replaced are dropped; the others keep their order, the streams follow
    blob = _Blob()
    remap: dict[int, int] = {}
    views = []
    for i, view in enumerate(doc.get("bufferViews", [])):
        if i in dropped:
            continue
        raw = _view_bytes(doc, data, i)
        remap[i] = len(views)
        views.append({**view, "buffer": 0, "byteOffset": blob.add(raw)})
    first = len(views)
    for buf in extra:
        views.append({"buffer": 0, "byteOffset": blob.add(buf), "byteLength": len(buf)})
    for acc in doc["accessors"]:
        if "bufferView" in acc:
            acc["bufferView"] = remap[acc["bufferView"]]
    for img in doc.get("images", []):
        if "bufferView" in img:
            img["bufferView"] = remap[img["bufferView"]]
    for k, ext in enumerate(pending):
        ext["bufferView"] = first + k
    out = dict(doc, meshes=meshes, bufferViews=views)
    body = blob.bytes()
    out["buffers"] = [{"byteLength": len(body)}]
    _require(out, DRACO)
    return out, body


def _set_distance(a: np.ndarray, b: np.ndarray) -> float:
    # deferred: scipy.spatial, only when compressing
    from scipy.spatial import cKDTree

    return float(max(cKDTree(a).query(b)[0].max(), cKDTree(b).query(a)[0].max()))


def _draco_ids(dec, names: list[str], has_uv: bool) -> dict[str, int]:
    """glTF attribute name -> the Draco attribute's unique id."""
    by_type: dict[int, list[int]] = {}
    for a in dec.attributes:
        by_type.setdefault(int(a["attribute_type"]), []).append(int(a["unique_id"]))
    out = {}
    for name in names:
        if name == "POSITION":
            out[name] = by_type[0][0]
        elif name == "NORMAL":
            out[name] = by_type[1][0]
        elif name == "TEXCOORD_0" and has_uv:
            out[name] = by_type[3][0]
        else:
            attr = dec.get_attribute_by_name(name)
            if attr is None:
                raise SutureError(f"internal: Draco lost the attribute {name}")
            out[name] = int(attr["unique_id"])
    return out
