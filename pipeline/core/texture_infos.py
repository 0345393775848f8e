"""The textureInfo objects inside glTF extension JSON (keys ``texture`` and ``...Texture``), which
ingest, the USD layers and export each re-point at their own texture lists."""

from __future__ import annotations

from collections.abc import Callable


def map_texture_infos(value, fn: Callable[[dict], dict | None]):
    """``value`` (extension JSON) with every textureInfo replaced by ``fn(info)``; those ``fn``
    gives None for are left out."""
    if isinstance(value, list):
        return [map_texture_infos(v, fn) for v in value]
    if not isinstance(value, dict):
        return value
    out = {}
    for k, v in value.items():
        if (
            (k == "texture" or k.endswith("Texture"))
            and isinstance(v, dict)
            and isinstance(v.get("index"), int)
        ):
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
