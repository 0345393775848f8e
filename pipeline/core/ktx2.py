"""KTX2 textures (KHR_texture_basisu) decoded to PNG, so USD (whose UsdUVTexture cannot read KTX2)
and suture's own stages can sample them; the KTX2 bytes themselves are kept for glTF export.

Basis Universal payloads (ETC1S/BasisLZ and UASTC, with or without zstd) are transcoded by the
Basis Universal transcoder (PyPI ``alktx2``); uncompressed 8-bit formats are read here. Only
level 0 of a 2D texture is decoded: arrays, cube maps and 3D textures are refused."""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import InputError
from suture.pipeline.core.limits import current
from suture.pipeline.core.png import write_png

MAGIC = b"\xabKTX 20\xbb\r\n\x1a\n"
HEADER = 80  # identifier, 9 u32 fields, the index (4 u32, 2 u64)
# uncompressed 8-bit vkFormats suture reads itself: channels per pixel
PLAIN = {9: 1, 15: 1, 16: 2, 22: 2, 23: 3, 29: 3, 37: 4, 43: 4}
SCHEMES = {0: "none", 1: "BasisLZ", 2: "zstd", 3: "ZLIB"}


@dataclass(frozen=True)
class Header:
    vk_format: int
    width: int
    height: int
    depth: int
    layers: int
    faces: int
    levels: int
    scheme: int
    level0: tuple[int, int]  # (byte offset, byte length) of mip level 0


def is_ktx2(data: bytes) -> bool:
    return data[:12] == MAGIC


def header(data: bytes, path: str | Path | None) -> Header:
    """The header and level 0's place, checked against the file's size."""
    if not is_ktx2(data):
        raise InputError("not a KTX2 file (bad identifier)", path)
    if len(data) < HEADER + 24:
        raise InputError(f"KTX2 file of {len(data)} bytes is truncated", path)
    fmt, _type_size, w, h, d, layers, faces, levels, scheme = struct.unpack_from("<9I", data, 12)
    off, length, _raw = struct.unpack_from("<3Q", data, HEADER)
    if off + length > len(data) or length == 0:
        raise InputError(
            f"KTX2 level 0 ({length} bytes at {off}) runs past the file's {len(data)} bytes", path
        )
    if d > 0 or layers > 0 or faces != 1:
        kind = "3D texture" if d > 0 else "texture array" if layers > 0 else "cube map"
        raise InputError(f"KTX2 {kind} not supported (2D textures only)", path)
    return Header(fmt, w, h, d, layers, faces, max(levels, 1), scheme, (off, length))


def decode(data: bytes, path: str | Path | None) -> np.ndarray:
    """Level 0 as (H, W, 4) uint8 RGBA, row 0 at the top (glTF's KTXorientation "rd")."""
    hd = header(data, path)
    current().check_pixels(hd.width, hd.height, "KTX2 texture", path)
    if hd.vk_format == 0:  # VK_FORMAT_UNDEFINED: a Basis Universal payload
        return _basis(data, hd, path)
    if hd.vk_format not in PLAIN:
        raise InputError(
            f"KTX2 vkFormat {hd.vk_format} not supported (Basis Universal or 8-bit R/RG/RGB/RGBA)",
            path,
        )
    c = PLAIN[hd.vk_format]
    need = hd.width * hd.height * c
    if hd.scheme == 3:  # inflated no further than the pixels need: a zlib bomb stops there
        try:
            raw = zlib.decompressobj().decompress(
                data[hd.level0[0] : hd.level0[0] + hd.level0[1]], need
            )
        except zlib.error as e:
            raise InputError(f"KTX2 level 0 does not inflate ({e})", path) from None
    elif hd.scheme == 0:
        raw = data[hd.level0[0] : hd.level0[0] + hd.level0[1]]
    else:
        raise InputError(
            f"KTX2 supercompression {SCHEMES.get(hd.scheme, hd.scheme)} of an uncompressed "
            f"format not supported",
            path,
        )
    if len(raw) < need:
        raise InputError(
            f"KTX2 level 0 holds {len(raw)} bytes, {need} needed for {hd.width}x{hd.height}", path
        )
    px = np.frombuffer(raw[:need], np.uint8).reshape(hd.height, hd.width, c)
    out = np.full((hd.height, hd.width, 4), 255, np.uint8)
    if c <= 2:  # R (and G) only: the other channels are 0, alpha 1 (Vulkan's component mapping)
        out[..., :3] = 0
    out[..., :c] = px
    return out


def _basis(data: bytes, hd: Header, path) -> np.ndarray:
    try:
        import alktx2  # deferred: the Basis Universal transcoder, only for KTX2 inputs
    except ImportError:  # pragma: no cover - a dependency of suture on Python >= 3.11
        raise InputError(
            "Basis Universal KTX2 needs the alktx2 package (Python 3.11 or later)", path
        ) from None
    try:
        tga, _mime = alktx2.decode_ktx2_to_bytes(data, format="tga")
    except Exception as e:  # the transcoder's own errors (RuntimeError subclasses)
        raise InputError(f"cannot transcode KTX2 ({hd.width}x{hd.height}): {e}", path) from None
    px = read_tga_rgba(tga, path)
    if px.shape[:2] != (hd.height, hd.width):
        raise InputError(
            f"KTX2 transcoded to {px.shape[1]}x{px.shape[0]}, its header says "
            f"{hd.width}x{hd.height}",
            path,
        )
    return px


def to_png(data: bytes, path: str | Path | None) -> bytes:
    """The KTX2 file's level 0 as PNG bytes (RGBA8; deterministic)."""
    return write_png(decode(data, path))


def read_tga_rgba(tga: bytes, path) -> np.ndarray:
    """(H, W, 4) uint8 of an uncompressed 24/32-bit TGA (the transcoder's raw output)."""
    if len(tga) < 18:
        raise InputError("the KTX2 transcoder returned no image", path)
    id_len, cmap, kind = tga[0], tga[1], tga[2]
    w, h, bpp, desc = struct.unpack_from("<HHBB", tga, 12)
    c = bpp // 8
    start = 18 + id_len
    if cmap or kind != 2 or c not in (3, 4) or len(tga) < start + w * h * c:
        raise InputError(f"unexpected transcoded image (TGA type {kind}, {bpp} bits)", path)
    px = np.frombuffer(tga, np.uint8, w * h * c, start).reshape(h, w, c)
    if not desc & 0x20:  # bottom-left origin: row 0 is the image's last
        px = px[::-1]
    out = np.full((h, w, 4), 255, np.uint8)
    out[..., :3] = px[..., 2::-1]  # BGR(A) -> RGB
    if c == 4:
        out[..., 3] = px[..., 3]
    return out
