"""Registers suture's codeless USD schema plugin before any stage is opened; reads its JSON Schemas."""

from __future__ import annotations

import json
from importlib.util import find_spec
from pathlib import Path

from pxr import Plug

_registered = False


def register() -> None:
    """Registers ``suture/schemas`` with USD's plugin registry once per process."""
    global _registered
    if _registered:
        return
    Plug.Registry().RegisterPlugins(str(_folder()))
    _registered = True


def load_json_schema(name: str) -> dict:
    """The JSON Schema ``schemas/NAME.schema.json`` shipped with suture."""
    return json.loads((_folder() / f"{name}.schema.json").read_text())


def _folder() -> Path:
    """``suture/schemas`` (found without importlib.resources, which costs every process its imports of
    tempfile and zipfile)."""
    return Path(find_spec("suture.schemas").submodule_search_locations[0])
