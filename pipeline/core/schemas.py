"""Registers suture's codeless USD schema plugin before any stage is opened; reads its JSON Schemas."""

from __future__ import annotations

import json
from importlib import resources

from pxr import Plug

_registered = False


def register() -> None:
    """Registers ``suture/schemas`` with USD's plugin registry once per process."""
    global _registered
    if _registered:
        return
    Plug.Registry().RegisterPlugins(str(resources.files("suture.schemas")))
    _registered = True


def load_json_schema(name: str) -> dict:
    """The JSON Schema ``schemas/NAME.schema.json`` shipped with suture."""
    return json.loads((resources.files("suture.schemas") / f"{name}.schema.json").read_text())
