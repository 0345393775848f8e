"""A PNG texture's size read from its chunks before the pixels, without OpenImageIO, where libpng
(through which OpenImageIO opens it) would read the same header: every chunk up to the first IDAT
whole with its CRC right, the header's fields valid, and only chunks that libpng reads without
failing whatever they hold. Anything else is left to ``core.images.texture_size``."""

from __future__ import annotations

import struct
import zlib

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
