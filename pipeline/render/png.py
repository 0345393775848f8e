"""8-bit PNGs written with zlib alone: the bytes OpenImageIO's writer (libpng) makes of the same pixels and
text at zlib level 1 with every row filtered by the one above, without importing OpenImageIO (about 30 ms
of a render process) or handing it the pixels a second time."""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import numpy as np
from suture.pipeline.core.errors import OutputUnwritable
from suture.pipeline.core.staging import mkstemp_beside, publish

SIGNATURE = b"\x89PNG\r\n\x1a\n"
COLOR_TYPES = {3: 2, 4: 6}  # channels: PNG colour type (RGB, RGBA)
FILTER_UP = 2
IDAT_BYTES = 8192  # libpng's zlib buffer: an IDAT chunk each time it fills
ROWS = 64  # rows filtered and compressed at a time (their temporaries stay in the cache)
# what OpenImageIO writes of an 8-bit image's spec before its text: sRGB (absolute colorimetric) with the
# gamma and chromaticities libpng pairs with it, an empty Exif directory and a zero offset
COLOUR_CHUNKS = (
    (b"sRGB", b"\x03"),
    (b"gAMA", struct.pack(">I", 45455)),
    (b"cHRM", struct.pack(">8I", 31270, 32900, 64000, 33000, 30000, 60000, 15000, 6000)),
    (b"eXIf", b"MM\x00*\x00\x00\x00\x08" + b"\x00" * 6),
    (b"oFFs", b"\x00" * 9),
)


def writes(pixels: np.ndarray, text: dict[str, str]) -> bool:
    """Whether ``write_png`` makes OpenImageIO's bytes of these: (H, W, 3 or 4) uint8 pixels of two rows
    or more (libpng filters a single row otherwise), alpha 0 or 255 (OpenImageIO divides colours by any
    other: it takes them as premultiplied), and text of printable ASCII keys (1-79 characters, no spaces
    at their ends or doubled) and values."""
    if pixels.dtype != np.uint8 or pixels.ndim != 3 or pixels.shape[2] not in COLOR_TYPES:
        return False
    if pixels.shape[0] < 2:
        return False
    if pixels.shape[2] == 4:
        alpha = pixels[..., 3]
        if not np.all((alpha == 0) | (alpha == 255)):
            return False
    for k, v in text.items():
        if not (0 < len(k) < 80 and k == k.strip() and "  " not in k and _printable(k)):
            return False
        if not (v and _printable(v)):
            return False
    return True


def _printable(s: str) -> bool:
    return s.isascii() and s.isprintable()


def write_png(path: Path, pixels: np.ndarray, text: dict[str, str], level: int = 1) -> None:
    """Writes (H, W, C) uint8 pixels (``writes`` them) as a PNG, atomically, with ``text`` as tEXt
    chunks in key order; zlib ``level``, every row filtered by the one above."""
    h, w, c = pixels.shape
    px = np.ascontiguousarray(pixels).reshape(h, w * c)
    data_size = h * (1 + w * c)
    comp = zlib.compressobj(level, zlib.DEFLATED, _window_bits(data_size), 8, zlib.Z_FILTERED)
    parts = []
    for a in range(0, h, ROWS):
        b = min(h, a + ROWS)
        rows = np.empty((b - a, 1 + w * c), np.uint8)
        rows[:, 0] = FILTER_UP
        if a == 0:  # the first row's "above" is zeros
            rows[0, 1:] = px[0]
            np.subtract(px[1:b], px[: b - 1], out=rows[1:, 1:])
        else:
            np.subtract(px[a:b], px[a - 1 : b - 1], out=rows[:, 1:])  # modulo 256
        parts.append(comp.compress(rows))
    parts.append(comp.flush())
    stream = bytearray(b"".join(parts))
    _optimize_cmf(stream, data_size)
    out = [SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, COLOR_TYPES[c], 0, 0, 0))]
    out += [_chunk(t, body) for t, body in COLOUR_CHUNKS]
    out += [_chunk(b"tEXt", k.encode() + b"\x00" + text[k].encode()) for k in sorted(text)]
    view = memoryview(stream)
    out += [_chunk(b"IDAT", view[i : i + IDAT_BYTES]) for i in range(0, len(view), IDAT_BYTES)]
    out.append(_chunk(b"IEND", b""))
    fd, tmp = mkstemp_beside(path, path.suffix)
    try:
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(b"".join(out))
        except OSError as e:
            raise OutputUnwritable(f"cannot write the output here ({e.strerror})", path) from None
        publish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _chunk(kind: bytes, body) -> bytes:
    body = bytes(body)
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def _window_bits(data_size: int) -> int:
    """libpng's window for an image of ``data_size`` filtered bytes (png_deflate_claim): the smallest
    that still sees the whole image with zlib's 262 bytes of lookahead, 9 at least (zlib's floor)."""
    bits = 15
    if data_size <= 16384:
        half = 1 << (bits - 1)
        while data_size + 262 <= half:
            half >>= 1
            bits -= 1
    return max(bits, 9)


def _optimize_cmf(stream: bytearray, data_size: int) -> None:
    """libpng's optimize_cmf: a small image's zlib header names the smallest window that holds it (the
    stream stays valid: its distances are all shorter)."""
    if data_size > 16384 or (stream[0] & 0x0F) != 8 or (stream[0] & 0xF0) > 0x70:
        return
    cinfo = stream[0] >> 4
    half = 1 << (cinfo + 7)
    if data_size > half:
        return
    while True:
        half >>= 1
        cinfo -= 1
        if not (cinfo > 0 and data_size <= half):
            break
    cmf = (stream[0] & 0x0F) | (cinfo << 4)
    stream[0] = cmf
    flg = stream[1] & 0xE0
    stream[1] = flg + 0x1F - ((cmf << 8) + flg) % 0x1F
