"""Registers suture's codeless USD schema plugin before any stage is opened."""

from __future__ import annotations

from importlib import resources

_registered = False


def register() -> None:
    """Registers ``suture/schemas`` with USD's plugin registry once per process."""
    global _registered
    if _registered:
        return
    from pxr import Plug

    Plug.Registry().RegisterPlugins(str(resources.files("suture.schemas")))
    _registered = True
