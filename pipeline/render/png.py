"""8-bit PNGs written with zlib alone: the bytes OpenImageIO's writer (libpng) makes of the same pixels and
text at zlib level 1 with every row filtered by the one above, without importing OpenImageIO (about 30 ms
of a render process) or handing it the pixels a second time."""

from __future__ import annotations

import os
import queue
import struct
import threading
import zlib
from collections.abc import Callable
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


def writes(shape: tuple[int, ...], alpha: np.ndarray | None, text: dict[str, str]) -> bool:
    """Whether ``write_png`` makes OpenImageIO's bytes of an image of ``shape`` (H, W, 3 or 4) and 8-bit
    ``alpha`` codes (None without): two rows or more (libpng filters a single row otherwise), alpha 0 or
    255 (OpenImageIO divides colours by any other: it takes them as premultiplied), and text of
    printable ASCII keys (1-79 characters, no spaces at their ends or doubled) and values."""
    if len(shape) != 3 or shape[2] not in COLOR_TYPES or shape[0] < 2:
        return False
    if shape[2] == 4 and (alpha is None or not np.all((alpha == 0) | (alpha == 255))):
        return False
    for k, v in text.items():
        if not (0 < len(k) < 80 and k == k.strip() and "  " not in k and _printable(k)):
            return False
        if not (v and _printable(v)):
            return False
    return True


def _printable(s: str) -> bool:
    return s.isascii() and s.isprintable()


def write_png(
    path: Path,
    shape: tuple[int, int, int],
    rows: Callable[[int, int], np.ndarray],
    text: dict[str, str],
    level: int = 1,
) -> None:
    """Writes an (H, W, C) 8-bit image (``writes`` it) as a PNG, atomically, with ``text`` as tEXt
    chunks in key order; zlib ``level``, every row filtered by the one above. ``rows(a, b)`` gives rows
    a..b-1 as (b - a, W, C) uint8, asked in order, ``ROWS`` at a time: the next block is made while zlib
    compresses the last on a thread of its own (zlib lets go of the GIL), one stream in order."""
    h, w, c = shape
    data_size = h * (1 + w * c)
    comp = zlib.compressobj(level, zlib.DEFLATED, _window_bits(data_size), 8, zlib.Z_FILTERED)
    blocks: queue.SimpleQueue = queue.SimpleQueue()
    parts: list[bytes] = []
    failed: list[BaseException] = []

    def compress() -> None:
        try:
            while (block := blocks.get()) is not None:
                if not failed:
                    parts.append(comp.compress(block))
            if not failed:
                parts.append(comp.flush())
        except BaseException as e:  # handed to the caller: no file from a broken stream
            failed.append(e)
            while blocks.get() is not None:
                pass

    worker = threading.Thread(target=compress, name="suture-png", daemon=True)
    worker.start()
    try:
        above = np.zeros(w * c, np.uint8)  # the first row's "above" is zeros
        for a in range(0, h, ROWS):
            b = min(h, a + ROWS)
            px = np.ascontiguousarray(rows(a, b), np.uint8).reshape(b - a, w * c)
            block = np.empty((b - a, 1 + w * c), np.uint8)
            block[:, 0] = FILTER_UP
            np.subtract(px[0], above, out=block[0, 1:])  # modulo 256
            np.subtract(px[1:], px[:-1], out=block[1:, 1:])
            above = px[-1]
            blocks.put(block)
    finally:
        blocks.put(None)
        worker.join()
    if failed:
        raise failed[0]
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
