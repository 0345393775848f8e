"""Reading and structurally checking a glTF document's JSON before the native load."""

from __future__ import annotations

import base64
import json
import math
import re
import struct
from pathlib import Path
from urllib.parse import unquote, unquote_to_bytes

from suture.pipeline.core.errors import InputError, LimitExceeded, MissingFile
from suture.pipeline.core.files import open_input, read_input, regular_file, resolve_ref
from suture.pipeline.core.limits import current

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
UNSUPPORTED_EXTENSIONS = (
    "KHR_draco_mesh_compression",
    "EXT_meshopt_compression",
    "KHR_meshopt_compression",
)
# extensionsRequired entries suture can honour: those it interprets, and material extensions,
# which it carries through to USD and back unchanged
REQUIRED_OK = (
    "KHR_texture_transform",
    "KHR_mesh_quantization",
    "KHR_texture_basisu",
    "EXT_texture_webp",
)
REQUIRED_CARRIED = ("KHR_materials_",)
SPEC_GLOSS = (
    "KHR_materials_pbrSpecularGlossiness"  # read as metal-rough where a material has no such block
)
COMPONENT_SIZE = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
MAX_ELEMENTS = 1 << 31
_DATA_URI = re.compile(r"^data:([^;,]*)(;base64)?,", re.IGNORECASE)
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def read_document(path: Path) -> tuple[dict, bool]:
    """Returns (the glTF JSON, whether the file is GLB), with a clear error for a bad container.

    Only the header and the JSON are read here: a GLB's binary chunk is left to the native loader."""
    size = regular_file(path)
    with open_input(path) as f:
        head = f.read(20)
    binary = head[:4] == GLB_MAGIC
    if not head:
        raise InputError("file is empty", path)
    if path.suffix.lower() == ".glb" and not binary:
        raise InputError("not a GLB file (bad magic)", path)
    if binary:
        text = _glb_json(head, size, path)
    else:
        _check_json_size(size, path)
        text = read_input(path)
    return parse_json(text, path), binary


def _check_json_size(size: int, path: Path) -> None:
    limit = current().max_json_bytes
    if size > limit:
        raise LimitExceeded(
            f"glTF JSON of {size} bytes, over the max_json_bytes limit of {limit}",
            path,
            "max_json_bytes",
        )


def parse_json(text: bytes, path: Path) -> dict:
    """The document of glTF JSON text, refusing nesting deeper than the max_json_depth limit."""
    depth = current().max_json_depth
    try:
        doc = json.loads(text.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError("malformed JSON: not UTF-8 text", path) from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"malformed JSON: {e.msg} at line {e.lineno} column {e.colno}", path
        ) from None
    except RecursionError:
        doc = None
    if doc is None or _depth(doc) > depth:
        raise LimitExceeded(
            f"JSON nested deeper than the max_json_depth limit of {depth}", path, "max_json_depth"
        )
    if not isinstance(doc, dict):
        raise InputError("malformed glTF: the top level is not a JSON object", path)
    return doc


def _depth(value) -> int:
    """Nesting depth of a parsed JSON value, without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            deepest = max(deepest, d)
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


def _glb_json(head: bytes, size: int, path: Path) -> bytes:
    if len(head) < 12:
        raise InputError("truncated GLB: the 12-byte header is incomplete", path)
    _, version, length = struct.unpack_from("<4sII", head, 0)
    if version != 2:
        raise InputError(f"unsupported GLB version {version}", path)
    if length != size:
        raise InputError(f"GLB length mismatch: header says {length} bytes, file has {size}", path)
    if len(head) < 20:
        raise InputError("truncated GLB: the JSON chunk header is incomplete", path)
    chunk_len, chunk_type = struct.unpack_from("<II", head, 12)
    if chunk_type != CHUNK_JSON:
        raise InputError("malformed GLB: the first chunk is not JSON", path)
    if 20 + chunk_len > size:
        raise InputError(f"truncated GLB: JSON chunk of {chunk_len} bytes runs past the end", path)
    _check_json_size(chunk_len, path)
    with open_input(path) as f:
        f.seek(20)
        return f.read(chunk_len)


def array_of_objects(doc: dict, key: str, path: Path) -> list:
    value = doc.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise InputError(f"malformed glTF: '{key}' must be an array of objects", path)
    return value


def _index(value, count: int, what: str, path: Path) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value < count:
        raise InputError(f"{what} refers to a missing object ({value!r}; {count} exist)", path)
    return value


def resolve_uri(
    uri: str, path: Path, what: str, allow_external: bool, warnings: list[str] | None = None
) -> Path:
    """The file a URI of the document ``path`` names, by the path rules (``core.files``)."""
    rel = unquote(uri)
    if "\0" in rel:
        raise InputError(f"{what} URI '{uri}' contains a NUL byte", path)
    if rel.lower().startswith("file://"):
        rel = rel[7:]
    elif _SCHEME.match(rel) and not re.match(r"^[A-Za-z]:[/\\]", rel):
        raise InputError(f"{what} URI '{uri}' uses a scheme suture does not read", path)
    return resolve_ref(rel, path, what, allow_external, warnings)


def data_uri_bytes(uri: str, what: str, path: Path) -> bytes | None:
    """Decoded payload of a data URI, or None for an ordinary URI."""
    m = _DATA_URI.match(uri)
    if not m:
        return None
    payload = uri[m.end() :]
    if not m.group(2):
        return unquote_to_bytes(payload)  # the bytes the escapes name, not UTF-8 decoded
    try:
        return base64.b64decode(payload, validate=True)
    except ValueError:
        raise InputError(f"{what} data URI is not valid base64", path) from None


# the buffer data URIs the native loader (tinygltf) reads as data; it takes any other for a path
NATIVE_DATA_URIS = ("data:application/octet-stream;base64,", "data:application/gltf-buffer;base64,")


def foreign_data_uris(doc: dict, path: Path) -> dict[int, bytes]:
    """The data of buffers whose data URIs the native loader does not read as data (another media
    type, upper case, no base64): ``data:text/plain,...`` is data all the same."""
    out = {}
    for i, b in enumerate(doc.get("buffers", [])):
        uri, length = b.get("uri"), b.get("byteLength")
        if not isinstance(uri, str) or not uri.startswith("data:"):
            continue
        longer = is_int(length) and _most_bytes(uri) > length  # the native loader wants it exact
        if not uri.startswith(NATIVE_DATA_URIS) or longer:
            data = data_uri_bytes(uri, f"buffer {i}", path)
            if data is not None:
                out[i] = data[:length] if is_int(length) and len(data) > length else data
    return out


def _most_bytes(uri: str) -> int:
    """At most how many bytes a base64 data URI holds (from its length: no decoding)."""
    return (len(uri) - uri.find(",") - 1) * 3 // 4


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


def _numbers(value, count: int, what: str, path: Path) -> None:
    """Refuses anything but ``count`` finite numbers (a bare number when ``count`` is 0)."""
    items = [value] if count == 0 else value
    if (
        (count and (not isinstance(value, list) or len(value) != count))
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items)
        or not all(math.isfinite(x) for x in items)
    ):
        need = "a finite number" if count == 0 else f"{count} finite numbers"
        raise InputError(f"{what} must be {need}, not {json.dumps(value)[:60]}", path)


def _check_texture_info(info, what: str, path: Path) -> None:
    if info is None:
        return
    if not isinstance(info, dict) or not is_int(info.get("index")):
        raise InputError(f"{what} must be an object with an integer index", path)
    if not is_int(info.get("texCoord", 0)) or info.get("texCoord", 0) < 0:
        raise InputError(f"{what} texCoord must be a non-negative integer", path)
    for key in ("scale", "strength"):
        if key in info:
            _numbers(info[key], 0, f"{what} {key}", path)
    xf = (info.get("extensions") or {}).get("KHR_texture_transform")
    if xf is None:
        return
    if not isinstance(xf, dict):
        raise InputError(f"{what} KHR_texture_transform must be an object", path)
    for key, n in (("offset", 2), ("scale", 2), ("rotation", 0)):
        if key in xf:
            _numbers(xf[key], n, f"{what} KHR_texture_transform {key}", path)
    if "texCoord" in xf and (not is_int(xf["texCoord"]) or xf["texCoord"] < 0):
        raise InputError(
            f"{what} KHR_texture_transform texCoord must be a non-negative integer", path
        )


def is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _check_materials(doc: dict, path: Path) -> None:
    for i, m in enumerate(array_of_objects(doc, "materials", path)):
        pbr = m.get("pbrMetallicRoughness", {})
        if not isinstance(pbr, dict):
            raise InputError(f"material {i} pbrMetallicRoughness must be an object", path)
        if "baseColorFactor" in pbr:
            _numbers(pbr["baseColorFactor"], 4, f"material {i} baseColorFactor", path)
        for key in ("metallicFactor", "roughnessFactor"):
            if key in pbr:
                _numbers(pbr[key], 0, f"material {i} {key}", path)
        if "emissiveFactor" in m:
            _numbers(m["emissiveFactor"], 3, f"material {i} emissiveFactor", path)
        if "alphaCutoff" in m:
            _numbers(m["alphaCutoff"], 0, f"material {i} alphaCutoff", path)
        if m.get("alphaMode", "OPAQUE") not in ("OPAQUE", "MASK", "BLEND"):
            raise InputError(f"material {i} alphaMode must be OPAQUE, MASK or BLEND", path)
        for key in ("baseColorTexture", "metallicRoughnessTexture"):
            _check_texture_info(pbr.get(key), f"material {i} {key}", path)
        for key in ("normalTexture", "occlusionTexture", "emissiveTexture"):
            _check_texture_info(m.get(key), f"material {i} {key}", path)
        sg = (m.get("extensions") or {}).get(SPEC_GLOSS)
        if isinstance(sg, dict) and "pbrMetallicRoughness" not in m:  # read as metal-rough
            what = f"material {i} {SPEC_GLOSS}"
            if "diffuseFactor" in sg:
                _numbers(sg["diffuseFactor"], 4, f"{what} diffuseFactor", path)
            if "glossinessFactor" in sg:
                _numbers(sg["glossinessFactor"], 0, f"{what} glossinessFactor", path)
            _check_texture_info(sg.get("diffuseTexture"), f"{what} diffuseTexture", path)


def _check_accessor(i: int, acc: dict, views: list, path: Path) -> None:
    """An accessor's fields, and its span against its bufferView, before anything is decoded."""
    what = f"accessor {i}"
    ctype, kind, count = acc.get("componentType"), acc.get("type"), acc.get("count")
    if not is_int(ctype) or ctype not in COMPONENT_SIZE:  # a list or a table is no key
        raise InputError(f"{what} has an invalid componentType {ctype!r}", path)
    if not isinstance(kind, str) or kind not in TYPE_COMPONENTS:
        raise InputError(f"{what} has an invalid type {kind!r}", path)
    if not is_int(count) or count < 0:
        raise InputError(f"{what} count must be a non-negative integer, not {count!r}", path)
    if count > MAX_ELEMENTS:
        raise InputError(f"{what} count {count} is too large", path)
    offset = acc.get("byteOffset", 0)
    if not is_int(offset) or offset < 0:
        raise InputError(f"{what} byteOffset must be a non-negative integer, not {offset!r}", path)
    elem = COMPONENT_SIZE[ctype] * TYPE_COMPONENTS[kind]
    current().check_memory(count * TYPE_COMPONENTS[kind] * 4, f"{what} ({count} elements)", path)
    if "bufferView" in acc and count:
        v = _index(acc["bufferView"], len(views), what, path)
        stride = views[v].get("byteStride") or elem
        if stride < elem:
            raise InputError(
                f"{what}: byteStride {stride} is smaller than its {elem}-byte element", path
            )
        end = offset + stride * (count - 1) + elem
        if end > views[v]["byteLength"]:
            raise InputError(
                f"{what}: data reads {end} bytes but its bufferView holds {views[v]['byteLength']}",
                path,
            )
    sparse = acc.get("sparse")
    if sparse is None:
        return
    n = sparse.get("count") if isinstance(sparse, dict) else None
    if not is_int(n) or not 1 <= n <= count:
        raise InputError(f"{what}: sparse count {n!r} must be 1..{count}", path)
    for part, size in (("indices", None), ("values", elem)):
        sp = sparse.get(part)
        if not isinstance(sp, dict):
            raise InputError(f"{what}: sparse {part} must be an object", path)
        v = _index(sp.get("bufferView"), len(views), f"{what} sparse {part}", path)
        off = sp.get("byteOffset", 0)
        if not is_int(off) or off < 0:
            raise InputError(
                f"{what}: sparse {part} byteOffset must be a non-negative integer", path
            )
        if size is None:
            if sp.get("componentType") not in (5121, 5123, 5125):
                raise InputError(f"{what}: sparse indices must be unsigned integers", path)
            size = COMPONENT_SIZE[sp["componentType"]]
        if off + size * n > views[v]["byteLength"]:
            raise InputError(f"{what}: sparse {part} run past their bufferView", path)


def _check_primitive(
    i: int, j: int, prim: dict, accessors: list, quantized: bool, path: Path
) -> None:
    what = f"mesh {i} primitive {j}"
    for name in UNSUPPORTED_EXTENSIONS:
        if name in (prim.get("extensions") or {}):
            raise InputError(f"{name} is not supported (decompress the file first)", path)
    attrs = prim.get("attributes")
    if not isinstance(attrs, dict):
        raise InputError(f"{what} has no attributes object", path)
    for name, acc in attrs.items():
        _index(acc, len(accessors), f"{what} attribute {name}", path)
    if "POSITION" in attrs:  # every attribute (and morph target) of the vertices, before decoding:
        # a zero-filled accessor of 2^31 elements beside 4 points would otherwise be 16 GiB first
        nv = accessors[attrs["POSITION"]].get("count")
        targets = prim.get("targets") or []
        named = [(f"attribute {k}", a) for k, a in sorted(attrs.items())]
        named += [(f"morph target {t} {k}", a) for t, tg in enumerate(targets) for k, a in sorted(tg.items())]  # fmt: skip
        for name, acc in named:
            n = accessors[_index(acc, len(accessors), f"{what} {name}", path)].get("count")
            if n != nv:
                raise InputError(f"{what}: {name} has {n} elements, POSITION has {nv}", path)
        acc = accessors[attrs["POSITION"]]
        allowed = (5126, 5120, 5121, 5122, 5123) if quantized else (5126,)
        if acc.get("type") != "VEC3" or acc.get("componentType") not in allowed:
            kinds = "FLOAT" + (" or (KHR_mesh_quantization) BYTE/SHORT" if quantized else "")
            raise InputError(
                f"{what}: POSITION must be a VEC3 of {kinds}, not {acc.get('type')} of componentType "
                f"{acc.get('componentType')}",
                path,
            )
    if "indices" in prim:
        acc = accessors[_index(prim["indices"], len(accessors), f"{what} indices", path)]
        if acc.get("type") != "SCALAR" or acc.get("componentType") not in (5121, 5123, 5125):
            raise InputError(f"{what}: indices must be SCALAR unsigned byte, short or int", path)
    if "material" in prim and not is_int(prim["material"]):
        raise InputError(f"{what}: material must be an integer", path)
    if not is_int(prim.get("mode", 4)):
        raise InputError(f"{what}: mode must be an integer", path)


def _triangles(doc: dict) -> int:
    """Triangles the meshes' triangle primitives hold, counted from their accessors' counts."""
    accessors = doc.get("accessors", [])
    total = 0
    for mesh in doc.get("meshes", []):
        for prim in mesh["primitives"]:
            mode = prim.get("mode", 4)
            if mode not in (4, 5, 6):
                continue
            acc = prim["indices"] if "indices" in prim else prim["attributes"].get("POSITION")
            n = accessors[acc].get("count", 0) if acc is not None else 0
            total += n // 3 if mode == 4 else max(n - 2, 0)
    return total


def check_layout(
    doc: dict, path: Path, allow_external: bool, warnings: list[str] | None = None
) -> None:
    """The document's arrays, buffers and bufferViews: what decoding compressed data (Draco,
    meshopt) reads before ``check`` can run on the decoded document."""
    for key in ("extensionsRequired", "extensionsUsed"):
        names = doc.get(key, [])
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise InputError(f"malformed glTF: '{key}' must be an array of names", path)
    for key in ("accessors", "images"):
        array_of_objects(doc, key, path)
    for i, mesh in enumerate(array_of_objects(doc, "meshes", path)):
        prims = mesh.get("primitives")
        if not isinstance(prims, list) or not all(isinstance(p, dict) for p in prims):
            raise InputError(f"mesh {i} has no valid primitives array", path)
    buffers = array_of_objects(doc, "buffers", path)
    for i, b in enumerate(buffers):
        length = b.get("byteLength")
        if not is_int(length) or length < 0:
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
        target = resolve_uri(uri, path, f"buffer {i}", allow_external, warnings)
        size = target.stat().st_size
        if size < length:
            raise InputError(
                f"buffer {i} file '{uri}' holds {size} bytes but byteLength is {length}", path
            )
    views = array_of_objects(doc, "bufferViews", path)
    for i, v in enumerate(views):
        b = _index(v.get("buffer"), len(buffers), f"bufferView {i}", path)
        off, ln = v.get("byteOffset", 0), v.get("byteLength")
        if not is_int(off) or not is_int(ln) or off < 0 or ln < 0:
            raise InputError(f"bufferView {i} has an invalid byteOffset/byteLength", path)
        if off + ln > buffers[b]["byteLength"]:
            raise InputError(
                f"bufferView {i} (offset {off}, length {ln}) exceeds buffer {b} of {buffers[b]['byteLength']} bytes",
                path,
            )
        stride = v.get("byteStride")
        if stride is not None and (not is_int(stride) or not 4 <= stride <= 252):
            raise InputError(f"bufferView {i} byteStride must be 4..252, not {stride!r}", path)


def check(
    doc: dict,
    path: Path,
    allow_external: bool,
    allow_missing: bool = False,
    warnings: list[str] | None = None,
) -> None:
    """Structural checks the native loader relies on; raises InputError naming the problem.

    Every count, offset and stride is checked against its buffer here, in time independent of the
    data, before the native loader allocates anything."""
    check_layout(doc, path, allow_external, warnings)
    for key in ("extensionsRequired", "extensionsUsed"):
        names = doc.get(key, [])
        for name in UNSUPPORTED_EXTENSIONS:
            if name in names:
                raise InputError(f"{name} is not supported (decompress the file first)", path)
    for name in doc.get("extensionsRequired", []):
        if name not in REQUIRED_OK and not name.startswith(REQUIRED_CARRIED):
            raise InputError(f"the file requires extension {name}, which suture cannot read", path)
    quantized = "KHR_mesh_quantization" in doc.get("extensionsUsed", [])
    views = doc.get("bufferViews", [])
    for i, img in enumerate(array_of_objects(doc, "images", path)):
        if "bufferView" in img:
            _index(img["bufferView"], len(views), f"image {i}", path)
        elif isinstance(img.get("uri"), str):
            if data_uri_bytes(img["uri"], f"image {i}", path) is None:
                try:
                    resolve_uri(img["uri"], path, "texture", allow_external, warnings)
                except MissingFile:
                    if not allow_missing:
                        raise
        else:
            raise InputError(f"image {i} has neither a uri nor a bufferView", path)
    accessors = array_of_objects(doc, "accessors", path)
    for i, acc in enumerate(accessors):
        _check_accessor(i, acc, views, path)
    for i, mesh in enumerate(array_of_objects(doc, "meshes", path)):
        prims = mesh.get("primitives")
        if not isinstance(prims, list) or not all(isinstance(p, dict) for p in prims):
            raise InputError(f"mesh {i} has no valid primitives array", path)
        for j, prim in enumerate(prims):
            _check_primitive(i, j, prim, accessors, quantized, path)
    current().check_triangles(_triangles(doc), path)  # before any index is decoded (or made)
    _check_materials(doc, path)
    for key in (
        "nodes",
        "textures",
        "samplers",
        "scenes",
        "skins",
        "animations",
        "cameras",
    ):
        array_of_objects(doc, key, path)
