"""Registers suture's codeless USD schema plugin before any stage is opened; reads its JSON Schemas."""

from __future__ import annotations

import json
import os
import sys
from importlib.util import find_spec
from pathlib import Path

# the folders USD's plugin registry reads when its library loads
PLUGIN_PATH = "PXR_PLUGINPATH_NAME"

_registered = False


def register() -> None:
    """Makes ``suture/schemas`` known to USD's plugin registry, once per process.

    Before pxr is imported that is a folder prepended to ``PXR_PLUGINPATH_NAME``, which USD reads
    when its library loads, so a process that never opens a stage (a render of a GLB) never imports
    pxr; once pxr is imported (a library user who imported it first) it is
    ``Plug.Registry().RegisterPlugins``.
    """
    global _registered
    if _registered:
        return
    folder = str(_folder())
    if "pxr" in sys.modules:
        from pxr import Plug

        Plug.Registry().RegisterPlugins(folder)
    else:
        paths = os.environ.get(PLUGIN_PATH, "")
        if folder not in paths.split(os.pathsep):
            os.environ[PLUGIN_PATH] = folder + os.pathsep + paths if paths else folder
    _registered = True


def load_json_schema(name: str) -> dict:
    """The JSON Schema ``schemas/NAME.schema.json`` shipped with suture."""
    return json.loads((_folder() / f"{name}.schema.json").read_text())


def _folder() -> Path:
    """``suture/schemas`` (found without importlib.resources, which costs every process its imports of
    tempfile and zipfile)."""
    return Path(find_spec("suture.schemas").submodule_search_locations[0])
