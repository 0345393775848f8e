"""Texture files as glTF accepts them (PNG or JPEG), converting other formats with OpenImageIO."""

from __future__ import annotations

import tempfile
from pathlib import Path

from suture.pipeline.core.errors import InputError
from suture.pipeline.core.model import Texture


def gltf_image(tex: Texture) -> tuple[str, str, bytes]:
    """(file name, mime type, bytes) of a texture in a glTF-core image format."""
    data = tex.read_bytes()
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return _named(tex.name, ".png"), "image/png", data
    if data[:3] == b"\xff\xd8\xff":
        return _named(tex.name, ".jpg", ".jpeg"), "image/jpeg", data
    return _named(tex.name, ".png"), "image/png", to_png(tex.name, data)


def _named(name: str, ext: str, *alts: str) -> str:
    p = Path(name)
    return name if p.suffix.lower() in (ext, *alts) else p.stem + ext


def to_png(name: str, data: bytes) -> bytes:
    """Re-encodes an image OpenImageIO can read as PNG."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / Path(name).name
        src.write_bytes(data)
        buf = oiio.ImageBuf(str(src))
        if buf.has_error:
            raise InputError(f"cannot read texture: {buf.geterror()}", name)
        dst = Path(d) / "out.png"
        if not buf.write(str(dst), "uint8"):
            raise InputError(f"cannot convert texture to PNG: {buf.geterror()}", name)
        return dst.read_bytes()
