"""PNG files read from their chunks, without OpenImageIO, where libpng (through which OpenImageIO
reads them) would read the same: a texture's size from the chunks before its pixels
(``png_size``), and whether its pixels decode whole (``decodes``). Each answers only where it can
vouch for libpng's answer (the chunks whole with their CRCs right, the header's fields valid, only
chunks that libpng reads without failing whatever they hold); anything else is left to
OpenImageIO (``core.images``)."""

from __future__ import annotations

import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
# the bit depths of each colour type (palette images are left to OpenImageIO: they need a PLTE)
_DEPTHS = {0: (1, 2, 4, 8, 16), 2: (8, 16), 4: (8, 16), 6: (8, 16)}
# ancillary chunks libpng reads (or skips) as warnings at worst; OpenImageIO takes their metadata
_BENIGN = {b"sRGB", b"gAMA", b"cHRM", b"pHYs", b"oFFs", b"eXIf", b"tEXt", b"zTXt", b"iTXt", b"tIME"}
LARGEST = 16384  # sides up to this only (larger ones meet libpng's and OpenImageIO's limits)
HEAD = 4096  # bytes of a file read for it


def png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) of a PNG whose header libpng opens as it is (see above), else None."""
    if not data.startswith(SIGNATURE) or len(data) < 33:
        return None
    view = memoryview(data)
    length, kind, width, height, depth, colour, compression, filtering, interlace = (
        struct.unpack_from(">I4sIIBBBBB", data, 8)
    )
    if (
        kind != b"IHDR"
        or length != 13
        or not (0 < width <= LARGEST and 0 < height <= LARGEST)
        or depth not in _DEPTHS.get(colour, ())
        or (compression, filtering) != (0, 0)
        or interlace not in (0, 1)
    ):
        return None
    pos = 8
    while pos + 8 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        if kind == b"IDAT":
            return width, height
        end = pos + 12 + length
        if end > len(data) or (pos > 8 and kind not in _BENIGN):
            return None
        if zlib.crc32(view[pos + 4 : end - 4]) != struct.unpack_from(">I", data, end - 4)[0]:
            return None
        pos = end
    return None


_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # by colour type
_PIECE = 1 << 20  # bytes of pixel rows inflated at a time, at most
_SLICE = 1 << 18  # bytes of an IDAT chunk's data given to zlib at a time


def decodes(data: bytes, crcs_checked: bool = False) -> bool:
    """Whether libpng decodes every pixel of this PNG: its header as ``png_size`` vouches for it,
    not interlaced, then consecutive IDAT chunks and the ancillary chunks ``png_size`` allows up
    to IEND, every CRC right, and the IDATs' data one zlib stream that ends (its Adler-32 right)
    with exactly the rows the header declares, each row's filter type 0-4. The rows are inflated
    a megabyte at a time and dropped, not unfiltered. False where it cannot vouch for libpng:
    the caller then decodes the file. ``crcs_checked``: the caller has checked every chunk's CRC
    up to IEND (``core.images`` has, before it asks), so they are not computed again."""
    size = png_size(data)
    if size is None or data[28] != 0:
        return False
    width, height = size
    stride = 1 + (width * _CHANNELS[data[25]] * data[24] + 7) // 8
    expected = stride * height
    inflate = zlib.decompressobj()
    view = memoryview(data)
    produced, idat = 0, 0  # rows' bytes so far; 0 before the IDATs, 1 in them, 2 after
    pos = 8
    while pos + 12 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        end = pos + 12 + length
        if end > len(data):
            return False
        if (
            not crcs_checked
            and zlib.crc32(view[pos + 4 : end - 4]) != struct.unpack_from(">I", data, end - 4)[0]
        ):
            return False
        if kind == b"IEND":
            return idat == 1 and inflate.eof and not inflate.unused_data and produced == expected
        if kind == b"IDAT":
            if idat == 2:
                return False
            idat = 1
            for start in range(pos + 8, end - 4, _SLICE):  # the zlib data's unread tail is copied
                left = view[start : min(start + _SLICE, end - 4)]
                while True:
                    try:
                        rows = inflate.decompress(left, _PIECE)
                    except zlib.error:
                        return False
                    filters = np.frombuffer(rows, np.uint8)[(-produced) % stride :: stride]
                    produced += len(rows)
                    if produced > expected or (filters > 4).any():
                        return False
                    left = inflate.unconsumed_tail
                    if inflate.eof or (not left and len(rows) < _PIECE):  # else rows are pending
                        break
                if inflate.unused_data:
                    return False
        elif pos > 8:
            if kind not in _BENIGN:
                return False
            idat = 2 if idat else 0
        pos = end
    return False


def write_png(rgba: np.ndarray) -> bytes:
    """An 8-bit RGBA PNG of (H, W, 4) pixels, with no time or text chunks."""
    h, w = rgba.shape[:2]
    rows = np.zeros((h, 1 + 4 * w), np.uint8)  # filter type 0 on every row
    rows[:, 1:] = np.ascontiguousarray(rgba, dtype=np.uint8).reshape(h, 4 * w)

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body))
            + kind
            + body
            + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
        )

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + chunk(b"IEND", b"")
    )
