"""The textureInfo objects inside glTF extension JSON (keys ``texture`` and ``...Texture``), which
ingest, the USD layers and export each re-point at their own texture lists."""

from __future__ import annotations

from collections.abc import Callable, Iterator

# what ingest keeps inside a passed-through textureInfo for the export: the glTF sampler of its
# texture, and the UV set its texCoord reads (the export numbers the sets anew)
SAMPLER_KEY = "suture:sampler"
UV_SET_KEY = "suture:uvSet"


def _is_info(key: str, v) -> bool:
    return (
        (key == "texture" or key.endswith("Texture"))
        and isinstance(v, dict)
        and isinstance(v.get("index"), int)
    )


def texture_infos(value) -> Iterator[dict]:
    """Every textureInfo in ``value`` (extension JSON), in order."""
    if isinstance(value, list):
        for v in value:
            yield from texture_infos(v)
    elif isinstance(value, dict):
        for k, v in value.items():
            if _is_info(k, v):
                yield v
            else:
                yield from texture_infos(v)


def map_texture_infos(value, fn: Callable[[dict], dict | None]):
    """``value`` (extension JSON) with every textureInfo replaced by ``fn(info)``; those ``fn``
    gives None for are left out."""
    if isinstance(value, list):
        return [map_texture_infos(v, fn) for v in value]
    if not isinstance(value, dict):
        return value
    out = {}
    for k, v in value.items():
        if _is_info(k, v):
            info = fn(v)
            if info is not None:
                out[k] = info
            continue
        out[k] = map_texture_infos(v, fn)
    return out


def reindexed(fn: Callable[[int], int | None]) -> Callable[[dict], dict | None]:
    """A ``map_texture_infos`` function that only changes the index, by ``fn(index)``."""

    def info(v: dict) -> dict | None:
        i = fn(v["index"])
        return None if i is None else {**v, "index": i}

    return info
