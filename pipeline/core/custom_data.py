"""The JSON objects suture keeps in a prim's customData (glTF extras, extensions, cameras, lights)."""

from __future__ import annotations

import json

from pxr import Usd


def custom_json(prim: Usd.Prim, key: str) -> dict | None:
    """The JSON object a prim's customData ``key`` holds (None without one, or for JSON null);
    ValueError naming the prim and the key when it holds something else (the readers'
    malformed-data error)."""
    raw = prim.GetCustomDataByKey(key)
    if not isinstance(raw, str) or not raw:
        return None
    try:
        value = json.loads(raw)
    except ValueError:
        raise ValueError(f"{prim.GetPath()} customData {key} is not JSON") from None
    if value is not None and not isinstance(value, dict):
        raise ValueError(f"{prim.GetPath()} customData {key} is not a JSON object")
    return value
