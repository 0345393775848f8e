"""Image I/O through OpenImageIO."""

from __future__ import annotations

import os
import struct
import tempfile
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError, SutureError
from suture.pipeline.core.files import regular_file
from suture.pipeline.core.limits import current
from suture.pipeline.core.staging import mkstemp_beside, publish


def read_image(path: str | Path, keep_8bit: bool = False) -> np.ndarray:
    """(H, W, C) float32 pixels, row 0 at the top of the file; 8-bit data maps to 0..1. With
    ``keep_8bit``, a file of 8-bit channels comes as its uint8 values (no float copy)."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    regular_file(path, "image")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        why = (oiio.geterror() or "not an image").strip().splitlines()
        raise InputError(f"cannot read image: {why[0] if why else 'not an image'}", path)
    spec = inp.spec()
    inp.close()
    current().check_pixels(int(spec.width), int(spec.height), "image", path)
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise InputError(f"cannot read image: {buf.geterror().splitlines()[0]}", path)
    raw = keep_8bit and buf.spec().format == oiio.UINT8
    px = buf.get_pixels(oiio.UINT8 if raw else oiio.FLOAT)
    if px is None or buf.has_error:
        raise InputError(
            f"cannot decode image: {buf.geterror().splitlines()[0] if buf.has_error else 'no pixels'}",
            path,
        )
    dtype = np.uint8 if raw else np.float32
    return np.asarray(px, dtype=dtype).reshape(buf.spec().height, buf.spec().width, -1)


def _with_file(tex, fn):
    """``fn(path)`` on a model Texture: its file, or its embedded bytes in a temporary file."""
    if tex.data is None:
        return fn(tex.path)
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / (Path(tex.name).name or "image.png")
        p.write_bytes(tex.data)
        return fn(p)


def read_texture(tex, keep_8bit: bool = False) -> np.ndarray:
    """``read_image`` of a model Texture, embedded or on disk."""
    return _with_file(tex, lambda p: read_image(p, keep_8bit))


def texture_size(tex) -> tuple[int, int] | None:
    """``image_size`` of a model Texture, embedded or on disk."""
    return _with_file(tex, image_size)


KTX2_IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"


def image_size(path: str | Path) -> tuple[int, int] | None:
    """(width, height) from the file header, or None when unreadable. KTX2 (which OpenImageIO
    does not read) from its own header: pixelWidth and pixelHeight."""
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    if not os.path.isfile(path):  # a FIFO or a device is never opened
        return None
    try:
        with open(path, "rb") as f:
            head = f.read(28)
    except OSError:
        return None
    if head.startswith(KTX2_IDENTIFIER):
        if len(head) < 28:
            return None
        width, height = struct.unpack_from("<2I", head, 20)
        return (width, max(height, 1)) if width else None
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()
        return None
    spec = inp.spec()
    inp.close()
    return int(spec.width), int(spec.height)


def write_image(
    path: str | Path,
    pixels: np.ndarray,
    fmt: str = "uint8",
    attributes: dict | None = None,
    channel_names: list[str] | None = None,
) -> None:
    """Writes (H, W, C) pixels (0..1 floats, or uint8) atomically, with no timestamp metadata.

    ``fmt`` is "uint8", "float" or "uint32" (integers written as they are; both zip-compressed in
    EXR); ``attributes`` become string metadata of the file, ``channel_names`` name the channels.
    """
    import OpenImageIO as oiio  # deferred: 0.1 s of start-up, only when images are read or written

    path = Path(path)
    px = np.ascontiguousarray(pixels)
    h, w = px.shape[:2]
    c = 1 if px.ndim == 2 else px.shape[2]
    kind = {"uint8": oiio.UINT8, "uint32": oiio.UINT32}.get(fmt, oiio.FLOAT)
    spec = oiio.ImageSpec(w, h, c, kind)
    if channel_names is not None:
        spec.channelnames = tuple(channel_names)
    if fmt != "uint8":
        spec.attribute("compression", "zip")
    spec.attribute(
        "DateTime", ""
    )  # OIIO stamps the wall clock otherwise: outputs must be reproducible
    for k, v in sorted((attributes or {}).items()):
        spec.attribute(k, v)
    if fmt == "uint32":
        px = px.astype(np.uint32, copy=False)
    elif px.dtype == np.uint8 and fmt != "uint8":
        px = px.astype(np.float32) / 255.0
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = mkstemp_beside(path, path.suffix)
    os.close(fd)
    try:
        out = oiio.ImageOutput.create(tmp)
        if out is None or not out.open(tmp, spec):
            raise SutureError(f"cannot write image: {oiio.geterror()}", path)
        as_is = fmt == "uint32" or (
            fmt == "uint8" and px.dtype == np.uint8
        )  # 8 bits in, 8 bits out
        ok = out.write_image(px if as_is else px.astype(np.float32, copy=False))
        out.close()
        if not ok:
            raise SutureError(f"cannot write image: {out.geterror()}", path)
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
