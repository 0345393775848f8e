"""Compressed glTF geometry in: KHR_draco_mesh_compression (DracoPy) and EXT_meshopt_compression
(the meshoptimizer package) decoded into a plain document, one embedded buffer holding every
bufferView's bytes, that the native loader reads like any other. KHR_mesh_quantization needs no
decoding: its normalized and integer accessors are read as they are."""

from __future__ import annotations

import base64
import struct
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import read_input
from suture.pipeline.core.limits import current
from suture.pipeline.ingest import gltf_json

DRACO = "KHR_draco_mesh_compression"
MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")
DECODED = (DRACO, *MESHOPT)
CHUNK_BIN = 0x004E4942
COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}  # fmt: skip
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def compressed(doc: dict) -> bool:
    """Whether the document uses a compression this module decodes."""
    used = doc.get("extensionsUsed", [])
    return isinstance(used, list) and any(name in used for name in DECODED)


def glb_bin(path: Path) -> bytes | None:
    """The binary chunk of a GLB file (None when it has none)."""
    raw = read_input(path)
    (json_len,) = struct.unpack_from("<I", raw, 12)
    at = 20 + json_len
    if at + 8 > len(raw):
        return None
    length, kind = struct.unpack_from("<II", raw, at)
    if kind != CHUNK_BIN or at + 8 + length > len(raw):
        raise InputError("malformed GLB: the second chunk is not a complete BIN chunk", path)
    return raw[at + 8 : at + 8 + length]


def decoded_document(doc: dict, glb_bin: bytes | None, path: Path, allow_external: bool) -> dict:
    """A copy of ``doc`` without compression: every bufferView in one data-URI buffer, meshopt
    views decoded in place and Draco primitives' accessors given views of their decoded data."""
    gltf_json.check_layout(doc, path, allow_external)
    buffers = _buffers(doc, glb_bin, path, allow_external)
    out = dict(doc)
    blob = bytearray()

    def append(data: bytes) -> tuple[int, int]:
        blob.extend(b"\0" * (-len(blob) % 16))
        start = len(blob)
        blob.extend(data)
        return start, len(data)

    views = []
    for i, view in enumerate(gltf_json.array_of_objects(doc, "bufferViews", path)):
        v = {k: val for k, val in view.items() if k != "extensions"}
        ext = _extensions(view, f"bufferView {i}", path)
        rest = {k: val for k, val in ext.items() if k not in MESHOPT}
        if rest:
            v["extensions"] = rest
        mo = next((ext[k] for k in MESHOPT if k in ext), None)
        if mo is not None:
            data = _meshopt(mo, buffers, f"bufferView {i}", path)
            if len(data) != view.get("byteLength"):
                raise InputError(
                    f"bufferView {i}: meshopt data decodes to {len(data)} bytes, not its byteLength {view['byteLength']}",
                    path,
                )
        else:
            data = _slice(view, buffers, f"bufferView {i}", path, "its data")
        v["buffer"], (v["byteOffset"], v["byteLength"]) = 0, append(data)
        views.append(v)
    out["bufferViews"] = views
    accessors = [dict(a) for a in doc.get("accessors", [])]
    meshes = []
    for mi, mesh in enumerate(gltf_json.array_of_objects(doc, "meshes", path)):
        prims = []
        for pi, prim in enumerate(gltf_json.array_of_objects(mesh, "primitives", path)):
            ext = _extensions(prim, f"mesh {mi} primitive {pi}", path).get(DRACO)
            if ext is None:
                prims.append(prim)
                continue
            what = f"mesh {mi} primitive {pi}"
            prims.append(_draco(prim, ext, views, blob, accessors, append, what, path))
        meshes.append({**mesh, "primitives": prims})
    if "meshes" in doc:
        out["meshes"] = meshes
    out["accessors"] = accessors
    out["buffers"] = [
        {
            "byteLength": len(blob),
            "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode(),
        }
    ]
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in doc:
            kept = [n for n in doc[key] if n not in DECODED]
            if kept:
                out[key] = kept
            else:
                del out[key]
    for img in out.get("images", []):
        if "bufferView" in img and not 0 <= img["bufferView"] < len(views):
            raise InputError("image refers to a missing bufferView", path)
    return out


def _extensions(obj: dict, what: str, path: Path) -> dict:
    ext = obj.get("extensions") or {}
    if not isinstance(ext, dict) or not all(isinstance(v, dict) for v in ext.values()):
        raise InputError(f"{what}: 'extensions' must be an object of objects", path)
    return ext


def _buffers(doc: dict, glb_bin: bytes | None, path: Path, allow_external: bool) -> list:
    """Each buffer's bytes; None for a meshopt fallback buffer that holds none."""
    out: list[bytes | None] = []
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            ext = _extensions(b, f"buffer {i}", path)
            fallback = any(isinstance(ext.get(k), dict) and ext[k].get("fallback") for k in MESHOPT)
            if fallback:
                out.append(None)
            elif i == 0 and glb_bin is not None:
                out.append(glb_bin)
            else:
                raise InputError(f"buffer {i} has no uri and no GLB chunk", path)
            continue
        data = gltf_json.data_uri_bytes(uri, f"buffer {i}", path)
        if data is None:
            target = gltf_json.resolve_uri(uri, path, f"buffer {i}", allow_external)
            data = read_input(target, f"buffer {i}", path)
        out.append(data)
    return out


def _slice(ext: dict, buffers: list, what: str, path: Path, data: str = "compressed data") -> bytes:
    b = ext.get("buffer")
    if not gltf_json.is_int(b) or not 0 <= b < len(buffers) or buffers[b] is None:
        raise InputError(f"{what}: {data} refers to a missing buffer {b!r}", path)
    off, n = ext.get("byteOffset", 0), ext.get("byteLength")
    if not gltf_json.is_int(off) or not gltf_json.is_int(n) or off < 0 or n < 0:
        raise InputError(f"{what}: {data} has an invalid byteOffset/byteLength", path)
    if off + n > len(buffers[b]):
        raise InputError(f"{what}: {data} runs past the end of buffer {b}", path)
    return buffers[b][off : off + n]


def _meshopt(ext: dict, buffers: list, what: str, path: Path) -> bytes:
    # deferred: the meshoptimizer package, only for files that use it
    import meshoptimizer

    data = _slice(ext, buffers, what, path)
    count, stride = ext.get("count"), ext.get("byteStride")
    mode, filt = ext.get("mode"), ext.get("filter", "NONE")
    if not isinstance(count, int) or not isinstance(stride, int) or count < 0 or stride <= 0:
        raise InputError(f"{what}: meshopt count/byteStride are invalid", path)
    current().check_memory(count * stride, f"{what}: meshopt data", path)
    try:
        if mode == "ATTRIBUTES":
            if stride % 4 or stride > 256:
                raise InputError(f"{what}: meshopt ATTRIBUTES byteStride {stride} is invalid", path)
            # the package's default mode allocates count * stride bytes (as float32 rows)
            out = meshoptimizer.decode_vertex_buffer(count, stride, data).view(np.uint8)
            out = np.ascontiguousarray(out.reshape(-1))
            if filt in ("OCTAHEDRAL", "QUATERNION", "EXPONENTIAL"):
                f = {
                    "OCTAHEDRAL": meshoptimizer.decode_filter_oct,
                    "QUATERNION": meshoptimizer.decode_filter_quat,
                    "EXPONENTIAL": meshoptimizer.decode_filter_exp,
                }[filt]
                out = f(out, count, stride)
            elif filt != "NONE":
                raise InputError(f"{what}: unknown meshopt filter {filt!r}", path)
        elif mode in ("TRIANGLES", "INDICES"):
            if stride not in (2, 4):
                raise InputError(f"{what}: meshopt index byteStride {stride} is invalid", path)
            decode = (
                meshoptimizer.decode_index_buffer
                if mode == "TRIANGLES"
                else meshoptimizer.decode_index_sequence
            )
            # decoded into count uint32s whatever the index size: the first count * stride bytes
            out = decode(count, stride, data).view(np.uint8)[: count * stride]
        else:
            raise InputError(f"{what}: unknown meshopt mode {mode!r}", path)
    except (RuntimeError, ValueError) as e:
        raise InputError(f"{what}: meshopt data does not decode ({e})", path) from None
    if out.nbytes != count * stride:
        raise InputError(f"{what}: meshopt data decoded to {out.nbytes} bytes", path)
    return out.tobytes()


def _draco(prim, ext, views, blob, accessors, append, what, path) -> dict:
    # deferred: DracoPy, only for files that use it
    import DracoPy

    v = ext.get("bufferView")
    if not isinstance(v, int) or not 0 <= v < len(views):
        raise InputError(f"{what}: {DRACO} refers to a missing bufferView {v!r}", path)
    start, length = views[v]["byteOffset"], views[v]["byteLength"]
    # what the decoded data must fill, from the accessors, within the memory limit before decoding
    attrs = prim.get("attributes")
    wanted = [prim.get("indices"), *(attrs.values() if isinstance(attrs, dict) else ())]
    for a in wanted:
        acc = accessors[a] if isinstance(a, int) and 0 <= a < len(accessors) else {}
        count, width = acc.get("count"), WIDTH.get(acc.get("type"), 1)
        if isinstance(count, int) and count >= 0:
            current().check_memory(count * width * 8, f"{what}: Draco data", path)
    try:
        mesh = DracoPy.decode(bytes(blob[start : start + length]))
    except Exception as e:  # DracoPy raises its own and ValueError/RuntimeError
        raise InputError(f"{what}: Draco data does not decode ({e})", path) from None
    if getattr(mesh, "points", None) is None:
        raise InputError(f"{what}: Draco data holds no points", path)
    points = len(mesh.points)
    out = {k: val for k, val in prim.items() if k != "extensions"}
    rest = {k: val for k, val in (prim.get("extensions") or {}).items() if k != DRACO}
    if rest:
        out["extensions"] = rest

    def fill(acc_index: int, values: np.ndarray, label: str) -> None:
        if not isinstance(acc_index, int) or not 0 <= acc_index < len(accessors):
            raise InputError(f"{what}: {label} refers to a missing accessor", path)
        acc = accessors[acc_index]
        dtype = COMPONENT.get(acc.get("componentType"))
        width = WIDTH.get(acc.get("type"))
        if dtype is None or width is None:
            raise InputError(f"{what}: {label} accessor has an unknown type", path)
        values = np.asarray(values)
        if values.ndim == 1:
            values = values[:, None]
        if values.shape[1] != width or len(values) != acc.get("count"):
            raise InputError(
                f"{what}: Draco {label} holds {values.shape[0]}x{values.shape[1]} values, the accessor {acc.get('count')}x{width}",
                path,
            )
        data = values.astype(dtype).tobytes()
        offset, length = append(data)
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": length})
        acc["bufferView"] = len(views) - 1
        acc.pop("byteOffset", None)
        acc.pop("sparse", None)

    if "indices" in prim:
        if getattr(mesh, "faces", None) is None:
            raise InputError(f"{what}: Draco data holds no faces for the indices", path)
        fill(prim["indices"], np.asarray(mesh.faces).reshape(-1), "indices")
    attributes = ext.get("attributes") or {}
    if not isinstance(attributes, dict) or not isinstance(prim.get("attributes", {}), dict):
        raise InputError(f"{what}: Draco or primitive 'attributes' is not an object", path)
    for name, uid in attributes.items():
        if name not in prim.get("attributes", {}):
            continue
        attr = mesh.get_attribute_by_unique_id(uid) if isinstance(uid, int) else None
        if attr is None:
            raise InputError(f"{what}: Draco data has no attribute {uid!r} for {name}", path)
        data = np.asarray(attr["data"])
        if len(data) != points:
            raise InputError(f"{what}: Draco attribute {name} has {len(data)} rows", path)
        fill(prim["attributes"][name], data, name)
    return out
