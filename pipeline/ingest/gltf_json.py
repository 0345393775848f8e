"""Reading and structurally checking a glTF document's JSON before the native load."""

from __future__ import annotations

import base64
import json
import re
import struct
from pathlib import Path
from urllib.parse import unquote

from suture.pipeline.core.errors import InputError
from suture.pipeline.core.files import read_input

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
UNSUPPORTED_EXTENSIONS = (
    "KHR_draco_mesh_compression",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
)
_DATA_URI = re.compile(r"^data:([^;,]*)(;base64)?,", re.IGNORECASE)
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def read_document(path: Path) -> tuple[dict, bool]:
    """Returns (the glTF JSON, whether the file is GLB), with a clear error for a bad container."""
    raw = read_input(path)
    binary = raw[:4] == GLB_MAGIC
    if path.suffix.lower() == ".glb" and not binary:
        raise InputError("not a GLB file (bad magic)", path)
    text = _glb_json(raw, path) if binary else raw
    try:
        doc = json.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError("malformed JSON: not UTF-8 text", path) from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"malformed JSON: {e.msg} at line {e.lineno} column {e.colno}", path
        ) from None
    if not isinstance(doc, dict):
        raise InputError("malformed glTF: the top level is not a JSON object", path)
    return doc, binary


def _glb_json(raw: bytes, path: Path) -> bytes:
    if len(raw) < 12:
        raise InputError("truncated GLB: the 12-byte header is incomplete", path)
    _, version, length = struct.unpack_from("<4sII", raw, 0)
    if version != 2:
        raise InputError(f"unsupported GLB version {version}", path)
    if length != len(raw):
        raise InputError(
            f"GLB length mismatch: header says {length} bytes, file has {len(raw)}", path
        )
    if len(raw) < 20:
        raise InputError("truncated GLB: the JSON chunk header is incomplete", path)
    chunk_len, chunk_type = struct.unpack_from("<II", raw, 12)
    if chunk_type != CHUNK_JSON:
        raise InputError("malformed GLB: the first chunk is not JSON", path)
    if 20 + chunk_len > len(raw):
        raise InputError(f"truncated GLB: JSON chunk of {chunk_len} bytes runs past the end", path)
    return raw[20 : 20 + chunk_len]


def _array(doc: dict, key: str, path: Path) -> list:
    value = doc.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise InputError(f"malformed glTF: '{key}' must be an array of objects", path)
    return value


def _index(value, count: int, what: str, path: Path) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < count:
        raise InputError(f"{what} refers to a missing object ({value!r}; {count} exist)", path)
    return value


def resolve_uri(uri: str, folder: Path, what: str, path: Path, allow_external: bool) -> Path:
    """The file a relative URI names, refusing ones that leave the input's folder."""
    rel = unquote(uri).replace("\\", "/")
    if _SCHEME.match(rel) or rel.startswith("/"):
        if not allow_external:
            raise InputError(
                f"{what} URI '{uri}' is absolute (refused; use --allow-external)", path
            )
        target = Path(rel[7:] if rel.lower().startswith("file://") else rel)
    else:
        target = folder / rel
    resolved = target.resolve()
    if not allow_external and not resolved.is_relative_to(folder.resolve()):
        raise InputError(
            f"{what} URI '{uri}' escapes the input's folder (refused; use --allow-external)", path
        )
    if not resolved.is_file():
        raise InputError(f"missing {what} file '{uri}'", path)
    return resolved


def data_uri_bytes(uri: str, what: str, path: Path) -> bytes | None:
    """Decoded payload of a data URI, or None for an ordinary URI."""
    m = _DATA_URI.match(uri)
    if not m:
        return None
    payload = uri[m.end() :]
    if not m.group(2):
        return unquote(payload).encode("latin-1", "replace")
    try:
        return base64.b64decode(payload, validate=True)
    except ValueError:
        raise InputError(f"{what} data URI is not valid base64", path) from None


def zero_index_primitives(doc: dict) -> dict[tuple[int, int], int]:
    """Primitives whose index accessor has no data (all zeros, as glTF allows): their index count.

    tinygltf refuses such index accessors, so the reader drops them and makes the zeros itself.
    """
    accessors = doc.get("accessors", [])
    out = {}
    for i, mesh in enumerate(doc.get("meshes", [])):
        for j, prim in enumerate(mesh.get("primitives", [])):
            acc = accessors[prim["indices"]] if "indices" in prim else None
            if acc is not None and "bufferView" not in acc and "sparse" not in acc:
                out[(i, j)] = int(acc.get("count", 0))
    return out


def check(doc: dict, path: Path, allow_external: bool) -> None:
    """Structural checks the native loader relies on; raises InputError naming the problem."""
    for key in ("extensionsRequired", "extensionsUsed"):
        names = doc.get(key, [])
        if not isinstance(names, list):
            raise InputError(f"malformed glTF: '{key}' must be an array", path)
        for name in UNSUPPORTED_EXTENSIONS:
            if name in names:
                raise InputError(f"{name} is not supported (decompress the file first)", path)
    folder = path.parent
    buffers = _array(doc, "buffers", path)
    for i, b in enumerate(buffers):
        length = b.get("byteLength")
        if not isinstance(length, int) or length < 0:
            raise InputError(f"buffer {i} has no valid byteLength", path)
        uri = b.get("uri")
        if uri is None:
            continue
        if not isinstance(uri, str):
            raise InputError(f"buffer {i} uri must be a string", path)
        data = data_uri_bytes(uri, f"buffer {i}", path)
        if data is not None:
            if len(data) < length:
                raise InputError(
                    f"buffer {i} data URI holds {len(data)} bytes but byteLength is {length}", path
                )
            continue
        target = resolve_uri(uri, folder, f"buffer {i}", path, allow_external)
        size = target.stat().st_size
        if size < length:
            raise InputError(
                f"buffer {i} file '{uri}' holds {size} bytes but byteLength is {length}", path
            )
    views = _array(doc, "bufferViews", path)
    for i, v in enumerate(views):
        b = _index(v.get("buffer"), len(buffers), f"bufferView {i}", path)
        off, ln = v.get("byteOffset", 0), v.get("byteLength")
        if not isinstance(off, int) or not isinstance(ln, int) or off < 0 or ln < 0:
            raise InputError(f"bufferView {i} has an invalid byteOffset/byteLength", path)
        if off + ln > buffers[b]["byteLength"]:
            raise InputError(
                f"bufferView {i} (offset {off}, length {ln}) exceeds buffer {b} of {buffers[b]['byteLength']} bytes",
                path,
            )
    for i, img in enumerate(_array(doc, "images", path)):
        if "bufferView" in img:
            _index(img["bufferView"], len(views), f"image {i}", path)
        elif isinstance(img.get("uri"), str):
            if data_uri_bytes(img["uri"], f"image {i}", path) is None:
                resolve_uri(img["uri"], folder, "texture", path, allow_external)
        else:
            raise InputError(f"image {i} has neither a uri nor a bufferView", path)
    accessors = _array(doc, "accessors", path)
    for i, mesh in enumerate(_array(doc, "meshes", path)):
        prims = mesh.get("primitives")
        if not isinstance(prims, list) or not all(isinstance(p, dict) for p in prims):
            raise InputError(f"mesh {i} has no valid primitives array", path)
        for j, prim in enumerate(prims):
            for name in UNSUPPORTED_EXTENSIONS:
                if name in (prim.get("extensions") or {}):
                    raise InputError(f"{name} is not supported (decompress the file first)", path)
            attrs = prim.get("attributes")
            if not isinstance(attrs, dict):
                raise InputError(f"mesh {i} primitive {j} has no attributes object", path)
            for name, acc in attrs.items():
                _index(acc, len(accessors), f"mesh {i} primitive {j} attribute {name}", path)
            if "indices" in prim:
                _index(prim["indices"], len(accessors), f"mesh {i} primitive {j} indices", path)
    for key in (
        "nodes",
        "materials",
        "textures",
        "samplers",
        "scenes",
        "skins",
        "animations",
        "cameras",
    ):
        _array(doc, key, path)
