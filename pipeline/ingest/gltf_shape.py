"""The JSON types of the glTF properties suture reads (glTF 2.0's schema and the extensions ingest
reads), checked before anything reads them: a property holding another type than the schema's (an
array where an index goes, a string where an object goes) is bad input naming the property
(``animations[0].channels[0].target.path must be a string, not an array``), never an internal
error. Values (ranges, counts, references) are checked where they are read."""

from __future__ import annotations

import json
import re
from pathlib import Path

from suture.pipeline.core.errors import InputError

# a shape: one of these names, [shape] (an array of them), {"*": shape} (an object whose values
# all have the shape) or {key: shape} (an object; the keys not named are not checked)
INDEX, INTEGER, NUMBER, STRING, BOOLEAN, OBJECT = "index", "integer", "number", "string", "boolean", "object"  # fmt: skip

_TEXTURE_TRANSFORM = {"offset": [NUMBER], "rotation": NUMBER, "scale": [NUMBER], "texCoord": INDEX}
_TEXTURE_INFO = {
    "index": INDEX,
    "texCoord": INDEX,
    "scale": NUMBER,
    "strength": NUMBER,
    "extensions": {"KHR_texture_transform": _TEXTURE_TRANSFORM},
}
_FEATURE_IDS = {
    "featureIds": [
        {"featureCount": INTEGER, "nullFeatureId": INTEGER, "label": STRING, "attribute": INTEGER,
         "texture": {"index": INDEX, "texCoord": INDEX, "channels": [INTEGER]},
         "propertyTable": INDEX},
    ]
}  # fmt: skip
_PRIMITIVE = {
    "attributes": {"*": INDEX},
    "indices": INDEX,
    "material": INDEX,
    "mode": INTEGER,
    "targets": [{"*": INDEX}],
    "extensions": {
        "KHR_draco_mesh_compression": {"bufferView": INDEX, "attributes": {"*": INDEX}},
        "EXT_mesh_features": _FEATURE_IDS,
    },
}
_NODE = {
    "name": STRING,
    "children": [INDEX],
    "mesh": INDEX,
    "skin": INDEX,
    "camera": INDEX,
    "matrix": [NUMBER],
    "translation": [NUMBER],
    "rotation": [NUMBER],
    "scale": [NUMBER],
    "weights": [NUMBER],
    "extensions": {
        "KHR_lights_punctual": {"light": INDEX},
        "EXT_mesh_gpu_instancing": {"attributes": {"*": INDEX}},
    },
}
_MATERIAL = {
    "name": STRING,
    "pbrMetallicRoughness": {
        "baseColorFactor": [NUMBER],
        "baseColorTexture": _TEXTURE_INFO,
        "metallicFactor": NUMBER,
        "roughnessFactor": NUMBER,
        "metallicRoughnessTexture": _TEXTURE_INFO,
    },
    "normalTexture": _TEXTURE_INFO,
    "occlusionTexture": _TEXTURE_INFO,
    "emissiveTexture": _TEXTURE_INFO,
    "emissiveFactor": [NUMBER],
    "alphaMode": STRING,
    "alphaCutoff": NUMBER,
    "doubleSided": BOOLEAN,
    "extensions": {"*": OBJECT},  # KHR_materials_*: carried through as they are
}
_VIEW = {"bufferView": INDEX, "byteOffset": INDEX, "componentType": INTEGER}
_MESHOPT = {"buffer": INDEX, "byteOffset": INDEX, "byteLength": INTEGER, "byteStride": INTEGER,
            "count": INTEGER, "mode": STRING, "filter": STRING}  # fmt: skip
ROOT = {
    "asset": {"version": STRING, "minVersion": STRING, "generator": STRING, "copyright": STRING},
    "extensionsUsed": [STRING],
    "extensionsRequired": [STRING],
    "scene": INDEX,
    "scenes": [{"name": STRING, "nodes": [INDEX]}],
    "nodes": [_NODE],
    "meshes": [{"name": STRING, "primitives": [_PRIMITIVE], "weights": [NUMBER]}],
    "accessors": [
        {"bufferView": INDEX, "byteOffset": INDEX, "componentType": INTEGER, "normalized": BOOLEAN,
         "count": INTEGER, "type": STRING, "min": [NUMBER], "max": [NUMBER], "name": STRING,
         "sparse": {"count": INTEGER, "indices": _VIEW, "values": _VIEW}},
    ],
    "bufferViews": [
        {"buffer": INDEX, "byteOffset": INDEX, "byteLength": INTEGER, "byteStride": INTEGER,
         "target": INTEGER,
         "extensions": {"EXT_meshopt_compression": _MESHOPT, "KHR_meshopt_compression": _MESHOPT}},
    ],
    "buffers": [{"uri": STRING, "byteLength": INTEGER}],
    "materials": [_MATERIAL],
    "textures": [
        {"sampler": INDEX, "source": INDEX, "name": STRING,
         "extensions": {"KHR_texture_basisu": {"source": INDEX},
                        "EXT_texture_webp": {"source": INDEX}}},
    ],
    "images": [{"uri": STRING, "mimeType": STRING, "bufferView": INDEX, "name": STRING}],
    "samplers": [{"magFilter": INTEGER, "minFilter": INTEGER, "wrapS": INTEGER, "wrapT": INTEGER}],
    "skins": [{"name": STRING, "joints": [INDEX], "inverseBindMatrices": INDEX, "skeleton": INDEX}],
    "animations": [
        {"name": STRING,
         "channels": [{"sampler": INDEX, "target": {"node": INDEX, "path": STRING}}],
         "samplers": [{"input": INDEX, "output": INDEX, "interpolation": STRING}]},
    ],
    "cameras": [
        {"name": STRING, "type": STRING,
         "perspective": {"aspectRatio": NUMBER, "yfov": NUMBER, "zfar": NUMBER, "znear": NUMBER},
         "orthographic": {"xmag": NUMBER, "ymag": NUMBER, "zfar": NUMBER, "znear": NUMBER}},
    ],
    "extensions": {
        "KHR_lights_punctual": {
            "lights": [
                {"name": STRING, "type": STRING, "color": [NUMBER], "intensity": NUMBER,
                 "range": NUMBER, "spot": {"innerConeAngle": NUMBER, "outerConeAngle": NUMBER}},
            ]
        },
    },
}  # fmt: skip

_JSON_NAMES = {dict: "an object", list: "an array", str: "a string"}
_WANTED = {INDEX: "a non-negative integer", INTEGER: "an integer", NUMBER: "a number",
           STRING: "a string", BOOLEAN: "a boolean", OBJECT: "an object"}  # fmt: skip


_SCALARS = {
    INDEX: lambda v: type(v) is int and v >= 0,  # json.loads makes exact types: a bool is not one
    INTEGER: lambda v: type(v) is int,
    NUMBER: lambda v: type(v) is int or type(v) is float,
    STRING: lambda v: type(v) is str,
    BOOLEAN: lambda v: type(v) is bool,
    OBJECT: lambda v: type(v) is dict,
}


def _wanted(shape) -> str:
    if isinstance(shape, list):
        return "an array"
    return "an object" if isinstance(shape, dict) else _WANTED[shape]


def _checker(shape):
    """A function of a value giving None, or the (reversed) keys and indices down to the first
    value that does not fit, and that value's shape, as a list ending in [shape, value]."""
    if isinstance(shape, str):
        fits = _SCALARS[shape]
        return lambda v: None if fits(v) else [v, shape]
    if isinstance(shape, list):
        inner = shape[0]
        if isinstance(inner, str):  # an array of scalars: one pass, the index found on failure
            fits = _SCALARS[inner]

            def scalars(v):
                if type(v) is not list:
                    return [v, shape]
                if all(map(fits, v)):
                    return None
                i = next(i for i, x in enumerate(v) if not fits(x))
                return [v[i], inner, i]

            return scalars
        each = _checker(inner)

        def array(v):
            if type(v) is not list:
                return [v, shape]
            for i, x in enumerate(v):
                bad = each(x)
                if bad is not None:
                    bad.append(i)
                    return bad
            return None

        return array
    # {"*": shape}: every member's value; {key: shape}: the named members' values
    every = _checker(shape["*"]) if "*" in shape else None
    keys = {k: _checker(sub) for k, sub in shape.items() if k != "*"}

    def obj(v):
        if type(v) is not dict:
            return [v, shape]
        for k, x in v.items():
            c = keys.get(k, every)
            if c is not None:
                bad = c(x)
                if bad is not None:
                    bad.append(k)
                    return bad
        return None

    return obj


_ROOT = {key: _checker(shape) for key, shape in ROOT.items()}


def _told(bad: list | None, where: str) -> str | None:
    if bad is None:
        return None
    value, shape, *trail = bad
    for step in reversed(trail):
        where += f"[{step}]" if isinstance(step, int) else f".{step}"
    found = (
        json.dumps(value)
        if value is None or type(value) in (bool, int, float)
        else _JSON_NAMES[type(value)]
    )
    return f"{where} must be {_wanted(shape)}, not {found}"


def check_shape(doc: dict, path: Path) -> None:
    """Refuses a document whose properties do not have the schema's types (see above), and a
    glTF 1.0 one (whose arrays are objects keyed by name) as what it is."""
    version = doc.get("asset", {}).get("version") if isinstance(doc.get("asset"), dict) else None
    if isinstance(version, str) and re.match(r"^\s*[01](\.|\s*$)", version):
        raise InputError(f"glTF {version.strip()} is not supported: suture reads glTF 2.0", path)
    for key, value in doc.items():
        check = _ROOT.get(key)
        if check is not None:
            found = _told(check(value), key)
            if found is not None:
                raise InputError(f"malformed glTF: {found}", path)
